// pbn-controller: the bench controller. Loads a bench configuration, opens the CAN bus and the
// interrogator port, and runs the insertion on a fixed-rate real-time thread; telemetry goes to
// LCM (and an LCM log). Operator commands, a line each: "start", "pause", "resume", "abort",
// "reset" (and with --drives-only "jog SEGMENT MM", "stop") on stdin or on the PBN_COMMAND LCM
// channel; SIGINT/SIGTERM abort (quick stop). Exit codes: docs/bench.md.
//   pbn-controller --config config/virtual-bench.toml [--auto-start] [--log FILE] [--out DIR]
//                  [--stop-depth-mm D] [--lcm-url URL] [--quiet]
//   pbn-controller --replay LOG --config FILE       re-run a logged insertion's decisions
//   pbn-controller --drives-only --config FILE      the drives alone: homing, jogs (commissioning)

#include <poll.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <iostream>
#include <string>
#include <thread>

#include "pbn/bench/bench_controller.hpp"
#include "pbn/bench/drives_only.hpp"
#include "pbn/bench/replay.hpp"
#include "pbn/bench/run_record.hpp"
#include "pbn/bench/sense_monitor.hpp"
#include "pbn/can/can_bus.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/units.hpp"

namespace {

std::atomic<int> g_signal{0};
void on_signal(int s) { g_signal.store(s); }

int usage() {
  std::fprintf(stderr,
               "usage: pbn-controller --config FILE [--auto-start] [--log FILE.lcmlog] [--out DIR] [--stop-depth-mm D]\n"
               "                      [--lcm-url URL] [--quiet]\n"
               "       pbn-controller --replay FILE.lcmlog --config FILE\n"
               "       pbn-controller --check --config FILE    validate; print the drives' units and limits (no bus)\n"
               "       pbn-controller --sense-only --config FILE [--depth-mm D] [--max-s S] [--log FILE.lcmlog] [--out DIR]\n"
               "                      the interrogator alone (no CAN, nothing moves): tare, then the shape to LCM and DIR\n"
               "       pbn-controller --drives-only --config FILE [--max-s S] [--log FILE.lcmlog] [--out DIR]\n"
               "                      the drives alone (no interrogator): homing, then 'jog SEGMENT MM' and 'stop' on stdin\n");
  return pbn::exit_code::kConfig;
}

// The operator's console: stdin without blocking, a command per line (parse_operator_line);
// a malformed line is reported and changes nothing. At the end of stdin only signals remain.
struct Console {
  bool open = true;
  std::string pending;
  template <typename Take>
  void poll(const Take& take) {
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (!open || ::poll(&p, 1, 0) <= 0) return;
    char buf[256];
    const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) {
      open = false;
      return;
    }
    pending.append(buf, static_cast<std::size_t>(n));
    for (std::size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
      const std::string line = pending.substr(0, nl);
      pending.erase(0, nl + 1);
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::string why;
      const pbn::OperatorCommand c = pbn::parse_operator_line(line, &why);
      if (c.command == pbn::BenchCommand::kNone)
        std::fprintf(stderr, "pbn-controller: %s\n", why.c_str());
      else
        take(c);
    }
  }
};

// A command from PBN_COMMAND: what LCM may command is decided (and a refusal logged) in the
// cycle; a malformed text is reported with printable characters only (it came from the network).
template <typename Take>
void take_lcm_command(pbn::TelemetryPublisher& pub, const Take& take) {
  const std::string text = pub.take_command();
  if (text.empty()) return;
  std::string why;
  const pbn::OperatorCommand c = pbn::parse_operator_line(text, &why);
  if (c.command != pbn::BenchCommand::kNone) return take(c);
  std::string shown = why.substr(0, 120);
  for (char& ch : shown)
    if (!std::isprint(static_cast<unsigned char>(ch))) ch = '?';
  std::fprintf(stderr, "pbn-controller: PBN_COMMAND ignored: %s\n", shown.c_str());
}

double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string metrics_json(const pbn::BenchMetrics& m, const pbn::BenchController& c, const pbn::interrogator::ReceiverCounters& rc,
                         const pbn::rt::ExecutiveStats& loop, double epoch, double scale, const pbn::BenchConfig& cfg) {
  using pbn::units::m_to_mm;
  const pbn::ErrorSummary d = m.errors.depth_weighted(), tw = m.errors.time_weighted();
  const bool fault = c.state() == pbn::BenchState::kFault;
  pbn::JsonWriter w;
  w.begin_object().string("state", pbn::to_string(c.state())).integer("exit_code", c.exit_code());
  w.string("curvature_feedback", pbn::to_string(cfg.mission.run.curvature_feedback));
  if (cfg.mission.run.curvature_feedback == pbn::CurvatureFeedback::kReconstructed)
    w.string("reconstructed_prediction", pbn::to_string(cfg.mission.run.reconstructed_prediction));
  // Target mode has no path: the errors along it are null, target_mm is the tip's distance to the target.
  const double path_only = c.target_mode() ? std::numeric_limits<double>::quiet_NaN() : 1.0;
  w.string("mode", c.target_mode() ? "target" : "path");
  w.fixed("mean_mm", path_only * m_to_mm(d.mean_m), 6).fixed("std_mm", path_only * m_to_mm(d.std_m), 6);
  w.fixed("max_mm", path_only * m_to_mm(d.max_m), 6).fixed("time_mean_mm", path_only * m_to_mm(tw.mean_m), 6);
  w.fixed("time_std_mm", path_only * m_to_mm(tw.std_m), 6).fixed("time_max_mm", path_only * m_to_mm(tw.max_m), 6);
  w.fixed("target_mm", m_to_mm(m.final_e_m), 6).fixed("goal_distance_mm", m_to_mm(m.goal_distance_m), 6);
  w.fixed("depth_mm", m_to_mm(m.depth_m), 4).fixed("duration_s", m.duration_s, 3).fixed("programming_s", m.programming_s, 3);
  w.fixed("advance_s", m.advance_s, 3).fixed("held_s", m.held_s, 3).integer("cycles", m.cycles).integer("llc_ticks", m.llc_ticks);
  w.integer("saturated_ticks", m.saturated_ticks).integer("holds", m.holds).integer("guard_rejections", m.guard_rejections);
  w.integer("recoveries", m.recoveries).integer("runs", m.runs).integer("retracts", m.retracts);
  w.fixed("sample_max_delay_ms", pbn::units::s_to_ms(m.sample_max_delay_s), 3).integer("straddled_samples", m.straddled_samples);
  if (c.target_mode())
    w.begin_object("targets")
        .integer("received", static_cast<long long>(m.targets.received))
        .integer("accepted", static_cast<long long>(m.targets.accepted))
        .integer("not_finite", static_cast<long long>(m.targets.not_finite))
        .integer("out_of_range", static_cast<long long>(m.targets.out_of_range))
        .integer("out_of_order", static_cast<long long>(m.targets.out_of_order))
        .integer("dropped", static_cast<long long>(m.targets.dropped))
        .end_object();
  w.boolean("stopped_by_rule", m.stopped_by_rule).fixed("fault_t_s", m.fault_t_s, 4).fixed("safe_t_s", m.safe_t_s, 4);
  w.string("fault", fault ? c.fault_message() : "").integer("samples", d.samples).integer("time_samples", tw.samples);
  // A stream's records count as datagrams; the last six are the streams' own (0 for the datagram).
  w.begin_object("datagrams")
      .string("protocol", pbn::interrogator::to_string(cfg.interrogator_protocol))
      .integer("received", static_cast<long long>(rc.datagrams))
      .integer("accepted", static_cast<long long>(rc.accepted))
      .integer("invalid", static_cast<long long>(rc.invalid))
      .integer("wrong_source", static_cast<long long>(rc.wrong_source))
      .integer("lost", static_cast<long long>(rc.lost))
      .integer("stale", static_cast<long long>(rc.stale))
      .integer("duplicates", static_cast<long long>(rc.duplicates))
      .integer("dropped_peaks", static_cast<long long>(rc.dropped_peaks))
      .integer("channel_faults", static_cast<long long>(rc.channel_faults))
      .integer("connects", static_cast<long long>(rc.connects))
      .integer("disconnects", static_cast<long long>(rc.disconnects))
      .integer("timeouts", static_cast<long long>(rc.timeouts))
      .integer("combined", static_cast<long long>(rc.combined))
      .end_object();
  w.begin_array("drives");  // each drive's identity (0x1018) as it reported it while configured (0: not read)
  for (int i = 0; i < pbn::kSegments; ++i) {
    const pbn::canopen::DriveStatus& s = c.network().link(i).status();
    char vendor[16], product[16];
    std::snprintf(vendor, sizeof vendor, "0x%08X", s.vendor_id);
    std::snprintf(product, sizeof product, "0x%08X", s.product_code);
    w.begin_object().integer("node", c.network().link(i).node()).string("vendor_id", vendor).string("product_code", product);
    w.string("phase", pbn::canopen::to_string(s.phase)).end_object();
  }
  w.end_array();
  w.integer("loop_overruns", static_cast<long long>(loop.overruns)).fixed("loop_max_late_ms", loop.latency.max_ns() * 1e-6, 3);
  w.fixed("epoch_unix_s", epoch, 6).fixed("time_scale", scale, 3).end_object();
  return w.str();
}

}  // namespace

// What both modes open, in this order: the interrogator, the telemetry publisher (its log
// starting with the run record, the CSVs in DIR), then, once configured, the signals and the
// executive at the configuration's rate (physical, so x time_scale on the wall clock).
void open_sensing_io(const pbn::BenchConfig& cfg, const char* program, const std::string& log, const std::string& out, bool quiet,
                     pbn::TelemetryRing& ring, std::unique_ptr<pbn::interrogator::SampleSource>& rx,
                     std::unique_ptr<pbn::TelemetryPublisher>& pub) {
  rx = pbn::interrogator::open_source(cfg.interrogator_protocol, cfg.interrogator, cfg.stream);
  pub = std::make_unique<pbn::TelemetryPublisher>(ring, cfg.lcm.url, log, !quiet);
  pub->record_run(pbn::make_run_record(cfg, program));  // the log's first message
  if (!out.empty()) pub->write_csv(out);
}
// Runs cycle(t) on the executive's thread in physical time t from 0 (time_scale x its clock):
// begin() at the first cycle, then every cycle until one returns false.
template <typename Begin, typename Cycle>
void start_in_physical_time(pbn::rt::Executive& exec, double scale, Begin begin, Cycle cycle) {
  exec.start([=, t0 = std::int64_t{0}, first = true](std::int64_t now_ns) mutable {
    if (first) first = false, t0 = now_ns, begin();
    return cycle(static_cast<double>(now_ns - t0) * 1e-9 * scale);
  });
}
pbn::rt::ExecutiveConfig scaled_executive(const pbn::BenchConfig& cfg) {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  pbn::rt::ExecutiveConfig ec = cfg.executive;
  ec.rate_hz = cfg.executive.rate_hz * cfg.time_scale;
  return ec;
}

// --sense-only: the interrogator and the sensing pipeline alone, for commissioning (no CAN bus
// is opened, no drive is touched). Ends on Ctrl-C, "stop" on stdin, or after max_s.
static int run_sense_only(const pbn::BenchConfig& cfg, double depth_mm, double max_s, const std::string& log, const std::string& out,
                          bool quiet) {
  std::unique_ptr<pbn::interrogator::SampleSource> rx;
  pbn::TelemetryRing ring(4096);
  std::unique_ptr<pbn::TelemetryPublisher> pub;
  pbn::SenseMonitor mon;
  try {
    open_sensing_io(cfg, "pbn-controller --sense-only", log, out, quiet, ring, rx, pub);
    mon.configure(cfg, *rx, ring, pbn::units::mm_to_m(depth_mm));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  pbn::rt::Executive exec(scaled_executive(cfg));
  pub->start();
  start_in_physical_time(
      exec, cfg.time_scale, [&] { mon.begin(0.0); },
      [&](double t) {
        if (t > max_s) mon.stop();
        return mon.cycle(t);
      });
  if (!quiet)
    std::fprintf(stderr, "pbn-controller: sensing only (no CAN, nothing moves), interrogator: %s, the needle held at %.1f mm, LCM %s\n",
                 rx->describe().c_str(), depth_mm, cfg.lcm.url.empty() ? "off" : cfg.lcm.url.c_str());
  Console console;  // at the end of stdin, only a signal or --max-s stops
  while (exec.running()) {
    mon.service();
    if (g_signal.load()) mon.stop();
    console.poll([&](const pbn::OperatorCommand& c) {
      if (c.command == pbn::BenchCommand::kStop || c.command == pbn::BenchCommand::kAbort) mon.stop();
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  exec.join();
  pub->stop();
  const pbn::SenseMonitorCounts& n = mon.counts();
  const pbn::interrogator::ReceiverCounters& rc = rx->counters();
  pbn::JsonWriter w;
  w.begin_object().string("mode", "sense-only").boolean("tared", n.tared).integer("samples", n.samples).integer("shapes", n.estimates);
  w.integer("silences", n.silences).fixed("depth_mm", depth_mm, 3);
  const Eigen::Vector3d tip = mon.pipeline().estimate().tip_pose.block<3, 1>(0, 3);
  w.fixed("tip_x_mm", pbn::units::m_to_mm(tip.x()), 4).fixed("tip_y_mm", pbn::units::m_to_mm(tip.y()), 4);
  w.fixed("tip_z_mm", pbn::units::m_to_mm(tip.z()), 4);
  w.begin_object("datagrams").string("protocol", pbn::interrogator::to_string(cfg.interrogator_protocol));
  w.integer("received", static_cast<long long>(rc.datagrams)).integer("accepted", static_cast<long long>(rc.accepted));
  w.integer("invalid", static_cast<long long>(rc.invalid)).integer("dropped_peaks", static_cast<long long>(rc.dropped_peaks));
  w.end_object().end_object();
  if (!out.empty()) std::ofstream(out + "/sense_metrics.json") << w.str();
  if (!quiet) std::printf("%s", w.str().c_str());
  return n.tared ? 0 : pbn::exit_code::kError;
}

// --drives-only: the CAN bus and the four drives alone, for commissioning (no interrogator, no
// insertion): boot, configure, homing, then jogs from the console (or PBN_COMMAND where
// lcm.accept_commands allows) until "stop", a signal or max_s.
static int run_drives_only(const pbn::BenchConfig& cfg, double max_s, const std::string& log, const std::string& out, bool quiet) {
  std::unique_ptr<pbn::can::Bus> bus;
  pbn::TelemetryRing ring(4096);
  std::unique_ptr<pbn::TelemetryPublisher> pub;
  pbn::DrivesOnly drives;
  try {
    bus = pbn::can::open_bus(cfg.bus);
    pub = std::make_unique<pbn::TelemetryPublisher>(ring, cfg.lcm.url, log, !quiet);
    pub->record_run(pbn::make_run_record(cfg, "pbn-controller --drives-only"));
    drives.configure(cfg, *bus, ring);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  pbn::rt::Executive exec(scaled_executive(cfg));
  pub->start();
  bool stop_sent = false;
  start_in_physical_time(
      exec, cfg.time_scale, [&] { drives.begin(0.0); },
      [&](double t) {
        if (t > max_s && !stop_sent) stop_sent = true, drives.command(pbn::OperatorCommand{pbn::BenchCommand::kStop});
        return drives.cycle(t);
      });
  if (!quiet)
    std::fprintf(stderr, "pbn-controller: drives only (no interrogator, no insertion), bus %s, jog %.2f mm/s, LCM %s\n",
                 bus->describe().c_str(), pbn::units::m_to_mm(cfg.jog_speed_mps), cfg.lcm.url.empty() ? "off" : cfg.lcm.url.c_str());
  Console console;
  while (exec.running()) {
    if (g_signal.load()) drives.command(pbn::OperatorCommand{pbn::BenchCommand::kAbort});
    take_lcm_command(*pub, [&](const pbn::OperatorCommand& c) { drives.command(c, pbn::CommandSource::kLcm); });
    console.poll([&](const pbn::OperatorCommand& c) { drives.command(c); });
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  exec.join();
  pub->stop();
  const int code = drives.exit_code();
  pbn::JsonWriter w;
  w.begin_object().string("mode", "drives-only").string("state", pbn::to_string(drives.state())).integer("exit_code", code);
  w.integer("jogs", drives.counts().jogs).integer("jogs_refused", drives.counts().refused);
  w.string("fault", drives.state() == pbn::BenchState::kFault ? drives.fault_message() : "");
  const pbn::Offsets l = drives.lengths_m();
  w.begin_array("drives");
  for (int i = 0; i < pbn::kSegments; ++i) {
    const pbn::canopen::DriveStatus& st = drives.network().link(i).status();
    w.begin_object().integer("node", drives.network().link(i).node()).string("phase", pbn::canopen::to_string(st.phase));
    w.fixed("from_home_mm", pbn::units::m_to_mm(l(i)), 4).end_object();
  }
  w.end_array().end_object();
  if (!out.empty()) std::ofstream(out + "/drives_metrics.json") << w.str();
  if (!quiet) {
    std::fprintf(stderr, "pbn-controller: %s (exit %d)%s%s\n", pbn::to_string(drives.state()), code,
                 drives.state() == pbn::BenchState::kFault ? ": " : "", drives.fault_message().c_str());
    std::printf("%s", w.str().c_str());
  }
  return code;
}

static int run(int argc, char** argv) {
  std::string config, log, out, lcm_url, replay;
  bool auto_start = false, quiet = false, url_given = false, check = false, sense_only = false, drives_only = false;
  double stop_depth_mm = -1.0, depth_mm = -1.0, max_s = 1e9;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "pbn-controller: %s needs a value\n", a.c_str());
        std::exit(pbn::exit_code::kConfig);
      }
      return argv[++i];
    };
    if (a == "--config")
      config = next();
    else if (a == "--log")
      log = next();
    else if (a == "--out")
      out = next();
    else if (a == "--replay")
      replay = next();
    else if (a == "--lcm-url")
      lcm_url = next(), url_given = true;
    else if (a == "--auto-start")
      auto_start = true;
    else if (a == "--check")
      check = true;
    else if (a == "--quiet")
      quiet = true;
    else if (a == "--sense-only")
      sense_only = true;
    else if (a == "--drives-only")
      drives_only = true;
    else if (a == "--stop-depth-mm" || a == "--depth-mm" || a == "--max-s") {
      try {
        (a == "--max-s" ? max_s : a == "--depth-mm" ? depth_mm : stop_depth_mm) = std::stod(next());
      } catch (const std::exception&) {
        std::fprintf(stderr, "pbn-controller: %s needs a number\n", a.c_str());
        return pbn::exit_code::kConfig;
      }
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else {
      std::fprintf(stderr, "pbn-controller: unknown argument %s\n", a.c_str());
      return usage();
    }
  }
  if (config.empty()) return usage();
  if (sense_only && drives_only) {
    std::fprintf(stderr, "pbn-controller: --sense-only and --drives-only exclude each other\n");
    return pbn::exit_code::kConfig;
  }

  pbn::BenchConfig cfg;
  try {
    cfg = pbn::load_bench_config(config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  if (check) {  // validates and describes; touches no bus, no socket
    try {
      std::printf("%s", pbn::describe_bench_config(cfg).c_str());
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pbn-controller: %s: %s\n", config.c_str(), e.what());
      return pbn::exit_code::kConfig;
    }
  }
  if (url_given) cfg.lcm.url = lcm_url;
  if (const std::string note = pbn::bench_feedback_note(cfg); !note.empty() && !quiet && replay.empty())
    std::fprintf(stderr, "pbn-controller: note: %s\n", note.c_str());

  if (sense_only)  // the needle held at --depth-mm, by default the whole sensorized length
    return run_sense_only(cfg, depth_mm >= 0.0 ? depth_mm : pbn::units::m_to_mm(cfg.mission.sensor.memory_length_m), max_s, log, out,
                          quiet);
  if (drives_only) return run_drives_only(cfg, max_s, log, out, quiet);
  if (!replay.empty()) {
    try {
      const pbn::ReplayReport r = pbn::replay_log(cfg, replay);
      std::printf("%s", r.summary.c_str());
      return r.reproduced ? 0 : 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pbn-controller: replay: %s\n", e.what());
      return pbn::exit_code::kConfig;
    }
  }

  std::unique_ptr<pbn::can::Bus> bus;
  std::unique_ptr<pbn::interrogator::SampleSource> rx;
  pbn::TelemetryRing ring(4096);
  std::unique_ptr<pbn::TelemetryPublisher> pub;
  pbn::BenchController bench;
  try {
    bus = pbn::can::open_bus(cfg.bus);
    open_sensing_io(cfg, "pbn-controller", log, out, quiet, ring, rx, pub);
    bench.configure(cfg, *bus, *rx, ring);
    if (bench.target_mode()) pub->feed_targets(bench.target_input());  // the target from PBN_TARGET
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  bench.set_auto_start(auto_start);
  if (stop_depth_mm > 0) bench.set_stop_depth(pbn::units::mm_to_m(stop_depth_mm));
  pbn::rt::Executive exec(scaled_executive(cfg));
  pub->start();
  const double scale = cfg.time_scale;
  double epoch = 0.0;
  start_in_physical_time(
      exec, scale,
      [&] {
        epoch = realtime_s();
        bench.set_loop_stats(&exec.stats(), &exec.setup());
        bench.begin(0.0);
      },
      [&](double t) { return bench.cycle(t); });
  if (!quiet) {
    std::fprintf(stderr, "pbn-controller: %s, bus %s, interrogator: %s, LCM %s, %.0f Hz (x%.1f time scale)\n", cfg.file.c_str(),
                 bus->describe().c_str(), rx->describe().c_str(), cfg.lcm.url.empty() ? "off" : cfg.lcm.url.c_str(), cfg.executive.rate_hz,
                 scale);
    for (const std::string& w : exec.setup().warnings) std::fprintf(stderr, "pbn-controller: warning: %s\n", w.c_str());
  }
  // The non-real-time side: commands, the tare's completion, signals.
  Console console;
  bool restart_tried = false;
  while (exec.running()) {
    bench.service();
    // Bus-off: the run is already ending in the safe state; restarting the interface (libsocketcan,
    // CAP_NET_ADMIN) lets the drives' feedback confirm it. The kernel's restart-ms does the same.
    if (bus->state() == pbn::can::BusState::kBusOff && !restart_tried) {
      restart_tried = true;
      std::string why;
      if (!bus->restart(why) && !quiet) std::fprintf(stderr, "pbn-controller: warning: %s\n", why.c_str());
    }
    if (g_signal.load()) bench.command(pbn::BenchCommand::kAbort);
    take_lcm_command(*pub, [&](const pbn::OperatorCommand& c) { bench.command(c, pbn::CommandSource::kLcm); });
    console.poll([&](const pbn::OperatorCommand& c) { bench.command(c); });
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  exec.join();
  pub->stop();
  const pbn::rt::ExecutiveStats& st = exec.stats();
  const int code = bench.exit_code();
  const std::string mj = metrics_json(bench.metrics(), bench, rx->counters(), st, epoch, scale, cfg);
  if (!out.empty()) {
    std::ofstream(out + "/controller_metrics.json") << mj;
  }
  if (!quiet) {
    std::fprintf(stderr, "pbn-controller: %s (exit %d)%s%s\n", pbn::to_string(bench.state()), code,
                 bench.state() == pbn::BenchState::kFault ? ": " : "",
                 bench.state() == pbn::BenchState::kFault ? bench.fault_message().c_str() : "");
    std::fprintf(
        stderr,
        "pbn-controller: loop %llu cycles, %llu overruns, wake-up latency median %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us; "
        "telemetry %llu published, %llu dropped\n",
        static_cast<unsigned long long>(st.cycles), static_cast<unsigned long long>(st.overruns),
        pbn::units::ns_to_us(st.latency.quantile(0.5)), pbn::units::ns_to_us(st.latency.quantile(0.99)),
        pbn::units::ns_to_us(st.latency.quantile(0.999)), pbn::units::ns_to_us(st.latency.max_ns()),
        static_cast<unsigned long long>(pub->published()), static_cast<unsigned long long>(ring.dropped()));
    std::printf("%s", mj.c_str());
  }
  return code;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // nothing that reaches here moved a drive: setup failed
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kError;
  }
}
