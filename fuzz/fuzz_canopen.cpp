// libFuzzer target: every CANopen and CAN decoder pbn has (SDO both ways, EMCY, heartbeat, NMT,
// RPDO/TPDO, error frames, CAN-over-UDP datagrams), and the master's DriveLink and a simulated
// drive fed the decoded frames. Input: CAN-over-UDP bytes, or 14-byte frames (id u32, len,
// flags, 8 data) when the first byte is 0xFF.
#include <cstdint>
#include <cstring>

#include "pbn/can/udp_bus.hpp"
#include "pbn/canopen/codec.hpp"
#include "pbn/canopen/drive.hpp"
#include "pbn/canopen/simulated_drive.hpp"

namespace {
// A bus that swallows everything (the fuzzer only drives decoders and state machines).
class NullBus final : public pbn::can::Bus {
 public:
  void set_filters(const std::vector<pbn::can::Filter>&) override {}
  pbn::can::SendStatus send(const pbn::can::Frame&) noexcept override { return pbn::can::SendStatus::kOk; }
  bool receive(pbn::can::Frame&) noexcept override { return false; }
  int fd() const noexcept override { return -1; }
  bool restart(std::string&) override { return true; }
  std::string describe() const override { return "null"; }
};

void decode_all(const pbn::can::Frame& f, pbn::canopen::DriveLink& link, pbn::canopen::SimulatedDrive& drive, NullBus& bus, double t) {
  using namespace pbn::canopen;
  for (std::uint8_t node : {std::uint8_t{1}, static_cast<std::uint8_t>(f.id & 0x7F)}) {
    Sdo s;
    decode_sdo(f, node, true, s);
    decode_sdo(f, node, false, s);
    std::uint16_t w = 0;
    std::int32_t p = 0;
    decode_rpdo1(f, node, w, p);
    decode_tpdo1(f, node, w, p);
    NmtCommand c;
    decode_nmt(f, node, c);
    if (s.kind == SdoKind::kAbort) (void)sdo_abort_text(s.value);
  }
  std::uint8_t n = 0;
  Emcy e;
  if (decode_emcy(f, n, e)) (void)emcy_text(e.code);
  NmtState ns;
  decode_heartbeat(f, n, ns);
  (void)pbn::can::decode_error_frame(f);
  (void)decode_statusword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
  link.on_frame(f, t);
  link.tick(t, bus);
  drive.on_frame(f, t, bus);
  drive.step(t, 1e-3, bus);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static NullBus bus;
  pbn::canopen::DriveLink link;
  pbn::canopen::DriveConfig dc;
  pbn::canopen::MasterConfig mc;
  link.configure(dc, mc);
  link.begin(0.0);
  pbn::canopen::SimulatedDrive drive;
  drive.power_on(0.0);
  drive.step(1.0, 1e-3, bus);  // booted
  double t = 1.0;
  if (size > 0 && data[0] == 0xFF) {
    for (std::size_t i = 1; i + 14 <= size; i += 14) {
      pbn::can::Frame f;
      std::memcpy(&f.id, data + i, 4);
      f.len = data[i + 4] % 9;
      f.flags = data[i + 5] & 7;
      std::memcpy(f.data.data(), data + i + 6, 8);
      decode_all(f, link, drive, bus, t += 1e-3);
      link.cycle(t, bus);
    }
    return 0;
  }
  pbn::can::Frame frames[pbn::can::kUdpMaxFrames];
  const int n = pbn::can::decode_udp_frames(data, size, frames);
  for (int i = 0; i < n; ++i) decode_all(frames[i], link, drive, bus, t += 1e-3);
  return 0;
}
