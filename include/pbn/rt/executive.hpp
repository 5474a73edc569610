#pragma once
// The fixed-rate executive: a thread that wakes at absolute times on CLOCK_MONOTONIC
// (clock_nanosleep TIMER_ABSTIME), measures each wake-up's latency into a histogram, counts
// overruns (a cycle that wakes a period or more late skips the missed periods and runs at the
// latest due time), and calls the cycle function. Before the loop: mlockall, a pre-faulted stack, SCHED_FIFO at the configured
// priority and CPU affinity where permitted, each with a warning and a fallback where not
// (SCHED_OTHER with 1 ns timer slack). ../shared/docs/protocols.md section 5.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>
#include <vector>

namespace pbn::rt {

/// Wake-up latency histogram: 1 us bins up to 1 ms, 100 us bins up to 100 ms, then one
/// overflow bin; the max is exact.
class LatencyHistogram {
 public:
  static constexpr int kFineBins = 1000, kCoarseBins = 990;
  static constexpr int kBins = kFineBins + kCoarseBins;
  void add(std::int64_t ns) noexcept;
  void reset() noexcept { *this = LatencyHistogram{}; }
  std::uint64_t count() const noexcept { return count_; }
  /// The q-quantile [ns] (the bin's upper edge, at most the max; the exact max for q = 1).
  std::int64_t quantile(double q) const noexcept;
  std::int64_t max_ns() const noexcept { return max_; }
  double mean_ns() const noexcept { return count_ ? static_cast<double>(sum_) / static_cast<double>(count_) : 0.0; }
  const std::array<std::uint64_t, kBins + 1>& bins() const { return bins_; }

 private:
  std::array<std::uint64_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ = 0, sum_ = 0;
};

struct ExecutiveConfig {
  double rate_hz = 1000.0;  ///< wake-ups per second of wall time
  int priority = 80;        ///< SCHED_FIFO priority (0: do not ask)
  int cpu = -1;             ///< CPU affinity (-1: any)
  bool lock_memory = true;  ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_stack_bytes = 256 * 1024;
};

/// What the executive obtained from the system (for the operator and the README).
struct ExecutiveSetup {
  bool fifo = false, memory_locked = false, affinity = false;
  std::vector<std::string> warnings;  ///< one line per fallback, with the reason and the remedy
};

struct ExecutiveStats {
  std::uint64_t cycles = 0, overruns = 0, skipped_periods = 0;
  std::int64_t max_cycle_ns = 0;  ///< longest cycle function call
  LatencyHistogram latency;
};

class Executive {
 public:
  /// The cycle function: called at every wake-up with the cycle's scheduled time [ns,
  /// CLOCK_MONOTONIC]. It returns false to stop the loop.
  using Cycle = std::function<bool(std::int64_t scheduled_ns)>;

  explicit Executive(const ExecutiveConfig& cfg);  ///< throws std::invalid_argument on a bad rate
  ~Executive();
  /// Starts the thread and returns once its setup is done (setup() is then valid).
  void start(Cycle cycle);
  /// Asks the loop to stop and joins.
  void stop();
  void join();
  bool running() const { return running_.load(std::memory_order_acquire); }
  const ExecutiveSetup& setup() const { return setup_; }
  /// The statistics: from the cycle function (the loop's own thread), or after join().
  const ExecutiveStats& stats() const { return live_; }

  static std::int64_t now_ns() noexcept;

 private:
  void run();
  ExecutiveConfig cfg_;
  Cycle cycle_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, running_{false};
  ExecutiveSetup setup_;
  ExecutiveStats live_;
};

}  // namespace pbn::rt
