#include "pbn/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <Eigen/Geometry>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "pbn/sensing/pipeline.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/control/target_prediction.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/number_format.hpp"
#include "pbn/sensing/curvature_feedback.hpp"
#include "pbn/sim/metrics.hpp"
#include "pbn/sim/needle_plant.hpp"
#include "pbn/sim/synthetic_insertion.hpp"
#include "pbn/units.hpp"

namespace pbn {
namespace {

using units::m_to_mm;

// curvature_feedback = "potential": the oracle the paper's simulation reads (a virtual FBG set at
// the tip); every other mode is the sensing's own, as on the bench.
template <typename Oracle>
class SimulatedFeedback final : public SensedCurvatureFeedback {
 public:
  explicit SimulatedFeedback(Oracle oracle) : oracle_(std::move(oracle)) {}
  ptf::Curvature read(const Offsets& o_current) noexcept override {
    return mode() == CurvatureFeedback::kPotential ? oracle_() : SensedCurvatureFeedback::read(o_current);
  }

 private:
  Oracle oracle_;
};

}  // namespace

SimResult simulate(const Scenario& sc, bool keep) {
  SimResult res;
  SimMetrics& M = res.metrics;
  const bool target_mode = sc.target.enabled;
  std::optional<ReferencePath> path;
  if (!target_mode) path.emplace(sc.build_path());

  PbnModel model;
  model.configure(sc.controller.needle);
  const double h = sc.controller.adrc.h_s;
  const double nu_all = sc.controller.programming.nu_all_mps;
  const double o_max = sc.controller.needle.o_max_m;
  const Eigen::Matrix4d entry = sc.start_pose();
  Rng rng(sc.sim.seed);

  // Goal and stop depth.
  Eigen::Vector3d target = sc.target.start_m;
  TargetPredictor predictor(sc.target.prediction);
  const Eigen::Vector3d path_end = target_mode ? Eigen::Vector3d::Zero() : path->end();
  const CycleRules rules = sc.cycle_rules(target_mode ? nullptr : &*path);
  const double max_depth = rules.max_depth_m;

  // Sensing, tared as on the bench (references off nominal by up to 0.2 nm).
  FbgForwardModel fwd;
  SensingPipeline pipe;
  std::optional<ReferenceWavelengths> loaded;
  if (!sc.reference_file.empty()) loaded = ReferenceWavelengths::load(sc.reference_file, sc.sensor);
  prepare_simulated_sensor(sc.sensor, sc.noise, entry, sc.sim.seed + 1, 50, fwd, pipe, loaded ? &*loaded : nullptr);
  res.fbg_reference = pipe.assigner().reference();
  InterrogatorSample sample;

  // The virtual FBG set at the tip for CurvatureFeedback::kPotential: the tip configuration's
  // curvature read through the same core strains, wavelength noise and eq. (17) fit.
  CurvatureFitter fitter;
  fitter.configure(sc.sensor);
  const double lambda_mid = 0.5 * (sc.sensor.nominal_nm(0, 0) + sc.sensor.nominal_nm(sc.sensor.fibers - 1, sc.sensor.gratings - 1));
  const double strain_sigma = units::pm_to_nm(sc.noise.wavelength_noise_pm) / (lambda_mid * sc.sensor.gauge_factor);
  const double mount0 = sc.sensor.fiber[0].mount_rad;
  const Eigen::Matrix2d to_needle = Eigen::Rotation2Dd(mount0).toRotationMatrix();
  ptf::Curvature last_potential_reading = ptf::Curvature::Zero();
  auto read_potential = [&](const ptf::Curvature& c_true) {
    std::array<double, kMaxCores> eps{};
    std::array<std::uint8_t, kMaxCores> ok{};
    for (int c = 0; c < sc.sensor.cores; ++c) {
      eps[static_cast<std::size_t>(c)] = fwd.core_strain(0, c, c_true) + strain_sigma * rng.normal();
      ok[static_cast<std::size_t>(c)] = sc.noise.dead_core[0] == c ? 0 : 1;
    }
    const CurvatureFit f = fitter.fit(eps, ok, std::max(strain_sigma, 1e-12));
    if (f.valid) last_potential_reading = to_needle * f.kappa_fiber;
    return last_potential_reading;
  };

  // Plant.
  Offsets s = Offsets::Zero();  // distal tip positions (arc length from the entry)
  double depth = 0.0, t = 0.0, next_sample_t = 0.0;
  NeedlePlant plant;
  plant.configure(sc.plant, model, entry, max_depth + 0.01, rng);
  auto potential = [&plant](const Offsets& s_pos, double depth) { return plant.potential(s_pos, depth); };
  const FbgForwardModel::ShapeFunction shape = plant.shape();
  const ptf::Frame& F = plant.tip();  // the true tip
  SimulatedFeedback feedback([&] { return read_potential(potential(s, depth)); });
  feedback.configure(sc.run.curvature_feedback, model, sc.run.residual_alpha, sc.run.adaptive, pipe, sc.run.reconstructed_prediction);
  InsertionCycle seq;
  seq.configure(sc.controller, target_mode ? nullptr : &*path, rules, feedback);
  const Controller& ctl = seq.controller();
  const double sample_dt = 1.0 / sc.run.sample_hz;
  ptf::Curvature cd = ptf::Curvature::Zero(), c_meas = ptf::Curvature::Zero();
  int phase = 0;
  std::vector<double> depths, errs, errs_true;
  {
    // A sample per sensor period: the advance takes max_depth / nu_all, and programming has
    // taken at most half of that again in every scenario here (the paper's: 48 s beside 120 s).
    // A longer run only grows the vectors as before; a very long one is not reserved past 200,000.
    const double rows = std::min(2e5, 1.5 * sc.run.sample_hz * max_depth / nu_all);
    const auto expected = static_cast<std::size_t>(rows) + 16;
    if (!target_mode) depths.reserve(expected), errs.reserve(expected), errs_true.reserve(expected);
    if (keep) res.trajectory.reserve(expected);
  }
  std::size_t recon_chunk = 0, true_chunk = 0;  // the path chunks of the last nearest points (ReferencePath::closest_point)

  auto note = [&](const std::string& what) {
    if (res.violations.size() < 20) {
      std::ostringstream os;
      os << "t = " << t << " s, depth " << m_to_mm(depth) << " mm: " << what;
      res.violations.push_back(os.str());
    }
  };
  // Physics self-check at an instant with positions p and velocities v.
  auto check_physics = [&](const Offsets& p, const Offsets& v, bool programming, double lead) {
    const PermissibilityCheck chk = check_permissibility(model, p, v);
    if (!chk.ok()) ++M.permissibility_violations, note(to_string(chk.verdict));
    if (programming && std::abs(p.maxCoeff() - lead) > kPermissibilityTolerance_m)
      ++M.permissibility_violations, note(to_string(Permissibility::kTipMoved));
    const Offsets o = relative_offsets(p);
    if (o.maxCoeff() > o_max + 1e-9) ++M.offset_violations, note("offset beyond o_max");
    // The offset-driven curvature must lie in b eta Pi [0, o_max]^4.
    const ptf::Curvature k = model.curvature(o);
    if (ctl.qp().config().method == QpMethod::kExact && (ctl.qp().nearest_reachable(k) - k).norm() > 1e-9)
      ++M.reachability_violations, note("curvature outside the reachable set");
    M.max_offset_m = std::max(M.max_offset_m, o.maxCoeff());
  };
  // Interrogator samples due up to time t_end, with segment positions from pos_at(time).
  auto sense_until = [&](double t_end, const auto& pos_at) {
    while (next_sample_t < t_end - 1e-12) {
      const Offsets p = pos_at(next_sample_t);
      if (sc.sim.temperature_drift_K_per_min != 0.0) {  // the gratings warm or cool after the tare
        FbgNoiseConfig drifting = sc.noise;
        drifting.temperature_offset_K += sc.sim.temperature_drift_K_per_min * next_sample_t / 60.0;
        fwd.set_noise(drifting);
      }
      fwd.sample(shape, p, sample);
      const ShapeEstimate& e = pipe.update(sample, p, next_sample_t);
      feedback.on_estimate(e);
      SimSample row;
      row.t_s = next_sample_t;
      row.depth_m = p.maxCoeff();
      row.tip_m = F.p;
      row.recon_m = e.tip_pose.block<3, 1>(0, 3);
      if (!target_mode) {
        row.e_pos_m = path->closest_point(row.recon_m, recon_chunk).distance_m;
        row.e_pos_true_m = path->closest_point(row.tip_m, true_chunk).distance_m;
        depths.push_back(row.depth_m);
        errs.push_back(row.e_pos_m);
        errs_true.push_back(row.e_pos_true_m);
      }
      row.cd = cd;
      row.c_meas = c_meas;
      row.c_true = potential(p, row.depth_m);
      row.o = relative_offsets(p);
      row.insertion = seq.insertion_from_distal(p);
      if (target_mode) row.target_m = target;
      row.phase = phase;
      if (keep) res.trajectory.push_back(row);
      next_sample_t += sample_dt;
    }
  };

  last_potential_reading = potential(s, 0.0);
  seq.reset(last_potential_reading);
  for (;;) {
    const Eigen::Matrix4d pose_est = sc.sim.pose_feedback == PoseFeedback::kTrue ? F.pose() : pipe.estimate().tip_pose;
    const Eigen::Vector3d goal = target_mode ? target : path_end;
    // Target mode: the target read once per cycle, optionally extrapolated.
    const Eigen::Vector3d aim = target_mode ? predictor.aim(target, pose_est.block<3, 1>(0, 3), depth) : target;
    const CycleStart& cs = seq.start(pose_est, goal, depth, target_mode ? &aim : nullptr);  // stop rule, Algorithm 1
    if (cs.done()) {
      M.stopped_by_rule = cs.stop == CycleStop::kGoalReached;
      break;
    }
    cd = seq.cd();

    // The low-level loop every h while the tip is programmed (eq. 7-13, Algorithm 2).
    phase = 0;
    const double lead = s.maxCoeff();
    for (;;) {
      const Offsets o_before = relative_offsets(s);
      const TickAction action = seq.tick(o_before, &s);
      c_meas = seq.c_meas();
      if (action == TickAction::kAdvance) break;
      const TipProgram& prog = seq.last_program();
      Offsets s_new = s;
      if (action == TickAction::kRefused) {
        ++M.permissibility_violations;
        note(std::string("tip program refused: ") + to_string(prog.status) + ", " + to_string(prog.violation.verdict));
        sense_until(t + h, [&](double) { return s; });
      } else {
        const double t0 = t;
        sense_until(t + h, [&](double tau) {
          Offsets p, v;
          ctl.programmer().state_at(prog, std::min(tau - t0, prog.programming_s), p, v);
          return p;
        });
        Offsets v;
        ctl.programmer().state_at(prog, std::min(h, prog.programming_s), s_new, v);
        check_physics(s_new, v, true, lead);
      }
      seq.observe(relative_offsets(s_new), action == TickAction::kCommand);
      s = s_new;
      t += h;
    }

    // The advance of all segments by m at nu_all (the last one shortened to the goal's plane).
    phase = 1;
    const double adv = cs.advance_m;
    const double ds_nominal = nu_all * sample_dt;
    const int n_sub = std::max(1, static_cast<int>(std::ceil(adv / ds_nominal - 1e-9)));
    const double ds = adv / n_sub;
    const double z0 = F.p.z();
    seq.begin_advance(depth, s);  // the lead-out and the estimator learn what is steered with
    for (int k = 0; k < n_sub; ++k) {
      plant.advance(potential(s, depth), ds);
      const Offsets s0 = s;
      s += Offsets::Constant(ds);
      depth += ds;
      const double t0 = t;
      t += ds / nu_all;
      sense_until(t, [&](double tau) { return s0 + Offsets::Constant(nu_all * (tau - t0)); });
      check_physics(s, Offsets::Constant(nu_all), false, 0.0);
    }
    seq.end_advance();
    M.advance_s += adv / nu_all;
    if (target_mode)
      target +=
          sc.target.ratio * (F.p.z() - z0) * Eigen::Vector3d(std::cos(sc.target.direction_rad), std::sin(sc.target.direction_rad), 0.0);
  }
  M.cycles = seq.counters().cycles;
  M.llc_ticks = seq.counters().llc_ticks;
  M.saturated_ticks = seq.counters().saturated_ticks;
  M.programming_s = seq.counters().programming_s;
  // One last sample at the final pose.
  sense_until(t + 1e-9 + sample_dt, [&](double) { return s; });

  M.curvature_feedback = sc.run.curvature_feedback;
  M.reconstructed_prediction = sc.run.reconstructed_prediction;
  M.guidance_law = seq.controller().nlgl().config().law;
  M.sphere_radius_m = seq.controller().nlgl().sphere_radius_m();
  M.duration_s = t;
  M.depth_m = depth;
  M.sensing = pipe.counters();
  const Eigen::Vector3d recon = pipe.estimate().tip_pose.block<3, 1>(0, 3);
  const Eigen::Vector3d goal = target_mode ? target : path_end;
  M.goal_distance_m = (recon - goal).norm();
  M.true_goal_distance_m = (F.p - goal).norm();
  M.target_m = target_mode ? M.goal_distance_m : path->closest_point(recon).distance_m;
  M.true_target_m = target_mode ? M.true_goal_distance_m : path->closest_point(F.p).distance_m;
  if (target_mode) {
    M.mean_m = M.std_m = M.max_m = M.true_mean_m = M.true_std_m = M.true_max_m = std::numeric_limits<double>::quiet_NaN();
    M.time_mean_m = M.time_std_m = M.time_max_m = M.true_time_mean_m = M.true_time_std_m = M.true_time_max_m = M.mean_m;
  } else {
    const ErrorStats e = error_stats(depths, errs, sc.run.settle_m), et = error_stats(depths, errs_true, sc.run.settle_m);
    M.mean_m = e.mean_m, M.std_m = e.std_m, M.max_m = e.max_m;
    M.true_mean_m = et.mean_m, M.true_std_m = et.std_m, M.true_max_m = et.max_m;
    M.time_mean_m = e.time_mean_m, M.time_std_m = e.time_std_m, M.time_max_m = e.time_max_m;
    M.true_time_mean_m = et.time_mean_m, M.true_time_std_m = et.time_std_m, M.true_time_max_m = et.time_max_m;
    M.settle_depth_m = et.settle_depth_m;
    M.recon_settle_depth_m = e.settle_depth_m;
    if (et.settle_depth_m >= 0.0) {
      const ErrorStats es = error_stats(depths, errs_true, et.settle_depth_m);
      M.settled_mean_m = es.mean_m;
      M.settled_max_m = es.max_m;
    }
  }
  return res;
}

void write_metrics(JsonWriter& w, const SimMetrics& m, bool target_mode, const char* key) {
  auto mm = [&](const char* k, double v) { w.number(k, m_to_mm(v)); };
  auto mm_or_null = [&](const char* k, double v) { v < 0 ? w.null(k) : w.number(k, m_to_mm(v)); };
  w.begin_object(key).string("mode", target_mode ? "target" : "path").string("curvature_feedback", to_string(m.curvature_feedback));
  if (m.curvature_feedback == CurvatureFeedback::kReconstructed)
    w.string("reconstructed_prediction", to_string(m.reconstructed_prediction));
  w.string("guidance_law", to_string(m.guidance_law)).number("sphere_radius_mm", m_to_mm(m.sphere_radius_m));
  mm("mean_mm", m.mean_m), mm("std_mm", m.std_m), mm("max_mm", m.max_m), mm("target_mm", m.target_m);
  mm("goal_distance_mm", m.goal_distance_m);
  mm("true_mean_mm", m.true_mean_m), mm("true_std_mm", m.true_std_m), mm("true_max_mm", m.true_max_m);
  mm("true_target_mm", m.true_target_m), mm("true_goal_distance_mm", m.true_goal_distance_m);
  mm("time_mean_mm", m.time_mean_m), mm("time_std_mm", m.time_std_m), mm("time_max_mm", m.time_max_m);
  mm("true_time_mean_mm", m.true_time_mean_m), mm("true_time_std_mm", m.true_time_std_m), mm("true_time_max_mm", m.true_time_max_m);
  w.number("duration_s", m.duration_s).number("programming_s", m.programming_s).number("advance_s", m.advance_s);
  w.integer("cycles", m.cycles).integer("llc_ticks", m.llc_ticks).integer("saturated_ticks", m.saturated_ticks);
  mm("depth_mm", m.depth_m), mm("max_offset_mm", m.max_offset_m);
  w.integer("permissibility_violations", m.permissibility_violations).integer("offset_violations", m.offset_violations);
  w.integer("reachability_violations", m.reachability_violations);
  mm_or_null("settle_depth_mm", m.settle_depth_m), mm("settled_mean_mm", m.settled_mean_m), mm("settled_max_mm", m.settled_max_m);
  mm_or_null("recon_settle_depth_mm", m.recon_settle_depth_m);
  w.boolean("stopped_by_rule", m.stopped_by_rule);
  w.begin_object("sensing")
      .integer("samples", static_cast<long long>(m.sensing.samples))
      .integer("rejected_samples", static_cast<long long>(m.sensing.rejected_samples))
      .integer("invalid_sets", static_cast<long long>(m.sensing.invalid_sets))
      .integer("missing_peaks", static_cast<long long>(m.sensing.peaks.missing))
      .integer("unassigned_peaks", static_cast<long long>(m.sensing.peaks.unassigned))
      .end_object();
  w.end_object();
}

std::string metrics_json(const SimMetrics& m, bool target_mode) {
  JsonWriter w;
  write_metrics(w, m, target_mode);
  return w.str();
}

namespace {
constexpr std::size_t kMaxCsvRow = 448;  // 27 numbers of at most 14 characters, their commas and the phase

// trajectory.csv appended to o, handed to sink (a callable taking o, which may empty it) before a
// row whenever o holds flush_at bytes, and at the end.
template <class Sink>
void format_trajectory_csv(const std::vector<SimSample>& rows, std::string& o, std::size_t flush_at, const Sink& sink) {
  constexpr int kPrecision = 7;  // significant digits, as the stream's precision(7) gave
  o += "t_s,depth_mm,tip_x_mm,tip_y_mm,tip_z_mm,recon_x_mm,recon_y_mm,recon_z_mm,e_pos_mm,e_pos_true_mm,"
       "cd1_per_m,cd2_per_m,c1_meas_per_m,c2_meas_per_m,c1_true_per_m,c2_true_per_m,"
       "o1_mm,o2_mm,o3_mm,o4_mm,l1_mm,l2_mm,l3_mm,l4_mm,target_x_mm,target_y_mm,target_z_mm,phase\n";
  auto num = [&](double v) {
    o += ',';
    append_general(o, v, kPrecision);
  };
  for (const SimSample& r : rows) {
    if (o.size() >= flush_at) sink(o);
    append_general(o, r.t_s, kPrecision);
    num(m_to_mm(r.depth_m));
    for (int i = 0; i < 3; ++i) num(m_to_mm(r.tip_m(i)));
    for (int i = 0; i < 3; ++i) num(m_to_mm(r.recon_m(i)));
    num(m_to_mm(r.e_pos_m));
    num(m_to_mm(r.e_pos_true_m));
    for (const ptf::Curvature* c : {&r.cd, &r.c_meas, &r.c_true}) num(c->x()), num(c->y());
    for (int i = 0; i < 4; ++i) num(m_to_mm(r.o(i)));
    for (int i = 0; i < 4; ++i) num(m_to_mm(r.insertion(i)));
    for (int i = 0; i < 3; ++i) {
      o += ',';
      if (std::isfinite(r.target_m(i))) append_general(o, m_to_mm(r.target_m(i)), 6);  // empty in path mode
    }
    o += r.phase == 0 ? ",programming\n" : ",advancing\n";
  }
  sink(o);
}
}  // namespace

std::string trajectory_csv(const std::vector<SimSample>& rows) {
  std::string o;
  o.reserve(256 * (rows.size() + 1));  // a row is about 215 characters
  format_trajectory_csv(rows, o, std::numeric_limits<std::size_t>::max(), [](std::string&) {});
  return o;
}

void write_trajectory_csv(const std::string& file, const std::vector<SimSample>& rows) {
  constexpr std::size_t kBuffer = 64 * 1024;
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (f == nullptr) throw std::runtime_error(file + ": cannot write");
  std::string o;
  o.reserve(kBuffer + kMaxCsvRow);
  bool ok = true;
  format_trajectory_csv(rows, o, kBuffer, [&](std::string& text) {
    ok = ok && std::fwrite(text.data(), 1, text.size(), f) == text.size();
    text.clear();
  });
  ok = std::fclose(f) == 0 && ok;
  if (!ok) throw std::runtime_error(file + ": cannot write");
}

}  // namespace pbn
