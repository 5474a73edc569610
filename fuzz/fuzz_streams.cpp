// libFuzzer target: the instruments' TCP streams (docs/interrogator-protocols.md). The first byte
// picks the protocol; the rest is a byte stream framed and decoded record by record, as
// StreamClient does. Whatever a decoder accepts satisfies every documented rule.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "pbn/interrogator/stream_protocols.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pbn::interrogator;
  if (size < 1) return 0;
  const Protocol p = (data[0] & 1) ? Protocol::kIllumisense : Protocol::kHyperion;
  const DatagramLimits lim{1500.0, 1600.0, 0};
  static pbn::InterrogatorSample out;
  std::size_t off = 1;
  while (off < size) {
    const Frame f = next_frame(p, data + off, size - off);
    if (f.status != Frame::kRecord) break;
    if (f.total > size - off || f.body + f.body_bytes > f.total) std::abort();
    PeakDrops drops;
    if (decode_record(p, data + off + f.body, f.body_bytes, f.instrument_status, lim, out, drops) == RecordError::kOk) {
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
    }
    off += f.total;
  }
  return 0;
}
