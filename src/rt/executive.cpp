#include "pbn/rt/executive.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <future>
#include <stdexcept>

namespace pbn::rt {

void LatencyHistogram::add(std::int64_t ns) noexcept {
  if (ns < 0) ns = 0;
  std::int64_t bin = ns / 1000;
  if (bin >= kFineBins) bin = kFineBins + (ns - 1'000'000) / 100'000;
  ++bins_[static_cast<std::size_t>(bin < kBins ? bin : kBins)];
  ++count_;
  sum_ += ns;
  if (ns > max_) max_ = ns;
}

std::int64_t LatencyHistogram::quantile(double q) const noexcept {
  if (count_ == 0) return 0;
  if (q >= 1.0) return max_;
  const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  std::uint64_t acc = 0;
  for (int i = 0; i <= kBins; ++i) {
    acc += bins_[static_cast<std::size_t>(i)];
    if (acc >= rank && acc > 0) {
      if (i >= kBins) return max_;
      const std::int64_t edge = i < kFineBins ? (i + 1) * 1000LL : 1'000'000LL + (i - kFineBins + 1) * 100'000LL;
      return std::min(edge, max_);
    }
  }
  return max_;
}

Executive::Executive(const ExecutiveConfig& cfg) : cfg_(cfg) {
  if (!(cfg.rate_hz >= 1.0 && cfg.rate_hz <= 20000.0))
    throw std::invalid_argument("executive.rate_hz = " + std::to_string(cfg.rate_hz) + " is out of range: allowed [1, 20000]");
  if (cfg.priority < 0 || cfg.priority > 99) throw std::invalid_argument("executive.priority must be in [0, 99]");
}

Executive::~Executive() { stop(); }

std::int64_t Executive::now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

namespace {
void prefault_stack(std::size_t bytes) {
  // Touch the stack the loop will use, so that its pages are resident before the first cycle.
  volatile unsigned char* p = static_cast<volatile unsigned char*>(__builtin_alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += 4096) p[i] = 0;
}
timespec to_timespec(std::int64_t ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return ts;
}
}  // namespace

void Executive::start(Cycle cycle) {
  if (thread_.joinable()) throw std::logic_error("Executive already started");
  cycle_ = std::move(cycle);
  stop_.store(false);
  std::promise<void> ready;
  std::future<void> done = ready.get_future();
  thread_ = std::thread([this, &ready] {
    // ---- setup (not real-time) ----
    if (cfg_.lock_memory) {
      if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
        setup_.memory_locked = true;
      } else {
        setup_.warnings.push_back(std::string("mlockall failed (") + std::strerror(errno) +
                                  "): pages may fault in the loop; grant CAP_IPC_LOCK or raise RLIMIT_MEMLOCK (ulimit -l)");
      }
    }
    prefault_stack(cfg_.prefault_stack_bytes);
    if (cfg_.cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(cfg_.cpu, &set);
      if (pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0)
        setup_.affinity = true;
      else
        setup_.warnings.push_back("CPU affinity to CPU " + std::to_string(cfg_.cpu) + " refused; the loop runs on any CPU");
    }
    if (cfg_.priority > 0) {
      sched_param sp{};
      sp.sched_priority = cfg_.priority;
      const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      if (e == 0) {
        setup_.fifo = true;
      } else {
        setup_.warnings.push_back(std::string("SCHED_FIFO priority ") + std::to_string(cfg_.priority) + " refused (" + std::strerror(e) +
                                  "): running SCHED_OTHER with 1 ns timer slack; grant CAP_SYS_NICE (setcap cap_sys_nice+ep) or an "
                                  "rtprio limit (limits.conf) for real-time latency");
      }
    }
    if (!setup_.fifo) prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    running_.store(true, std::memory_order_release);
    ready.set_value();
    run();
    running_.store(false, std::memory_order_release);
  });
  done.wait();
}

void Executive::run() {
  const auto period = static_cast<std::int64_t>(std::llround(1e9 / cfg_.rate_hz));
  std::int64_t next = now_ns() + period;
  while (!stop_.load(std::memory_order_relaxed)) {
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t woke = now_ns();
    live_.latency.add(woke - next);
    ++live_.cycles;
    // Woken a period or more late (a stall, or the last cycle overran): the missed periods are
    // skipped and counted, and this cycle runs at the latest due time, so the time it is given is
    // never more than a period old (a fault seen now is stamped now, not at the missed time).
    if (woke - next >= period) {
      ++live_.overruns;
      const std::int64_t behind = (woke - next) / period;
      live_.skipped_periods += static_cast<std::uint64_t>(behind);
      next += behind * period;
    }
    const bool go_on = cycle_(next);
    const std::int64_t end = now_ns();
    if (end - woke > live_.max_cycle_ns) live_.max_cycle_ns = end - woke;
    if (!go_on) break;
    next += period;
  }
}

void Executive::stop() {
  stop_.store(true);
  join();
}

void Executive::join() {
  if (thread_.joinable()) thread_.join();
}

}  // namespace pbn::rt
