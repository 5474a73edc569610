#pragma once
// An interrogator's own TCP stream (Hyperion, ILLumiSense: stream_protocols.hpp) as a
// SampleSource. A thread of its own, off the real-time thread, connects (with a timeout),
// reads, frames and validates each record, reconnects when the connection drops, when framing is
// lost or when nothing arrived for the timeout, and brings the instrument's rate down to the
// configured one (the newest record at each period, or the period's records averaged). It hands
// each sample, with a snapshot of its counters, to the real-time thread through a wait-free SPSC
// ring; poll() only pops. Durations are physical seconds (time_scale: physical per wall second,
// > 1 only on the virtual bench).

#include <array>
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "pbn/interrogator/sample_source.hpp"
#include "pbn/interrogator/stream_protocols.hpp"
#include "pbn/rt/spsc_ring.hpp"

namespace pbn::interrogator {

struct StreamConfig {
  Protocol protocol = Protocol::kHyperion;
  std::string host = "127.0.0.1";  ///< the instrument's IPv4 address
  int port = 0;                    ///< 0: the protocol's default (default_port)
  double timeout_s = 0.5;          ///< connect, and nothing received this long: reconnect [s]
  double reconnect_s = 0.05;       ///< wait before the next connection attempt [s]
  double rate_hz = 0.0;            ///< at most this rate of the source's stamps (0: every record) [Hz]
  bool average = false;            ///< each period's records averaged (same peak counts), not the newest alone
  double time_scale = 1.0;         ///< physical seconds per wall second
  /// The stream thread's SCHED_FIFO priority (0: SCHED_OTHER). It hands the real-time loop its
  /// samples, so on a loaded host a SCHED_OTHER thread delivers them late (seen: 46 ms of wall
  /// time on this 2-core VM with both cores busy; docs/bench.md, Threads). Below the loop's: it must never preempt the control cycle.
  int priority = 0;
  DatagramLimits limits;
  /// Throws std::invalid_argument naming interrogator.<key> and the allowed range.
  void validate() const;
};

class StreamClient final : public SampleSource {
 public:
  /// Validates and allocates, then starts the thread (it connects in the background).
  explicit StreamClient(const StreamConfig& cfg);
  ~StreamClient() override;
  StreamClient(const StreamClient&) = delete;
  StreamClient& operator=(const StreamClient&) = delete;

  /// Real-time thread: the newest sample the stream thread handed over since the last call.
  bool poll(InterrogatorSample& out) noexcept override;
  /// The stream thread's counters as of the last item poll() took.
  const ReceiverCounters& counters() const noexcept override { return counters_; }
  std::string describe() const override;
  /// Whether the stream thread holds a connection now (any thread).
  bool connected() const noexcept { return connected_.load(std::memory_order_relaxed); }
  int port() const { return port_; }
  const StreamConfig& config() const { return cfg_; }

 private:
  struct Item {
    bool has_sample = false;
    InterrogatorSample sample;
    ReceiverCounters counters;
  };
  void run();
  int connect_once() noexcept;
  /// Frames and decodes buf_[0, have); returns the bytes used, or -1 when framing is lost.
  long parse(std::size_t have) noexcept;
  void on_record(InterrogatorSample& s) noexcept;
  void hand_over(bool has_sample, const InterrogatorSample* s) noexcept;

  StreamConfig cfg_;
  int port_ = 0;
  std::uint32_t addr_ = 0;  // network order
  std::unique_ptr<rt::SpscRing<Item>> ring_;
  std::atomic<bool> stop_{false}, connected_{false};
  std::thread thread_;
  std::string sched_;  // the stream thread's scheduling, as set (or refused), for describe()
  // The stream thread's own.
  std::vector<std::uint8_t> buf_;
  ReceiverCounters mine_;
  InterrogatorSample rec_, acc_;
  std::array<std::array<double, kMaxPeaksPerChannel>, kMaxChannels> sum_nm_{};
  int acc_n_ = 0;
  double acc_dt_ns_ = 0.0;
  std::int64_t acc_t0_ns_ = 0, next_emit_ns_ = 0, period_ns_ = 0;
  bool have_seq_ = false, have_emit_ = false, handed_ = false;
  std::uint64_t last_seq_ = 0;
  // The real-time thread's own.
  Item item_;
  ReceiverCounters counters_;
};

}  // namespace pbn::interrogator
