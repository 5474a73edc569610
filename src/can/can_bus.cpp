#include "pbn/can/can_bus.hpp"

#include <cerrno>
#include <stdexcept>

#include "pbn/can/socketcan_bus.hpp"
#include "pbn/can/udp_bus.hpp"

namespace pbn::can {

const char* to_string(BusState s) noexcept {
  switch (s) {
    case BusState::kActive: return "error-active";
    case BusState::kWarning: return "error-warning";
    case BusState::kPassive: return "error-passive";
    case BusState::kBusOff: return "bus-off";
  }
  return "?";
}

ErrorInfo decode_error_frame(const Frame& f) noexcept {
  ErrorInfo e;
  if ((f.flags & Frame::kError) == 0) return e;
  e.classes = f.id & 0x1FFFFFFFu;
  if (e.classes & err::kBusOff) {
    e.changes_state = true;
    e.state = BusState::kBusOff;
  } else if (e.classes & err::kRestarted) {
    e.changes_state = true;
    e.state = BusState::kActive;
  } else if ((e.classes & err::kController) && f.len >= 2) {
    const std::uint8_t d = f.data[1];
    e.changes_state = true;
    if (d & (err::kCtrlRxPassive | err::kCtrlTxPassive))
      e.state = BusState::kPassive;
    else if (d & (err::kCtrlRxWarning | err::kCtrlTxWarning))
      e.state = BusState::kWarning;
    else if (d & err::kCtrlActive)
      e.state = BusState::kActive;
    else
      e.changes_state = false;  // RX/TX overflow only
  }
  return e;
}

void Bus::note_error_frame(const Frame& f) noexcept {
  ++counters_.error_frames;
  const ErrorInfo e = decode_error_frame(f);
  if (!e.changes_state) return;
  if (e.state == BusState::kBusOff && state() != BusState::kBusOff) ++counters_.bus_off;
  if (e.classes & err::kRestarted) ++counters_.restarts;
  set_state(e.state);
}

SendStatus Bus::note_send(long written, unsigned long wanted) noexcept {
  if (written >= 0 && static_cast<unsigned long>(written) == wanted) {
    ++counters_.tx;
    return SendStatus::kOk;
  }
  if (errno == ENOBUFS || errno == EAGAIN) {  // a full TX queue: the master counts it as a fault
    ++counters_.tx_queue_full;
    return SendStatus::kQueueFull;
  }
  ++counters_.tx_errors;  // on CAN-over-UDP also ECONNREFUSED: nobody listens (no ACK on a bus)
  return SendStatus::kError;
}

std::unique_ptr<Bus> open_bus(const std::string& spec) {
  const auto colon = spec.find(':');
  const std::string kind = spec.substr(0, colon), rest = colon == std::string::npos ? "" : spec.substr(colon + 1);
  if (kind == "socketcan" && !rest.empty()) return std::make_unique<SocketCanBus>(rest);
  if (kind == "udp") {
    // udp:LOCAL_PORT:PEER_HOST:PEER_PORT
    const auto a = rest.find(':'), b = rest.rfind(':');
    if (a != std::string::npos && b != a) {
      try {
        std::size_t used = 0;
        const int local = std::stoi(rest.substr(0, a), &used);
        const int peer = std::stoi(rest.substr(b + 1));
        const std::string host = rest.substr(a + 1, b - a - 1);
        if (local > 0 && local < 65536 && peer > 0 && peer < 65536 && !host.empty()) return std::make_unique<UdpBus>(local, host, peer);
      } catch (const std::logic_error&) {
      }
    }
  }
  throw std::runtime_error("can bus \"" + spec + "\": expected socketcan:IFACE or udp:LOCAL_PORT:PEER_HOST:PEER_PORT (ports 1-65535)");
}

}  // namespace pbn::can
