#include "pbn/can/socketcan_bus.hpp"

#include <fcntl.h>
#include <libsocketcan.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace pbn::can {

static_assert(err::kBusOff == CAN_ERR_BUSOFF && err::kRestarted == CAN_ERR_RESTARTED && err::kController == CAN_ERR_CRTL &&
                  err::kTxTimeout == CAN_ERR_TX_TIMEOUT && err::kCtrlTxPassive == CAN_ERR_CRTL_TX_PASSIVE,
              "error classes follow linux/can/error.h");

SocketCanBus::SocketCanBus(const std::string& iface) : iface_(iface) {
  if (iface.empty() || iface.size() >= IFNAMSIZ) throw std::runtime_error("can bus socketcan:" + iface + ": bad interface name");
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) {
    const int e = errno;
    throw std::runtime_error("can bus socketcan:" + iface + ": socket(PF_CAN): " + std::strerror(e) +
                             (e == EAFNOSUPPORT ? " (this kernel has no AF_CAN; use the udp: transport or the vcan VM)" : ""));
  }
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, iface.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) != 0) {
    const int e = errno;
    ::close(fd_);
    throw std::runtime_error("can bus socketcan:" + iface + ": no such interface (" + std::strerror(e) + ")");
  }
  const can_err_mask_t emask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED | CAN_ERR_PROT | CAN_ERR_ACK;
  ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &emask, sizeof emask);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    ::close(fd_);
    throw std::runtime_error("can bus socketcan:" + iface + ": bind: " + std::strerror(e));
  }
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

void SocketCanBus::set_filters(const std::vector<Filter>& filters) {
  std::vector<can_filter> f;
  f.reserve(filters.size());
  for (const Filter& x : filters) f.push_back(can_filter{x.id, x.mask | CAN_EFF_FLAG | CAN_RTR_FLAG});
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, f.empty() ? nullptr : f.data(),
                   static_cast<socklen_t>(f.size() * sizeof(can_filter))) != 0)
    throw std::runtime_error("can bus socketcan:" + iface_ + ": CAN_RAW_FILTER: " + std::strerror(errno));
}

SendStatus SocketCanBus::send(const Frame& f) noexcept {
  if (state() == BusState::kBusOff) return SendStatus::kBusOff;
  can_frame cf{};
  cf.can_id = (f.flags & Frame::kExtended) ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
  if (f.flags & Frame::kRtr) cf.can_id |= CAN_RTR_FLAG;
  cf.can_dlc = f.len > 8 ? 8 : f.len;
  std::memcpy(cf.data, f.data.data(), 8);
  return note_send(::write(fd_, &cf, sizeof cf), sizeof cf);
}

bool SocketCanBus::receive(Frame& f) noexcept {
  can_frame cf{};
  const ssize_t r = ::read(fd_, &cf, sizeof cf);
  if (r != static_cast<ssize_t>(sizeof cf)) {
    if (r >= 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) ++counters_.rx_errors;
    return false;
  }
  f = Frame{};
  f.len = cf.can_dlc > 8 ? 8 : cf.can_dlc;
  std::memcpy(f.data.data(), cf.data, 8);
  if (cf.can_id & CAN_ERR_FLAG) {
    f.flags = Frame::kError;
    f.id = cf.can_id & CAN_ERR_MASK;
    note_error_frame(f);
  } else {
    f.flags =
        static_cast<std::uint8_t>(((cf.can_id & CAN_EFF_FLAG) ? Frame::kExtended : 0) | ((cf.can_id & CAN_RTR_FLAG) ? Frame::kRtr : 0));
    f.id = cf.can_id & ((cf.can_id & CAN_EFF_FLAG) ? CAN_EFF_MASK : CAN_SFF_MASK);
  }
  ++counters_.rx;
  return true;
}

bool SocketCanBus::restart(std::string& why) {
  // can_do_restart needs CAP_NET_ADMIN and a real controller (vcan has no bus-off).
  if (::can_do_restart(iface_.c_str()) != 0) {
    why = "can_do_restart(" + iface_ + ") failed (" + std::strerror(errno) + "): needs CAP_NET_ADMIN, or set 'ip link set " + iface_ +
          " type can restart-ms 100'";
    return false;
  }
  set_state(BusState::kActive);  // counters_ belong to the real-time thread: restarts counts RESTARTED frames
  why.clear();
  return true;
}

}  // namespace pbn::can
