// pbn-virtual-bench: the bench hardware in one process, for pbn-controller on machines without
// the real needle: four simulated EPOS4 nodes on the CAN bus (udp: or socketcan:), the
// needle-tissue physics of the simulator (NeedlePlant) driven by the drives' true positions,
// and an FBG interrogator that sends pbn datagrams at the scenario's rate. Faults and network
// impairments are injected on schedule; the truth (the real tip) is written for comparison.
//   pbn-virtual-bench --config FILE [--out DIR] [--fault SPEC]... [--loss P] [--reorder P]
//                     [--duplicate P] [--malformed P] [--seed N] [--max-s S] [--quiet]
// SPEC = KIND[:ARG[:ARG]]@t=SECONDS | @depth=MM, KIND one of
//   drive-fault:NODE[:EMCY_HEX]   the drive faults (default 0x2310 overcurrent)
//   heartbeat-loss:NODE           the drive goes silent (a cut cable)
//   interrogator-silence[:S]      no datagrams for S seconds (default: for good)
//   bus-off[:S]                   the controller's CAN interface goes bus-off for S s (default 0.3)
//   loss:P | malformed:P          from then on, drop / corrupt this fraction of datagrams

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "pbn/bench/bench_config.hpp"
#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/simulated_drive.hpp"
#include "pbn/control/controller.hpp"
#include "pbn/interrogator/datagram.hpp"
#include "pbn/needle/permissibility.hpp"
#include "pbn/rt/executive.hpp"
#include "pbn/sim/needle_plant.hpp"
#include "pbn/sim/synthetic_insertion.hpp"
#include "pbn/units.hpp"

namespace {

using pbn::units::m_to_mm;
std::atomic<int> g_stop{0};
void on_signal(int) { g_stop.store(1); }

/// The controller's view of the bus can be cut (bus-off): frames then go nowhere.
class GatedBus final : public pbn::can::Bus {
 public:
  explicit GatedBus(pbn::can::Bus& inner) : inner_(inner) {}
  void set_filters(const std::vector<pbn::can::Filter>& f) override { inner_.set_filters(f); }
  pbn::can::SendStatus send(const pbn::can::Frame& f) noexcept override {
    if (blocked) return pbn::can::SendStatus::kOk;
    return inner_.send(f);
  }
  bool receive(pbn::can::Frame& f) noexcept override {
    const bool got = inner_.receive(f);
    return got && !blocked;
  }
  int fd() const noexcept override { return inner_.fd(); }
  bool restart(std::string& why) override { return inner_.restart(why); }
  std::string describe() const override { return inner_.describe(); }
  bool blocked = false;

 private:
  pbn::can::Bus& inner_;
};

struct Fault {
  std::string kind;
  std::vector<std::string> args;
  double at_t = -1.0, at_depth_m = -1.0;
  bool fired = false;
  std::string spec;
};

Fault parse_fault(const std::string& spec) {
  Fault f;
  f.spec = spec;
  const auto at = spec.find('@');
  if (at == std::string::npos) throw std::runtime_error("--fault " + spec + ": needs @t=SECONDS or @depth=MM");
  std::stringstream head(spec.substr(0, at));
  std::string part;
  std::getline(head, f.kind, ':');
  while (std::getline(head, part, ':')) f.args.push_back(part);
  const std::string trig = spec.substr(at + 1);
  try {
    if (trig.rfind("t=", 0) == 0) f.at_t = std::stod(trig.substr(2));
    else if (trig.rfind("depth=", 0) == 0) f.at_depth_m = pbn::units::mm_to_m(std::stod(trig.substr(6)));
    else throw std::invalid_argument("trigger");
  } catch (const std::exception&) {
    throw std::runtime_error("--fault " + spec + ": the trigger must be @t=SECONDS or @depth=MM");
  }
  static const char* kinds[] = {"drive-fault", "heartbeat-loss", "interrogator-silence", "bus-off", "loss", "malformed"};
  bool ok = false;
  for (const char* k : kinds) ok = ok || f.kind == k;
  if (!ok) throw std::runtime_error("--fault " + spec + ": unknown kind '" + f.kind +
                                    "' (drive-fault, heartbeat-loss, interrogator-silence, bus-off, loss, malformed)");
  if ((f.kind == "drive-fault" || f.kind == "heartbeat-loss") && (f.args.empty() || std::stoi(f.args[0]) < 1 || std::stoi(f.args[0]) > 4))
    throw std::runtime_error("--fault " + spec + ": needs the segment 1-4, e.g. drive-fault:2@depth=30");
  return f;
}

double probability(const char* flag, const std::string& v) {
  const double p = std::stod(v);
  if (!(p >= 0.0 && p <= 1.0)) throw std::runtime_error(std::string(flag) + " " + v + " is out of range: allowed [0, 1]");
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config, out;
  std::vector<Fault> faults;
  double loss = 0, reorder = 0, duplicate = 0, malformed = 0, max_s = 1e9;
  std::uint64_t seed = 1;
  bool quiet = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto next = [&]() -> std::string {
        if (i + 1 >= argc) throw std::runtime_error(a + " needs a value");
        return argv[++i];
      };
      if (a == "--config") config = next();
      else if (a == "--out") out = next();
      else if (a == "--fault") faults.push_back(parse_fault(next()));
      else if (a == "--loss") loss = probability("--loss", next());
      else if (a == "--reorder") reorder = probability("--reorder", next());
      else if (a == "--duplicate") duplicate = probability("--duplicate", next());
      else if (a == "--malformed") malformed = probability("--malformed", next());
      else if (a == "--seed") seed = std::stoull(next());
      else if (a == "--max-s") max_s = std::stod(next());
      else if (a == "--quiet") quiet = true;
      else throw std::runtime_error("unknown argument " + a);
    }
    if (config.empty()) throw std::runtime_error("--config FILE is required");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-virtual-bench: %s\n", e.what());
    return 2;
  }
  pbn::BenchConfig cfg;
  try {
    cfg = pbn::load_bench_config(config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-virtual-bench: %s\n", e.what());
    return 2;
  }
  const pbn::Scenario& sc = cfg.scenario;

  // The hardware.
  std::unique_ptr<pbn::can::Bus> raw_bus;
  int dgram_fd = -1;
  sockaddr_in target{};
  try {
    raw_bus = pbn::can::open_bus(cfg.virtual_bus);
    const std::string& tgt = cfg.virtual_bench.interrogator_target;
    const auto colon = tgt.rfind(':');
    target.sin_family = AF_INET;
    if (colon == std::string::npos || inet_pton(AF_INET, tgt.substr(0, colon).c_str(), &target.sin_addr) != 1)
      throw std::runtime_error("virtual_bench.interrogator_target = \"" + tgt + "\" must be IPV4:PORT");
    target.sin_port = htons(static_cast<std::uint16_t>(std::stoi(tgt.substr(colon + 1))));
    dgram_fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    if (inet_pton(AF_INET, cfg.virtual_bench.interrogator_source.c_str(), &src.sin_addr) != 1)
      throw std::runtime_error("virtual_bench.interrogator_source must be an IPv4 address");
    if (::bind(dgram_fd, reinterpret_cast<sockaddr*>(&src), sizeof src) != 0)
      throw std::runtime_error("virtual_bench.interrogator_source " + cfg.virtual_bench.interrogator_source + ": " + std::strerror(errno));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-virtual-bench: %s\n", e.what());
    return 2;
  }
  GatedBus bus(*raw_bus);
  std::vector<pbn::canopen::SimulatedDrive> drives;
  const double inc_per_m = cfg.drives[0].units.increments_per_m();
  for (int i = 0; i < pbn::kSegments; ++i) {
    pbn::canopen::SimulatedDriveConfig dc;
    dc.node_id = cfg.drives[static_cast<std::size_t>(i)].node_id;
    dc.supports_csp = cfg.virtual_bench.supports_csp;
    dc.boot_time_s = cfg.virtual_bench.boot_time_s;
    dc.lag_time_constant_s = cfg.virtual_bench.lag_time_constant_s;
    dc.max_speed_inc_per_s = 2.0 * cfg.drives[0].max_speed_mps * inc_per_m;
    drives.emplace_back(dc);
  }
  pbn::PbnModel model;
  model.configure(sc.controller.needle);
  pbn::OffsetDiscrepancy truth_discrepancy;
  truth_discrepancy.configure(model);
  const Eigen::Matrix4d entry = sc.start_pose();
  const pbn::ReferencePath path = sc.build_path();
  std::mt19937_64 rng(sc.run.seed);
  pbn::NeedlePlant plant;
  const double max_depth = (sc.run.insertion_m > 0 ? sc.run.insertion_m : 1.1 * path.length_m()) + 0.02;
  plant.configure(sc.plant, model, entry, max_depth + 0.01, rng);
  pbn::FbgForwardModel fwd;
  pbn::SensingPipeline unused;
  pbn::prepare_simulated_sensor(sc.sensor, sc.noise, entry, sc.run.seed + 1, 50, fwd, unused);
  const auto shape = plant.shape();
  pbn::InterrogatorSample sample;
  std::mt19937_64 net_rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const double dt = 1.0 / cfg.virtual_bench.rate_hz, sample_dt = 1.0 / sc.run.sample_hz;
  pbn::rt::ExecutiveConfig ec;
  ec.rate_hz = cfg.virtual_bench.rate_hz * cfg.time_scale;
  ec.priority = 0;
  ec.lock_memory = false;
  pbn::rt::Executive exec(ec);

  // Truth records.
  struct Row {
    double t, depth, x, y, z, e;
  };
  std::vector<Row> rows;
  rows.reserve(200000);
  double next_sample = 0.0, silence_until = -1.0, busoff_until = -1.0, last_rx_t = -1.0, t = 0.0;
  std::uint32_t seq = 0;
  std::vector<std::uint8_t> held;  // a datagram kept back to reorder
  long sent = 0, dropped = 0, dup = 0, reord = 0, corrupted = 0;
  double max_perm_violation_m = 0.0, moving_after_stop = 0.0, first_fault_t = -1.0;
  std::vector<std::string> log_lines;
  bool controller_seen = false;
  pbn::Offsets s_true = pbn::Offsets::Zero();
  auto send_datagram = [&](const std::uint8_t* b, std::size_t n) {
    ::sendto(dgram_fd, b, n, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&target), sizeof target);
    ++sent;
  };
  auto note = [&](const std::string& s) {
    char b[64];
    std::snprintf(b, sizeof b, "[%9.3f s] ", t);
    log_lines.push_back(b + s);
    if (!quiet) std::fprintf(stderr, "pbn-virtual-bench: %s%s\n", b, s.c_str());
  };

  for (auto& d : drives) d.power_on(0.0);
  std::int64_t t0 = 0;
  bool first = true;
  exec.start([&](std::int64_t now) {
    if (first) first = false, t0 = now;
    t = static_cast<double>(now - t0) * 1e-9 * cfg.time_scale;
    if (g_stop.load() || t > max_s) return false;
    // CAN in.
    pbn::can::Frame f;
    for (int n = 0; n < 512 && bus.receive(f); ++n) {
      last_rx_t = t;
      controller_seen = true;
      for (auto& d : drives) d.on_frame(f, t, bus);
    }
    for (auto& d : drives) d.step(t, dt, bus);
    // Physics: the true distal positions from the drives' true (unquantised) positions.
    pbn::Offsets l;
    for (int i = 0; i < pbn::kSegments; ++i) l(i) = drives[static_cast<std::size_t>(i)].position_inc() / inc_per_m;
    const pbn::Offsets s_new = truth_discrepancy.distal_from_insertion(l);
    const pbn::Offsets v = (s_new - s_true) / dt;
    const double before = plant.depth_m();
    const double grown = plant.follow(s_new);
    if (grown > 0.0) truth_discrepancy.accumulate(plant.curvature_at(before), grown);
    // P1-P3 with the real (lagging) positions: the largest violation, for the report.
    const pbn::PermissibilityCheck chk = pbn::check_permissibility(model, s_new, v, 20e-6);
    if (!chk.ok()) max_perm_violation_m = std::max(max_perm_violation_m, 20e-6);
    s_true = s_new;
    // Faults on schedule.
    for (Fault& fl : faults) {
      if (fl.fired) continue;
      if (!((fl.at_t >= 0 && t >= fl.at_t) || (fl.at_depth_m >= 0 && plant.depth_m() >= fl.at_depth_m))) continue;
      fl.fired = true;
      if (first_fault_t < 0) first_fault_t = t;
      if (fl.kind == "drive-fault") {
        const int seg = std::stoi(fl.args[0]);
        const auto code = static_cast<std::uint16_t>(fl.args.size() > 1 ? std::stoul(fl.args[1], nullptr, 16) : 0x2310);
        drives[static_cast<std::size_t>(seg - 1)].inject_fault(code, false, t, bus);
      } else if (fl.kind == "heartbeat-loss") {
        drives[static_cast<std::size_t>(std::stoi(fl.args[0]) - 1)].set_silent(true);
      } else if (fl.kind == "interrogator-silence") {
        silence_until = fl.args.empty() ? 1e18 : t + std::stod(fl.args[0]);
      } else if (fl.kind == "bus-off") {
        pbn::can::Frame e;
        e.flags = pbn::can::Frame::kError;
        e.id = pbn::can::err::kBusOff;
        e.len = 8;
        raw_bus->send(e);
        bus.blocked = true;
        busoff_until = t + (fl.args.empty() ? 0.3 : std::stod(fl.args[0]));
      } else if (fl.kind == "loss") {
        loss = std::stod(fl.args.at(0));
      } else if (fl.kind == "malformed") {
        malformed = std::stod(fl.args.at(0));
      }
      note("injected " + fl.spec + " at depth " + std::to_string(m_to_mm(plant.depth_m())) + " mm");
    }
    if (busoff_until >= 0 && t >= busoff_until) {
      busoff_until = -1;
      bus.blocked = false;
      pbn::can::Frame e;
      e.flags = pbn::can::Frame::kError;
      e.id = pbn::can::err::kRestarted;
      e.len = 8;
      raw_bus->send(e);
      note("bus restarted (CAN_ERR_RESTARTED sent)");
    }
    // The interrogator.
    if (t >= next_sample) {
      next_sample += sample_dt;
      if (next_sample < t) next_sample = t + sample_dt;
      fwd.sample(shape, s_true, sample);
      sample.timestamp_ns = static_cast<std::int64_t>(t * 1e9);
      const Eigen::Vector3d tip = plant.tip().p;
      rows.push_back({t, plant.depth_m(), tip.x(), tip.y(), tip.z(), path.closest_point(tip).distance_m});
      if (!(silence_until >= 0 && t < silence_until)) {
        std::uint8_t buf[pbn::interrogator::kMaxDatagramBytes];
        const std::size_t n = pbn::interrogator::encode_datagram(sample, ++seq, 0, buf, sizeof buf);
        if (U(net_rng) < loss) {
          ++dropped;
        } else {
          if (U(net_rng) < malformed) {
            buf[40 + static_cast<std::size_t>(U(net_rng) * static_cast<double>(n - 44))] ^= 0x5A;
            ++corrupted;
          }
          if (!held.empty()) {
            send_datagram(buf, n);
            send_datagram(held.data(), held.size());  // the older one arrives late
            held.clear();
          } else if (U(net_rng) < reorder) {
            held.assign(buf, buf + n);
            ++reord;
          } else {
            send_datagram(buf, n);
          }
          if (U(net_rng) < duplicate) send_datagram(buf, n), ++dup;
        }
      }
    }
    // The run ends when the controller has been gone for a second.
    if (controller_seen && t - last_rx_t > 1.0 && busoff_until < 0) {
      for (auto& d : drives) moving_after_stop = std::max(moving_after_stop, std::abs(d.velocity_inc_per_s()) / inc_per_m);
      return false;
    }
    return true;
  });
  exec.join();

  // Truth.
  const double settle = sc.run.settle_m;
  double sum = 0, sum2 = 0, mx = 0;
  long n = 0;
  for (const Row& r : rows)
    if (r.depth >= settle) sum += r.e, sum2 += r.e * r.e, mx = std::max(mx, r.e), ++n;
  const double mean = n ? sum / n : 0.0, sd = n ? std::sqrt(std::max(0.0, sum2 / n - mean * mean)) : 0.0;
  const Eigen::Vector3d tip = plant.tip().p;
  bool stopped = true;
  std::string states;
  for (auto& d : drives) {
    stopped = stopped && d.velocity_inc_per_s() == 0.0;
    states += std::string(states.empty() ? "" : ", ") + pbn::canopen::to_string(d.state());
  }
  char js[1600];
  std::snprintf(js, sizeof js,
                "{\n  \"true_mean_mm\": %.6f,\n  \"true_std_mm\": %.6f,\n  \"true_max_mm\": %.6f,\n  \"true_target_mm\": %.6f,\n"
                "  \"true_goal_distance_mm\": %.6f,\n  \"depth_mm\": %.4f,\n  \"duration_s\": %.3f,\n  \"datagrams_sent\": %ld,\n"
                "  \"datagrams_dropped\": %ld,\n  \"datagrams_duplicated\": %ld,\n  \"datagrams_reordered\": %ld,\n  \"datagrams_corrupted\": %ld,\n"
                "  \"drives_stopped\": %s,\n  \"drive_states\": \"%s\",\n  \"first_fault_t_s\": %.4f,\n  \"permissibility_violation_20um\": %s,\n"
                "  \"following_error_faults\": %u\n}\n",
                m_to_mm(mean), m_to_mm(sd), m_to_mm(mx), m_to_mm(path.closest_point(tip).distance_m), m_to_mm((tip - path.end()).norm()),
                m_to_mm(plant.depth_m()), t, sent, dropped, dup, reord, corrupted, stopped ? "true" : "false", states.c_str(), first_fault_t,
                max_perm_violation_m > 0 ? "true" : "false",
                drives[0].following_error_faults() + drives[1].following_error_faults() + drives[2].following_error_faults() + drives[3].following_error_faults());
  if (!out.empty()) {
    std::ofstream(out + "/virtual_bench_metrics.json") << js;
    std::ofstream csv(out + "/truth.csv");
    csv << "t_s,depth_mm,tip_x_mm,tip_y_mm,tip_z_mm,e_pos_true_mm\n";
    for (const Row& r : rows) csv << r.t << ',' << m_to_mm(r.depth) << ',' << m_to_mm(r.x) << ',' << m_to_mm(r.y) << ',' << m_to_mm(r.z) << ',' << m_to_mm(r.e) << '\n';
    std::ofstream ref(out + "/reference.csv");
    ref << "x_mm,y_mm,z_mm\n";
    for (std::size_t i = 0; i < path.size(); ++i) ref << m_to_mm(path.point(i).x()) << ',' << m_to_mm(path.point(i).y()) << ',' << m_to_mm(path.point(i).z()) << '\n';
    std::ofstream ev(out + "/virtual_bench_events.txt");
    for (const auto& s : log_lines) ev << s << '\n';
  }
  if (!quiet) std::printf("%s", js);
  ::close(dgram_fd);
  return stopped ? 0 : 1;
}
