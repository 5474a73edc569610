// The real-time building blocks: the SPSC ring between two threads, the latency histogram, and
// the executive's fixed-rate loop (counts, not timing: timing is measured by benchmarks).
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <thread>

#include "pbn/rt/executive.hpp"
#include "pbn/rt/spsc_ring.hpp"

using namespace pbn::rt;

TEST(SpscRing, OneMillionItemsCrossThreadsInOrderAndAFullRingDropsAndCounts) {
  SpscRing<std::uint64_t> ring(1024);
  constexpr std::uint64_t kN = 1000000;
  std::atomic<bool> done{false};
  std::uint64_t received = 0, expect = 0;
  bool ordered = true;
  std::thread consumer([&] {
    std::uint64_t v;
    while (!done.load() || ring.size() > 0) {
      while (ring.pop(v)) {
        ordered = ordered && v == expect;
        ++expect, ++received;
      }
    }
  });
  for (std::uint64_t i = 0; i < kN; ++i)
    while (!ring.push(i)) {
    }
  done.store(true);
  consumer.join();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(received, kN);
  // Without a consumer: capacity items fit, the rest is dropped and counted, nothing blocks.
  SpscRing<int> small(8);
  int pushed = 0;
  for (int i = 0; i < 20; ++i) pushed += small.push(i) ? 1 : 0;
  EXPECT_EQ(pushed, 8);
  EXPECT_GE(small.dropped(), 12u);
  EXPECT_THROW(SpscRing<int>(6), std::invalid_argument);
}

TEST(LatencyHistogram, QuantilesAreBinUpperEdgesAndTheMaxIsExact) {
  LatencyHistogram h;
  for (int i = 0; i < 990; ++i) h.add(10'500);  // 10.5 us
  for (int i = 0; i < 9; ++i) h.add(40'200);
  h.add(2'550'000);  // 2.55 ms: a 100 us bin
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_EQ(h.quantile(0.5), 11'000);
  EXPECT_EQ(h.quantile(0.99), 11'000);
  EXPECT_EQ(h.quantile(0.999), 41'000);
  EXPECT_EQ(h.quantile(1.0), 2'550'000);
  EXPECT_EQ(h.bins()[LatencyHistogram::kFineBins + 15], 1u);
  h.add(500'000'000);  // half a second: the overflow bin
  EXPECT_EQ(h.bins()[LatencyHistogram::kBins], 1u);
}

TEST(Executive, CallsTheCycleEveryPeriodUntilItReturnsFalseAndReportsItsSetup) {
  ExecutiveConfig c;
  c.rate_hz = 2000;
  Executive e(c);
  int calls = 0;
  std::int64_t last = 0;
  bool monotonic = true;
  e.start([&](std::int64_t scheduled) {
    monotonic = monotonic && scheduled > last;
    last = scheduled;
    return ++calls < 500;
  });
  e.join();
  EXPECT_EQ(calls, 500);
  EXPECT_TRUE(monotonic);
  EXPECT_EQ(e.stats().cycles, 500u);
  EXPECT_EQ(e.stats().latency.count(), 500u);
  // Either SCHED_FIFO was granted or a warning says why not and what to do.
  EXPECT_TRUE(e.setup().fifo || !e.setup().warnings.empty());
  EXPECT_THROW(Executive(ExecutiveConfig{0.5}), std::invalid_argument);
}

TEST(Executive, AfterTheProcessWasFrozenTheNextCycleRunsAtTheLatestDueTimeNotTheMissedOne) {
  // The whole process is stopped (SIGSTOP) for 300 ms while the loop runs, as a VM or a debugger
  // freezes it. The first cycle after it must be given the latest due time: the missed one,
  // 300 ms old, would stamp what that cycle sees (a fault, an EMCY) with a stale time.
  // A child process both stops and resumes us, so the freeze lasts at least 300 ms however
  // loaded the machine is (CI runs this under ASan on two busy cores); the bounds below leave
  // 100 ms of scheduling slack on either side and still tell "a period old" from "the freeze old".
  constexpr int kFreeze_ms = 300;
  ExecutiveConfig c;
  c.rate_hz = 100;
  c.priority = 0;
  c.lock_memory = false;
  Executive e(c);
  std::atomic<int> calls{0};
  std::atomic<std::int64_t> worst_lag_ns{0};
  e.start([&](std::int64_t scheduled) {
    const std::int64_t lag = Executive::now_ns() - scheduled;
    if (lag > worst_lag_ns.load()) worst_lag_ns.store(lag);
    return ++calls < 60;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(55));  // mid-period, between wake-ups
  const pid_t self = ::getpid();
  const pid_t freezer = ::fork();
  ASSERT_GE(freezer, 0);
  if (freezer == 0) {  // the child: async-signal-safe calls only
    ::kill(self, SIGSTOP);
    ::usleep(kFreeze_ms * 1000);
    ::kill(self, SIGCONT);
    ::_exit(0);
  }
  int status = 0;
  while (::waitpid(freezer, &status, 0) < 0 && errno == EINTR) {
  }
  e.join();
  EXPECT_EQ(calls.load(), 60);
  EXPECT_LT(worst_lag_ns.load(), 10'000'000 + 100'000'000);               // within a period (+ slack), not ~300 ms
  EXPECT_GE(e.stats().latency.max_ns(), (kFreeze_ms - 100) * 1'000'000);  // the wake-up itself was that late, and measured
  EXPECT_GE(e.stats().overruns, 1u);
  EXPECT_GE(e.stats().skipped_periods, 20u);
}
