// The bench controller's parts, each on its own: the command guard, the setpoint profile, the
// tare's hand-over, the telemetry ring's claim/commit and its sink, the JSON writer of the output
// files, and the bench configuration's errors.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>
#include <fstream>
#include <string>

#include "alloc_counter.hpp"
#include "json_syntax.hpp"
#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/replay.hpp"
#include "pbn/bench/run_record.hpp"
#include "pbn/bench/sense_monitor.hpp"
#include "pbn/bench/telemetry.hpp"
#include "pbn/bench/command_guard.hpp"
#include "pbn/bench/sample_alignment.hpp"
#include "pbn/bench/setpoint_profile.hpp"
#include "pbn/bench/tare_mailbox.hpp"
#include "pbn/bench/target_input.hpp"
#include "pbn/bench/telemetry_pack.hpp"
#include "pbn/event_t.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/loop_stats_t.hpp"
#include "pbn/run_record_t.hpp"
#include "pbn/paper.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

const std::string kConfig = std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml";

struct Guard {
  PbnModel model;
  CommandGuard guard;
  std::array<double, kSegments> home{};
  Guard() {
    model.configure(paper::table4_ladrc().needle);
    guard.configure(model, load_bench_config(kConfig).command_guard());
  }
};

TEST(CommandGuard, AStepFasterThanTheProgrammingSpeedIsRefusedAndSaysByHowMuch) {
  Guard g;
  g.guard.reset(Offsets::Zero(), 0.0);
  Offsets p = Offsets::Constant(0.0), v = Offsets::Zero();
  p(0) = 1e-3;  // 1 mm in 10 ms
  test::AllocationScope scope;
  EXPECT_FALSE(g.guard.check(0.01, p, v, p, g.home));
  EXPECT_EQ(scope.count(), 0u) << "the check runs in the real-time cycle";
  const std::string why = g.guard.why().str();
  EXPECT_NE(why.find("speed limit: a setpoint step of 1.0000 mm in 10.00 ms"), std::string::npos) << why;
  EXPECT_EQ(g.guard.rejections(), 1);
}

TEST(CommandGuard, OffsetsBeyondOMaxSoftwareLimitsAndNonFiniteSetpointsAreRefused) {
  Guard g;
  const double o_max = paper::table4_ladrc().needle.o_max_m;
  Offsets p = Offsets::Zero(), v = Offsets::Zero();
  p(1) = -(o_max + 1e-3);
  g.guard.reset(p, 0.0);
  EXPECT_FALSE(g.guard.check(1.0, p, v, p, g.home));
  EXPECT_NE(g.guard.why().str().find("offset beyond o_max"), std::string::npos) << g.guard.why().str();
  p.setConstant(0.3);  // 300 mm: level, slow enough after 1000 s, beyond the 150 mm limit
  g.guard.reset(p, 0.0);
  EXPECT_FALSE(g.guard.check(1000.0, p, v, p, g.home));
  EXPECT_NE(g.guard.why().str().find("software limit: segment 1 setpoint 300.000 mm"), std::string::npos) << g.guard.why().str();
  p.setZero();
  p(2) = std::nan("");
  EXPECT_FALSE(g.guard.check(1000.0, p, v, p, g.home));
  EXPECT_NE(g.guard.why().str().find("non-finite"), std::string::npos);
  p.setZero();
  g.guard.reset(p, 0.0);
  EXPECT_TRUE(g.guard.check(0.01, p, v, p, g.home));
  EXPECT_TRUE(g.guard.why().empty());
}

// A profile at nu_all 1 mm/s, 20 um tolerance, 2 s settle timeout, on the paper's programmer.
struct Profile {
  PbnModel model;
  TipProgrammer programmer;
  SetpointProfile prof;
  Profile() {
    model.configure(paper::table4_ladrc().needle);
    programmer.configure(model, paper::table4_ladrc().programming);
    prof.configure(programmer, 1e-3, 20e-6, 2.0);
  }
};

TEST(SetpointProfile, AnAdvanceRampsAtNuAllHoldsTimeShiftedAndEndsWhenTheDrivesArrive) {
  Profile f;
  SetpointProfile& prof = f.prof;
  const Offsets start = Offsets::Constant(0.010);
  prof.advance(start, 0.005, 10.0);  // 5 mm at 1 mm/s from t = 10 s
  Offsets p, v;
  prof.at(12.0, start, p, v);
  EXPECT_NEAR(p(0), 0.012, 1e-12);
  EXPECT_DOUBLE_EQ(v(3), 1e-3);
  prof.shift(3.0);  // held for 3 s: the ramp continues where it stopped
  prof.at(15.0, start, p, v);
  EXPECT_NEAR(p(0), 0.012, 1e-12);
  EXPECT_EQ(prof.advance_progress(16.0, start), AdvanceProgress::kMoving);
  EXPECT_EQ(prof.advance_progress(19.0, start), AdvanceProgress::kSettling) << "the drives are still at the start";
  EXPECT_EQ(prof.advance_progress(21.5, start), AdvanceProgress::kTimedOut);
  EXPECT_EQ(prof.advance_progress(21.5, prof.advance_end() + Offsets::Constant(10e-6)), AdvanceProgress::kReached);
  EXPECT_FALSE(prof.moving());
  prof.at(30.0, prof.advance_end(), p, v);
  EXPECT_EQ(v, Offsets::Zero());
}

TEST(SetpointProfile, AProgrammingTickFollowsAlgorithmTwosPlanAndEndsAfterH) {
  Profile f;
  SetpointProfile& prof = f.prof;
  const TipProgrammer& programmer = f.programmer;
  Offsets od = Offsets::Zero();
  od(0) = 1e-3;
  const TipProgram plan = programmer.plan(Offsets::Zero(), od, 5e-3);
  ASSERT_TRUE(plan.ok());
  prof.program(plan, 1.0);
  Offsets p, v, q, w;
  const double t = 1.0 + 0.5 * plan.programming_s;
  prof.at(t, Offsets::Zero(), p, v);
  programmer.state_at(plan, t - 1.0, q, w);  // the same elapsed time, to the last bit
  EXPECT_EQ(p, q);
  EXPECT_NE(p, Offsets::Zero());
  EXPECT_FALSE(prof.tick_elapsed(1.05, 0.1));
  EXPECT_TRUE(prof.tick_elapsed(1.1, 0.1));
}

TEST(InterrogatorClock, StampsMapOntoTheControllersClockByTheFastestSampleAndARestartResyncs) {
  InterrogatorClock clock(10);
  // The interrogator's clock runs 100 s behind ours; datagrams take 0.2 to 3 ms.
  const double delays[] = {2e-3, 0.4e-3, 3e-3, 0.2e-3, 1e-3};
  double t = 5.0;
  for (int k = 0; k < 5; ++k, t += 0.02) {
    const auto stamp = static_cast<std::int64_t>((t - 100.0) * 1e9);
    const double local = clock.to_local(stamp, t + delays[k]);
    EXPECT_LE(local, t + delays[k]);  // never later than the arrival
  }
  EXPECT_NEAR(clock.offset(), 100.0 + 0.2e-3, 1e-9);      // the fastest datagram bounds the offset
  EXPECT_NEAR(clock.max_delay_s(), 3e-3 - 0.4e-3, 1e-9);  // the 3 ms one, beyond the fastest before it
  EXPECT_NEAR(clock.to_local(static_cast<std::int64_t>((t - 100.0) * 1e9), t + 5e-3), t + 0.2e-3, 1e-9);
  EXPECT_NEAR(clock.max_delay_s(), 5e-3 - 0.2e-3, 1e-9);  // a sample held up 4.8 ms on its way
  // The fastest sample leaves the window after two blocks: a slow drift is followed.
  for (int k = 0; k < 25; ++k, t += 0.02) (void)clock.to_local(static_cast<std::int64_t>((t - 100.0) * 1e9), t + 1e-3);
  EXPECT_NEAR(clock.offset(), 100.0 + 1e-3, 1e-9);
  // The interrogator restarts its clock: the estimate starts afresh instead of holding 100 s (the
  // first sample after it is known only to have arrived).
  EXPECT_NEAR(clock.to_local(static_cast<std::int64_t>(0.5e9), t + 1e-3), t + 1e-3, 1e-9);
  EXPECT_NEAR(clock.offset(), t + 1e-3 - 0.5, 1e-9);
  EXPECT_NEAR(clock.max_delay_s(), 4.8e-3, 1e-9);  // the worst delay outlives the resync
  // An interrogator without time stamps: the arrival is all there is.
  EXPECT_DOUBLE_EQ(clock.to_local(0, 7.0), 7.0);
}

TEST(PositionHistory, PositionsAreInterpolatedBetweenSyncsExtrapolatedForOneCycleAtMostAndHeldBeyond) {
  PositionHistory h;
  EXPECT_TRUE(h.empty());
  EXPECT_EQ(h.at(1.0), Offsets::Zero());
  // A segment moving at 5.5 mm/s, latched every 10 ms.
  for (int k = 0; k < 100; ++k) h.record(0.01 * k, Offsets(5.5e-3 * 0.01 * k, 0.0, 0.0, -1e-3));
  EXPECT_NEAR(h.at(0.505)(0), 5.5e-3 * 0.505, 1e-12);  // between two SYNCs
  EXPECT_NEAR(h.at(0.995)(0), 5.5e-3 * 0.995, 1e-12);  // a sample newer than the last SYNC answered
  EXPECT_NEAR(h.at(2.0)(0), 5.5e-3 * 1.0, 1e-12);      // but not by more than one interval
  EXPECT_NEAR(h.at(0.0)(0), 5.5e-3 * (0.99 - 0.01 * (PositionHistory::kCapacity - 1)), 1e-12);  // the oldest kept
  EXPECT_DOUBLE_EQ(h.at(0.5)(3), -1e-3);
  // A second answer to the same SYNC replaces the first.
  h.record(0.99, Offsets::Constant(1.0));
  EXPECT_DOUBLE_EQ(h.at(0.99)(1), 1.0);
  h.reset();
  EXPECT_TRUE(h.empty());
}

TEST(TareMailbox, TheCycleCollectsTheMainThreadComputesAndLoadedReferencesNeedNoTare) {
  const BenchConfig cfg = load_bench_config(kConfig);
  TareMailbox tare;
  tare.configure(cfg.mission.sensor, 3);
  tare.begin(false);
  EXPECT_EQ(tare.state(), TareState::kIdle);
  tare.begin(true);
  EXPECT_EQ(tare.state(), TareState::kCollecting);
  // Samples at the nominal wavelengths of a straight needle.
  InterrogatorSample s;
  const ReferenceWavelengths nominal = ReferenceWavelengths::nominal(cfg.mission.sensor);
  s.channels = cfg.mission.sensor.cores;
  for (int c = 0; c < cfg.mission.sensor.cores; ++c)
    for (int f = 0; f < cfg.mission.sensor.fibers; ++f)
      for (int g = 0; g < cfg.mission.sensor.gratings; ++g)
        s.add_peak(c, nominal.nm[static_cast<std::size_t>(f)][static_cast<std::size_t>(c)][static_cast<std::size_t>(g)]);
  {
    test::AllocationScope scope;
    for (int k = 0; k < 3; ++k) tare.add(s);
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_EQ(tare.state(), TareState::kFull);
  tare.service();
  ASSERT_EQ(tare.state(), TareState::kDone);
  EXPECT_NEAR(tare.result().nm[0][0][0], nominal.nm[0][0][0], 1e-9);
  EXPECT_EQ(tare.samples_taken(), 3);
}

TEST(Telemetry, ClaimAndCommitPassRecordsInOrderAndAFullRingDropsAndCounts) {
  TelemetryRing ring(4);
  telemetry::Sink sink;
  sink.attach(ring);
  sink.set_epoch(100.0);
  static const std::string zone = "vessel \"A\"";
  {
    test::AllocationScope scope;
    for (int k = 0; k < 6; ++k)
      sink.event(100.5 + k, BenchState::kAdvancing, Severity::kWarning, "paused", "zone %s, k = %d", zone.c_str(), k);
    EXPECT_EQ(scope.count(), 0u) << "events are recorded, not formatted";
  }
  EXPECT_GE(sink.dropped(), 2u);
  TelemetryRecord r;
  ASSERT_TRUE(ring.pop(r));
  EXPECT_EQ(r.kind, TelemetryRecord::kEvent);
  EXPECT_DOUBLE_EQ(r.t_s, 0.5);
  EXPECT_EQ(r.state, BenchState::kAdvancing);
  EXPECT_EQ(r.event.text.str(), "zone vessel \"A\", k = 0");
  ASSERT_TRUE(ring.pop(r));
  EXPECT_EQ(r.event.text.str(), "zone vessel \"A\", k = 1");
}

TEST(Telemetry, LoopStatisticsCarryTheRealSchedulingAndMemoryLocking) {
  rt::ExecutiveStats x;
  x.cycles = 7;
  rt::ExecutiveSetup setup;
  setup.fifo = true;
  setup.memory_locked = false;
  interrogator::ReceiverCounters rc;
  StatsRecord s{};
  telemetry::pack_stats(s, x, &setup, 1000.0, rc, 3);
  EXPECT_TRUE(s.fifo);
  EXPECT_FALSE(s.locked);
  EXPECT_EQ(s.cycles, 7);
  EXPECT_EQ(s.dropped, 3);
  telemetry::pack_stats(s, x, nullptr, 1000.0, rc, 3);
  EXPECT_FALSE(s.fifo) << "unknown set-up: not claimed";
}

TEST(JsonWriter, EscapesEveryStringAndWritesNonFiniteNumbersAsNull) {
  JsonWriter w;
  w.begin_object()
      .string("fault", "no-go zone 0 (\"vessel\")\n\tC:\\path \x01")
      .number("mean_mm", 0.0971234567)
      .fixed("t_s", 1.5, 3)
      .number("nan", std::nan(""))
      .begin_array("empty")
      .end_array()
      .begin_object("counts")
      .integer("lost", -3)
      .boolean("ok", true)
      .end_object()
      .end_object();
  EXPECT_EQ(w.str(),
            "{\n  \"fault\": \"no-go zone 0 (\\\"vessel\\\")\\n\\tC:\\\\path \\u0001\",\n  \"mean_mm\": 0.0971235,\n  \"t_s\": 1.500,\n"
            "  \"nan\": null,\n  \"empty\": [],\n  \"counts\": {\n    \"lost\": -3,\n    \"ok\": true\n  }\n}\n");
  JsonWriter open;
  open.begin_object();
  EXPECT_THROW((void)open.str(), std::logic_error);
}

TEST(JsonSyntax, TheVmTestsCheckerAcceptsJsonAndNamesWhereOtherTextStops) {
  // The check test_socketcan uses in the VM (no Python there) must itself be right.
  using test::JsonSyntax;
  JsonWriter w;
  w.begin_object().string("fault", "node 2: \"x\"\n").number("nan", std::nan("")).fixed("t", -1.5, 3).end_object();
  EXPECT_EQ(JsonSyntax::check(w.str()), "");
  EXPECT_EQ(JsonSyntax::check("[1, -0.5e+3, true, false, null, {\"a\": [\"\\u00e9\"]}]"), "");
  EXPECT_EQ(JsonSyntax::check("{\"fault\": \"SDO \"x\" aborted\"}"), "offset 16: ',' or '}' expected");
  EXPECT_NE(JsonSyntax::check("{\"a\": 1,}"), "");
  EXPECT_NE(JsonSyntax::check("{\"a\": 01}"), "");
  EXPECT_NE(JsonSyntax::check("{\"a\": \"\t\"}"), "");
  EXPECT_NE(JsonSyntax::check("{\"a\": nan}"), "");
  EXPECT_NE(JsonSyntax::check("{\"a\": 1} x"), "");
  EXPECT_NE(JsonSyntax::check("{\"a\": \"open"), "");
}

std::string bench_config_error(const std::string& text) {
  try {
    (void)parse_bench_config(text, "bad.toml", std::string(PBN_SOURCE_DIR) + "/config");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(BenchConfig, ErrorsNameTheFileTheLineTheKeyAndTheAllowedRange) {
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n";
  const std::string drives = "[drives]\nmax_speed_mm_s = 8\n";
  EXPECT_EQ(bench_config_error(head + "[can]\ncycle_hz = 5000\n"),
            "bad.toml:3:12: can.cycle_hz = 5000 is out of range: allowed [10, 1000]");
  EXPECT_NE(bench_config_error(head + "[drives]\nspeed = 3\n").find("bad.toml:3:9: unknown key 'drives.speed'"), std::string::npos);
  EXPECT_NE(bench_config_error(head + "[drives]\nmin_position_mm = 0\n").find("drives.min_position_mm = 0 must be at most -o_max"),
            std::string::npos);
  EXPECT_NE(bench_config_error("time_scale = 2\n").find("'scenario'"), std::string::npos);
  // An integer no double holds exactly (found by fuzz_config): named with its range, not a crash.
  EXPECT_EQ(bench_config_error(head + "[can]\ncycle_hz = 99999999999999100\n"),
            "bad.toml:3:12: can.cycle_hz = 1e+17 is out of range: allowed [10, 1000]");
  EXPECT_NE(
      bench_config_error(head + drives + "[interrogator]\nfreshness_ms = 900\nsilence_fault_s = 0.5\n").find("silence_fault_s must exceed"),
      std::string::npos);
}

TEST(BenchConfig, TheRealBenchFileStatesItsEncodersPolarityAndUnitsAndCheckDescribesThem) {
  // config/bench.toml, the paper's hardware: encoders on the lead screws, so no gear in the count.
  const BenchConfig cfg = load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/bench.toml");
  EXPECT_EQ(cfg.bus, "socketcan:can0");
  EXPECT_EQ(cfg.drives[0].units.encoder, canopen::EncoderLocation::kLeadScrew);
  EXPECT_DOUBLE_EQ(cfg.drives[0].units.increments_per_m(), 4.0 * 1000.0 / 0.5e-3);
  const std::string d = describe_bench_config(cfg);
  EXPECT_NE(d.find("node 4: csp, encoder on the lead screw, 8000 increments/mm (0.125 um per increment), polarity +1"), std::string::npos)
      << d;
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const BenchConfig flipped = parse_bench_config(head + "polarity = [1, -1, 1, 1]\n", "b.toml", std::string(PBN_SOURCE_DIR) + "/config");
  EXPECT_EQ(flipped.drives[1].units.polarity, -1);
  EXPECT_EQ(flipped.drives[2].units.polarity, 1);
  EXPECT_NE(describe_bench_config(flipped).find("node 2: csp, encoder on the motor, 77824 increments/mm"), std::string::npos);
  EXPECT_NE(bench_config_error(head + "polarity = [1, 0, 1, 1]\n").find("bad.toml:4:12: drives.polarity: each entry must be 1 or -1"),
            std::string::npos)
      << bench_config_error(head + "polarity = [1, 0, 1, 1]\n");
  EXPECT_NE(bench_config_error(head + "encoder_location = \"gear\"\n").find("drives.encoder_location"), std::string::npos);
  EXPECT_NE(d.find("homing method 37 (0x6098), the counter 0 at home (0x607C = 0), limits from home"), std::string::npos) << d;
  EXPECT_NE(bench_config_error(head + "homing = \"index_pulse\"\n").find("drives.homing"), std::string::npos);
  const BenchConfig unhomed = parse_bench_config(head + "homing = \"none\"\n", "b.toml", std::string(PBN_SOURCE_DIR) + "/config");
  EXPECT_EQ(unhomed.drives[0].homing_method, canopen::homing::kNone);
  EXPECT_NE(bench_config_error(head + "homing_speed_mm_s = 9\n").find("drives.homing_speed_mm_s must be in (0, drives.max_speed_mm_s]"),
            std::string::npos)
      << bench_config_error(head + "homing_speed_mm_s = 9\n");
  const BenchConfig maxon = parse_bench_config(head + "vendor_id = 0xFB\n", "b.toml", std::string(PBN_SOURCE_DIR) + "/config");
  EXPECT_EQ(maxon.drives[3].vendor_id, 0xFBu);
  // Units so coarse that 1 mm is less than a count: refused on loading (so by --check), naming the keys.
  const std::string m = bench_config_error(head + "encoder_location = \"lead_screw\"\nencoder_counts_per_turn = 1\nlead_mm = 10\n");
  EXPECT_NE(m.find("1 mm of travel is 0.4 increments"), std::string::npos) << m;
  EXPECT_NE(m.find("drives.encoder_counts_per_turn"), std::string::npos) << m;
}

TEST(BenchConfig, TheInterrogatorsProtocolPicksTheSourceItsPortAndWhatTheVirtualInstrumentServes) {
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  const BenchConfig paper = load_bench_config(dir + "/bench.toml");  // the 804D's ILLumiSense
  EXPECT_EQ(paper.interrogator_protocol, interrogator::Protocol::kIllumisense);
  EXPECT_EQ(paper.stream.port, 2055);
  EXPECT_NE(describe_bench_config(paper).find("interrogator: illumisense over tcp to 192.168.10.2:2055, 100 Hz (newest)"),
            std::string::npos)
      << describe_bench_config(paper);
  const BenchConfig luna = parse_bench_config(head + "[interrogator]\nprotocol = \"hyperion\"\nhost = \"10.0.0.55\"\n", "b.toml", dir);
  EXPECT_EQ(luna.stream.port, 51972) << "the instrument's default port when none is given";
  EXPECT_EQ(luna.virtual_bench.interrogator_protocol, interrogator::Protocol::kHyperion) << "the virtual instrument speaks it too";
  EXPECT_EQ(parse_bench_config(head, "b.toml", dir).interrogator_protocol, interrogator::Protocol::kPbn) << "the default: pbn's datagram";
  EXPECT_NE(bench_config_error(head + "[interrogator]\nprotocol = \"fbgs\"\n").find("interrogator.protocol"), std::string::npos);
  EXPECT_NE(bench_config_error(head + "[interrogator]\nprotocol = \"hyperion\"\nhost = \"hyperion.lab\"\n").find("interrogator.host"),
            std::string::npos);
  const std::string slow = bench_config_error(head + "[interrogator]\nprotocol = \"hyperion\"\ntimeout_ms = 2000\n");
  EXPECT_NE(slow.find("interrogator.timeout_ms = 2000 must be below interrogator.silence_fault_s"), std::string::npos) << slow;
}

TEST(BenchConfig, TheStreamThreadRunsBelowTheLoopsPriorityNeverAtOrAboveIt) {
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  EXPECT_EQ(parse_bench_config(head, "b.toml", dir).stream.priority, 70) << "by default 10 below executive.priority = 80";
  EXPECT_EQ(parse_bench_config(head + "[executive]\npriority = 5\n", "b.toml", dir).stream.priority, 1);
  EXPECT_EQ(parse_bench_config(head + "[executive]\npriority = 0\n", "b.toml", dir).stream.priority, 0) << "SCHED_OTHER, as the loop";
  EXPECT_EQ(parse_bench_config(head + "[interrogator]\npriority = 0\n", "b.toml", dir).stream.priority, 0);
  const std::string above = bench_config_error(head + "[interrogator]\npriority = 80\n");
  EXPECT_NE(above.find("interrogator.priority = 80 must be below executive.priority = 80"), std::string::npos) << above;
  const std::string range = bench_config_error(head + "[interrogator]\npriority = 99\n");
  EXPECT_NE(range.find("interrogator.priority"), std::string::npos) << range;
}

TEST(BenchConfig, LcmAcceptsOnlyTheCommandsTheConfigurationLists) {
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  const std::uint16_t by_default = parse_bench_config(head, "b.toml", dir).lcm.accept_commands;
  EXPECT_EQ(take_command(pack_command(BenchCommand::kStart, CommandSource::kLcm), by_default).refused, BenchCommand::kStart);
  EXPECT_EQ(take_command(pack_command(BenchCommand::kResume, CommandSource::kLcm), by_default).command, BenchCommand::kNone);
  EXPECT_EQ(take_command(pack_command(BenchCommand::kAbort, CommandSource::kLcm), by_default).command, BenchCommand::kAbort);
  EXPECT_EQ(take_command(pack_command(BenchCommand::kStart, CommandSource::kConsole), by_default).command, BenchCommand::kStart);
  EXPECT_EQ(take_command(0, by_default).refused, BenchCommand::kNone) << "no command is not a refusal";
  const std::uint16_t all =
      parse_bench_config(head + "[lcm]\naccept_commands = [\"start\", \"resume\", \"pause\", \"abort\"]\n", "b.toml", dir)
          .lcm.accept_commands;
  EXPECT_EQ(take_command(pack_command(BenchCommand::kStart, CommandSource::kLcm), all).command, BenchCommand::kStart);
  EXPECT_NE(bench_config_error(head + "[lcm]\naccept_commands = [\"fly\"]\n").find("lcm.accept_commands[0] = \"fly\" is not one of"),
            std::string::npos);
  EXPECT_EQ(take_command(pack_command(BenchCommand::kJog, CommandSource::kLcm), by_default).refused, BenchCommand::kJog)
      << "a jog moves the needle: the console's unless listed";
  EXPECT_EQ(take_command(pack_command(BenchCommand::kReset, CommandSource::kLcm), by_default).refused, BenchCommand::kReset);
  const std::uint16_t jog = parse_bench_config(head + "[lcm]\naccept_commands = [\"jog\"]\n", "b.toml", dir).lcm.accept_commands;
  EXPECT_EQ(take_command(pack_command(BenchCommand::kJog, CommandSource::kLcm), jog).command, BenchCommand::kJog);
}

TEST(BenchConfig, AJogFasterThanTheDrivesAndAnUnknownRecoveryAreRefusedNamingTheKey) {
  const std::string head = "scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const std::string fast = bench_config_error(head + "jog_speed_mm_s = 9\n");
  EXPECT_NE(fast.find("drives.jog_speed_mm_s = 9 must be at most drives.max_speed_mm_s = 8"), std::string::npos) << fast;
  const std::string rec = bench_config_error(head + "[operator]\nafter_fault = \"auto\"\n");
  EXPECT_NE(rec.find("operator.after_fault = \"auto\" is not one of \"exit\", \"wait\""), std::string::npos) << rec;
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  EXPECT_FALSE(parse_bench_config(head, "b.toml", dir).session.wait_after_fault) << "by default a fault ends the run";
  EXPECT_TRUE(parse_bench_config(head + "[operator]\nafter_fault = \"wait\"\n", "b.toml", dir).session.wait_after_fault);
  EXPECT_TRUE(parse_bench_config(head + "[operator]\nafter_done = \"wait\"\n", "b.toml", dir).session.wait_after_done);
}

TEST(OperatorCommand, ALineIsACommandWithItsArgumentsOrAnErrorThatSaysWhatIsAllowed) {
  std::string why;
  const OperatorCommand jog = parse_operator_line("jog 3 -1.25", &why);
  EXPECT_EQ(jog.command, BenchCommand::kJog);
  EXPECT_EQ(jog.segment, 3);
  EXPECT_DOUBLE_EQ(jog.distance_m, -1.25e-3);
  EXPECT_EQ(parse_operator_line("  reset\r", &why).command, BenchCommand::kReset);
  for (const char* bad : {"jog", "jog 0 1", "jog 5 1", "jog 2.5 1", "jog 2 0", "jog 2 250", "jog 2 nan", "jog 2 1 mm"}) {
    EXPECT_EQ(parse_operator_line(bad, &why).command, BenchCommand::kNone) << bad;
    EXPECT_NE(why.find("jog SEGMENT MM, SEGMENT 1..4, MM non-zero within +-200"), std::string::npos) << bad << ": " << why;
  }
  EXPECT_EQ(parse_operator_line("start now", &why).command, BenchCommand::kNone);
  EXPECT_NE(why.find("start takes no argument"), std::string::npos) << why;
  EXPECT_EQ(parse_operator_line("fly", &why).command, BenchCommand::kNone);
  EXPECT_NE(why.find("unknown command 'fly' (start, pause, resume, abort, reset, retract, retare, jog SEGMENT MM, stop)"),
            std::string::npos)
      << why;
  EXPECT_EQ(parse_operator_line("retract", &why).command, BenchCommand::kRetract);
}

TEST(OperatorCommand, TheMailboxCarriesTheSourceAndTheJogsArgumentsInOneWord) {
  CommandMailbox box;
  unsigned packed = 0;
  EXPECT_EQ(box.take(&packed).command, BenchCommand::kNone);
  box.post(OperatorCommand{BenchCommand::kJog, 4, -0.1999}, CommandSource::kLcm);
  const OperatorCommand c = box.take(&packed);
  EXPECT_EQ(c.command, BenchCommand::kJog);
  EXPECT_EQ(c.segment, 4);
  EXPECT_NEAR(c.distance_m, -0.1999, 1e-9);
  EXPECT_EQ(packed, pack_command(BenchCommand::kJog, CommandSource::kLcm));
  EXPECT_EQ(box.take(&packed).command, BenchCommand::kNone) << "taken once";
}

TEST(BenchConfig, TheSimulatorsOracleFeedbackIsReplacedOnTheBenchAndTheOperatorIsTold) {
  const BenchConfig cfg = parse_bench_config("scenario = \"../scenarios/paper-ladrc.toml\"\n[drives]\nmax_speed_mm_s = 8\n", "b.toml",
                                             std::string(PBN_SOURCE_DIR) + "/config");
  EXPECT_EQ(cfg.requested_feedback, CurvatureFeedback::kPotential);
  EXPECT_EQ(cfg.mission.run.curvature_feedback, CurvatureFeedback::kAdaptive);
  EXPECT_NE(bench_feedback_note(cfg).find("\"potential\" is the simulator's oracle"), std::string::npos) << bench_feedback_note(cfg);
}

}  // namespace
}  // namespace pbn

namespace pbn {
namespace {

// --sense-only's monitor: a straight needle's samples are tared, then every sample becomes a shape
// whose tip is where the needle is held, and a cycle allocates nothing.
namespace {
class StraightNeedle final : public interrogator::SampleSource {
 public:
  explicit StraightNeedle(const SensorConfig& sc) {
    const ReferenceWavelengths ref = ReferenceWavelengths::nominal(sc);
    s_.channels = sc.cores;
    for (int c = 0; c < sc.cores; ++c) {
      std::vector<double> nm;
      for (int f = 0; f < sc.fibers; ++f)
        for (int g = 0; g < sc.gratings; ++g) nm.push_back(ref.nm[f][c][g]);
      std::sort(nm.begin(), nm.end());
      for (double v : nm) s_.add_peak(c, v);
    }
  }
  bool poll(InterrogatorSample& out) noexcept override {
    if (++calls_ % 20 != 0) return false;  // 50 Hz at a 1 kHz cycle
    s_.sequence++;
    out = s_;
    return true;
  }
  const interrogator::ReceiverCounters& counters() const noexcept override { return c_; }
  std::string describe() const override { return "a straight needle"; }

 private:
  InterrogatorSample s_;
  interrogator::ReceiverCounters c_;
  long calls_ = 0;
};
}  // namespace

TEST(SenseMonitor, TaresTheStraightNeedleThenStreamsItsShapeWithoutAllocatingInTheCycle) {
  BenchConfig cfg = load_bench_config(kConfig);
  StraightNeedle src(cfg.mission.sensor);
  TelemetryRing ring(1 << 14);
  SenseMonitor mon;
  EXPECT_THROW(mon.configure(cfg, src, ring, 2.0), std::invalid_argument) << "2 m is beyond the memory's length";
  mon.configure(cfg, src, ring, 0.1);
  mon.begin(0.0);
  double t = 0.0;
  for (int i = 0; i < 3000 && !mon.counts().tared; ++i, t += 1e-3) {
    ASSERT_TRUE(mon.cycle(t));
    mon.service();  // the main thread's part: the tare's references
  }
  ASSERT_TRUE(mon.counts().tared);
  std::size_t allocations = 0;
  {
    test::AllocationScope scope;
    for (int i = 0; i < 2000; ++i, t += 1e-3) (void)mon.cycle(t);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_GT(mon.counts().estimates, 90);
  const Eigen::Matrix4d entry = cfg.mission.start_pose();
  const Eigen::Vector3d expected = entry.block<3, 1>(0, 3) + 0.1 * entry.block<3, 1>(0, 0);  // 100 mm along the tangent
  EXPECT_LT((mon.pipeline().estimate().tip_pose.block<3, 1>(0, 3) - expected).norm(), 1e-6);
  mon.stop();
  EXPECT_FALSE(mon.cycle(t));
}

// A log starts with its run record; --replay refuses it with another mission, naming the line.
TEST(RunRecord, TheLogStartsWithItsRecordAndReplayRefusesAnotherMissionNamingTheLine) {
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  const BenchConfig cfg = load_bench_config(dir + "/virtual-bench.toml");
  const std::string log = ::testing::TempDir() + "/pbn-run-record-test.lcmlog";
  std::remove(log.c_str());
  TelemetryRing ring(8);
  {
    TelemetryPublisher pub(ring, "", log, false);
    pub.record_run(make_run_record(cfg, "pbn-controller"));
  }
  {
    lcm::LogFile f(log, "r");
    const lcm::LogEvent* first = f.readNextEvent();
    ASSERT_NE(first, nullptr);
    EXPECT_EQ(first->channel, channel::kRunRecord);
    pbn::run_record_t m;
    ASSERT_GE(m.decode(first->data, 0, first->datalen), 0);
    EXPECT_EQ(m.record_version, 1);
    EXPECT_EQ(m.program.rfind("pbn-controller ", 0), 0u) << m.program;
    EXPECT_FALSE(m.host.empty());
    EXPECT_NE(m.bench_config.find("[executive]"), std::string::npos) << "the bench configuration's text";
    EXPECT_NE(m.scenario.find("kp = 2.48"), std::string::npos) << "the scenario's text";
    EXPECT_NE(m.mission.find("curvature_feedback = \"adaptive\""), std::string::npos) << "the mission as the bench runs it";
    EXPECT_EQ(m.interrogator_protocol, "pbn");
  }
  const ReplayReport same = replay_log(cfg, log);  // the same configuration: accepted
  EXPECT_NE(same.summary.find("its mission matches the configuration"), std::string::npos) << same.summary;
  BenchConfig other = cfg;
  other.mission.controller.adrc.kp = 3.0;
  try {
    (void)replay_log(other, log);
    FAIL() << "a log recorded with kp = 2.48 was replayed with kp = 3";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("`kp = 2.48` in the log, `kp = 3` in the configuration"), std::string::npos) << e.what();
  }
  EXPECT_EQ(first_difference("a\nb\n", "a\nb\n"), "");
  EXPECT_EQ(first_difference("a\nb\n", "a\n"), "line 2: `b` in the log, `(end)` in the configuration");
}

// The publisher thread as pbn-controller runs it, into a real LCM log file: the event's text is
// formatted there, the state is named there, and the stats record carries the set-up.
TEST(TelemetryPublisher, FormatsEventsOffTheRealTimeThreadIntoTheLcmLog) {
  const std::string log = ::testing::TempDir() + "/pbn-telemetry-test.lcmlog";
  std::remove(log.c_str());
  TelemetryRing ring(64);
  telemetry::Sink sink;
  sink.attach(ring);
  sink.set_epoch(10.0);
  {
    TelemetryPublisher pub(ring, "", log, false);
    pub.start();
    static const std::string zone = "vessel \"A\"";
    sink.event(12.5, BenchState::kFault, Severity::kFault, "no-go-predicted", "zone %s at %.2f mm", zone.c_str(), 4.0);
    rt::ExecutiveStats x;
    rt::ExecutiveSetup setup;
    setup.fifo = true;
    setup.memory_locked = true;
    sink.put(TelemetryRecord::kStats, 13.0, BenchState::kFault,
             [&](TelemetryRecord& r) { telemetry::pack_stats(r.stats, x, &setup, 1000.0, interrogator::ReceiverCounters{}, 0); });
    sink.put(TelemetryRecord::kEnd, 13.5, BenchState::kFault, [](TelemetryRecord&) {});
    pub.stop();
    EXPECT_EQ(pub.published(), 3u);  // the event, the statistics and the end record
  }
  lcm::LogFile f(log, "r");
  ASSERT_TRUE(f.good());
  int events = 0, stats = 0;
  while (const lcm::LogEvent* ev = f.readNextEvent()) {
    if (ev->channel == channel::kEvent) {
      pbn::event_t m;
      ASSERT_GE(m.decode(ev->data, 0, ev->datalen), 0);
      EXPECT_EQ(m.text, "zone vessel \"A\" at 4.00 mm");
      EXPECT_EQ(m.code, "no-go-predicted");
      EXPECT_EQ(m.state, "fault");
      EXPECT_EQ(m.severity, 2);
      EXPECT_DOUBLE_EQ(m.t_s, 2.5);
      ++events;
    } else if (ev->channel == channel::kStats) {
      pbn::loop_stats_t m;
      ASSERT_GE(m.decode(ev->data, 0, ev->datalen), 0);
      EXPECT_TRUE(m.sched_fifo);
      EXPECT_TRUE(m.memory_locked);
      ++stats;
    }
  }
  EXPECT_EQ(events, 1);
  EXPECT_EQ(stats, 1);
}

}  // namespace
}  // namespace pbn

namespace pbn {
namespace {
TargetReading reading(double x_mm, double y_mm, double z_mm, std::int64_t sequence, std::int64_t utime = 0) {
  TargetReading r;
  r.position_m = Eigen::Vector3d(x_mm, y_mm, z_mm) * 1e-3;
  r.sequence = sequence;
  r.utime = utime;
  return r;
}

TEST(TargetInput, RefusesANonFiniteAFarAndAnOutOfOrderReadingAndTheLoopTakesTheNewest) {
  TargetInput in;
  TargetInputConfig cfg;
  cfg.max_distance_m = 0.2;
  in.configure(cfg);
  EXPECT_FALSE(in.have());
  EXPECT_FALSE(in.fresh(0.0));
  EXPECT_EQ(in.post(reading(0, 0, 110, 1)), TargetRefusal::kNone);
  EXPECT_EQ(in.post(reading(2, 0, 110, 2)), TargetRefusal::kNone);
  EXPECT_EQ(in.post(reading(std::nan(""), 0, 110, 3)), TargetRefusal::kNotFinite);
  EXPECT_EQ(in.post(reading(0, 0, 250, 4)), TargetRefusal::kOutOfRange) << "250 mm from the entry, limit 200 mm";
  EXPECT_EQ(in.post(reading(9, 9, 90, 2)), TargetRefusal::kOutOfOrder) << "a duplicate sequence number";
  ASSERT_TRUE(in.poll(1.0));
  EXPECT_NEAR(in.position_m().x(), 2e-3, 1e-15) << "the newest accepted, the refused ones never reach the loop";
  EXPECT_TRUE(in.fresh(1.0 + cfg.freshness_s));
  EXPECT_FALSE(in.fresh(1.0 + cfg.freshness_s + 1e-3)) << "older than target.freshness_ms: the needle holds";
  EXPECT_DOUBLE_EQ(in.silent_s(4.0, 0.0), 3.0);
  EXPECT_FALSE(in.poll(1.1)) << "nothing new";
  const TargetCounts n = in.counts();
  EXPECT_EQ(n.received, 5u);
  EXPECT_EQ(n.accepted, 2u);
  EXPECT_EQ(n.not_finite, 1u);
  EXPECT_EQ(n.out_of_range, 1u);
  EXPECT_EQ(n.out_of_order, 1u);
}

TEST(TargetInput, ASourceThatRestartsItsSequenceIsFollowedOnceItsClockHasMovedOn) {
  TargetInput in;
  in.configure(TargetInputConfig{});
  EXPECT_EQ(in.post(reading(0, 0, 100, 500, 10'000'000)), TargetRefusal::kNone);
  EXPECT_EQ(in.post(reading(0, 0, 100, 1, 10'500'000)), TargetRefusal::kOutOfOrder) << "within 1 s: a reordered datagram";
  EXPECT_EQ(in.post(reading(0, 1, 100, 1, 12'000'000)), TargetRefusal::kNone) << "2 s later from 1: the source restarted";
  EXPECT_EQ(in.post(reading(0, 2, 100, 2, 12'050'000)), TargetRefusal::kNone);
}

TEST(TargetInput, TheConfigurationNamesTheKeyAndItsRange) {
  TargetInputConfig c;
  c.freshness_s = 0.0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  try {
    c.freshness_s = 0.5, c.silence_fault_s = 0.4;
    c.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("target.silence_fault_s"), std::string::npos) << e.what();
  }
  const std::string head = "scenario = \"../scenarios/target-hitting.toml\"\n[drives]\nmax_speed_mm_s = 8\n";
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/config";
  const BenchConfig t = parse_bench_config(head, "b.toml", dir);
  EXPECT_TRUE(t.mission.target.enabled) << "the bench takes target mode";
  EXPECT_NEAR(t.target.freshness_s, 0.5, 1e-12);
  const std::string near = bench_config_error(head + "[target]\nmax_distance_mm = 50\n");
  EXPECT_NE(near.find("the scenario's target starts 110 mm from the needle's start, beyond target.max_distance_mm = 50"), std::string::npos)
      << near;
  const std::string no_lcm = bench_config_error(head + "[lcm]\nurl = \"\"\n");
  EXPECT_NE(no_lcm.find("lcm.url must be set"), std::string::npos) << no_lcm;
}

TEST(TargetInput, PostAndPollAllocateNothing) {
  TargetInput in;
  in.configure(TargetInputConfig{});
  test::AllocationScope scope;
  for (int k = 1; k <= 1000; ++k) {
    (void)in.post(reading(0, 0.01 * k, 100, k));
    (void)in.poll(0.001 * k);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(in.have());
}

TEST(TargetChannel, ReadingsSentOnPbnTargetOverMulticastReachTheLoopThroughThePublishersThread) {
  const std::string url = "udpm://239.255.76.67:27810?ttl=0";
  TelemetryRing ring(64);
  TelemetryPublisher pub(ring, url, "", false);
  TargetInput in;
  in.configure(TargetInputConfig{});
  pub.feed_targets(in);
  pub.start();
  TargetSender sender(url);
  for (int k = 0; k < 200 && !in.poll(0.0); ++k) {  // multicast may take a moment to join
    sender.send(0.001, 0.002, 0.1);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  pub.stop();
  ASSERT_TRUE(in.have());
  EXPECT_DOUBLE_EQ(in.position_m().y(), 0.002);
  EXPECT_DOUBLE_EQ(in.position_m().z(), 0.1);
  EXPECT_GE(in.counts().accepted, 1u);
  EXPECT_EQ(in.counts().out_of_order, 0u) << "the sender's sequence numbers increase";
}

}  // namespace
}  // namespace pbn
