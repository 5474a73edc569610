#include "pbn/virtual_bench/interrogator_server.hpp"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "pbn/interrogator/datagram.hpp"
#include "pbn/interrogator/stream_protocols.hpp"

namespace pbn {

namespace {
constexpr std::size_t kMaxPendingBytes = 1u << 20;  // a client this far behind is dropped
}

InterrogatorServer::InterrogatorServer(const BenchConfig& cfg, std::uint64_t seed)
    : protocol_(cfg.virtual_bench.interrogator_protocol), rng_(seed), buf_(interrogator::kMaxRecordBytes) {
  if (protocol_ == interrogator::Protocol::kPbn) {
    const std::string& tgt = cfg.virtual_bench.interrogator_target;
    const auto colon = tgt.rfind(':');
    target_.sin_family = AF_INET;
    int port = 0;
    try {
      port = colon == std::string::npos ? 0 : std::stoi(tgt.substr(colon + 1));
    } catch (const std::exception&) {
    }
    if (colon == std::string::npos || port < 1 || port > 65535 || inet_pton(AF_INET, tgt.substr(0, colon).c_str(), &target_.sin_addr) != 1)
      throw std::runtime_error("virtual_bench.interrogator_target = \"" + tgt + "\" must be IPV4:PORT");
    target_.sin_port = htons(static_cast<std::uint16_t>(port));
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    if (inet_pton(AF_INET, cfg.virtual_bench.interrogator_source.c_str(), &src.sin_addr) != 1)
      throw std::runtime_error("virtual_bench.interrogator_source must be an IPv4 address");
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&src), sizeof src) != 0)
      throw std::runtime_error("virtual_bench.interrogator_source " + cfg.virtual_bench.interrogator_source + ": " + std::strerror(errno));
    return;
  }
  // An instrument's stream: listen where the controller will connect (interrogator.host:port).
  listen_name_ = "interrogator.host:port " + cfg.stream.host + ":" + std::to_string(cfg.stream.port) + " (" +
                 interrogator::to_string(protocol_) + ", the virtual instrument's listener)";
  listen_.sin_family = AF_INET;
  listen_.sin_port = htons(static_cast<std::uint16_t>(cfg.stream.port));
  if (inet_pton(AF_INET, cfg.stream.host.c_str(), &listen_.sin_addr) != 1) throw std::runtime_error(listen_name_ + ": not an IPv4 address");
  listen_again();
  if (fd_ < 0) throw std::runtime_error(listen_name_ + ": " + std::strerror(errno));
  pending_.reserve(kMaxPendingBytes);
}

void InterrogatorServer::listen_again() {
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  const int one = 1;
  if (fd_ >= 0) ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (fd_ >= 0 && (::bind(fd_, reinterpret_cast<const sockaddr*>(&listen_), sizeof listen_) != 0 || ::listen(fd_, 4) != 0)) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    errno = e;
  }
}

InterrogatorServer::~InterrogatorServer() {
  if (client_ >= 0) ::close(client_);
  if (fd_ >= 0) ::close(fd_);
}

void InterrogatorServer::send_datagram(const std::uint8_t* b, std::size_t n) {
  ::sendto(fd_, b, n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&target_), sizeof target_);
  ++n_.sent;
}

void InterrogatorServer::drop_connection(double t, double away_s) {
  if (away_s > 0.0 && fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
    away_until_s_ = t + away_s;
  }
  if (client_ < 0) return;
  ::close(client_);
  client_ = -1;
  pending_.clear();
  ++n_.disconnections;
}

void InterrogatorServer::serve(double t) {
  if (protocol_ == interrogator::Protocol::kPbn) return;
  if (fd_ < 0 && t >= away_until_s_) listen_again();  // back after a restart (or retried until the port is free)
  const int c = fd_ < 0 ? -1 : ::accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (c >= 0) {  // the controller (re)connected: the new connection replaces the old
    if (client_ >= 0) drop_connection();
    const int one = 1;  // each record leaves as it is written, as an instrument's peak stream should (no Nagle)
    (void)::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    client_ = c;
    ++n_.connections;
  }
  if (client_ < 0 || pending_.empty()) return;
  const ssize_t w = ::send(client_, pending_.data(), pending_.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  if (w > 0) pending_.erase(pending_.begin(), pending_.begin() + w);
  if (w < 0 && errno != EAGAIN && errno != EWOULDBLOCK) drop_connection();
}

void InterrogatorServer::send_stream(const std::uint8_t* b, std::size_t n) {
  if (client_ < 0) return;  // nobody connected: the instrument streams into the void
  ++n_.sent;
  std::size_t done = 0;
  if (pending_.empty()) {
    const ssize_t w = ::send(client_, b, n, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (w < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return drop_connection();
    done = w > 0 ? static_cast<std::size_t>(w) : 0;
  }
  if (pending_.size() + (n - done) > kMaxPendingBytes) return drop_connection();
  pending_.insert(pending_.end(), b + done, b + n);  // the rest follows in serve(), in order
}

void InterrogatorServer::send(InterrogatorSample& s, const Impairments& imp) {
  if (imp.bad_peak > 0.0 && rng_.uniform() < imp.bad_peak && s.channels > 0) {  // one peak of the sample is NaN
    const int c = static_cast<int>(rng_.uniform() * s.channels) % s.channels;
    const int k = s.peak_count[static_cast<std::size_t>(c)];
    if (k > 0)
      s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(static_cast<int>(rng_.uniform() * k) % k)] =
          std::numeric_limits<double>::quiet_NaN();
    ++n_.bad_peaks;
  }
  if (protocol_ != interrogator::Protocol::kPbn) {
    if (rng_.uniform() < imp.loss) {
      ++n_.dropped;
      return;
    }
    const std::size_t n = interrogator::encode_record(protocol_, s, nullptr, buf_.data(), buf_.size());
    if (n == 0) return;
    if (rng_.uniform() < imp.malformed) {  // refused by the reader, its framing intact
      if (protocol_ == interrogator::Protocol::kHyperion) {
        buf_[interrogator::kHyperionReadHeaderBytes + interrogator::kHyperionPeaksHeaderBytes] = 0xFF;  // channel 1: -1 peaks
        buf_[interrogator::kHyperionReadHeaderBytes + interrogator::kHyperionPeaksHeaderBytes + 1] = 0xFF;
      } else {
        std::size_t at = interrogator::kIllumisensePrefixBytes + static_cast<std::size_t>(rng_.uniform() * static_cast<double>(n - 6));
        while (at < n && (buf_[at] < '0' || buf_[at] > '9')) ++at;  // a digit becomes a letter
        if (at < n) buf_[at] = 'x';
      }
      ++n_.corrupted;
    }
    send_stream(buf_.data(), n);
    if (rng_.uniform() < imp.duplicate) send_stream(buf_.data(), n), ++n_.duplicated;
    return;
  }
  std::uint8_t buf[interrogator::kMaxDatagramBytes];
  const std::size_t n = interrogator::encode_datagram(s, ++seq_, 0, buf, sizeof buf);
  if (rng_.uniform() < imp.loss) {
    ++n_.dropped;
  } else {
    if (rng_.uniform() < imp.malformed) {
      buf[40 + static_cast<std::size_t>(rng_.uniform() * static_cast<double>(n - 44))] ^= 0x5A;
      ++n_.corrupted;
    }
    if (!held_.empty()) {
      send_datagram(buf, n);
      send_datagram(held_.data(), held_.size());  // the older one arrives late
      held_.clear();
    } else if (rng_.uniform() < imp.reorder) {
      held_.assign(buf, buf + n);
      ++n_.reordered;
    } else {
      send_datagram(buf, n);
    }
    if (rng_.uniform() < imp.duplicate) send_datagram(buf, n), ++n_.duplicated;
  }
}

}  // namespace pbn
