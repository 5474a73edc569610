#include "pbn/bench/bench_config.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "pbn/canopen/drive.hpp"
#include "pbn/units.hpp"
#include "pbn/config/toml_reader.hpp"

namespace pbn {

using config::Reader;
using units::mm_to_m;

BenchConfig parse_bench_config(const std::string& text, const std::string& name, const std::string& base_dir) {
  const toml::table root = config::parse_toml(text, name);
  Reader r(root, name);
  r.check_keys(
      root, "",
      {"scenario", "time_scale", "executive", "can", "drives", "interrogator", "lcm", "safety", "operator", "target", "virtual_bench"});
  BenchConfig c;
  c.file = name;
  std::string scen;
  if (!r.string(&root, "", "scenario", scen, {}))
    r.fail(nullptr, "'scenario' (the scenario file with the controller, path and sensor) is required");
  c.scenario_file = scen.empty() || scen[0] == '/' ? scen : base_dir + "/" + scen;
  c.mission = load_mission(c.scenario_file);
  r.number(&root, "", "time_scale", c.time_scale, 1.0, 20.0);
  // The simulator's virtual FBG at the tip has no bench counterpart: the gain-and-bias fit
  // (GainBiasEstimator) stands in for "potential" (docs/bench.md); the controller says so.
  c.requested_feedback = c.mission.run.curvature_feedback;
  if (!bench_realizable(c.mission.run.curvature_feedback)) c.mission.run.curvature_feedback = CurvatureFeedback::kAdaptive;
  double v = 0.0;
  bool stream_priority_set = false;  // interrogator.priority given (else derived from executive.priority)

  if (const toml::table* e = r.table("executive", {"rate_hz", "priority", "cpu", "lock_memory"})) {
    r.number(e, "executive", "rate_hz", c.executive.rate_hz, 50.0, 5000.0);
    if (r.number(e, "executive", "priority", v, 0.0, 99.0)) c.executive.priority = static_cast<int>(v);
    if (r.number(e, "executive", "cpu", v, -1.0, 1023.0)) c.executive.cpu = static_cast<int>(v);
    r.boolean(e, "executive", "lock_memory", c.executive.lock_memory);
  }
  if (const toml::table* t =
          r.table("can", {"bus", "virtual_bus", "cycle_hz", "master_node_id", "master_heartbeat_ms", "drive_heartbeat_ms",
                          "heartbeat_loss_factor", "consumer_timeout_ms", "boot_timeout_s", "boot_attempts", "sdo_timeout_ms",
                          "sdo_attempts", "enable_timeout_s", "feedback_timeout_cycles"})) {
    r.string(t, "can", "bus", c.bus, {});
    r.string(t, "can", "virtual_bus", c.virtual_bus, {});
    r.number(t, "can", "cycle_hz", c.can_cycle_hz, 10.0, 1000.0);
    if (r.number(t, "can", "master_node_id", v, 1.0, 127.0)) c.master.master_node_id = static_cast<int>(v);
    if (r.number(t, "can", "master_heartbeat_ms", v, 5.0, 1000.0)) c.master.master_heartbeat_s = units::ms_to_s(v);
    if (r.number(t, "can", "drive_heartbeat_ms", v, 5.0, 1000.0)) c.master.drive_heartbeat_s = units::ms_to_s(v);
    r.number(t, "can", "heartbeat_loss_factor", c.master.heartbeat_loss_factor, 1.5, 10.0);
    if (r.number(t, "can", "consumer_timeout_ms", v, 10.0, 5000.0)) c.master.consumer_timeout_s = units::ms_to_s(v);
    r.number(t, "can", "boot_timeout_s", c.master.boot_timeout_s, 0.01, 60.0);
    if (r.number(t, "can", "boot_attempts", v, 1.0, 10.0)) c.master.boot_attempts = static_cast<int>(v);
    if (r.number(t, "can", "sdo_timeout_ms", v, 1.0, 5000.0)) c.master.sdo_timeout_s = units::ms_to_s(v);
    if (r.number(t, "can", "sdo_attempts", v, 1.0, 10.0)) c.master.sdo_attempts = static_cast<int>(v);
    r.number(t, "can", "enable_timeout_s", c.master.enable_timeout_s, 0.01, 60.0);
    if (r.number(t, "can", "feedback_timeout_cycles", v, 1.0, 100.0)) c.master.feedback_timeout_cycles = static_cast<int>(v);
  }
  c.master.sync_period_s = 1.0 / c.can_cycle_hz;
  if (c.time_scale != 1.0 && c.bus.rfind("socketcan:", 0) == 0)
    r.fail(root.get("time_scale"),
           "time_scale must be 1 on a real CAN bus (can.bus = \"" + c.bus + "\"); it speeds up the virtual bench only");

  canopen::DriveConfig d;
  std::array<int, kSegments> ids{{1, 2, 3, 4}};
  double polarity[kSegments] = {1.0, 1.0, 1.0, 1.0};
  if (const toml::table* t = r.table("drives", {"node_ids",
                                                "mode",
                                                "encoder_counts_per_turn",
                                                "encoder_location",
                                                "gear_ratio",
                                                "lead_mm",
                                                "polarity",
                                                "min_position_mm",
                                                "max_position_mm",
                                                "max_speed_mm_s",
                                                "acceleration_mm_s2",
                                                "quick_stop_deceleration_mm_s2",
                                                "following_window_mm",
                                                "vendor_id",
                                                "product_code",
                                                "homing",
                                                "homing_speed_mm_s",
                                                "homing_zero_speed_mm_s",
                                                "homing_acceleration_mm_s2",
                                                "homing_timeout_s",
                                                "jog_speed_mm_s"})) {
    double n[kSegments];
    if (r.numbers(t, "drives", "node_ids", n, kSegments, 1.0, 127.0))
      for (int i = 0; i < kSegments; ++i) ids[static_cast<std::size_t>(i)] = static_cast<int>(n[i]);
    std::string mode;
    if (r.string(t, "drives", "mode", mode, {"csp", "ppm"}))
      d.mode = mode == "csp" ? canopen::Mode::kCyclicSynchronousPosition : canopen::Mode::kProfilePosition;
    r.number(t, "drives", "encoder_counts_per_turn", d.units.counts_per_turn, 1.0, 1e6);
    std::string where;
    if (r.string(t, "drives", "encoder_location", where, {"motor", "lead_screw"}))
      d.units.encoder = where == "motor" ? canopen::EncoderLocation::kMotor : canopen::EncoderLocation::kLeadScrew;
    if (r.numbers(t, "drives", "polarity", polarity, kSegments, -1.0, 1.0))
      for (double p : polarity)
        if (p != 1.0 && p != -1.0) r.fail(t->get("polarity"), "drives.polarity: each entry must be 1 or -1 (one per drive)");
    r.number(t, "drives", "gear_ratio", d.units.gear_ratio, 1.0, 1000.0);
    if (r.number(t, "drives", "lead_mm", v, 0.01, 50.0)) d.units.lead_m = mm_to_m(v);
    if (r.number(t, "drives", "min_position_mm", v, -1000.0, 1000.0)) d.min_position_m = mm_to_m(v);
    if (r.number(t, "drives", "max_position_mm", v, -1000.0, 1000.0)) d.max_position_m = mm_to_m(v);
    if (r.number(t, "drives", "max_speed_mm_s", v, 0.0, 50.0, true)) d.max_speed_mps = mm_to_m(v);
    if (r.number(t, "drives", "acceleration_mm_s2", v, 0.0, 10000.0, true)) d.acceleration_mps2 = mm_to_m(v);
    if (r.number(t, "drives", "quick_stop_deceleration_mm_s2", v, 0.0, 10000.0, true)) d.quick_stop_deceleration_mps2 = mm_to_m(v);
    if (r.number(t, "drives", "following_window_mm", v, 0.0, 10.0, true)) d.following_window_m = mm_to_m(v);
    if (r.number(t, "drives", "vendor_id", v, 0.0, 4294967295.0)) d.vendor_id = static_cast<std::uint32_t>(v);
    if (r.number(t, "drives", "product_code", v, 0.0, 4294967295.0)) d.product_code = static_cast<std::uint32_t>(v);
    std::string homing;
    if (r.string(t, "drives", "homing", homing, {"current_position", "negative_limit_switch", "positive_limit_switch", "none"}))
      d.homing_method = homing == "current_position"        ? canopen::homing::kCurrentPosition
                        : homing == "negative_limit_switch" ? canopen::homing::kNegativeLimitSwitch
                        : homing == "positive_limit_switch" ? canopen::homing::kPositiveLimitSwitch
                                                            : canopen::homing::kNone;
    if (r.number(t, "drives", "homing_speed_mm_s", v, 0.0, 50.0, true)) d.homing_speed_mps = mm_to_m(v);
    if (r.number(t, "drives", "homing_zero_speed_mm_s", v, 0.0, 50.0, true)) d.homing_zero_speed_mps = mm_to_m(v);
    if (r.number(t, "drives", "homing_acceleration_mm_s2", v, 0.0, 10000.0, true)) d.homing_acceleration_mps2 = mm_to_m(v);
    r.number(t, "drives", "homing_timeout_s", d.homing_timeout_s, 0.1, 600.0);
    if (r.number(t, "drives", "jog_speed_mm_s", v, 0.0, 50.0, true)) c.jog_speed_mps = mm_to_m(v);
  }
  for (int i = 0; i < kSegments; ++i) {
    c.drives[static_cast<std::size_t>(i)] = d;
    c.drives[static_cast<std::size_t>(i)].node_id = ids[static_cast<std::size_t>(i)];
    c.drives[static_cast<std::size_t>(i)].units.polarity = polarity[i] < 0 ? -1 : 1;
  }
  const double o_max = c.mission.controller.needle.o_max_m;
  if (d.min_position_m > -o_max)
    r.fail(root.get("drives"), "drives.min_position_mm = " + Reader::fmt(units::m_to_mm(d.min_position_m)) + " must be at most -o_max = " +
                                   Reader::fmt(-units::m_to_mm(o_max)) + " mm: at the entry Algorithm 2 retracts a segment by up to o_max");
  if (c.jog_speed_mps > d.max_speed_mps)
    r.fail(root.get("drives"), "drives.jog_speed_mm_s = " + Reader::fmt(units::m_to_mm(c.jog_speed_mps)) +
                                   " must be at most drives.max_speed_mm_s = " + Reader::fmt(units::m_to_mm(d.max_speed_mps)));
  const ProgrammingConfig& pg = c.mission.controller.programming;
  if (std::max(pg.nu_s_mps, pg.nu_all_mps) > d.max_speed_mps)
    r.fail(root.get("drives"), "drives.max_speed_mm_s = " + Reader::fmt(units::m_to_mm(d.max_speed_mps)) +
                                   " is below the scenario's programming speeds (nu_s, nu_all up to " +
                                   Reader::fmt(units::m_to_mm(std::max(pg.nu_s_mps, pg.nu_all_mps))) + " mm/s)");

  if (const toml::table* t = r.table(
          "interrogator", {"protocol", "host", "bind_host", "port", "source_host", "source_port", "min_nm", "max_nm", "freshness_ms",
                           "silence_fault_s", "tare_samples", "rate_hz", "average", "timeout_ms", "reconnect_ms", "priority"})) {
    std::string proto = "pbn";
    if (r.string(t, "interrogator", "protocol", proto, {"pbn", "hyperion", "illumisense"}))
      (void)interrogator::parse_protocol(proto, c.interrogator_protocol);
    c.stream.protocol = c.interrogator_protocol;
    r.string(t, "interrogator", "host", c.stream.host, {});
    r.string(t, "interrogator", "bind_host", c.interrogator.bind_host, {});
    if (r.number(t, "interrogator", "port", v, 0.0, 65535.0)) c.interrogator.port = c.stream.port = static_cast<int>(v);
    r.number(t, "interrogator", "rate_hz", c.stream.rate_hz, 0.0, 100000.0);
    r.boolean(t, "interrogator", "average", c.stream.average);
    if (r.number(t, "interrogator", "timeout_ms", v, 1.0, 60000.0)) c.stream.timeout_s = units::ms_to_s(v);
    if (r.number(t, "interrogator", "reconnect_ms", v, 0.0, 60000.0)) c.stream.reconnect_s = units::ms_to_s(v);
    if (r.number(t, "interrogator", "priority", v, 0.0, 98.0)) c.stream.priority = static_cast<int>(v), stream_priority_set = true;
    r.string(t, "interrogator", "source_host", c.interrogator.source_host, {});
    if (r.number(t, "interrogator", "source_port", v, 0.0, 65535.0)) c.interrogator.source_port = static_cast<int>(v);
    r.number(t, "interrogator", "min_nm", c.interrogator.limits.min_nm, 1000.0, 2000.0);
    r.number(t, "interrogator", "max_nm", c.interrogator.limits.max_nm, 1000.0, 2000.0);
    if (r.number(t, "interrogator", "freshness_ms", v, 1.0, 10000.0)) c.watchdog.freshness_s = units::ms_to_s(v);
    r.number(t, "interrogator", "silence_fault_s", c.watchdog.silence_fault_s, 0.01, 600.0);
    if (r.number(t, "interrogator", "tare_samples", v, 1.0, 10000.0)) c.watchdog.tare_samples = static_cast<int>(v);
  }
  if (c.interrogator.limits.min_nm >= c.interrogator.limits.max_nm)
    r.fail(root.get("interrogator"), "interrogator.min_nm must be below interrogator.max_nm");
  if (c.watchdog.silence_fault_s <= c.watchdog.freshness_s)
    r.fail(root.get("interrogator"), "interrogator.silence_fault_s must exceed interrogator.freshness_ms");
  c.interrogator.limits.channels = c.mission.sensor.cores;
  c.stream.limits = c.interrogator.limits;
  c.stream.time_scale = c.time_scale;
  // The stream thread's default: 10 below the loop's SCHED_FIFO priority (SCHED_OTHER with it).
  if (!stream_priority_set) c.stream.priority = c.executive.priority > 10 ? c.executive.priority - 10 : c.executive.priority > 1 ? 1 : 0;
  if (c.stream.priority > 0 && c.stream.priority >= c.executive.priority)
    r.fail(root.get("interrogator"), "interrogator.priority = " + std::to_string(c.stream.priority) +
                                         " must be below executive.priority = " + std::to_string(c.executive.priority) +
                                         " (0: SCHED_OTHER): the stream thread must never preempt the control cycle");
  if (c.stream.port == 0) c.stream.port = interrogator::default_port(c.stream.protocol);
  if (c.interrogator_protocol != interrogator::Protocol::kPbn) {
    if (c.stream.timeout_s >= c.watchdog.silence_fault_s)
      r.fail(root.get("interrogator"),
             "interrogator.timeout_ms = " + Reader::fmt(units::s_to_ms(c.stream.timeout_s)) +
                 " must be below interrogator.silence_fault_s: a stalled connection is made again before the run faults");
    try {
      c.stream.validate();
    } catch (const std::invalid_argument& e) {
      r.fail(root.get("interrogator"), e.what());
    }
  }
  c.watchdog.sample_hz = c.mission.run.sample_hz;

  if (const toml::table* t = r.table("lcm", {"url", "shape_hz", "drives_hz", "stats_hz", "accept_commands"})) {
    r.string(t, "lcm", "url", c.lcm.url, {});
    std::vector<std::string> accepted;
    if (r.strings(t, "lcm", "accept_commands", accepted,
                  {"start", "pause", "resume", "abort", "reset", "jog", "stop", "retract", "retare"})) {
      c.lcm.accept_commands = 0;
      for (const std::string& a : accepted) c.lcm.accept_commands |= command_bit(parse_command(a.c_str()));
    }
    r.number(t, "lcm", "shape_hz", c.lcm.shape_hz, 0.0, 1000.0);
    r.number(t, "lcm", "drives_hz", c.lcm.drives_hz, 0.0, 1000.0);
    r.number(t, "lcm", "stats_hz", c.lcm.stats_hz, 0.0, 100.0);
  }
  if (const toml::table* t = r.table("operator", {"after_fault", "after_done"})) {
    std::string after;
    if (r.string(t, "operator", "after_fault", after, {"exit", "wait"})) c.session.wait_after_fault = after == "wait";
    if (r.string(t, "operator", "after_done", after, {"exit", "wait"})) c.session.wait_after_done = after == "wait";
  }
  if (const toml::table* t = r.table("safety", {"speed_margin", "offset_tolerance_mm", "position_tolerance_mm", "settle_timeout_s",
                                                "safe_state_timeout_s", "max_tracking_error_mm"})) {
    if (r.number(t, "safety", "max_tracking_error_mm", v, 0.0, 100.0, true)) c.safety.max_tracking_error_m = mm_to_m(v);
    r.number(t, "safety", "speed_margin", c.safety.speed_margin, 1.0, 2.0);
    if (r.number(t, "safety", "offset_tolerance_mm", v, 0.0, 1.0)) c.safety.offset_tolerance_m = mm_to_m(v);
    if (r.number(t, "safety", "position_tolerance_mm", v, 0.0, 1.0, true)) c.safety.position_tolerance_m = mm_to_m(v);
    r.number(t, "safety", "settle_timeout_s", c.safety.settle_timeout_s, 0.01, 60.0);
    r.number(t, "safety", "safe_state_timeout_s", c.safety.safe_state_timeout_s, 0.01, 60.0);
  }
  c.virtual_bench.interrogator_protocol = c.interrogator_protocol;  // by default the instrument speaks what the controller reads
  if (const toml::table* t =
          r.table("virtual_bench", {"interrogator_target", "interrogator_source", "interrogator_protocol", "interrogator_hz",
                                    "lag_time_constant_ms", "boot_time_ms", "supports_csp", "rate_hz", "target_hz"})) {
    std::string proto;
    if (r.string(t, "virtual_bench", "interrogator_protocol", proto, {"pbn", "hyperion", "illumisense"}))
      (void)interrogator::parse_protocol(proto, c.virtual_bench.interrogator_protocol);
    r.number(t, "virtual_bench", "interrogator_hz", c.virtual_bench.interrogator_hz, 0.0, 10000.0);
    r.string(t, "virtual_bench", "interrogator_target", c.virtual_bench.interrogator_target, {});
    r.string(t, "virtual_bench", "interrogator_source", c.virtual_bench.interrogator_source, {});
    if (r.number(t, "virtual_bench", "lag_time_constant_ms", v, 0.0, 1000.0, true)) c.virtual_bench.lag_time_constant_s = units::ms_to_s(v);
    if (r.number(t, "virtual_bench", "boot_time_ms", v, 0.0, 60000.0)) c.virtual_bench.boot_time_s = units::ms_to_s(v);
    r.boolean(t, "virtual_bench", "supports_csp", c.virtual_bench.supports_csp);
    r.number(t, "virtual_bench", "rate_hz", c.virtual_bench.rate_hz, 100.0, 20000.0);
    r.number(t, "virtual_bench", "target_hz", c.virtual_bench.target_hz, 0.1, 1000.0);
  }
  // Target mode's readings (PBN_TARGET): their freshness and range (docs/bench.md, "Target mode").
  c.target.origin_m = c.mission.start_pose().block<3, 1>(0, 3);
  if (const toml::table* t = r.table("target", {"freshness_ms", "silence_fault_s", "max_distance_mm"})) {
    if (r.number(t, "target", "freshness_ms", v, 1.0, 60000.0)) c.target.freshness_s = units::ms_to_s(v);
    r.number(t, "target", "silence_fault_s", c.target.silence_fault_s, 0.01, 600.0);
    if (r.number(t, "target", "max_distance_mm", v, 1.0, 2000.0)) c.target.max_distance_m = mm_to_m(v);
  }
  if (c.mission.target.enabled && c.lcm.url.empty())
    r.fail(root.get("lcm"),
           "the scenario's [target] puts the bench in target mode, which reads the target on PBN_TARGET: lcm.url must be set");
  if (c.target.silence_fault_s <= c.target.freshness_s)
    r.fail(root.get("target"), "target.silence_fault_s must exceed target.freshness_ms");
  if (c.mission.target.enabled && (c.mission.target.start_m - c.target.origin_m).norm() > c.target.max_distance_m)
    r.fail(root.get("target"),
           "the scenario's target starts " + Reader::fmt(units::m_to_mm((c.mission.target.start_m - c.target.origin_m).norm())) +
               " mm from the needle's start, beyond target.max_distance_mm = " + Reader::fmt(units::m_to_mm(c.target.max_distance_m)));
  if (c.executive.rate_hz < c.can_cycle_hz) r.fail(root.get("can"), "can.cycle_hz must not exceed executive.rate_hz");
  if (c.executive.rate_hz * c.time_scale > 20000.0)
    r.fail(root.get("time_scale"), "executive.rate_hz x time_scale = " + Reader::fmt(c.executive.rate_hz * c.time_scale) +
                                       " wake-ups per second is out of range: allowed up to 20000");
  // Every drive's own checks (node ids, limits, heartbeat times), located at their table.
  try {
    canopen::DriveLink probe;
    for (const auto& dc : c.drives) probe.configure(dc, c.master);
    for (int i = 0; i < kSegments; ++i)
      for (int j = 0; j < i; ++j)
        if (ids[static_cast<std::size_t>(i)] == ids[static_cast<std::size_t>(j)])
          throw std::invalid_argument("drives.node_ids: node " + std::to_string(ids[static_cast<std::size_t>(i)]) +
                                      " is used by two segments");
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    r.fail(root.get(msg.rfind("can.", 0) == 0 ? "can" : "drives"), msg);
  }
  return c;
}

CommandGuardConfig BenchConfig::command_guard() const {
  CommandGuardConfig g;
  const ControllerConfig& c = mission.controller;
  g.o_max_m = c.needle.o_max_m;
  g.offset_tolerance_m = safety.offset_tolerance_m;
  g.max_speed_mps = std::max(c.programming.nu_s_mps, c.programming.nu_all_mps) * safety.speed_margin;
  for (std::size_t k = 0; k < kSegments; ++k) {
    g.min_position_m[k] = drives[k].min_position_m;
    g.max_position_m[k] = drives[k].max_position_m;
  }
  return g;
}

std::string bench_feedback_note(const BenchConfig& cfg) {
  if (cfg.requested_feedback == cfg.mission.run.curvature_feedback) return "";
  return cfg.scenario_file + ": sensor.curvature_feedback = \"" + to_string(cfg.requested_feedback) +
         "\" is the simulator's oracle (no bench can read it); the bench uses \"" + to_string(cfg.mission.run.curvature_feedback) + "\"";
}

BenchConfig load_bench_config(const std::string& file) {
  const config::ConfigFile f = config::read_config_file(file, "bench configuration");
  return parse_bench_config(f.text, file, f.dir);
}

}  // namespace pbn

namespace pbn {

std::string describe_bench_config(const BenchConfig& c) {
  std::ostringstream o;
  o.precision(6);
  o << c.file << ": valid\n";
  o << "  can: " << c.bus << ", cycle " << c.can_cycle_hz << " Hz, master node " << c.master.master_node_id << ", heartbeat "
    << units::s_to_ms(c.master.master_heartbeat_s) << " ms (drives stop after " << units::s_to_ms(c.master.consumer_timeout_s)
    << " ms without it)\n";
  for (const canopen::DriveConfig& d : c.drives) {
    canopen::DriveLink probe;
    probe.configure(d, c.master);  // throws, naming the key
    const canopen::ActuatorUnits& u = d.units;
    const double per_mm = u.increments_per_m() * 1e-3;
    o << "  node " << d.node_id << ": " << (d.mode == canopen::Mode::kCyclicSynchronousPosition ? "csp" : "ppm") << ", encoder on the "
      << (u.encoder == canopen::EncoderLocation::kMotor ? "motor" : "lead screw") << ", " << per_mm << " increments/mm (" << 1e3 / per_mm
      << " um per increment), polarity " << (u.polarity > 0 ? "+1" : "-1") << "; limits " << units::m_to_mm(d.min_position_m) << " .. "
      << units::m_to_mm(d.max_position_m) << " mm = " << u.to_increments(d.min_position_m) << " .. " << u.to_increments(d.max_position_m)
      << " increments; " << units::m_to_mm(d.max_speed_mps) << " mm/s = " << u.to_rpm(d.max_speed_mps) << " motor rpm; following window "
      << units::m_to_mm(d.following_window_m) << " mm = " << std::lround(d.following_window_m * u.increments_per_m())
      << " increments; homing "
      << (d.homing_method == canopen::homing::kNone
              ? std::string("none: positions and limits from the drive's own zero")
              : "method " + std::to_string(d.homing_method) + " (0x6098), the counter 0 at home (0x607C = 0), limits from home")
      << "\n";
  }
  if (c.interrogator_protocol == interrogator::Protocol::kPbn)
    o << "  interrogator: pbn datagrams on udp " << c.interrogator.bind_host << ":" << c.interrogator.port << " from "
      << c.interrogator.source_host << (c.interrogator.source_port > 0 ? ":" + std::to_string(c.interrogator.source_port) : std::string());
  else
    o << "  interrogator: " << interrogator::to_string(c.interrogator_protocol) << " over tcp to " << c.stream.host << ":" << c.stream.port
      << ", "
      << (c.stream.rate_hz > 0.0 ? Reader::fmt(c.stream.rate_hz) + " Hz (" + (c.stream.average ? "mean" : "newest") + ")"
                                 : std::string("every record"))
      << ", reconnect after " << units::s_to_ms(c.stream.timeout_s) << " ms of silence";
  o << ", " << c.interrogator.limits.min_nm << " .. " << c.interrogator.limits.max_nm << " nm, hold after "
    << units::s_to_ms(c.watchdog.freshness_s) << " ms, fault after " << c.watchdog.silence_fault_s << " s\n";
  o << "  lcm: " << (c.lcm.url.empty() ? std::string("off") : c.lcm.url) << "; executive " << c.executive.rate_hz << " Hz; scenario "
    << c.scenario_file << "\n";
  o << "  safety: the tip at most " << units::m_to_mm(c.safety.max_tracking_error_m) << " mm from the path; operator: after a fault "
    << (c.session.wait_after_fault ? "wait for reset" : "exit") << ", after done "
    << (c.session.wait_after_done ? "wait for retract" : "exit") << "\n";
  return o.str();
}

}  // namespace pbn
