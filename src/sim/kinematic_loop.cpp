#include "pbn/sim/kinematic_loop.hpp"

#include <algorithm>
#include <cmath>

#include "pbn/geometry/reference_path.hpp"
#include "pbn/sim/metrics.hpp"

namespace pbn {

TrackingMetrics tracking_metrics(const std::vector<KinematicSample>& samples, double settle_m, double target_m) {
  TrackingMetrics m;
  m.target_m = target_m;
  if (samples.empty()) return m;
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

KinematicLoopResult run_kinematic_loop(const ReferencePath& path, const KinematicLoopConfig& cfg) {
  KinematicLoopResult res;
  Controller ctl;
  ctl.configure(cfg.controller, &path);
  const PbnModel& model = ctl.model();
  const double m_step = cfg.controller.guidance.step_m;
  const double h = cfg.controller.adrc.h_s;

  Eigen::Matrix4d X = path.start_pose();
  X.block<3, 1>(0, 3) += cfg.start_offset_m;
  Offsets s = Offsets::Zero();  // distal tip positions, all segments level at the start
  Offsets o = Offsets::Zero();
  double depth = 0.0, t = 0.0;
  const Eigen::Vector3d goal = path.end();
  const double max_depth = cfg.insertion_m > 0.0 ? cfg.insertion_m : 1.1 * path.length_m();
  ctl.reset(model.curvature(o));

  auto record = [&](const ptf::Curvature& cd, const ptf::Curvature& c) {
    KinematicSample k;
    k.t_s = t;
    k.depth_m = depth;
    k.tip_m = X.block<3, 1>(0, 3);
    k.e_pos_m = path.closest_point(k.tip_m).distance_m;
    k.cd = cd;
    k.c = c;
    k.o = o;
    k.insertion_m = ctl.discrepancy().insertion_from_distal(s);
    res.samples.push_back(k);
  };
  record(ptf::Curvature::Zero(), model.curvature(o));

  while (depth < max_depth - 1e-12) {
    const Eigen::Vector3d p = X.block<3, 1>(0, 3), T = X.block<3, 1>(0, 0);
    const double to_plane = T.dot(goal - p);  // stop rule: the goal on the tip's normal plane
    if (to_plane <= 1e-9) break;
    const GuidanceResult& g = ctl.guide(X);  // Algorithm 1
    // The low-level loop at h while the tip is programmed (eq. 7-13).
    const ptf::Curvature cd_reach = ctl.qp().nearest_reachable(g.cd);
    int ticks = 0;
    for (; ticks < cfg.max_llc_ticks; ++ticks) {
      const ptf::Curvature c = model.curvature(o);
      if (ticks > 0 && (cd_reach - c).norm() < cfg.llc_tolerance_per_m) break;
      const LlcResult& r = ctl.llc_tick(c, o);
      if (r.qp.saturated) ++res.saturated_ticks;
      o = r.qp.o;
    }
    res.llc_ticks += ticks;
    // Algorithm 2 from where the segments are to the final offsets, then the advance by m.
    const TipProgram prog = ctl.program(s, o);
    if (!prog.ok()) {
      ++res.permissibility_violations;
      o = relative_offsets(s);  // keep the configuration
    } else {
      s = prog.end_m;
    }
    res.max_offset_m = std::max(res.max_offset_m, o.maxCoeff());
    t += std::max(ticks * h, prog.programming_s);
    const ptf::Curvature c = model.curvature(o);
    const double adv = std::min({m_step, max_depth - depth, to_plane});
    double done = 0.0;
    while (done < adv - 1e-15) {
      const double ds = std::min(cfg.sample_m, adv - done);
      X = ptf::advance(X, c, ds);  // eq. (1)-(2), exact for constant c
      done += ds;
      depth += ds;
      t += ds / cfg.controller.programming.nu_all_mps;
      record(g.cd, c);
    }
    s += Offsets::Constant(adv);
    ctl.discrepancy().accumulate(c, adv);
    ++res.cycles;
  }
  res.duration_s = t;
  res.metrics = tracking_metrics(res.samples, cfg.settle_m, (X.block<3, 1>(0, 3) - goal).norm());
  return res;
}

}  // namespace pbn
