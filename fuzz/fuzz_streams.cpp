// libFuzzer target: the instruments' TCP streams (docs/interrogator-protocols.md). The first byte
// picks the protocol; the rest is a byte stream framed and decoded record by record, as
// StreamClient does. Whatever a decoder accepts satisfies every documented rule.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "pbn/interrogator/stream_protocols.hpp"
#include "sample_rules.hpp"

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
    if (decode_record(p, data + off + f.body, f.body_bytes, f.instrument_status, lim, out, drops) == RecordError::kOk)
      check_accepted_sample(out, lim);
    off += f.total;
  }
  return 0;
}
