#pragma once
// Where the bench controller's interrogator samples come from: pbn's UDP datagram (Receiver) or
// an instrument's own TCP stream (StreamClient). poll() is called once per real-time cycle and
// is real-time safe in every implementation: no allocation, no lock, no exception, no blocking.

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "pbn/interrogator/datagram.hpp"

namespace pbn::interrogator {

/// What a source received and refused. For a stream, a record counts as a datagram.
struct ReceiverCounters {
  std::uint64_t datagrams = 0, accepted = 0, wrong_source = 0, invalid = 0, stale = 0, duplicates = 0, lost = 0, restarts = 0,
                upstream_drops = 0, socket_errors = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(DatagramError::kCount)> by_error{};
  // Streams only (0 for the datagram):
  std::uint64_t dropped_peaks = 0;   ///< single peaks dropped (non-finite, out of band, not ascending), the rest used
  std::uint64_t channel_faults = 0;  ///< channels whose status was not 0: their peaks dropped, the rest used
  std::uint64_t connects = 0, disconnects = 0, timeouts = 0;  ///< TCP connections made, lost, and given up for silence
  std::uint64_t combined = 0;                                 ///< records decimated or averaged into another sample (the configured rate)
};

class SampleSource {
 public:
  virtual ~SampleSource() = default;
  /// true when `out` received a newer valid sample than the last one returned.
  [[nodiscard]] virtual bool poll(InterrogatorSample& out) noexcept = 0;
  virtual const ReceiverCounters& counters() const noexcept = 0;
  /// What it listens to, for the operator (not for the real-time thread).
  virtual std::string describe() const = 0;
};

struct ReceiverConfig;
struct StreamConfig;
enum class Protocol : std::uint8_t;
/// The source for interrogator.protocol: the UDP Receiver for kPbn, else a StreamClient.
/// Throws what their constructors throw (naming the key).
std::unique_ptr<SampleSource> open_source(Protocol p, const ReceiverConfig& udp, const StreamConfig& tcp);

}  // namespace pbn::interrogator
