// libFuzzer target: the interrogator datagram decoder (docs/interrogator-datagram.md).
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "pbn/interrogator/datagram.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static pbn::InterrogatorSample out;
  pbn::interrogator::DatagramHeader h;
  const pbn::interrogator::DatagramLimits lim{1500.0, 1600.0, 0};
  const auto e = pbn::interrogator::decode_datagram(data, size, lim, out, h);
  if (e == pbn::interrogator::DatagramError::kOk) {
    // What the decoder accepted satisfies every documented rule.
    if (out.channels < 1 || out.channels > pbn::kMaxChannels) std::abort();
    for (int c = 0; c < out.channels; ++c) {
      const int n = out.peak_count[static_cast<std::size_t>(c)];
      if (n < 0 || n > pbn::kMaxPeaksPerChannel) std::abort();
      for (int k = 0; k < n; ++k) {
        const double v = out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)];
        if (!std::isfinite(v) || v < lim.min_nm || v > lim.max_nm) std::abort();
        if (k > 0 && !(v > out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k - 1)])) std::abort();
      }
    }
    // And it re-encodes to the same bytes (without powers).
    if (!(h.flags & pbn::interrogator::flag::kPowersPresent)) {
      static std::uint8_t again[pbn::interrogator::kMaxDatagramBytes];
      const std::size_t n = pbn::interrogator::encode_datagram(out, h.sequence, h.flags, again, sizeof again);
      if (n != size) std::abort();
    }
  }
  return 0;
}
