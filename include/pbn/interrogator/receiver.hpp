#pragma once
// Receives pbn interrogator datagrams on a UDP port: only from the configured source address,
// validated (datagram.hpp), ordered by the datagram sequence number (a gap counts as loss, an
// older or repeated number is stale and dropped), newest sample kept. Opened by a non-real-time
// caller; poll() is real-time safe (non-blocking recv, no allocation).

#include <array>
#include <cstdint>
#include <string>

#include "pbn/interrogator/datagram.hpp"
#include "pbn/interrogator/sample_source.hpp"

namespace pbn::interrogator {

struct ReceiverConfig {
  std::string bind_host = "127.0.0.1";
  int port = 47010;
  std::string source_host = "127.0.0.1";  ///< datagrams from any other address are dropped
  int source_port = 0;                    ///< 0: any port of source_host
  DatagramLimits limits;
};

class Receiver final : public SampleSource {
 public:
  /// Binds; throws std::runtime_error naming the address and the system error.
  explicit Receiver(const ReceiverConfig& cfg);
  ~Receiver() override;
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;

  /// Drains the socket (at most max_datagrams). Returns true when `out` received a newer valid
  /// sample than the last one returned.
  bool drain(InterrogatorSample& out, int max_datagrams) noexcept;
  bool poll(InterrogatorSample& out) noexcept override { return drain(out, 64); }
  const ReceiverCounters& counters() const noexcept override { return counters_; }
  std::string describe() const override;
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
