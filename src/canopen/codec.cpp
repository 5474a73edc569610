#include "pbn/canopen/codec.hpp"

#include "pbn/rt/byte_order.hpp"

namespace pbn::canopen {
namespace {

Frame make(std::uint32_t id, std::uint8_t len) noexcept {
  Frame f;
  f.id = id;
  f.len = len;
  return f;
}
bool plain(const Frame& f) noexcept { return (f.flags & (Frame::kExtended | Frame::kRtr | Frame::kError)) == 0; }

}  // namespace

const char* to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
    case NmtState::kUnknown: break;
  }
  return "unknown";
}

Frame nmt(NmtCommand cmd, std::uint8_t node) noexcept {
  Frame f = make(kNmtId, 2);
  f.data[0] = static_cast<std::uint8_t>(cmd);
  f.data[1] = node;
  return f;
}

Frame sync_frame() noexcept { return make(kSyncId, 0); }

Frame heartbeat(std::uint8_t node, NmtState s) noexcept {
  Frame f = make(kHeartbeatBase + node, 1);
  f.data[0] = static_cast<std::uint8_t>(s);
  return f;
}

bool decode_heartbeat(const Frame& f, std::uint8_t& node, NmtState& state) noexcept {
  if (!plain(f) || f.len != 1 || f.id <= kHeartbeatBase || f.id > kHeartbeatBase + 127) return false;
  node = static_cast<std::uint8_t>(f.id - kHeartbeatBase);
  switch (f.data[0] & 0x7F) {
    case 0x00: state = NmtState::kBootUp; break;
    case 0x04: state = NmtState::kStopped; break;
    case 0x05: state = NmtState::kOperational; break;
    case 0x7F: state = NmtState::kPreOperational; break;
    default: state = NmtState::kUnknown; break;
  }
  return true;
}

bool decode_nmt(const Frame& f, std::uint8_t self, NmtCommand& cmd) noexcept {
  if (!plain(f) || f.id != kNmtId || f.len != 2 || (f.data[1] != 0 && f.data[1] != self)) return false;
  switch (f.data[0]) {
    case 0x01:
    case 0x02:
    case 0x80:
    case 0x81:
    case 0x82: cmd = static_cast<NmtCommand>(f.data[0]); return true;
    default: return false;
  }
}

namespace {
Frame sdo(std::uint32_t id, std::uint8_t ccs, std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept {
  Frame f = make(id, 8);
  f.data[0] = ccs;
  rt::put_u16(&f.data[1], index);
  f.data[3] = sub;
  rt::put_u32(&f.data[4], value);
  return f;
}
std::uint8_t size_bits(std::uint8_t size) noexcept { return static_cast<std::uint8_t>((4 - (size < 1 ? 4 : size > 4 ? 4 : size)) << 2); }
std::uint32_t masked(std::uint32_t v, std::uint8_t size) noexcept { return size >= 4 ? v : v & ((1u << (8 * size)) - 1u); }
}  // namespace

Frame sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  return sdo(kSdoRxBase + node, 0x40, index, sub, 0);
}
Frame sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) noexcept {
  return sdo(kSdoRxBase + node, static_cast<std::uint8_t>(0x23 | size_bits(size)), index, sub, masked(value, size));
}
Frame sdo_upload_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) noexcept {
  return sdo(kSdoTxBase + node, static_cast<std::uint8_t>(0x43 | size_bits(size)), index, sub, masked(value, size));
}
Frame sdo_download_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  return sdo(kSdoTxBase + node, 0x60, index, sub, 0);
}
Frame sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t code, bool from_server) noexcept {
  return sdo((from_server ? kSdoTxBase : kSdoRxBase) + node, 0x80, index, sub, code);
}

bool decode_sdo(const Frame& f, std::uint8_t node, bool from_server, Sdo& out) noexcept {
  if (!plain(f) || f.id != (from_server ? kSdoTxBase : kSdoRxBase) + node || f.len != 8) return false;
  out = Sdo{};
  const std::uint8_t c = f.data[0];
  out.index = rt::get_u16(&f.data[1]);
  out.sub = f.data[3];
  out.value = rt::get_u32(&f.data[4]);
  const std::uint8_t scs = c >> 5;
  const bool expedited = (c & 0x02) != 0, sized = (c & 0x01) != 0;
  const std::uint8_t size = sized ? static_cast<std::uint8_t>(4 - ((c >> 2) & 0x03)) : 0;
  if (c == 0x80) {
    out.kind = SdoKind::kAbort;
    return true;
  }
  if (from_server) {
    if (scs == 2 && expedited) {  // upload response
      out.kind = SdoKind::kUploadResponse;
      out.size = size;
      if (size) out.value = masked(out.value, size);
      return true;
    }
    if (c == 0x60) {
      out.kind = SdoKind::kDownloadResponse;
      out.value = 0;
      return true;
    }
  } else {
    if (c == 0x40) {
      out.kind = SdoKind::kUploadRequest;
      out.value = 0;
      return true;
    }
    if (scs == 1 && expedited) {
      out.kind = SdoKind::kDownloadRequest;
      out.size = size;
      if (size) out.value = masked(out.value, size);
      return true;
    }
  }
  out.kind = SdoKind::kUnsupported;  // segmented / block transfers: pbn needs none
  return true;
}

const char* sdo_abort_text(std::uint32_t code) noexcept {
  switch (code) {
    case 0x05030000: return "toggle bit not alternated";
    case 0x05040000: return "SDO protocol timed out";
    case 0x05040001: return "command specifier not valid or unknown";
    case 0x06010000: return "unsupported access to an object";
    case 0x06010001: return "attempt to read a write-only object";
    case 0x06010002: return "attempt to write a read-only object";
    case 0x06020000: return "object does not exist in the object dictionary";
    case 0x06040041: return "object cannot be mapped to the PDO";
    case 0x06040042: return "mapped objects would exceed the PDO length";
    case 0x06070010: return "data type does not match, length of service parameter does not match";
    case 0x06090011: return "sub-index does not exist";
    case 0x06090030: return "invalid value for parameter (download only)";
    case 0x06090031: return "value of parameter written too high";
    case 0x06090032: return "value of parameter written too low";
    case 0x08000000: return "general error";
    case 0x08000020: return "data cannot be transferred or stored to the application";
    case 0x08000022: return "data cannot be transferred because of the present device state";
    default: return "unknown abort code";
  }
}

Frame emcy(std::uint8_t node, const Emcy& e) noexcept {
  Frame f = make(kEmcyBase + node, 8);
  rt::put_u16(&f.data[0], e.code);
  f.data[2] = e.reg;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = e.vendor[i];
  return f;
}

bool decode_emcy(const Frame& f, std::uint8_t& node, Emcy& out) noexcept {
  if (!plain(f) || f.id <= kEmcyBase || f.id > kEmcyBase + 127 || f.len != 8) return false;
  node = static_cast<std::uint8_t>(f.id - kEmcyBase);
  out.code = rt::get_u16(&f.data[0]);
  out.reg = f.data[2];
  for (std::size_t i = 0; i < 5; ++i) out.vendor[i] = f.data[3 + i];
  return true;
}

const char* emcy_text(std::uint16_t code) noexcept {
  switch (code) {
    case 0x0000: return "no error / error reset";
    case 0x1000: return "generic error";
    case 0x2310: return "overcurrent";
    case 0x3210: return "overvoltage";
    case 0x3220: return "undervoltage";
    case 0x4210: return "excess temperature (device)";
    case 0x5113: return "logic supply voltage too low";
    case 0x6100: return "internal software error";
    case 0x7320: return "position sensor error";
    case 0x8110: return "CAN overrun (objects lost)";
    case 0x8120: return "CAN in error passive mode";
    case 0x8130: return "life guard or heartbeat error";
    case 0x8140: return "recovered from bus-off";
    case 0x8250: return "RPDO timeout";
    case 0x8611: return "following error";
    case 0xFF01: return "software position limit";
    default: break;
  }
  switch (code & 0xF000) {
    case 0x2000: return "current";
    case 0x3000: return "voltage";
    case 0x4000: return "temperature";
    case 0x5000: return "device hardware";
    case 0x6000: return "device software";
    case 0x7000: return "additional modules";
    case 0x8000: return "monitoring / communication";
    case 0xF000: return "additional functions";
    default: return "unclassified";
  }
}

const char* to_string(DriveState s) noexcept {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn: return "not ready to switch on";
    case DriveState::kSwitchOnDisabled: return "switch on disabled";
    case DriveState::kReadyToSwitchOn: return "ready to switch on";
    case DriveState::kSwitchedOn: return "switched on";
    case DriveState::kOperationEnabled: return "operation enabled";
    case DriveState::kQuickStopActive: return "quick stop active";
    case DriveState::kFaultReactionActive: return "fault reaction active";
    case DriveState::kFault: return "fault";
    case DriveState::kUnknown: break;
  }
  return "unknown";
}

DriveState decode_statusword(std::uint16_t w) noexcept {
  if ((w & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((w & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((w & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((w & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((w & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((w & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((w & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((w & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kUnknown;
}

Frame rpdo1(std::uint8_t node, std::uint16_t controlword, std::int32_t target_inc) noexcept {
  Frame f = make(kRpdo1Base + node, 6);
  rt::put_u16(&f.data[0], controlword);
  rt::put_u32(&f.data[2], static_cast<std::uint32_t>(target_inc));
  return f;
}
bool decode_rpdo1(const Frame& f, std::uint8_t node, std::uint16_t& controlword, std::int32_t& target_inc) noexcept {
  if (!plain(f) || f.id != kRpdo1Base + node || f.len != 6) return false;
  controlword = rt::get_u16(&f.data[0]);
  target_inc = static_cast<std::int32_t>(rt::get_u32(&f.data[2]));
  return true;
}
Frame tpdo1(std::uint8_t node, std::uint16_t statusword, std::int32_t position_inc) noexcept {
  Frame f = make(kTpdo1Base + node, 6);
  rt::put_u16(&f.data[0], statusword);
  rt::put_u32(&f.data[2], static_cast<std::uint32_t>(position_inc));
  return f;
}
bool decode_tpdo1(const Frame& f, std::uint8_t node, std::uint16_t& statusword, std::int32_t& position_inc) noexcept {
  if (!plain(f) || f.id != kTpdo1Base + node || f.len != 6) return false;
  statusword = rt::get_u16(&f.data[0]);
  position_inc = static_cast<std::int32_t>(rt::get_u32(&f.data[2]));
  return true;
}

}  // namespace pbn::canopen
