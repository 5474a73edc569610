// pbn-controller: the bench controller. Loads a bench configuration, opens the CAN bus and the
// interrogator port, and runs the insertion on a fixed-rate real-time thread; telemetry goes to
// LCM (and an LCM log). Operator commands: "start", "pause", "resume", "abort" on stdin or on
// the PBN_COMMAND LCM channel; SIGINT/SIGTERM abort (quick stop). Exit codes: docs/bench.md.
//   pbn-controller --config config/virtual-bench.toml [--auto-start] [--log FILE] [--out DIR]
//                  [--stop-depth-mm D] [--lcm-url URL] [--quiet]
//   pbn-controller --replay LOG --config FILE       re-run a logged insertion's decisions

#include <poll.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>

#include "pbn/bench/bench_controller.hpp"
#include "pbn/bench/replay.hpp"
#include "pbn/can/can_bus.hpp"
#include "pbn/units.hpp"

namespace {

std::atomic<int> g_signal{0};
void on_signal(int s) { g_signal.store(s); }

int usage() {
  std::fprintf(stderr,
               "usage: pbn-controller --config FILE [--auto-start] [--log FILE.lcmlog] [--out DIR] [--stop-depth-mm D]\n"
               "                      [--lcm-url URL] [--quiet]\n"
               "       pbn-controller --replay FILE.lcmlog --config FILE\n");
  return pbn::exit_code::kConfig;
}

double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string metrics_json(const pbn::BenchMetrics& m, const pbn::BenchController& c, const pbn::interrogator::ReceiverCounters& rc,
                         const pbn::rt::ExecutiveStats& loop, double epoch, double scale) {
  using pbn::units::m_to_mm;
  char buf[3072];
  const double n = m.e_samples > 0 ? static_cast<double>(m.e_samples) : 1.0;
  const double mean = m.sum_e / n, var = std::max(0.0, m.sum_e2 / n - mean * mean);
  std::snprintf(buf, sizeof buf,
                "{\n  \"state\": \"%s\",\n  \"exit_code\": %d,\n  \"mean_mm\": %.6f,\n  \"std_mm\": %.6f,\n  \"max_mm\": %.6f,\n"
                "  \"target_mm\": %.6f,\n  \"goal_distance_mm\": %.6f,\n  \"depth_mm\": %.4f,\n  \"duration_s\": %.3f,\n"
                "  \"programming_s\": %.3f,\n  \"advance_s\": %.3f,\n  \"held_s\": %.3f,\n  \"cycles\": %d,\n  \"llc_ticks\": %d,\n"
                "  \"saturated_ticks\": %d,\n  \"holds\": %d,\n  \"guard_rejections\": %d,\n  \"stopped_by_rule\": %s,\n"
                "  \"fault_t_s\": %.4f,\n  \"safe_t_s\": %.4f,\n  \"fault\": \"%s\",\n  \"samples\": %ld,\n"
                "  \"datagrams\": {\"received\": %llu, \"accepted\": %llu, \"invalid\": %llu, \"wrong_source\": %llu, \"lost\": %llu, "
                "\"stale\": %llu, \"duplicates\": %llu},\n  \"loop_overruns\": %llu,\n  \"loop_max_late_ms\": %.3f,\n"
                "  \"epoch_unix_s\": %.6f,\n  \"time_scale\": %.3f\n}\n",
                pbn::to_string(c.state()), c.exit_code(), m_to_mm(mean), m_to_mm(std::sqrt(var)), m_to_mm(m.max_e), m_to_mm(m.final_e_m),
                m_to_mm(m.goal_distance_m), m_to_mm(m.depth_m), m.duration_s, m.programming_s, m.advance_s, m.held_s, m.cycles, m.llc_ticks,
                m.saturated_ticks, m.holds, m.guard_rejections, m.stopped_by_rule ? "true" : "false", m.fault_t_s, m.safe_t_s,
                c.state() == pbn::BenchState::kFault ? c.fault_message() : "", m.e_samples, static_cast<unsigned long long>(rc.datagrams),
                static_cast<unsigned long long>(rc.accepted), static_cast<unsigned long long>(rc.invalid),
                static_cast<unsigned long long>(rc.wrong_source), static_cast<unsigned long long>(rc.lost),
                static_cast<unsigned long long>(rc.stale), static_cast<unsigned long long>(rc.duplicates),
                static_cast<unsigned long long>(loop.overruns), loop.latency.max_ns() * 1e-6, epoch, scale);
  return buf;
}

}  // namespace

static int run(int argc, char** argv) {
  std::string config, log, out, lcm_url, replay;
  bool auto_start = false, quiet = false, url_given = false;
  double stop_depth_mm = -1.0;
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
    else if (a == "--quiet")
      quiet = true;
    else if (a == "--stop-depth-mm") {
      try {
        stop_depth_mm = std::stod(next());
      } catch (const std::exception&) {
        std::fprintf(stderr, "pbn-controller: --stop-depth-mm needs a number in mm\n");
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

  pbn::BenchConfig cfg;
  try {
    cfg = pbn::load_bench_config(config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  if (url_given) cfg.lcm.url = lcm_url;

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
  std::unique_ptr<pbn::interrogator::Receiver> rx;
  pbn::TelemetryRing ring(4096);
  std::unique_ptr<pbn::TelemetryPublisher> pub;
  pbn::BenchController bench;
  try {
    bus = pbn::can::open_bus(cfg.bus);
    rx = std::make_unique<pbn::interrogator::Receiver>(cfg.interrogator);
    pub = std::make_unique<pbn::TelemetryPublisher>(ring, cfg.lcm.url, log, !quiet);
    if (!out.empty()) pub->write_csv(out);
    bench.configure(cfg, *bus, *rx, ring);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-controller: %s\n", e.what());
    return pbn::exit_code::kConfig;
  }
  bench.set_auto_start(auto_start);
  if (stop_depth_mm > 0) bench.set_stop_depth(pbn::units::mm_to_m(stop_depth_mm));
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  pbn::rt::ExecutiveConfig ec = cfg.executive;
  ec.rate_hz = cfg.executive.rate_hz * cfg.time_scale;
  pbn::rt::Executive exec(ec);
  pub->start();
  const double scale = cfg.time_scale;
  std::int64_t t0 = 0;
  double epoch = 0.0;
  bool first = true;
  const pbn::rt::ExecutiveStats* stats = nullptr;
  exec.start([&](std::int64_t now_ns) {
    if (first) {
      first = false;
      t0 = now_ns;
      epoch = realtime_s();
      stats = &exec.stats();
      bench.set_loop_stats(stats);
      bench.begin(0.0);
    }
    return bench.cycle(static_cast<double>(now_ns - t0) * 1e-9 * scale);
  });
  if (!quiet) {
    std::fprintf(stderr, "pbn-controller: %s, bus %s, interrogator udp %s:%d (from %s), LCM %s, %.0f Hz (x%.1f time scale)\n",
                 cfg.file.c_str(), bus->describe().c_str(), cfg.interrogator.bind_host.c_str(), rx->port(),
                 cfg.interrogator.source_host.c_str(), cfg.lcm.url.empty() ? "off" : cfg.lcm.url.c_str(), cfg.executive.rate_hz, scale);
    for (const std::string& w : exec.setup().warnings) std::fprintf(stderr, "pbn-controller: warning: %s\n", w.c_str());
  }
  // The non-real-time side: commands, the tare's completion, signals.
  std::string line;
  bool stdin_open = true;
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
    const std::string c = pub->take_command();
    if (!c.empty()) bench.command(pbn::parse_command(c.c_str()));
    if (stdin_open) {
      pollfd p{STDIN_FILENO, POLLIN, 0};
      if (::poll(&p, 1, 0) > 0) {
        char buf[256];
        const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf - 1);
        if (n <= 0) {
          stdin_open = false;
        } else {
          buf[n] = '\0';
          for (char* s = std::strtok(buf, "\r\n "); s; s = std::strtok(nullptr, "\r\n ")) {
            const pbn::BenchCommand cmd = pbn::parse_command(s);
            if (cmd == pbn::BenchCommand::kNone)
              std::fprintf(stderr, "pbn-controller: unknown command '%s' (start, pause, resume, abort)\n", s);
            else
              bench.command(cmd);
          }
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  exec.join();
  pub->stop();
  const pbn::rt::ExecutiveStats& st = exec.stats();
  const int code = bench.exit_code();
  const std::string mj = metrics_json(bench.metrics(), bench, rx->counters(), st, epoch, scale);
  if (!out.empty()) {
    std::ofstream(out + "/controller_metrics.json") << mj;
  }
  if (!quiet) {
    std::fprintf(stderr, "pbn-controller: %s (exit %d)%s%s\n", pbn::to_string(bench.state()), code,
                 bench.state() == pbn::BenchState::kFault ? ": " : "",
                 bench.state() == pbn::BenchState::kFault ? bench.fault_message() : "");
    std::fprintf(
        stderr,
        "pbn-controller: loop %llu cycles, %llu overruns, wake-up latency median %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us; "
        "telemetry %llu published, %llu dropped\n",
        static_cast<unsigned long long>(st.cycles), static_cast<unsigned long long>(st.overruns), st.latency.quantile(0.5) * 1e-3,
        st.latency.quantile(0.99) * 1e-3, st.latency.quantile(0.999) * 1e-3, st.latency.max_ns() * 1e-3,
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
