#include "pbn/virtual_bench/virtual_bench.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "pbn/interrogator/datagram.hpp"
#include "pbn/error_statistics.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/needle/permissibility.hpp"
#include "pbn/sim/synthetic_insertion.hpp"
#include "pbn/units.hpp"

namespace pbn {

using units::m_to_mm;

namespace {
// P1-P2 checked on the drives' true positions allow for their lag (move() explains the values).
constexpr double kPermissibilityLagTolerance_m = 50e-6;
constexpr double kPermissibilityLagSpeedTolerance_m_s = 20e-6;
constexpr double kPermissibilityLagSpeedFraction = 0.02;
// A stall longer than this (2 s) is not caught up beyond it: the controller has faulted by then.
constexpr long long kMaxCatchUpPeriods = 2000;
// The lead this far behind the tip is a retract; from there the plant follows the lead back. A
// smaller pull-back is not followed (the tip stays where it cut; the lead going forward again
// follows its own channel): tip programming with a needle gain not yet known pulls the lead back
// by 50 um at times (the true step past the believed one), and the drives lag by a few um.
constexpr double kRetractThreshold_m = 1e-3;
// After a retract, every drive within this of insertion 0 (or behind) is the needle out of the
// tissue; its lead beyond it again is a new insertion (its own truth figures).
constexpr double kOutOfTissue_m = 2e-6;
}  // namespace

VirtualFault parse_virtual_fault(const std::string& spec) {
  VirtualFault f;
  f.spec = spec;
  const auto at = spec.find('@');
  if (at == std::string::npos) throw std::runtime_error("--fault " + spec + ": needs @t=SECONDS or @depth=MM");
  std::stringstream head(spec.substr(0, at));
  std::string part;
  std::getline(head, f.kind, ':');
  while (std::getline(head, part, ':')) f.args.push_back(part);
  const std::string trig = spec.substr(at + 1);
  try {
    if (trig.rfind("t=", 0) == 0)
      f.at_t = std::stod(trig.substr(2));
    else if (trig.rfind("depth=", 0) == 0)
      f.at_depth_m = units::mm_to_m(std::stod(trig.substr(6)));
    else
      throw std::invalid_argument("trigger");
    if (f.kind == "drive-fault" || f.kind == "heartbeat-loss") {
      const int seg = f.args.empty() ? 0 : std::stoi(f.args[0]);
      if (seg < 1 || seg > kSegments) throw std::invalid_argument("segment");
      if (f.kind == "drive-fault" && f.args.size() > 1) (void)std::stoul(f.args[1], nullptr, 16);
    }
    if ((f.kind == "interrogator-silence" || f.kind == "bus-off" || f.kind == "connection-drop" || f.kind == "target-silence") &&
        !f.args.empty() && !(std::stod(f.args[0]) > 0.0))
      throw std::invalid_argument("duration");
    if (f.kind == "loss" || f.kind == "malformed" || f.kind == "bad-peak") {
      const double p = f.args.empty() ? -1.0 : std::stod(f.args[0]);
      if (!(p >= 0.0 && p <= 1.0)) throw std::invalid_argument("probability");
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(
        "--fault " + spec + ": bad " + e.what() +
        " (examples: drive-fault:2@depth=30, drive-fault:2:7320@t=40, heartbeat-loss:3@depth=30, "
        "interrogator-silence:2@t=50, bus-off:0.3@depth=30, loss:0.2@t=0, bad-peak:0.05@t=0, connection-drop:0.5@depth=15, "
        "target-silence:1@depth=40)");
  }
  static const char* kinds[] = {"drive-fault", "heartbeat-loss", "interrogator-silence", "bus-off",       "loss",
                                "malformed",   "bad-peak",       "connection-drop",      "target-silence"};
  bool ok = false;
  for (const char* k : kinds) ok = ok || f.kind == k;
  if (!ok)
    throw std::runtime_error("--fault " + spec + ": unknown kind '" + f.kind +
                             "' (drive-fault, heartbeat-loss, interrogator-silence, bus-off, loss, malformed, bad-peak, connection-drop, "
                             "target-silence)");
  return f;
}

/// The controller's view of the bus can be cut (bus-off): frames then go nowhere.
class VirtualBench::Gate final : public can::Bus {
 public:
  explicit Gate(can::Bus& inner) : inner_(inner) {}
  void set_filters(const std::vector<can::Filter>& f) override { inner_.set_filters(f); }
  can::SendStatus send(const can::Frame& f) noexcept override { return blocked ? can::SendStatus::kOk : inner_.send(f); }
  bool receive(can::Frame& f) noexcept override { return inner_.receive(f) && !blocked; }
  int fd() const noexcept override { return inner_.fd(); }
  bool restart(std::string& why) override { return inner_.restart(why); }
  std::string describe() const override { return inner_.describe(); }
  bool blocked = false;

 private:
  can::Bus& inner_;
};

VirtualBench::VirtualBench(const BenchConfig& cfg, can::Bus& bus, const Impairments& imp, std::vector<VirtualFault> faults)
    : cfg_(cfg), world_(load_scenario(cfg.scenario_file)), gate_(new Gate(bus)), raw_(bus), imp_(imp), faults_(std::move(faults)) {
  const Scenario& sc = world_;
  if (!sc.target.enabled) path_.emplace(sc.build_path());
  if (sc.target.enabled) target_m_ = sc.target.start_m;
  interrogator_ = std::make_unique<InterrogatorServer>(cfg_, imp.seed);
  inc_per_m_ = cfg_.drives[0].units.increments_per_m();
  for (int i = 0; i < kSegments; ++i) {
    canopen::SimulatedDriveConfig dc;
    dc.node_id = cfg_.drives[static_cast<std::size_t>(i)].node_id;
    dc.supports_csp = cfg_.virtual_bench.supports_csp;
    dc.boot_time_s = cfg_.virtual_bench.boot_time_s;
    dc.lag_time_constant_s = cfg_.virtual_bench.lag_time_constant_s;
    dc.max_speed_inc_per_s = 2.0 * cfg_.drives[0].max_speed_mps * inc_per_m_;
    drives_.emplace_back(dc);
  }
  model_.configure(sc.controller.needle);
  truth_discrepancy_.configure(model_);
  const Eigen::Matrix4d entry = sc.start_pose();
  entry_z_m_ = entry(2, 3);
  Rng rng(sc.sim.seed);
  const double max_depth = sc.max_depth_m(path()) + 0.02;
  plant_.configure(sc.plant, model_, entry, max_depth + 0.01, rng);
  SensingPipeline unused;  // prepare_simulated_sensor also tares a pipeline; the controller tares its own
  prepare_simulated_sensor(sc.sensor, sc.noise, entry, sc.sim.seed + 1, 1, fwd_, unused);
  shape_ = plant_.shape();
  dt_ = 1.0 / cfg_.virtual_bench.rate_hz;
  lag_skew_s_ = 1.0 / cfg_.can_cycle_hz + cfg_.virtual_bench.lag_time_constant_s;
  sample_dt_ = 1.0 / (cfg_.virtual_bench.interrogator_hz > 0.0 ? cfg_.virtual_bench.interrogator_hz : sc.run.sample_hz);
  rows_.reserve(static_cast<std::size_t>(600.0 * sc.run.sample_hz));
  for (auto& d : drives_) d.power_on(0.0);
}

VirtualBench::~VirtualBench() = default;

void VirtualBench::inject(VirtualFault& fl, double t) {
  fl.fired = true;
  if (first_fault_t_ < 0) first_fault_t_ = t;
  if (fl.kind == "drive-fault") {
    const int seg = std::stoi(fl.args[0]);
    const auto code = static_cast<std::uint16_t>(fl.args.size() > 1 ? std::stoul(fl.args[1], nullptr, 16) : 0x2310);
    drives_[static_cast<std::size_t>(seg - 1)].inject_fault(code, false, t, *gate_);
  } else if (fl.kind == "heartbeat-loss") {
    drives_[static_cast<std::size_t>(std::stoi(fl.args[0]) - 1)].set_silent(true);
  } else if (fl.kind == "interrogator-silence") {
    silence_until_ = fl.args.empty() ? 1e18 : t + std::stod(fl.args[0]);
  } else if (fl.kind == "bus-off") {
    can::Frame e;
    e.flags = can::Frame::kError;
    e.id = can::err::kBusOff;
    e.len = 8;
    (void)raw_.send(e);  // the injected error frame; a full queue would only delay the fault
    gate_->blocked = true;
    busoff_until_ = t + (fl.args.empty() ? 0.3 : std::stod(fl.args[0]));
  } else if (fl.kind == "loss") {
    imp_.loss = std::stod(fl.args.at(0));
  } else if (fl.kind == "malformed") {
    imp_.malformed = std::stod(fl.args.at(0));
  } else if (fl.kind == "bad-peak") {
    imp_.bad_peak = std::stod(fl.args.at(0));
  } else if (fl.kind == "connection-drop") {
    interrogator_->drop_connection(t, fl.args.empty() ? 0.0 : std::stod(fl.args[0]));
  } else if (fl.kind == "target-silence") {
    target_silent_until_ = fl.args.empty() ? 1e18 : t + std::stod(fl.args[0]);
  }
  char b[200];
  std::snprintf(b, sizeof b, "[%9.3f s] injected %s at depth %.2f mm", t, fl.spec.c_str(), m_to_mm(plant_.depth_m()));
  events_.push_back(b);
}

void VirtualBench::move(double t, can::Bus& bus) {
  for (auto& d : drives_) d.step(t, dt_, bus);
  // Physics: the true distal positions from the drives' true (unquantised) positions.
  Offsets l;
  for (int i = 0; i < kSegments; ++i)  // a drive of polarity -1 counts down as its segment advances
    l(i) = cfg_.drives[static_cast<std::size_t>(i)].units.polarity * drives_[static_cast<std::size_t>(i)].position_inc() / inc_per_m_;
  const double before = plant_.depth_m();
  // Every drive at or behind insertion 0 after a retract: the needle is out, and straight.
  if (retracted_ && l.maxCoeff() <= kOutOfTissue_m) {
    plant_.retract_to(0.0);
    truth_discrepancy_.reset();
    out_ = true;
  }
  const Offsets s_new = truth_discrepancy_.distal_from_insertion(l);
  const Offsets v = (s_new - s_true_) / dt_;
  const double lead = s_new.maxCoeff();
  if (retracted_) {
    if (out_ && lead > kOutOfTissue_m) {  // in again from the entry: a new insertion, in fresh tissue
      retracted_ = out_ = false;
      ++insertion_;
    } else {
      // Followed back all the way; forward again only once out (a retract is not resumed).
      if (lead < before) {
        plant_.retract_to(lead);
        truth_discrepancy_.set_bend_integral(plant_.bend_integral());  // the part still inserted
      }
      s_true_ = s_new;
      return;
    }
  } else if (lead < before - kRetractThreshold_m) {  // a retract: the lead this far behind the tip
    retracted_ = true;
    plant_.retract_to(lead);
    truth_discrepancy_.set_bend_integral(plant_.bend_integral());
    s_true_ = s_new;
    return;
  }
  const double grown = plant_.follow(s_new);
  if (grown > 0.0) truth_discrepancy_.accumulate(plant_.curvature_at(before), grown);
  // With the real, lagging positions. Drives on one ramp are apart by their timing: a CI run saw
  // one 7.5 ms (51 um at 6.9 mm/s) behind two others at equal speed, beyond a fixed 50 um, with
  // commands the guard had verified within 2 um (docs/bench.md). A SYNC latched late, a drive
  // joining a moving ramp, the CSP hold of a setpoint for a SYNC period with the drives' lag: each
  // is bounded by one SYNC period plus the lag time constant, so the position tolerance grows by
  // speed x that. Speeds are 1 % apart (0.01 mm/s seen at 1.1 mm/s). Where three offsets are
  // nearly equal (one segment leading) that alone puts a diagonal pair ahead while it moves, so
  // the tolerances are the lag's, not the plan's.
  const double vmax = v.cwiseAbs().maxCoeff();
  const double vtol = kPermissibilityLagSpeedTolerance_m_s + kPermissibilityLagSpeedFraction * vmax;
  const double ptol = kPermissibilityLagTolerance_m + vmax * lag_skew_s_;
  if (const PermissibilityCheck pc = check_permissibility(model_, s_new, v, ptol, vtol); !pc.ok()) {
    if (!perm_violation_) {  // the first one, with what broke it (a test's failure names it)
      char b[320];
      std::snprintf(b, sizeof b,
                    "[%9.3f s] permissibility broken, %s (segment %d), at depth %.3f mm: s = (%.4f, %.4f, %.4f, %.4f) mm, "
                    "v = (%.4f, %.4f, %.4f, %.4f) mm/s, tolerance %.4f mm",
                    t, to_string(pc.verdict), pc.segment + 1, m_to_mm(plant_.depth_m()), m_to_mm(s_new(0)), m_to_mm(s_new(1)),
                    m_to_mm(s_new(2)), m_to_mm(s_new(3)), m_to_mm(v(0)), m_to_mm(v(1)), m_to_mm(v(2)), m_to_mm(v(3)), m_to_mm(ptol));
      events_.push_back(b);
    }
    perm_violation_ = true;
  }
  s_true_ = s_new;
}

void VirtualBench::step(double t) {
  Gate& bus = *gate_;
  can::Frame f;
  for (int n = 0; n < 100000 && bus.receive(f); ++n) {  // all of it: a heartbeat left queued would look lost
    last_rx_t_ = t;
    controller_seen_ = true;
    for (auto& d : drives_) d.on_frame(f, t, bus);
  }
  // The hardware keeps moving while this process is stalled: a cycle that comes whole periods
  // late (the executive skips them) runs the drives and the physics once per missed period, with
  // the same step as always. Neither the motors standing still for the stall (that tripped the
  // drives' following error in CI) nor one coarse step (that closed every drive's lag at once, so
  // the permissibility check saw speeds millimetres per second apart).
  const long long periods = last_step_t_ < 0.0 ? 1LL : std::clamp(std::llround((t - last_step_t_) / dt_), 1LL, kMaxCatchUpPeriods);
  last_step_t_ = t;
  for (long long k = periods - 1; k >= 0; --k) move(t - static_cast<double>(k) * dt_, bus);
  if (world_.target.enabled) {  // Section VI.C's motion, continuous: ratio x the tip's advance in z (a new insertion starts it over)
    const TargetConfig& tc = world_.target;
    const double dz = std::max(0.0, plant_.tip().p.z() - entry_z_m_);
    target_m_ = tc.start_m + tc.ratio * dz * Eigen::Vector3d(std::cos(tc.direction_rad), std::sin(tc.direction_rad), 0.0);
  }
  for (VirtualFault& fl : faults_)
    if (!fl.fired && ((fl.at_t >= 0 && t >= fl.at_t) || (fl.at_depth_m >= 0 && plant_.depth_m() >= fl.at_depth_m))) inject(fl, t);
  if (busoff_until_ >= 0 && t >= busoff_until_) {
    busoff_until_ = -1;
    bus.blocked = false;
    can::Frame e;
    e.flags = can::Frame::kError;
    e.id = can::err::kRestarted;
    e.len = 8;
    (void)raw_.send(e);
    char b[96];
    std::snprintf(b, sizeof b, "[%9.3f s] bus restarted (CAN_ERR_RESTARTED)", t);
    events_.push_back(b);
  }
  // The interrogator.
  if (t >= next_sample_) {
    next_sample_ += sample_dt_;
    if (next_sample_ < t) next_sample_ = t + sample_dt_;
    fwd_.sample(shape_, s_true_, sample_);
    sample_.timestamp_ns = static_cast<std::int64_t>(t * 1e9);
    const Eigen::Vector3d tip = plant_.tip().p;
    if (!retracted_) rows_.push_back({t, plant_.depth_m(), tip, true_error_m(tip), insertion_, target_m_});
    if (!(silence_until_ >= 0 && t < silence_until_)) interrogator_->send(sample_, imp_);
  }
  interrogator_->serve(t);
}

bool VirtualBench::target_due(double t) {
  if (!world_.target.enabled || t < next_target_) return false;
  next_target_ += 1.0 / cfg_.virtual_bench.target_hz;
  if (next_target_ < t) next_target_ = t + 1.0 / cfg_.virtual_bench.target_hz;
  return !(target_silent_until_ >= 0.0 && t < target_silent_until_);
}

bool VirtualBench::drives_stopped() const {
  for (const auto& d : drives_)
    if (d.velocity_inc_per_s() != 0.0) return false;
  return true;
}

std::string VirtualBench::metrics_json(double t) const {
  InsertionErrorStats errors(world_.run.settle_m);  // the true tip (docs/metrics.md), of the first insertion
  for (const TruthRow& r : rows_)
    if (r.insertion == 0) errors.add(r.depth_m, r.e_pos_m);
  const ErrorSummary d = errors.depth_weighted(), tw = errors.time_weighted();
  const Eigen::Vector3d tip = plant_.tip().p;
  std::string states;
  for (const auto& d : drives_) states += std::string(states.empty() ? "" : ", ") + canopen::to_string(d.state());
  unsigned following = 0, faulted = 0;
  for (const auto& d : drives_) following += d.following_error_faults(), faulted += d.state() == canopen::DriveState::kFault ? 1 : 0;
  // Target mode has no path: the errors along it are null; true_target_mm is the true tip's
  // distance to where the target is at the end (the simulator's true_target_mm).
  const double path_only = path_ ? 1.0 : std::numeric_limits<double>::quiet_NaN();
  JsonWriter w;
  w.begin_object()
      .string("mode", path_ ? "path" : "target")
      .fixed("true_mean_mm", path_only * m_to_mm(d.mean_m), 6)
      .fixed("true_std_mm", path_only * m_to_mm(d.std_m), 6)
      .fixed("true_max_mm", path_only * m_to_mm(d.max_m), 6);
  w.fixed("true_time_mean_mm", path_only * m_to_mm(tw.mean_m), 6).fixed("true_time_std_mm", path_only * m_to_mm(tw.std_m), 6);
  w.fixed("true_target_mm", m_to_mm(true_error_m(tip)), 6);
  w.fixed("true_goal_distance_mm", m_to_mm((tip - (path_ ? path_->end() : target_m_)).norm()), 6)
      .fixed("depth_mm", m_to_mm(plant_.depth_m()), 4);
  if (!path_) {
    w.begin_array("target_final_mm");
    for (int i = 0; i < 3; ++i) w.fixed(nullptr, m_to_mm(target_m_(i)), 4);
    w.end_array();
  }
  const InterrogatorServerCounts& n = interrogator_->counts();  // a stream's records count as datagrams
  w.fixed("duration_s", t, 3).string("interrogator_protocol", interrogator::to_string(interrogator_->protocol()));
  w.integer("datagrams_sent", n.sent).integer("datagrams_dropped", n.dropped);
  w.integer("datagrams_duplicated", n.duplicated).integer("datagrams_reordered", n.reordered).integer("datagrams_corrupted", n.corrupted);
  w.integer("bad_peaks", n.bad_peaks).integer("connections", n.connections).integer("disconnections", n.disconnections);
  w.boolean("drives_stopped", drives_stopped()).string("drive_states", states).fixed("first_fault_t_s", first_fault_t_, 4);
  w.boolean("permissibility_violation", perm_violation_)
      .fixed("permissibility_tolerance_mm", m_to_mm(kPermissibilityLagTolerance_m), 3)
      .fixed("permissibility_lag_skew_s", lag_skew_s_, 4)
      .integer("following_error_faults", following)
      .integer("drives_faulted", faulted);  // at the end: after a clean release, none
  // Each insertion on its own (one unless the needle was retracted and went in again): the true
  // tip's depth-weighted errors, its deepest point and the error there.
  w.begin_array("insertions");
  for (int k = 0; k <= insertion_; ++k) {
    InsertionErrorStats e(world_.run.settle_m);
    const TruthRow* deepest = nullptr;
    for (const TruthRow& r : rows_)
      if (r.insertion == k) {
        e.add(r.depth_m, r.e_pos_m);
        if (deepest == nullptr || r.depth_m > deepest->depth_m) deepest = &r;
      }
    const ErrorSummary s = e.depth_weighted();
    w.begin_object().fixed("true_mean_mm", path_only * m_to_mm(s.mean_m), 6).fixed("true_max_mm", path_only * m_to_mm(s.max_m), 6);
    w.fixed("depth_mm", deepest ? m_to_mm(deepest->depth_m) : 0.0, 4).fixed("true_final_mm", deepest ? m_to_mm(deepest->e_pos_m) : 0.0, 6);
    w.end_object();
  }
  w.end_array().end_object();
  return w.str();
}

}  // namespace pbn
