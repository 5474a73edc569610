#include "pbn/interrogator/receiver.hpp"
#include "pbn/interrogator/stream_client.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace pbn::interrogator {

namespace {
constexpr std::int32_t kRestartWindow = 1000;  // a jump back by more than this: the source restarted
}

Receiver::Receiver(const ReceiverConfig& cfg) : cfg_(cfg) {
  const std::string where = "interrogator.bind " + cfg.bind_host + ":" + std::to_string(cfg.port);
  if (cfg.port < 0 || cfg.port > 65535)
    throw std::runtime_error("interrogator.port = " + std::to_string(cfg.port) + " is out of range: allowed [0, 65535]");
  if (cfg.source_port < 0 || cfg.source_port > 65535)
    throw std::runtime_error("interrogator.source_port = " + std::to_string(cfg.source_port) + " is out of range: allowed [0, 65535]");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(cfg.port));
  in_addr src{};
  if (inet_pton(AF_INET, cfg.bind_host.c_str(), &a.sin_addr) != 1)
    throw std::runtime_error(where + ": interrogator.bind_host is not an IPv4 address");
  if (inet_pton(AF_INET, cfg.source_host.c_str(), &src) != 1)
    throw std::runtime_error("interrogator.source_host = \"" + cfg.source_host + "\" is not an IPv4 address");
  source_addr_ = src.s_addr;
  source_port_ = htons(static_cast<std::uint16_t>(cfg.source_port));
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(where + ": socket: " + std::strerror(errno));
  const int rcvbuf = 1 << 20;
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    ::close(fd_);
    throw std::runtime_error(where + ": bind: " + std::strerror(e));
  }
  socklen_t len = sizeof a;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

std::string Receiver::describe() const {
  return "pbn datagrams on udp " + cfg_.bind_host + ":" + std::to_string(port_) + " from " + cfg_.source_host +
         (cfg_.source_port > 0 ? ":" + std::to_string(cfg_.source_port) : std::string());
}

std::unique_ptr<SampleSource> open_source(Protocol p, const ReceiverConfig& udp, const StreamConfig& tcp) {
  if (p == Protocol::kPbn) return std::make_unique<Receiver>(udp);
  StreamConfig c = tcp;
  c.protocol = p;
  return std::make_unique<StreamClient>(c);
}

Receiver::~Receiver() {
  if (fd_ >= 0) ::close(fd_);
}

bool Receiver::accept(const std::uint8_t* buf, std::size_t n, InterrogatorSample& out) noexcept {
  DatagramHeader h;
  const DatagramError e = decode_datagram(buf, n, cfg_.limits, scratch_, h);
  if (e != DatagramError::kOk) {
    ++counters_.invalid;
    ++counters_.by_error[static_cast<std::size_t>(e)];
    last_error_ = e;
    return false;
  }
  if (have_seq_) {
    const auto d = static_cast<std::int32_t>(h.sequence - last_seq_);  // wraps at 2^32
    if (d == 0) {
      ++counters_.duplicates;
      return false;
    }
    if (d < 0 && d >= -kRestartWindow) {
      ++counters_.stale;  // reordered: an older sample than one already used
      return false;
    }
    if (d < 0)
      ++counters_.restarts;
    else
      counters_.lost += static_cast<std::uint64_t>(d - 1);
  }
  if (h.flags & flag::kUpstreamDrop) ++counters_.upstream_drops;
  have_seq_ = true;
  last_seq_ = h.sequence;
  last_ = h;
  ++counters_.accepted;
  out = scratch_;
  return true;
}

bool Receiver::drain(InterrogatorSample& out, int max_datagrams) noexcept {
  bool fresh = false;
  std::array<std::uint8_t, kMaxDatagramBytes + 64> buf{};
  for (int i = 0; i < max_datagrams; ++i) {
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t r = ::recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &len);
    if (r < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK) ++counters_.socket_errors;
      break;
    }
    ++counters_.datagrams;
    if (from.sin_addr.s_addr != source_addr_ || (source_port_ != 0 && from.sin_port != source_port_)) {
      ++counters_.wrong_source;
      continue;
    }
    fresh = accept(buf.data(), static_cast<std::size_t>(r), out) || fresh;
  }
  return fresh;
}

}  // namespace pbn::interrogator
