// The bench controller's cycle in one process: pbn::VirtualBench (simulated drives, plant,
// interrogator) and pbn::BenchController on real loopback sockets, stepped in physical time by
// the test. It proves the real-time cycle allocates nothing, follows the state machine, holds on
// stale data and stops on a fault.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>

#include "alloc_counter.hpp"
#include "pbn/bench/bench_controller.hpp"
#include "pbn/bench/drives_only.hpp"
#include "pbn/units.hpp"
#include "pbn/virtual_bench/virtual_bench.hpp"
#include "pbn/can/udp_bus.hpp"

using namespace pbn;

namespace {
struct InProcessBench {
  BenchConfig cfg;
  std::unique_ptr<can::UdpBus> ctl_bus, vb_bus;
  std::unique_ptr<interrogator::Receiver> rx;
  TelemetryRing ring{8192};
  std::unique_ptr<VirtualBench> vb;
  BenchController bench;
  double t = 0.0;
  std::size_t cycle_allocations = 0;
  long cycles = 0;
  bool count = false;

  explicit InProcessBench(int port, std::vector<VirtualFault> faults = {}, const std::vector<NoGoZone>& zones = {},
                          double max_tracking_error_m = -1.0, void (*edit)(BenchConfig&) = nullptr)
      : cfg(load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml")) {
    if (edit != nullptr) edit(cfg);
    cfg.mission.safety.zones = zones;
    if (max_tracking_error_m > 0.0) cfg.safety.max_tracking_error_m = max_tracking_error_m;
    cfg.interrogator.port = port + 2;
    cfg.virtual_bench.interrogator_target = "127.0.0.1:" + std::to_string(port + 2);
    ctl_bus = std::make_unique<can::UdpBus>(port, "127.0.0.1", port + 1);
    vb_bus = std::make_unique<can::UdpBus>(port + 1, "127.0.0.1", port);
    rx = std::make_unique<interrogator::Receiver>(cfg.interrogator);
    vb = std::make_unique<VirtualBench>(cfg, *vb_bus, Impairments{}, faults);
    bench.configure(cfg, *ctl_bus, *rx, ring);
    bench.set_auto_start(true);
    bench.begin(0.0);
  }
  // Both sides advance 1 ms; the telemetry ring is drained as the publisher thread would.
  int vb_period_stride = 1;         ///< the virtual bench's host runs one period in this many
  std::vector<std::string> events;  ///< "code: text" of every event, as the publisher would print it
  std::int64_t target_sequence = 0;
  bool step() {
    t += 1e-3;
    if (cycles % vb_period_stride == 0) vb->step(t);
    if (vb->target_due(t)) {  // target mode: the moving target, as PBN_TARGET's handler posts it
      TargetReading r;
      r.position_m = vb->target_m();
      r.sequence = ++target_sequence;
      r.utime = static_cast<std::int64_t>(t * 1e6);
      (void)bench.target_input().post(r);
    }
    bool go;
    {
      test::AllocationScope scope;
      go = bench.cycle(t);
      if (count) cycle_allocations += scope.count();
    }
    ++cycles;
    bench.service();
    TelemetryRecord r;
    while (ring.pop(r))
      if (r.kind == TelemetryRecord::kEvent) events.push_back(std::string(r.event.code) + ": " + r.event.text.str());
    return go;
  }
  bool run_until(BenchState s, double max_s) {
    const double end = t + max_s;
    while (t < end) {
      if (!step()) return bench.state() == s;
      if (bench.state() == s) return true;
    }
    return false;
  }
};
}  // namespace

TEST(BenchController, ConnectsHomesTaresAndInsertsWithoutAllocatingInTheCycle) {
  InProcessBench b(27600);
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  b.count = true;  // from here on every cycle is on the real-time path
  b.bench.set_stop_depth(6e-3);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  EXPECT_EQ(b.bench.exit_code(), exit_code::kDone);
  EXPECT_GE(b.bench.metrics().cycles, 2);
  EXPECT_GT(b.bench.metrics().llc_ticks, 10);
  EXPECT_EQ(b.cycle_allocations, 0u) << "over " << b.cycles << " cycles";
  EXPECT_NEAR(b.vb->plant().depth_m(), 6e-3, 0.1e-3) << "the needle really moved";
  EXPECT_TRUE(b.vb->drives_stopped());
}

TEST(BenchController, AfterDoneTheDrivesAreReleasedAndStayFaultFreeWhenTheMasterStops) {
  // A lab must not reset four drives after every insertion: at the end the controller disables
  // each drive, switches its heartbeat consumer off and leaves it pre-operational, so that the
  // master's heartbeat can stop (the process ends) without the drives faulting 0.25 s later.
  InProcessBench b(27660);
  b.bench.set_stop_depth(2e-3);
  while (b.step()) {
  }
  ASSERT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  EXPECT_EQ(b.bench.exit_code(), exit_code::kDone);
  EXPECT_EQ(b.bench.network().released_count(), canopen::kDrives);
  for (int k = 0; k < 1000; ++k) b.vb->step(b.t += 1e-3);  // 1 s without the master: 4x its consumer timeout
  for (const auto& d : b.vb->drives()) {
    EXPECT_EQ(d.state(), canopen::DriveState::kSwitchOnDisabled) << "node " << d.node();
    EXPECT_EQ(d.nmt_state(), canopen::NmtState::kPreOperational) << "node " << d.node();
  }
  EXPECT_NE(b.vb->metrics_json(b.t).find("\"drives_faulted\": 0"), std::string::npos) << b.vb->metrics_json(b.t);
}

TEST(BenchController, ADriveThatRefusesItsConfigurationEndsTheRunWithExit2AndNamesTheObject) {
  // Drives without cyclic synchronous position (an EPOS2, or a device without the CiA 402
  // profile) while the configuration asks for it: the master's read of 0x6502 shows no mode 8.
  // Nothing was enabled, so the safe state needs no feedback and the run ends at once with the
  // configuration-failure code, not 4 ("unconfirmed") after the safe-state timeout.
  InProcessBench b(27670, {}, {}, -1.0, [](BenchConfig& c) { c.virtual_bench.supports_csp = false; });
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kConfig);
  const std::string m = b.bench.fault_message();
  EXPECT_NE(m.find("node 1: configure: "), std::string::npos) << m;
  EXPECT_NE(m.find("0x6502"), std::string::npos) << m;
  EXPECT_NE(m.find("drives.mode = \"ppm\""), std::string::npos) << m;
  EXPECT_LT(b.t, 0.5) << "ended without waiting for the safe-state timeout";
  EXPECT_EQ(b.bench.network().released_count(), 0);
}

TEST(BenchController, LcmMayPauseAndAbortButNotStartUnlessTheConfigurationSaysSo) {
  // Any process on the multicast group can publish PBN_COMMAND: by default it may only stop
  // the needle. Its 'start' is refused (an event; nothing moves); the console's is obeyed.
  InProcessBench b(27680);
  b.bench.set_auto_start(false);
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  b.bench.command(BenchCommand::kStart, CommandSource::kLcm);
  b.run_until(BenchState::kProgramming, 0.5);
  EXPECT_EQ(b.bench.state(), BenchState::kReady) << "an LCM start moves nothing";
  EXPECT_NE(std::find(b.events.begin(), b.events.end(), "command-refused: 'start' from LCM: not in lcm.accept_commands"), b.events.end());
  b.bench.command(BenchCommand::kStart, CommandSource::kConsole);
  EXPECT_TRUE(b.run_until(BenchState::kProgramming, 0.5));
  b.bench.command(BenchCommand::kPause, CommandSource::kLcm);
  EXPECT_TRUE(b.run_until(BenchState::kHolding, 0.5)) << "LCM may pause";
  b.bench.command(BenchCommand::kResume, CommandSource::kLcm);
  b.run_until(BenchState::kProgramming, 0.5);
  EXPECT_EQ(b.bench.state(), BenchState::kHolding) << "but not resume";
  b.bench.command(BenchCommand::kAbort, CommandSource::kLcm);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.exit_code(), exit_code::kAborted) << "and may abort";
}

namespace {
/// A silence injected at 3 mm: the needle holds, nothing moves for watch_s, then the readings
/// come back and the insertion goes on to 5 mm, with one hold.
void holds_still_then_goes_on(InProcessBench& b, double watch_s) {
  ASSERT_TRUE(b.run_until(BenchState::kHolding, 60.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  const double held_at = b.vb->plant().depth_m();
  b.run_until(BenchState::kDone, watch_s);
  EXPECT_NEAR(b.vb->plant().depth_m(), held_at, 20e-6) << "nothing moves on stale data";
  b.bench.set_stop_depth(5e-3);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  EXPECT_EQ(b.bench.metrics().holds, 1);
}
}  // namespace

TEST(BenchController, HoldsOnStaleInterrogatorDataAndResumesWhereItStopped) {
  InProcessBench b(27610, {parse_virtual_fault("interrogator-silence:0.4@depth=3")});
  holds_still_then_goes_on(b, 0.2);
}

TEST(BenchController, TheVirtualDrivesKeepMovingWhileTheirOwnHostSkipsPeriods) {
  // Mid-programming (three segments at 5.5-8 mm/s), the virtual bench's process runs only one
  // period in four for 1.5 s, as on a loaded CI host, while the controller runs every period.
  // Real drives follow their targets all along: the model must move its drives over the periods
  // it skipped. Had it stood the motors still for them (as it did), they could not move faster
  // than 16 mm/s / 4, fell behind by more than the 0.5 mm following window, and node 2 faulted
  // with EMCY 0x8611: what CI's vcan VM showed.
  InProcessBench b(27650);
  ASSERT_TRUE(b.run_until(BenchState::kProgramming, 5.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  b.run_until(BenchState::kDone, 0.3);
  ASSERT_EQ(b.bench.state(), BenchState::kProgramming) << b.bench.fault_message();
  b.vb_period_stride = 4;
  b.run_until(BenchState::kDone, 1.5);
  b.vb_period_stride = 1;
  b.bench.set_stop_depth(3e-3);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  unsigned following = 0;
  for (const auto& d : b.vb->drives()) following += d.following_error_faults();
  EXPECT_EQ(following, 0u);
  // Nor one coarse step per stall, which closes every drive's lag at once: the physics check of
  // the segments' true speeds (P1-P2, docs/permissibility.md) then failed without a real cause.
  const std::string m = b.vb->metrics_json(b.t);
  EXPECT_NE(m.find("\"permissibility_violation\": false"), std::string::npos) << m;
  // Its position tolerance grows by speed x (SYNC period 10 ms + the drives' lag 4 ms): how far a
  // drive that has just joined a moving ramp can be from one that has been on it.
  EXPECT_NE(m.find("\"permissibility_lag_skew_s\": 0.0140"), std::string::npos) << m;
}

TEST(BenchController, ATipOffThePathStopsTheInsertionWithTheErrorAndTheDepth) {
  // The needle starts 2.1 mm from the path (1.5 mm / 1.5 mm): with a 1 mm limit the first
  // reconstructed tip of the insertion is too far, and the run may not end "done".
  InProcessBench b(27640, {}, {}, 1e-3);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kFaultSafe);
  const std::string m = b.bench.fault_message();
  EXPECT_NE(m.find("the reconstructed tip is 2.1"), std::string::npos) << m;
  EXPECT_NE(m.find("limit 1.00 mm, safety.max_tracking_error_mm"), std::string::npos) << m;
  EXPECT_TRUE(b.vb->drives_stopped());
}

TEST(BenchController, ADriveFaultQuickStopsEveryDriveAndNamesTheNode) {
  InProcessBench b(27620, {parse_virtual_fault("drive-fault:3:2310@depth=2")});
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kFaultSafe);
  EXPECT_NE(std::string(b.bench.fault_message()).find("node 3"), std::string::npos) << b.bench.fault_message();
  EXPECT_LT(b.bench.metrics().safe_t_s - b.bench.metrics().fault_t_s, 0.2);
  EXPECT_TRUE(b.vb->drives_stopped());
}

namespace {
void wait_after_fault(BenchConfig& c) { c.session.wait_after_fault = true; }
/// An event with this code (or, whole, one that begins with this text).
bool has_event(const InProcessBench& b, const std::string& code, bool whole = false) {
  const std::string head = whole ? code : code + ": ";
  return std::any_of(b.events.begin(), b.events.end(), [&](const std::string& e) { return e.rfind(head, 0) == 0; });
}

// operator.after_fault = "wait", node 2 faulted mid-insertion: every drive stops, the safe state
// is confirmed, and the controller waits with the drives stopped (not released, the heartbeat on).
// 'resume' alone is ignored; 'reset' clears node 2's fault and enables every drive where it
// stopped, without homing or re-zeroing; the bench holds until 'resume', which goes on from where
// the needle is, and the insertion reaches its stop depth without allocating.
void reset_resume_and_complete(InProcessBench& b, const char* interrupted) {
  ASSERT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_NE(b.bench.fault_message().find("node 2"), std::string::npos) << b.bench.fault_message();
  b.run_until(BenchState::kDone, 1.0);  // the safe state, then the wait
  ASSERT_EQ(b.bench.state(), BenchState::kFault);
  ASSERT_TRUE(has_event(b, "awaiting-operator"));
  EXPECT_EQ(b.bench.exit_code(), exit_code::kError) << "the run has not ended";
  EXPECT_EQ(b.bench.network().released_count(), 0) << "the drives stay stopped under the master, not released";
  EXPECT_TRUE(b.vb->drives_stopped());
  const double stopped_at = b.vb->plant().depth_m();
  const double position2 = b.bench.network().link(1).status().position_m;

  b.bench.command(BenchCommand::kResume);  // not before a reset
  b.run_until(BenchState::kDone, 0.1);
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_TRUE(has_event(b, "command-ignored"));

  b.count = true;  // the reset and the resume are on the real-time path
  b.bench.command(BenchCommand::kReset);
  ASSERT_TRUE(b.run_until(BenchState::kHolding, 2.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  EXPECT_TRUE(has_event(b, "reset-done"));
  EXPECT_TRUE(b.bench.network().all_operational());
  EXPECT_EQ(b.bench.fault_message(), "");
  EXPECT_NEAR(b.bench.network().link(1).status().position_m, position2, 5e-6) << "enabled where it stopped: no homing, no jump";
  b.run_until(BenchState::kDone, 0.3);
  EXPECT_EQ(b.bench.state(), BenchState::kHolding) << "holding until the operator resumes";
  EXPECT_NEAR(b.vb->plant().depth_m(), stopped_at, 5e-6);

  b.bench.command(BenchCommand::kResume);
  while (b.step()) {
  }
  EXPECT_TRUE(has_event(b, std::string("resumed: after the fault, ") + interrupted, true));
  EXPECT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  EXPECT_EQ(b.bench.exit_code(), exit_code::kDone);
  EXPECT_EQ(b.bench.metrics().recoveries, 1);
  EXPECT_NEAR(b.vb->plant().depth_m(), 6e-3, 0.1e-3);
  EXPECT_EQ(b.bench.network().released_count(), canopen::kDrives);
  EXPECT_EQ(b.cycle_allocations, 0u);
  const std::string m = b.vb->metrics_json(b.t);
  EXPECT_NE(m.find("\"permissibility_violation\": false"), std::string::npos) << m;
  EXPECT_EQ(b.vb->drives()[1].following_error_faults(), 0u);
}
}  // namespace

TEST(BenchController, AfterADriveFaultMidAdvanceTheOperatorResetsResumesAndTheInsertionCompletes) {
  InProcessBench b(27690, {parse_virtual_fault("drive-fault:2@depth=3")}, {}, -1.0, wait_after_fault);
  b.bench.set_stop_depth(6e-3);
  ASSERT_TRUE(b.run_until(BenchState::kFault, 60.0)) << to_string(b.bench.state());
  reset_resume_and_complete(b, "advancing");
}

TEST(BenchController, AfterADriveFaultMidProgrammingTheOperatorResetsResumesAndTheInsertionCompletes) {
  InProcessBench b(27720, {}, {}, -1.0, wait_after_fault);
  b.bench.set_stop_depth(6e-3);
  while (!(b.bench.state() == BenchState::kProgramming && b.vb->plant().depth_m() > 2e-3 && b.bench.insertion_cycle().ticks() >= 3))
    ASSERT_TRUE(b.step() && b.t < 60.0) << to_string(b.bench.state());
  b.vb->drives()[1].inject_fault(0x2310, false, b.t, *b.vb_bus);  // overcurrent, while the tip is programmed
  ASSERT_TRUE(b.run_until(BenchState::kFault, 0.1)) << to_string(b.bench.state());
  reset_resume_and_complete(b, "programming");
}

TEST(BenchController, AFaultPbnCannotBringTheDrivesBackFromEndsTheRunEvenWhenTheOperatorIsAwaited) {
  // A drive gone silent (its heartbeat lost) cannot be reset from the master: with
  // after_fault = "wait" the run still ends, unconfirmed (exit 4), and nothing waits.
  InProcessBench b(27700, {parse_virtual_fault("heartbeat-loss:3@depth=2")}, {}, -1.0, wait_after_fault);
  for (int k = 0; k < 120000 && b.step(); ++k) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kFaultUnconfirmed);
  EXPECT_FALSE(has_event(b, "awaiting-operator"));
}

TEST(BenchController, AnAbortWhileAFaultWaitsEndsTheRunAsTheFault) {
  InProcessBench b(27710, {parse_virtual_fault("drive-fault:3@depth=2")}, {}, -1.0, wait_after_fault);
  ASSERT_TRUE(b.run_until(BenchState::kFault, 60.0));
  b.run_until(BenchState::kDone, 1.0);
  ASSERT_TRUE(has_event(b, "awaiting-operator"));
  b.bench.command(BenchCommand::kAbort);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kFaultSafe);
  EXPECT_EQ(b.bench.network().released_count(), canopen::kDrives) << "the faulted drive too, keeping its fault";
  EXPECT_EQ(b.bench.network().link(2).status().fault, canopen::DriveFault::kDriveFault);
  EXPECT_EQ(b.bench.network().link(2).status().state, canopen::DriveState::kFault);
}

TEST(BenchController, APredictedContactWithANoGoZoneStopsTheNeedleBeforeTheAdvance) {
  // A 0.3 mm sphere 4 mm deep beside the entry: 2.12 mm from the path (the scenario accepts it:
  // more than the 1.25 mm radius + 0.5 mm margin + 0.3 mm), but in the way of the needle, which
  // starts 1.5 mm / 1.5 mm off the path.
  NoGoZone z;
  z.kind = NoGoZone::Kind::kSphere;
  z.name = "vessel";
  z.radius_m = 0.3e-3;
  BenchConfig probe = load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml");
  z.center_m = probe.mission.start_pose().block<3, 1>(0, 3) + 4e-3 * probe.mission.start_pose().block<3, 1>(0, 0);
  probe.mission.safety.zones = {z};
  ASSERT_NO_THROW(validate(probe.mission));
  InProcessBench b(27630, {}, {z});
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_NE(std::string(b.bench.fault_message()).find("no-go zone 0 (\"vessel\")"), std::string::npos) << b.bench.fault_message();
  EXPECT_LT(b.vb->plant().depth_m(), 1e-6) << "stopped before the advance";
  EXPECT_TRUE(b.vb->drives_stopped());
}

TEST(BenchController, TheScenarioRefusesAReferencePathThroughANoGoZone) {
  BenchConfig cfg = load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml");
  NoGoZone z;
  z.kind = NoGoZone::Kind::kSphere;
  z.name = "vessel";
  z.radius_m = 1e-3;
  // On the path: the scenario refuses it at load (the simulator's check).
  Mission sc = cfg.mission;
  z.center_m = sc.build_path().point(sc.build_path().size() / 2);
  sc.safety.zones = {z};
  EXPECT_THROW(validate(sc), std::invalid_argument);
}

namespace {
// pbn-controller --drives-only in one process against the virtual bench (its interrogator sends
// to nobody): the drives booted, homed, jogged and released.
struct InProcessDrives {
  BenchConfig cfg;
  std::unique_ptr<can::UdpBus> ctl_bus, vb_bus;
  TelemetryRing ring{8192};
  std::unique_ptr<VirtualBench> vb;
  DrivesOnly drives;
  double t = 0.0;
  std::size_t cycle_allocations = 0;
  std::vector<std::string> events;
  explicit InProcessDrives(int port, std::vector<VirtualFault> faults = {})
      : cfg(load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml")) {
    cfg.virtual_bench.interrogator_target = "127.0.0.1:" + std::to_string(port + 2);
    ctl_bus = std::make_unique<can::UdpBus>(port, "127.0.0.1", port + 1);
    vb_bus = std::make_unique<can::UdpBus>(port + 1, "127.0.0.1", port);
    vb = std::make_unique<VirtualBench>(cfg, *vb_bus, Impairments{}, faults);
    drives.configure(cfg, *ctl_bus, ring);
    drives.begin(0.0);
  }
  bool step() {
    t += 1e-3;
    vb->step(t);
    bool go;
    {
      test::AllocationScope scope;
      go = drives.cycle(t);
      cycle_allocations += scope.count();
    }
    TelemetryRecord r;
    while (ring.pop(r))
      if (r.kind == TelemetryRecord::kEvent) events.push_back(std::string(r.event.code) + ": " + r.event.text.str());
    return go;
  }
  bool run_until(BenchState s, double max_s) {
    for (const double end = t + max_s; t < end;)
      if (!step() || drives.state() == s) return drives.state() == s;
    return false;
  }
};
}  // namespace

TEST(DrivesOnly, HomesJogsOneSegmentRefusesAJogBeyondTheLimitsOrOMaxAndEndsReleased) {
  // Commissioning without sensing: after homing, "jog 2 1.5" moves segment 2 alone by 1.5 mm
  // at drives.jog_speed_mm_s; a jog past the software limit, or one that would part the segments
  // by more than o_max, is refused and nothing moves; "stop" quick-stops and releases the drives.
  InProcessDrives b(27730);
  ASSERT_TRUE(b.run_until(BenchState::kReady, 3.0)) << to_string(b.drives.state()) << ": " << b.drives.fault_message();
  b.drives.command(OperatorCommand{BenchCommand::kJog, 2, 1.5e-3});
  ASSERT_TRUE(b.run_until(BenchState::kAdvancing, 0.1));
  const double t0 = b.t;
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << b.drives.fault_message();
  EXPECT_NEAR(b.t - t0, 1.5e-3 / b.cfg.jog_speed_mps, 0.1) << "at the jog speed";
  b.run_until(BenchState::kDone, 0.2);  // settled
  const Offsets l = b.drives.lengths_m();
  EXPECT_NEAR(l(1), 1.5e-3, 5e-6);
  EXPECT_NEAR(l(0), 0.0, 2e-6);
  EXPECT_NEAR(l(2), 0.0, 2e-6);
  EXPECT_NEAR(l(3), 0.0, 2e-6);
  EXPECT_NEAR(b.vb->plant().depth_m(), 1.5e-3, 10e-6) << "the needle's segment really moved";

  b.drives.command(OperatorCommand{BenchCommand::kJog, 1, -40e-3});  // below drives.min_position_mm = -35
  b.run_until(BenchState::kAdvancing, 0.1);
  b.drives.command(OperatorCommand{BenchCommand::kJog, 3, 31e-3});  // parts the segments by 31 mm > o_max = 30
  b.run_until(BenchState::kAdvancing, 0.3);
  EXPECT_EQ(b.drives.state(), BenchState::kReady);
  EXPECT_EQ(b.drives.counts().refused, 2);
  EXPECT_NEAR(b.drives.lengths_m()(0), 0.0, 2e-6);
  EXPECT_NEAR(b.drives.lengths_m()(2), 0.0, 2e-6);
  const std::string all = [&] {
    std::string s;
    for (const auto& e : b.events) s += e + "\n";
    return s;
  }();
  EXPECT_NE(all.find("jog-refused: segment 1 by -40.000 mm would end at -40.000 mm, beyond its software limits -35.0 .. 150.0 mm"),
            std::string::npos)
      << all;
  EXPECT_NE(all.find("jog-refused: segment 3 by 31.000 mm would part the segments by 31.000 mm, beyond the needle's o_max 30.000 mm"),
            std::string::npos)
      << all;

  b.drives.command(OperatorCommand{BenchCommand::kJog, 2, -1.5e-3});  // and back: the needle out again
  ASSERT_TRUE(b.run_until(BenchState::kAdvancing, 0.1));
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << b.drives.fault_message();
  b.run_until(BenchState::kDone, 0.2);
  EXPECT_NEAR(b.drives.lengths_m()(1), 0.0, 5e-6);
  EXPECT_LT(b.vb->plant().depth_m(), 10e-6) << "the virtual needle followed the segment back";

  b.drives.command(OperatorCommand{BenchCommand::kStop});
  while (b.step()) {
  }
  EXPECT_EQ(b.drives.state(), BenchState::kDone);
  EXPECT_EQ(b.drives.exit_code(), exit_code::kDone);
  EXPECT_EQ(b.drives.network().released_count(), canopen::kDrives);
  EXPECT_EQ(b.drives.counts().jogs, 2);
  EXPECT_EQ(b.cycle_allocations, 0u) << "the cycle allocates nothing, jogs and refusals included";
}

TEST(DrivesOnly, ADriveFaultDuringAJogStopsEveryDrive) {
  InProcessDrives b(27740, {parse_virtual_fault("drive-fault:2@depth=0.5")});
  ASSERT_TRUE(b.run_until(BenchState::kReady, 3.0)) << b.drives.fault_message();
  b.drives.command(OperatorCommand{BenchCommand::kJog, 1, 2e-3});
  while (b.step()) {
  }
  EXPECT_EQ(b.drives.state(), BenchState::kFault);
  EXPECT_EQ(b.drives.exit_code(), exit_code::kFaultSafe);
  EXPECT_NE(b.drives.fault_message().find("node 2: EMCY 0x2310"), std::string::npos) << b.drives.fault_message();
  EXPECT_TRUE(b.vb->drives_stopped());
  EXPECT_LT(b.drives.lengths_m()(0), 1.0e-3) << "stopped soon after the fault at 0.5 mm";
}

namespace {
void wait_after_done(BenchConfig& c) { c.session.wait_after_done = c.session.wait_after_fault = true; }
}  // namespace

TEST(BenchController, ARunARetractAndASecondRunWithoutRestartingTheDrives) {
  // operator.after_done = "wait": after "done" at 4 mm the needle stays in, the drives stopped
  // under the master. 'retract' enables them where they stopped and brings every segment back
  // together (the offsets unchanged while the needle is in tissue), then to home; the controller
  // tares again and is ready; the second run (auto-start) also reaches 4 mm, without homing or
  // re-zeroing; 'stop' ends the session with the drives released. Nothing allocates.
  InProcessBench b(27750, {}, {}, -1.0, wait_after_done);
  b.bench.set_stop_depth(4e-3);
  ASSERT_TRUE(b.run_until(BenchState::kDone, 120.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  b.run_until(BenchState::kFault, 0.5);
  ASSERT_EQ(b.bench.state(), BenchState::kDone);
  ASSERT_TRUE(has_event(b, "awaiting-operator"));
  EXPECT_EQ(b.bench.exit_code(), exit_code::kError) << "the session goes on";
  const double deepest = b.vb->plant().depth_m();
  EXPECT_NEAR(deepest, 4e-3, 0.1e-3);

  b.count = true;
  b.bench.command(BenchCommand::kRetract);
  ASSERT_TRUE(b.run_until(BenchState::kRetracting, 1.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  ASSERT_TRUE(b.run_until(BenchState::kHome, 60.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  EXPECT_TRUE(has_event(b, "retracted"));
  EXPECT_LT(b.vb->plant().depth_m(), 20e-6) << "the virtual needle is out";
  for (int i = 0; i < kSegments; ++i)
    EXPECT_NEAR(b.bench.network().link(i).status().position_m, 0.0, 25e-6) << "segment " << i + 1 << " at home (the homed counter's 0)";
  const std::string m1 = b.vb->metrics_json(b.t);
  EXPECT_NE(m1.find("\"permissibility_violation\": false"), std::string::npos) << m1;

  ASSERT_TRUE(b.run_until(BenchState::kProgramming, 10.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  ASSERT_TRUE(b.run_until(BenchState::kDone, 120.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  EXPECT_NEAR(b.vb->plant().depth_m(), 4e-3, 0.1e-3) << "the second insertion";
  EXPECT_EQ(b.bench.metrics().runs, 2);
  EXPECT_EQ(b.bench.metrics().retracts, 1);
  b.run_until(BenchState::kFault, 0.5);
  b.bench.command(BenchCommand::kStop);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kDone);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kDone);
  EXPECT_EQ(b.bench.network().released_count(), canopen::kDrives);
  EXPECT_EQ(b.cycle_allocations, 0u);
  const std::string m = b.vb->metrics_json(b.t);
  EXPECT_NE(m.find("\"permissibility_violation\": false"), std::string::npos) << m;
  EXPECT_EQ(std::count(m.begin(), m.end(), '{') - 1, 2) << "two insertions in the truth: " << m;
}

TEST(BenchController, AfterASafetyRulesFaultTheNeedleCanBeRetractedButNotResumed) {
  // The tip off its path (a 1 mm limit, the needle starting 2.1 mm from it): with
  // after_fault = "wait" the controller waits; 'reset' then holds, 'resume' is refused, and
  // 'retract' brings the needle home.
  InProcessBench b(27760, {}, {}, 1e-3, wait_after_done);
  ASSERT_TRUE(b.run_until(BenchState::kFault, 60.0));
  b.run_until(BenchState::kDone, 0.5);
  ASSERT_TRUE(has_event(b, "awaiting-operator"));
  b.bench.command(BenchCommand::kReset);
  ASSERT_TRUE(b.run_until(BenchState::kHolding, 2.0)) << b.bench.fault_message();
  b.bench.command(BenchCommand::kResume);
  b.run_until(BenchState::kProgramming, 0.2);
  EXPECT_EQ(b.bench.state(), BenchState::kHolding);
  EXPECT_TRUE(has_event(b, "resume-refused"));
  b.bench.command(BenchCommand::kRetract);
  ASSERT_TRUE(b.run_until(BenchState::kHome, 60.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  EXPECT_LT(b.vb->plant().depth_m(), 20e-6);
}

TEST(BenchController, RetareInReadyTakesTheStraightNeedlesReferencesAgain) {
  // The operator has straightened the needle (or changed the fibre's temperature): 'retare' in
  // ready collects interrogator.tare_samples samples again and returns to ready; nothing moves.
  InProcessBench b(27770);
  b.bench.set_auto_start(false);
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << b.bench.fault_message();
  b.count = true;
  b.bench.command(BenchCommand::kRetare);
  ASSERT_TRUE(b.run_until(BenchState::kHome, 0.1));
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << b.bench.fault_message();
  EXPECT_EQ(std::count_if(b.events.begin(), b.events.end(), [](const std::string& e) { return e.rfind("tared: references from", 0) == 0; }),
            2);
  EXPECT_TRUE(has_event(b, "retare"));
  EXPECT_LT(b.vb->plant().depth_m(), 1e-9) << "nothing moved";
  EXPECT_EQ(b.cycle_allocations, 0u);
  b.bench.command(BenchCommand::kAbort);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.exit_code(), exit_code::kAborted);
}

namespace {
// Section VI.C's moving target (scenarios/target-hitting.toml) on the virtual bench.
void target_mode(BenchConfig& c) {
  std::ifstream in(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string from = "scenarios/paper-ladrc.toml";
  text.replace(text.find(from), from.size(), "scenarios/target-hitting.toml");
  c = parse_bench_config(text, "virtual-bench.toml", std::string(PBN_SOURCE_DIR) + "/config");
}
}  // namespace

TEST(BenchController, InTargetModeItHitsTheMovingTargetReadOnItsChannelWithoutAllocating) {
  // Section VI.C on the virtual bench: the target starts 110 mm ahead and moves by a fifth of the
  // tip's advance at 20 deg; the controller reads it as PBN_TARGET's handler posts it (20 Hz).
  InProcessBench b(27780, {}, {}, -1.0, target_mode);
  ASSERT_TRUE(b.bench.target_mode());
  ASSERT_TRUE(b.run_until(BenchState::kReady, 5.0)) << to_string(b.bench.state()) << ": " << b.bench.fault_message();
  b.count = true;
  while (b.step()) {
  }
  ASSERT_EQ(b.bench.state(), BenchState::kDone) << b.bench.fault_message();
  EXPECT_TRUE(b.bench.metrics().stopped_by_rule) << "the target reached the tip's normal plane";
  EXPECT_EQ(b.cycle_allocations, 0u) << "over " << b.cycles << " cycles";
  const TargetCounts n = b.bench.metrics().targets;
  EXPECT_GT(n.accepted, 2000u) << "20 Hz for the whole run";
  EXPECT_EQ(n.accepted, n.received);
  EXPECT_GT((b.vb->target_m() - b.cfg.mission.target.start_m).norm(), 20e-3) << "it moved about 22 mm";
  // Hit: the true tip where the target truly is (the simulator: 0.017 mm mean over 20 seeds).
  EXPECT_LT((b.vb->plant().tip().p - b.vb->target_m()).norm(), 0.1e-3);
  EXPECT_LT(b.bench.metrics().final_e_m, 0.1e-3) << "the reconstructed tip at the last reading";
}

TEST(BenchController, InTargetModeAStaleTargetHoldsTheNeedleAndASilentOneFaults) {
  {
    // Readings gone for 1 s: older than target.freshness_ms (0.5 s), so the needle holds.
    InProcessBench b(27790, {parse_virtual_fault("target-silence:1.0@depth=3")}, {}, -1.0, target_mode);
    holds_still_then_goes_on(b, 0.3);
    EXPECT_TRUE(has_event(b, "target-stale"));
    EXPECT_FALSE(has_event(b, "interrogator-stale")) << "the hold names the input that went stale";
  }
  InProcessBench b(27800, {parse_virtual_fault("target-silence@depth=3")}, {}, -1.0, target_mode);
  while (b.step()) {
  }
  EXPECT_EQ(b.bench.state(), BenchState::kFault);
  EXPECT_EQ(b.bench.exit_code(), exit_code::kFaultSafe);
  EXPECT_TRUE(has_event(b, "target-silent"));
  EXPECT_NE(b.bench.fault_message().find("no valid target reading on PBN_TARGET"), std::string::npos) << b.bench.fault_message();
}
