#pragma once
// CAN-over-UDP: the frames of a CAN bus carried in UDP datagrams between two processes (the
// controller and pbn-virtual-bench) on machines without AF_CAN. docs/bench.md ("CAN-over-UDP") has the
// wire format; each datagram holds 1-32 frames in SocketCAN's id encoding.

#include <cstddef>
#include <cstdint>

#include "pbn/can/can_bus.hpp"

namespace pbn::can {

constexpr std::uint32_t kUdpMagic = 0x4E414350u;  // "PCAN" little-endian
constexpr std::uint8_t kUdpVersion = 1;
constexpr int kUdpMaxFrames = 32;
constexpr std::size_t kUdpHeaderBytes = 8, kUdpFrameBytes = 16;

/// Encodes frames [0, n) into buf (capacity cap); returns the bytes written (0: does not fit).
std::size_t encode_udp_frames(const Frame* frames, int n, std::uint8_t* buf, std::size_t cap) noexcept;
/// Decodes one datagram into out (capacity kUdpMaxFrames); returns the frame count, or -1 for an
/// invalid datagram (bad magic, version, count, length, DLC or reserved bits). Pure.
int decode_udp_frames(const std::uint8_t* buf, std::size_t len, Frame* out) noexcept;

class UdpBus final : public Bus {
 public:
  /// Binds 127.0.0.1:local_port (or the address given) and sends to peer_host:peer_port.
  /// Throws std::runtime_error with the address and the system error.
  UdpBus(int local_port, const std::string& peer_host, int peer_port, const std::string& bind_host = "127.0.0.1");
  ~UdpBus() override;
  UdpBus(const UdpBus&) = delete;
  UdpBus& operator=(const UdpBus&) = delete;

  void set_filters(const std::vector<Filter>& filters) override;
  [[nodiscard]] SendStatus send(const Frame& f) noexcept override;
  bool receive(Frame& f) noexcept override;
  int fd() const noexcept override { return fd_; }
  bool restart(std::string& why) override;
  std::string describe() const override;

 private:
  bool pass(const Frame& f) const noexcept;
  int fd_ = -1;
  std::string desc_;
  std::array<std::uint8_t, 16> peer_{};  // sockaddr_in
  std::array<Frame, kUdpMaxFrames> pending_{};
  int pending_n_ = 0, pending_i_ = 0;
  std::array<Filter, 64> filters_{};
  int n_filters_ = 0;
};

}  // namespace pbn::can
