#pragma once
// The virtual bench's FBG interrogator on the wire: pbn datagrams sent over UDP to the
// controller, or an instrument's TCP stream (Hyperion, ILLumiSense) served on
// interrogator.host:port to one client at a time, as the instrument would. The network
// impairments and the faults that concern the interrogator (loss, malformed records, a bad peak,
// a dropped connection) are applied here. Non-blocking throughout: it runs in the virtual
// bench's loop.

#include <arpa/inet.h>

#include <cstdint>
#include <string>
#include <vector>

#include "pbn/random.hpp"
#include "pbn/bench/bench_config.hpp"

namespace pbn {

struct Impairments {
  double loss = 0.0, reorder = 0.0, duplicate = 0.0, malformed = 0.0;
  double bad_peak = 0.0;  ///< probability that one peak of a sample is NaN (a stream drops it alone)
  std::uint64_t seed = 1;
};

struct InterrogatorServerCounts {
  long sent = 0, dropped = 0, duplicated = 0, reordered = 0, corrupted = 0, bad_peaks = 0;
  long connections = 0, disconnections = 0;  ///< TCP clients accepted, and dropped (by a fault, or gone)
};

class InterrogatorServer {
 public:
  /// Opens the socket (UDP from virtual_bench.interrogator_source, or a TCP listener); throws
  /// std::runtime_error naming the key.
  InterrogatorServer(const BenchConfig& cfg, std::uint64_t seed);
  ~InterrogatorServer();
  InterrogatorServer(const InterrogatorServer&) = delete;
  InterrogatorServer& operator=(const InterrogatorServer&) = delete;

  /// One sample, impaired by imp (its peaks may be changed by a bad-peak draw).
  void send(InterrogatorSample& s, const Impairments& imp);
  /// TCP: takes a waiting client (a new one replaces the old) and flushes what the socket could
  /// not take; at t [s] the listener comes back after drop_connection(away_s).
  void serve(double t);
  /// TCP: closes the client's connection (a cable pulled); with away_s > 0 the listener is
  /// closed too until t + away_s, so connection attempts are refused (the instrument restarting).
  void drop_connection(double t = 0.0, double away_s = 0.0);
  interrogator::Protocol protocol() const { return protocol_; }
  const InterrogatorServerCounts& counts() const { return n_; }

 private:
  void send_datagram(const std::uint8_t* b, std::size_t n);
  void send_stream(const std::uint8_t* b, std::size_t n);
  void listen_again();
  interrogator::Protocol protocol_;
  int fd_ = -1, client_ = -1;
  sockaddr_in target_{}, listen_{};
  std::string listen_name_;
  double away_until_s_ = -1.0;
  Rng rng_;
  std::uint32_t seq_ = 0;
  std::vector<std::uint8_t> held_, pending_, buf_;
  InterrogatorServerCounts n_;
};

}  // namespace pbn
