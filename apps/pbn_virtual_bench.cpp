// pbn-virtual-bench: the bench hardware in one process, for pbn-controller on machines without
// the real needle (pbn::VirtualBench): four simulated EPOS4 nodes on the CAN bus (udp: or
// socketcan:), the simulator's needle-tissue physics driven by the drives' true positions, and
// an FBG interrogator sending pbn datagrams or serving an instrument's TCP stream
// (virtual_bench.interrogator_protocol). Faults and impairments on schedule; the truth (the
// real tip) is written for comparison. It ends 1 s after the controller left the bus.
//   pbn-virtual-bench --config FILE [--out DIR] [--fault SPEC]... [--loss P] [--reorder P]
//                     [--duplicate P] [--malformed P] [--seed N] [--max-s S] [--quiet]
// SPEC = KIND[:ARG[:ARG]]@t=SECONDS | @depth=MM (docs/bench.md):
//   drive-fault:SEG[:EMCY_HEX]  heartbeat-loss:SEG  interrogator-silence[:S]  bus-off[:S]
//   loss:P  malformed:P  bad-peak:P (one peak of a sample NaN)  connection-drop[:S] (TCP: the client cut off; for S s no connection taken)
//   target-silence[:S] (target mode: no reading on PBN_TARGET for S s)
// Target mode (the scenario's [target]): the moving target is published on PBN_TARGET at
// virtual_bench.target_hz, as an imaging system would observe it.

#include <time.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "pbn/bench/telemetry.hpp"
#include "pbn/virtual_bench/virtual_bench.hpp"
#include "pbn/rt/executive.hpp"
#include "pbn/units.hpp"

namespace {
std::atomic<int> g_stop{0};
void on_signal(int) { g_stop.store(1); }
double probability(const std::string& flag, const std::string& v) {
  double p = -1.0;
  try {
    p = std::stod(v);
  } catch (const std::exception&) {
  }
  if (!(p >= 0.0 && p <= 1.0)) throw std::runtime_error(flag + " " + v + " is out of range: allowed [0, 1]");
  return p;
}
double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

int main(int argc, char** argv) {
  using pbn::units::m_to_mm;
  std::string config, out;
  std::vector<pbn::VirtualFault> faults;
  pbn::Impairments imp;
  double max_s = 1e9;
  bool quiet = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto next = [&]() -> std::string {
        if (i + 1 >= argc) throw std::runtime_error(a + " needs a value");
        return argv[++i];
      };
      if (a == "--config")
        config = next();
      else if (a == "--out")
        out = next();
      else if (a == "--fault")
        faults.push_back(pbn::parse_virtual_fault(next()));
      else if (a == "--loss")
        imp.loss = probability(a, next());
      else if (a == "--reorder")
        imp.reorder = probability(a, next());
      else if (a == "--duplicate")
        imp.duplicate = probability(a, next());
      else if (a == "--malformed")
        imp.malformed = probability(a, next());
      else if (a == "--seed")
        imp.seed = std::stoull(next());
      else if (a == "--max-s")
        max_s = std::stod(next());
      else if (a == "--quiet")
        quiet = true;
      else
        throw std::runtime_error("unknown argument " + a);
    }
    if (config.empty()) throw std::runtime_error("--config FILE is required");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-virtual-bench: %s\n", e.what());
    return 2;
  }
  pbn::BenchConfig cfg;
  std::unique_ptr<pbn::can::Bus> bus;
  std::unique_ptr<pbn::VirtualBench> vb;
  std::unique_ptr<pbn::TargetSender> target;
  try {
    cfg = pbn::load_bench_config(config);
    bus = pbn::can::open_bus(cfg.virtual_bus);
    vb = std::make_unique<pbn::VirtualBench>(cfg, *bus, imp, faults);
    if (vb->target_mode()) target = std::make_unique<pbn::TargetSender>(cfg.lcm.url);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-virtual-bench: %s\n", e.what());
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  pbn::rt::ExecutiveConfig ec;
  ec.rate_hz = cfg.virtual_bench.rate_hz * cfg.time_scale;
  // SCHED_OTHER: at 5x the hardware model can use a whole core, and a real-time thread that does
  // would trip the kernel's RT throttling (95 % per second) and stall the controller's loop too
  // (seen: 100 ms wake-ups of pbn-controller while pbn-virtual-bench ran SCHED_FIFO).
  ec.priority = 0;
  ec.lock_memory = false;
  pbn::rt::Executive exec(ec);
  std::int64_t t0 = 0;
  double t = 0.0, epoch = 0.0;
  bool first = true;
  exec.start([&](std::int64_t now) {
    if (first) first = false, t0 = now, epoch = realtime_s();
    t = static_cast<double>(now - t0) * 1e-9 * cfg.time_scale;
    if (g_stop.load() || t > max_s) return false;
    vb->step(t);
    if (target && vb->target_due(t)) target->send(vb->target_m().x(), vb->target_m().y(), vb->target_m().z());
    return vb->controller_silence_s(t) <= 1.0;
  });
  if (!quiet)
    std::fprintf(stderr, "pbn-virtual-bench: 4 EPOS4 nodes on %s, interrogator: %s at %.0f Hz, x%.1f time scale\n", bus->describe().c_str(),
                 cfg.virtual_bench.interrogator_protocol == pbn::interrogator::Protocol::kPbn
                     ? ("pbn datagrams to " + cfg.virtual_bench.interrogator_target).c_str()
                     : (std::string(pbn::interrogator::to_string(cfg.virtual_bench.interrogator_protocol)) + " served on tcp " +
                        cfg.stream.host + ":" + std::to_string(cfg.stream.port))
                           .c_str(),
                 cfg.virtual_bench.interrogator_hz > 0.0 ? cfg.virtual_bench.interrogator_hz : cfg.mission.run.sample_hz, cfg.time_scale);
  exec.join();
  std::string js = vb->metrics_json(t);
  // The loop's worst lateness: the e2e tests tell a host stall (either process) from a failure.
  char extra[192];
  std::snprintf(extra, sizeof extra,
                "  \"epoch_unix_s\": %.6f,\n  \"time_scale\": %.3f,\n  \"loop_overruns\": %llu,\n  \"loop_max_late_ms\": %.3f,\n", epoch,
                cfg.time_scale, static_cast<unsigned long long>(exec.stats().overruns), exec.stats().latency.max_ns() * 1e-6);
  js.insert(2, extra);
  if (!out.empty()) {
    std::ofstream(out + "/virtual_bench_metrics.json") << js;
    std::ofstream csv(out + "/truth.csv");
    // e_pos_true_mm: to the path, or in target mode to the target (whose columns are empty in path mode).
    csv << "t_s,depth_mm,tip_x_mm,tip_y_mm,tip_z_mm,e_pos_true_mm,target_x_mm,target_y_mm,target_z_mm\n";
    for (const pbn::TruthRow& r : vb->truth()) {
      csv << r.t_s << ',' << m_to_mm(r.depth_m) << ',' << m_to_mm(r.tip_m.x()) << ',' << m_to_mm(r.tip_m.y()) << ',' << m_to_mm(r.tip_m.z())
          << ',' << m_to_mm(r.e_pos_m);
      for (int i = 0; i < 3; ++i) {
        csv << ',';
        if (std::isfinite(r.target_m(i))) csv << m_to_mm(r.target_m(i));
      }
      csv << '\n';
    }
    std::ofstream ref(out + "/reference.csv");  // target mode: the header alone
    ref << "x_mm,y_mm,z_mm\n";
    for (std::size_t i = 0; vb->path() != nullptr && i < vb->path()->size(); ++i)
      ref << m_to_mm(vb->path()->point(i).x()) << ',' << m_to_mm(vb->path()->point(i).y()) << ',' << m_to_mm(vb->path()->point(i).z())
          << '\n';
    std::ofstream ev(out + "/virtual_bench_events.txt");
    for (const auto& s : vb->events()) ev << s << '\n';
  }
  if (!quiet) {
    for (const auto& s : vb->events()) std::fprintf(stderr, "pbn-virtual-bench: %s\n", s.c_str());
    std::printf("%s", js.c_str());
  }
  return vb->drives_stopped() ? 0 : 1;
}
