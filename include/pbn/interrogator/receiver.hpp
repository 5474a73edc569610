#pragma once
// Receives pbn interrogator datagrams on a UDP port: only from the configured source address,
// validated (datagram.hpp), ordered by the datagram sequence number (a gap counts as loss, an
// older or repeated number is stale and dropped), newest sample kept. Opened by a non-real-time
// caller; poll() is real-time safe (non-blocking recv, no allocation).

#include <array>
#include <cstdint>
#include <string>

#include "pbn/interrogator/datagram.hpp"

namespace pbn::interrogator {

struct ReceiverConfig {
  std::string bind_host = "127.0.0.1";
  int port = 47010;
  std::string source_host = "127.0.0.1";  ///< datagrams from any other address are dropped
  int source_port = 0;                    ///< 0: any port of source_host
  DatagramLimits limits;
};

struct ReceiverCounters {
  std::uint64_t datagrams = 0, accepted = 0, wrong_source = 0, invalid = 0, stale = 0, duplicates = 0, lost = 0, restarts = 0,
                upstream_drops = 0, socket_errors = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(DatagramError::kCount)> by_error{};
};

class Receiver {
 public:
  /// Binds; throws std::runtime_error naming the address and the system error.
  explicit Receiver(const ReceiverConfig& cfg);
  ~Receiver();
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;

  /// Drains the socket (at most max_datagrams). Returns true when `out` received a newer valid
  /// sample than the last one returned.
  bool poll(InterrogatorSample& out, int max_datagrams = 64) noexcept;
  const ReceiverCounters& counters() const { return counters_; }
  const DatagramHeader& last_header() const { return last_; }
  DatagramError last_error() const { return last_error_; }
  int fd() const { return fd_; }
  int port() const { return port_; }

 private:
  /// One datagram's bytes from `from` (IPv4, network order): the validation and ordering.
  bool accept(const std::uint8_t* buf, std::size_t n, InterrogatorSample& out) noexcept;
  ReceiverConfig cfg_;
  int fd_ = -1, port_ = 0;
  std::uint32_t source_addr_ = 0;  // network order
  std::uint16_t source_port_ = 0;  // network order, 0 = any
  bool have_seq_ = false;
  std::uint32_t last_seq_ = 0;
  DatagramHeader last_{};
  DatagramError last_error_ = DatagramError::kOk;
  ReceiverCounters counters_;
  InterrogatorSample scratch_;
};

}  // namespace pbn::interrogator
