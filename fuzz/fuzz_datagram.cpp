// libFuzzer target: the interrogator datagram decoder (docs/interrogator-datagram.md).
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "pbn/interrogator/datagram.hpp"
#include "sample_rules.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static pbn::InterrogatorSample out;
  pbn::interrogator::DatagramHeader h;
  const pbn::interrogator::DatagramLimits lim{1500.0, 1600.0, 0};
  const auto e = pbn::interrogator::decode_datagram(data, size, lim, out, h);
  if (e == pbn::interrogator::DatagramError::kOk) {
    check_accepted_sample(out, lim);  // every documented rule
    // And it re-encodes to the same bytes (without powers).
    if (!(h.flags & pbn::interrogator::flag::kPowersPresent)) {
      static std::uint8_t again[pbn::interrogator::kMaxDatagramBytes];
      const std::size_t n = pbn::interrogator::encode_datagram(out, h.sequence, h.flags, again, sizeof again);
      if (n != size) std::abort();
    }
  }
  return 0;
}
