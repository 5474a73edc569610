#include "pbn/can/udp_bus.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "pbn/rt/byte_order.hpp"

namespace pbn::can {

std::size_t encode_udp_frames(const Frame* frames, int n, std::uint8_t* buf, std::size_t cap) noexcept {
  if (n < 1 || n > kUdpMaxFrames) return 0;
  const std::size_t need = kUdpHeaderBytes + kUdpFrameBytes * static_cast<std::size_t>(n);
  if (cap < need) return 0;
  std::memset(buf, 0, need);
  rt::put_u32(buf, kUdpMagic);
  buf[4] = kUdpVersion;
  buf[5] = static_cast<std::uint8_t>(n);
  for (int i = 0; i < n; ++i) {
    const Frame& f = frames[i];
    std::uint8_t* p = buf + kUdpHeaderBytes + kUdpFrameBytes * static_cast<std::size_t>(i);
    std::uint32_t id = f.id & ((f.flags & Frame::kExtended) ? 0x1FFFFFFFu : 0x7FFu);
    if (f.flags & Frame::kError) id = (f.id & 0x1FFFFFFFu) | 0x20000000u;
    if (f.flags & Frame::kExtended) id |= 0x80000000u;
    if (f.flags & Frame::kRtr) id |= 0x40000000u;
    rt::put_u32(p, id);
    p[4] = f.len > 8 ? 8 : f.len;
    std::memcpy(p + 8, f.data.data(), 8);
  }
  return need;
}

int decode_udp_frames(const std::uint8_t* buf, std::size_t len, Frame* out) noexcept {
  if (buf == nullptr || len < kUdpHeaderBytes) return -1;
  if (rt::get_u32(buf) != kUdpMagic || buf[4] != kUdpVersion || buf[6] != 0 || buf[7] != 0) return -1;
  const int n = buf[5];
  if (n < 1 || n > kUdpMaxFrames || len != kUdpHeaderBytes + kUdpFrameBytes * static_cast<std::size_t>(n)) return -1;
  for (int i = 0; i < n; ++i) {
    const std::uint8_t* p = buf + kUdpHeaderBytes + kUdpFrameBytes * static_cast<std::size_t>(i);
    const std::uint32_t id = rt::get_u32(p);
    Frame& f = out[i];
    f = Frame{};
    f.len = p[4];
    if (f.len > 8 || p[5] != 0 || p[6] != 0 || p[7] != 0) return -1;
    const bool eff = (id & 0x80000000u) != 0, rtr = (id & 0x40000000u) != 0, errf = (id & 0x20000000u) != 0;
    if (!eff && !errf && (id & 0x1FFFF800u) != 0) return -1;  // an 11-bit id with high bits set
    f.id = id & 0x1FFFFFFFu;
    f.flags = static_cast<std::uint8_t>((eff ? Frame::kExtended : 0) | (rtr ? Frame::kRtr : 0) | (errf ? Frame::kError : 0));
    std::memcpy(f.data.data(), p + 8, 8);
  }
  return n;
}

UdpBus::UdpBus(int local_port, const std::string& peer_host, int peer_port, const std::string& bind_host)
    : desc_("udp:" + std::to_string(local_port) + ":" + peer_host + ":" + std::to_string(peer_port)) {
  sockaddr_in local{}, peer{};
  local.sin_family = peer.sin_family = AF_INET;
  local.sin_port = htons(static_cast<std::uint16_t>(local_port));
  peer.sin_port = htons(static_cast<std::uint16_t>(peer_port));
  if (inet_pton(AF_INET, bind_host.c_str(), &local.sin_addr) != 1 || inet_pton(AF_INET, peer_host.c_str(), &peer.sin_addr) != 1)
    throw std::runtime_error("can bus " + desc_ + ": addresses must be IPv4 dotted quads");
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error("can bus " + desc_ + ": socket: " + std::strerror(errno));
  const int rcvbuf = 1 << 20;
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
    const int e = errno;
    ::close(fd_);
    throw std::runtime_error("can bus " + desc_ + ": bind " + bind_host + ":" + std::to_string(local_port) + ": " + std::strerror(e));
  }
  static_assert(sizeof(sockaddr_in) == 16, "sockaddr_in");
  std::memcpy(peer_.data(), &peer, sizeof peer);
}

UdpBus::~UdpBus() {
  if (fd_ >= 0) ::close(fd_);
}

void UdpBus::set_filters(const std::vector<Filter>& filters) {
  if (filters.size() > filters_.size()) throw std::invalid_argument("can bus " + desc_ + ": at most 64 filters");
  n_filters_ = static_cast<int>(filters.size());
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
}

bool UdpBus::pass(const Frame& f) const noexcept {
  if (n_filters_ == 0 || (f.flags & Frame::kError)) return true;
  for (int i = 0; i < n_filters_; ++i)
    if ((f.id & filters_[static_cast<std::size_t>(i)].mask) ==
        (filters_[static_cast<std::size_t>(i)].id & filters_[static_cast<std::size_t>(i)].mask))
      return true;
  return false;
}

SendStatus UdpBus::send(const Frame& f) noexcept {
  if (state() == BusState::kBusOff) return SendStatus::kBusOff;
  std::array<std::uint8_t, kUdpHeaderBytes + kUdpFrameBytes> buf{};
  const std::size_t n = encode_udp_frames(&f, 1, buf.data(), buf.size());
  return note_send(::sendto(fd_, buf.data(), n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(peer_.data()), sizeof(sockaddr_in)), n);
}

bool UdpBus::receive(Frame& f) noexcept {
  for (;;) {
    while (pending_i_ < pending_n_) {
      f = pending_[static_cast<std::size_t>(pending_i_++)];
      if (f.flags & Frame::kError) {
        note_error_frame(f);
        ++counters_.rx;
        return true;
      }
      if (pass(f)) {
        ++counters_.rx;
        return true;
      }
    }
    std::array<std::uint8_t, 1024> buf{};
    const ssize_t r = ::recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT);
    if (r < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != ECONNREFUSED) ++counters_.rx_errors;
      return false;
    }
    const int n = decode_udp_frames(buf.data(), static_cast<std::size_t>(r), pending_.data());
    if (n < 0) {
      ++counters_.malformed;
      continue;
    }
    pending_n_ = n;
    pending_i_ = 0;
  }
}

bool UdpBus::restart(std::string& why) {
  // The UDP "controller" leaves bus-off when told to: the peer injected the error frame.
  set_state(BusState::kActive);  // counters_ belong to the real-time thread: restarts counts RESTARTED frames
  why.clear();
  return true;
}

std::string UdpBus::describe() const { return desc_; }

}  // namespace pbn::can
