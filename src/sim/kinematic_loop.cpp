#include "pbn/sim/kinematic_loop.hpp"

#include <algorithm>
#include <cmath>

#include "pbn/control/insertion_cycle.hpp"
#include "pbn/geometry/reference_path.hpp"
#include "pbn/sim/metrics.hpp"

namespace pbn {

TrackingMetrics tracking_metrics(const std::vector<KinematicSample>& samples, double settle_m, double goal_distance_m) {
  TrackingMetrics m;
  m.goal_distance_m = goal_distance_m;
  if (samples.empty()) return m;
  m.target_m = samples.back().e_pos_m;  // docs/simulator.md: target_mm is e_pos at the final tip
  std::vector<double> depth, err;
  for (const KinematicSample& s : samples) depth.push_back(s.depth_m), err.push_back(s.e_pos_m);
  const ErrorStats e = error_stats(depth, err, settle_m);
  m.mean_m = e.mean_m;
  m.std_m = e.std_m;
  m.max_m = e.max_m;
  m.samples = e.samples;
  m.settle_depth_m = e.settle_depth_m;
  return m;
}

namespace {
// The ideal needle's c: eq. (3) with no disturbance, measured exactly.
class IdealFeedback final : public CurvatureFeedbackSource {
 public:
  explicit IdealFeedback(const PbnModel& model) : model_(model) {}
  ptf::Curvature read(const Offsets& o) noexcept override { return model_.curvature(o); }
  void note_advance(double, double, const ptf::Curvature&, const Offsets&) noexcept override {}

 private:
  const PbnModel& model_;
};
}  // namespace

KinematicLoopResult run_kinematic_loop(const ReferencePath& path, const KinematicLoopConfig& cfg) {
  KinematicLoopResult res;
  PbnModel model;
  model.configure(cfg.controller.needle);
  IdealFeedback ideal(model);
  const double max_depth = cfg.insertion_m > 0.0 ? cfg.insertion_m : 1.1 * path.length_m();
  CycleRules rules;
  rules.max_depth_m = max_depth;
  rules.llc_tolerance_per_m = cfg.llc_tolerance_per_m;
  rules.max_ticks = cfg.max_llc_ticks;
  InsertionCycle seq;
  seq.configure(cfg.controller, &path, rules, ideal);
  const double h = cfg.controller.adrc.h_s;

  Eigen::Matrix4d X = path.start_pose();
  X.block<3, 1>(0, 3) += cfg.start_offset_m;
  Offsets s = Offsets::Zero();  // distal tip positions, all segments level at the start
  Offsets o = Offsets::Zero();
  double depth = 0.0, t = 0.0;
  const Eigen::Vector3d goal = path.end();
  seq.reset(model.curvature(o));

  std::size_t closest_chunk = 0;  // where the last nearest point was (ReferencePath::closest_point)
  auto record = [&](const ptf::Curvature& cd, const ptf::Curvature& c) {
    KinematicSample k;
    k.t_s = t;
    k.depth_m = depth;
    k.tip_m = X.block<3, 1>(0, 3);
    k.e_pos_m = path.closest_point(k.tip_m, closest_chunk).distance_m;
    k.cd = cd;
    k.c = c;
    k.o = o;
    k.insertion_m = seq.insertion_from_distal(s);
    res.samples.push_back(k);
  };
  record(ptf::Curvature::Zero(), model.curvature(o));

  for (;;) {
    const CycleStart& cs = seq.start(X, goal, depth);  // the stop rule, then Algorithm 1
    if (cs.done()) break;
    // The low-level loop at h while the tip is programmed (eq. 7-13); the offsets reach o^d at once.
    while (seq.tick(o, nullptr) != TickAction::kAdvance) {
      seq.observe_reached();
      o = seq.last_llc().qp.o;
    }
    const int ticks = seq.ticks();
    // Algorithm 2 from where the segments are to the final offsets, then the advance by m.
    const TipProgram prog = seq.controller().program(s, o);
    if (!prog.ok()) {
      ++res.permissibility_violations;
      o = relative_offsets(s);  // keep the configuration
    } else {
      s = prog.end_m;
    }
    res.max_offset_m = std::max(res.max_offset_m, o.maxCoeff());
    t += std::max(ticks * h, prog.programming_s);
    const ptf::Curvature c = model.curvature(o);
    const double adv = cs.advance_m;
    seq.begin_advance(depth, s);
    double done = 0.0;
    while (done < adv - 1e-15) {
      const double ds = std::min(cfg.sample_m, adv - done);
      X = ptf::advance(X, c, ds);  // eq. (1)-(2), exact for constant c
      done += ds;
      depth += ds;
      t += ds / cfg.controller.programming.nu_all_mps;
      record(seq.cd(), c);
    }
    s += Offsets::Constant(adv);
    seq.end_advance();
  }
  res.cycles = seq.counters().cycles;
  res.llc_ticks = seq.counters().llc_ticks;
  res.saturated_ticks = seq.counters().saturated_ticks;
  res.duration_s = t;
  res.metrics = tracking_metrics(res.samples, cfg.settle_m, (X.block<3, 1>(0, 3) - goal).norm());
  return res;
}

}  // namespace pbn
