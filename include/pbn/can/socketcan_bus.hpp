#pragma once
// SocketCAN (CAN_RAW) on a Linux CAN interface (can0 on the bench, vcan0 in tests): kernel
// filters, error frames (bus-off, controller state, restarted, TX timeout), O_NONBLOCK I/O with
// ENOBUFS counted, and the interface's restart after bus-off through libsocketcan.

#include "pbn/can/can_bus.hpp"

namespace pbn::can {

class SocketCanBus final : public Bus {
 public:
  /// Opens CAN_RAW on `iface`. Throws std::runtime_error naming the interface and the error
  /// (EAFNOSUPPORT: this kernel has no AF_CAN; use the udp: transport).
  explicit SocketCanBus(const std::string& iface);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  void set_filters(const std::vector<Filter>& filters) override;
  [[nodiscard]] SendStatus send(const Frame& f) noexcept override;
  bool receive(Frame& f) noexcept override;
  int fd() const noexcept override { return fd_; }
  bool restart(std::string& why) override;
  std::string describe() const override { return "socketcan:" + iface_; }

 private:
  int fd_ = -1;
  std::string iface_;
};

}  // namespace pbn::can
