#include "pbn/config/scenario.hpp"

#include <toml++/toml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "pbn/paper.hpp"
#include "pbn/units.hpp"
#include "pbn/config/toml_reader.hpp"

namespace pbn {
namespace {

using config::Reader;

using units::deg_to_rad;
using units::m_to_mm;
using units::mm_to_m;
using units::rad_to_deg;

constexpr double kBig = 1e9;

}  // namespace

Scenario default_scenario() {
  Scenario s;
  s.sections = paper::table2_sections();
  s.start_offset_m = Eigen::Vector3d(1.5e-3, 1.5e-3, 0.0);
  s.controller = paper::table4_ladrc();
  s.controller.guidance.law = GuidanceLaw::kAuto;  // from the needle's authority (Controller::configure)
  s.noise.wavelength_noise_pm = 2.0;
  s.sensor.wavelength_noise_pm = 2.0;
  // The lead-out drawn with the curvature the controller steered with (the tip set cannot see it).
  s.sensor.lead_out_from_steering = true;
  return s;
}

ReferencePath Mission::build_path() const {
  if (!csv.empty()) return ReferencePath::from_csv(csv, sample_m);
  return ReferencePath::from_sections(sections, paper::start_pose(), sample_m);
}

double Mission::max_depth_m(const ReferencePath* path) const {
  if (run.insertion_m > 0.0) return run.insertion_m;
  if (path != nullptr) return 1.1 * path->length_m();
  return 1.3 * (target.start_m - start_pose().block<3, 1>(0, 3)).norm() + 0.02;
}

CycleRules Mission::cycle_rules(const ReferencePath* path) const {
  CycleRules r;
  r.max_depth_m = max_depth_m(path);
  r.llc_tolerance_per_m = run.llc_tolerance_per_m;
  r.llc_min_s = run.llc_min_s;
  r.max_programming_s = run.max_programming_s;
  return r;
}

NoGoZones Mission::no_go_zones() const {
  NoGoZones z;
  z.configure(safety.zones, safety.needle_radius_m, safety.margin_m);
  return z;
}

Eigen::Matrix4d Mission::start_pose() const {
  // Sections and targets start at the paper's pose; a CSV path at its own first chord.
  Eigen::Matrix4d X = !target.enabled && !csv.empty() ? build_path().start_pose() : paper::start_pose();
  if (has_heading) {
    const Eigen::Matrix3d R = X.topLeftCorner<3, 3>();
    const Eigen::Matrix3d rot =
        (Eigen::AngleAxisd(heading_rad.x(), Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(heading_rad.y(), Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();  // body axes: y = N1, z = N2
    X.topLeftCorner<3, 3>() = R * rot;
  }
  X.topRightCorner<3, 1>() += start_offset_m;
  return X;
}

void validate(const Mission& s) {
  s.sensor.validate();
  {
    PbnModel model;
    model.configure(s.controller.needle);
    GainBiasEstimator probe;
    probe.configure(model, s.run.adaptive);  // names sensor.adaptive_* and its range
  }
  if (s.target.enabled) {
    Controller c;
    c.configure(s.controller, nullptr);
    (void)s.no_go_zones();
    return;
  }
  const ReferencePath path = s.build_path();
  {
    Controller c;
    c.configure(s.controller, &path);
    if (s.run.settle_m >= path.length_m())
      throw std::invalid_argument("run.settle_mm must be below the path length " + Reader::fmt(m_to_mm(path.length_m())) + " mm");
  }
  const NoGoZones zones = s.no_go_zones();
  if (!zones.empty()) {
    for (std::size_t i = 0; i + 1 < path.size(); ++i) {
      const NoGoHit h = zones.check_capsule(path.point(i), path.point(i + 1), zones.capsule_radius_m());
      if (h.hit)
        throw std::invalid_argument(
            "safety.zone[" + std::to_string(h.zone) + "] (\"" + zones.zones()[static_cast<std::size_t>(h.zone)].name +
            "\"): the reference path passes within the needle radius + margin of it at s = " + Reader::fmt(m_to_mm(path.arc_length(i))) +
            " mm");
    }
  }
}

void validate(const Scenario& s) {
  validate(s.mission());
  if (!(s.plant.b > 0.0)) throw std::invalid_argument("needle.b must be > 0");
  const StabilityReport rep = analyse_stability(s.controller.adrc, s.plant.b / s.controller.adrc.b0);
  if (!rep.discrete_stable)
    throw std::invalid_argument("needle.b: the true gain b / b0 = " + Reader::fmt(s.plant.b / s.controller.adrc.b0) +
                                " makes the sampled loop unstable (spectral radius " + Reader::fmt(rep.spectral_radius) +
                                " >= 1; Appendix test at h)");
}

Scenario parse_scenario(const std::string& text, const std::string& name, const std::string& base_dir) {
  const toml::table root = config::parse_toml(text, name);
  Reader r(root, name);
  r.check_keys(root, "", {"path", "start", "target", "needle", "controller", "sensor", "disturbance", "run", "safety"});
  Scenario s = default_scenario();
  s.file = name;

  // [path]
  const toml::table* path = r.table("path", {"sections", "csv", "sample_mm"});
  const toml::table* target = r.table("target", {"start_mm", "direction_deg", "ratio", "predict"});
  if (path == nullptr && target == nullptr) r.fail(nullptr, "needs a [path] (sections or csv) or a [target]");
  if (path != nullptr && target != nullptr) r.fail(root.get("target"), "[path] and [target] are exclusive: follow a path or hit a target");
  double v = 0.0;
  if (path != nullptr) {
    if (r.number(path, "path", "sample_mm", v, 0.0, 5.0, true)) s.sample_m = mm_to_m(v);
    const toml::node* secs = path->get("sections");
    std::string csv;
    const bool has_csv = r.string(path, "path", "csv", csv, {});
    if ((secs != nullptr) == has_csv) r.fail(path->get(has_csv ? "csv" : "sections"), "[path] needs exactly one of sections or csv");
    if (has_csv) {
      s.sections.clear();
      s.csv = csv.empty() || csv[0] == '/' ? csv : base_dir + "/" + csv;
    } else {
      const toml::array* arr = secs->as_array();
      if (arr == nullptr || arr->empty()) r.fail(secs, "path.sections must be a non-empty array of tables");
      s.sections.clear();
      for (std::size_t i = 0; i < arr->size(); ++i) {
        const toml::table* t = arr->get(i)->as_table();
        const std::string p = "path.sections[" + std::to_string(i) + "]";
        if (t == nullptr) r.fail(arr->get(i), p + " must be a table { length_mm, curvature_per_m, plane_deg }");
        r.check_keys(*t, p, {"length_mm", "curvature_per_m", "plane_deg"});
        PathSection sec;
        if (!r.number(t, p, "length_mm", v, 0.0, 10000.0, true)) r.fail(arr->get(i), p + ".length_mm is required");
        sec.length_m = mm_to_m(v);
        if (r.number(t, p, "curvature_per_m", v, 0.0, 1000.0)) sec.curvature_per_m = v;
        if (r.number(t, p, "plane_deg", v, -3600.0, 3600.0)) sec.plane_rad = deg_to_rad(v);
        s.sections.push_back(sec);
      }
    }
  } else {
    s.sections.clear();
    s.target.enabled = true;
    double p[3];
    if (!r.numbers(target, "target", "start_mm", p, 3, -kBig, kBig)) r.fail(root.get("target"), "target.start_mm is required");
    s.target.start_m = Eigen::Vector3d(mm_to_m(p[0]), mm_to_m(p[1]), mm_to_m(p[2]));
    if (r.number(target, "target", "direction_deg", v, -3600.0, 3600.0)) s.target.direction_rad = deg_to_rad(v);
    r.number(target, "target", "ratio", s.target.ratio, 0.0, 10.0);
    if (const toml::node* n = target->get("predict"); n != nullptr && n->is_boolean()) {
      // Files from before the intercept: true was the one-cycle extrapolation, false the paper's.
      s.target.prediction = n->as_boolean()->get() ? TargetPrediction::kOneCycle : TargetPrediction::kNone;
    } else {
      std::string str;
      if (r.string(target, "target", "predict", str, {"none", "one_cycle", "intercept"}))
        s.target.prediction = str == "none"        ? TargetPrediction::kNone
                              : str == "one_cycle" ? TargetPrediction::kOneCycle
                                                   : TargetPrediction::kIntercept;
    }
    s.start_offset_m.setZero();
  }

  // [start]
  if (const toml::table* st = r.table("start", {"offset_mm", "heading_deg"})) {
    double p[3];
    if (r.numbers(st, "start", "offset_mm", p, 3, -1000.0, 1000.0))
      s.start_offset_m = Eigen::Vector3d(mm_to_m(p[0]), mm_to_m(p[1]), mm_to_m(p[2]));
    double h[2];
    if (r.numbers(st, "start", "heading_deg", h, 2, -180.0, 180.0)) {
      s.has_heading = true;
      s.heading_rad = Eigen::Vector2d(deg_to_rad(h[0]), deg_to_rad(h[1]));
    }
  }

  // [needle]
  if (const toml::table* nd =
          r.table("needle", {"eta_per_m_per_mm", "o_max_mm", "b", "centroid_radius_mm", "bending_deg", "position_deg"})) {
    PbnConfig& n = s.controller.needle;
    if (r.number(nd, "needle", "eta_per_m_per_mm", v, 0.0, 1000.0, true)) n.eta_per_m2 = units::per_m_per_mm_to_per_m2(v);
    if (r.number(nd, "needle", "o_max_mm", v, 0.0, 1000.0, true)) n.o_max_m = mm_to_m(v);
    r.number(nd, "needle", "b", s.plant.b, 0.0, 100.0, true);
    if (r.number(nd, "needle", "centroid_radius_mm", v, 0.0, 50.0)) n.centroid_radius_m = mm_to_m(v);
    double a[4];
    if (r.numbers(nd, "needle", "bending_deg", a, 4, -720.0, 720.0))
      for (int i = 0; i < 4; ++i) n.bending_rad[static_cast<std::size_t>(i)] = deg_to_rad(a[i]);
    if (r.numbers(nd, "needle", "position_deg", a, 4, -720.0, 720.0))
      for (int i = 0; i < 4; ++i) n.position_rad[static_cast<std::size_t>(i)] = deg_to_rad(a[i]);
  }

  // [controller]
  if (const toml::table* ct = r.table("controller", {"kind",
                                                     "sphere_radius_mm",
                                                     "kp",
                                                     "h_s",
                                                     "step_mm",
                                                     "omega_o",
                                                     "eso_gains",
                                                     "alpha1",
                                                     "alpha2",
                                                     "delta",
                                                     "beta1",
                                                     "beta2",
                                                     "zeta2_update",
                                                     "b0",
                                                     "qp_method",
                                                     "q_diag",
                                                     "qp_target",
                                                     "qp_base",
                                                     "nu_s_mm_s",
                                                     "nu_all_mm_s",
                                                     "overlap_phases",
                                                     "guidance",
                                                     "authority_fraction",
                                                     "authority_follows_gain",
                                                     "sphere_radius_max_mm",
                                                     "guidance_law",
                                                     "sphere_at_least_step"})) {
    ControllerConfig& c = s.controller;
    std::string str;
    if (r.string(ct, "controller", "kind", str, {"ladrc", "nadrc"})) {
      if (str == "nadrc" && c.adrc.kind != EsoKind::kNonlinear) {
        const PbnConfig needle = c.needle;
        const GuidanceLaw law = c.guidance.law;
        c = paper::table4_nadrc();  // the paper's NADRC defaults
        c.needle = needle;
        c.guidance.law = law;
      }
      c.adrc.kind = str == "nadrc" ? EsoKind::kNonlinear : EsoKind::kLinear;
    }
    if (r.number(ct, "controller", "sphere_radius_mm", v, 0.0, 1000.0, true)) c.guidance.sphere_radius_m = mm_to_m(v);
    if (r.number(ct, "controller", "step_mm", v, 0.0, 100.0, true)) c.guidance.step_m = mm_to_m(v);
    r.number(ct, "controller", "kp", c.adrc.kp, 0.0, 1000.0, true);
    r.number(ct, "controller", "h_s", c.adrc.h_s, 0.0, 10.0, true);
    r.number(ct, "controller", "b0", c.adrc.b0, 0.0, 100.0, true);
    r.number(ct, "controller", "omega_o", c.adrc.omega_o, 0.0, 1000.0, true);
    if (r.string(ct, "controller", "eso_gains", str, {"paper", "bandwidth"}))
      c.adrc.linear_gains = str == "paper" ? LinearEsoGains::kPaper : LinearEsoGains::kBandwidth;
    r.number(ct, "controller", "alpha1", c.adrc.alpha1, 0.0, 1.0, true, true);
    r.number(ct, "controller", "alpha2", c.adrc.alpha2, 0.0, 1.0, true, true);
    r.number(ct, "controller", "delta", c.adrc.delta_per_m, 0.0, 1000.0, true);
    r.number(ct, "controller", "beta1", c.adrc.beta1_n, 0.0, 1000.0, true);
    r.number(ct, "controller", "beta2", c.adrc.beta2_n, 0.0, 1e6);
    if (r.string(ct, "controller", "zeta2_update", str, {"as_written", "scaled_by_h"}))
      c.adrc.zeta2_update = str == "as_written" ? NonlinearZeta2Update::kAsWritten : NonlinearZeta2Update::kScaledByH;
    if (r.string(ct, "controller", "qp_method", str, {"exact", "nlopt"}))
      c.qp.method = str == "exact" ? QpMethod::kExact : QpMethod::kNlopt;
    double q[4];
    if (r.numbers(ct, "controller", "q_diag", q, 4, 1e-9, 1e9)) c.qp.Q = Eigen::Vector4d(q[0], q[1], q[2], q[3]).asDiagonal();
    if (r.string(ct, "controller", "qp_target", str, {"c_plus_h_u", "c_plus_u"}))
      c.qp_increment = str == "c_plus_h_u" ? QpIncrement::kHTimesU : QpIncrement::kU;
    if (r.string(ct, "controller", "qp_base", str, {"feedback", "commanded"}))
      c.qp_base = str == "feedback" ? QpTargetBase::kFeedback : QpTargetBase::kCommanded;
    if (r.number(ct, "controller", "nu_s_mm_s", v, 0.0, 1000.0, true)) c.programming.nu_s_mps = mm_to_m(v);
    if (r.number(ct, "controller", "nu_all_mm_s", v, 0.0, 1000.0, true)) c.programming.nu_all_mps = mm_to_m(v);
    r.boolean(ct, "controller", "overlap_phases", c.programming.overlap_phases);
    if (r.string(ct, "controller", "guidance", str, {"saturation_aware", "paper"}) && str == "paper") c.authority_fraction = 0.0;
    if (r.number(ct, "controller", "authority_fraction", v, 0.0, 1.0, true)) {
      std::string g;
      if (r.string(ct, "controller", "guidance", g, {}) && g == "paper")
        r.fail(ct->get("authority_fraction"), "controller.authority_fraction needs guidance = \"saturation_aware\"");
      c.authority_fraction = v;
    }
    if (r.number(ct, "controller", "sphere_radius_max_mm", v, 0.0, 1000.0)) c.guidance.sphere_radius_max_m = mm_to_m(v);
    if (r.string(ct, "controller", "guidance_law", str, {"auto", "twist", "arc", "cross_track"}))
      c.guidance.law = str == "twist"         ? GuidanceLaw::kTwist
                       : str == "arc"         ? GuidanceLaw::kArc
                       : str == "cross_track" ? GuidanceLaw::kCrossTrack
                                              : GuidanceLaw::kAuto;
    r.boolean(ct, "controller", "sphere_at_least_step", c.guidance.sphere_at_least_step);
    r.boolean(ct, "controller", "authority_follows_gain", c.authority_follows_gain);
  }

  // [sensor]
  if (const toml::table* se = r.table("sensor", {"wavelength_noise_pm",
                                                 "temperature_offset_K",
                                                 "drop_probability",
                                                 "spurious_per_channel",
                                                 "dead_core",
                                                 "grating_average",
                                                 "lead_out_mm",
                                                 "memory_cell_mm",
                                                 "memory_length_mm",
                                                 "memory_process_noise",
                                                 "memory_update_spacing_mm",
                                                 "memory_first_pass",
                                                 "curvature_feedback",
                                                 "residual_alpha",
                                                 "reconstructed_prediction",
                                                 "adaptive_memory_mm",
                                                 "adaptive_spacing_mm",
                                                 "adaptive_gain_min",
                                                 "adaptive_gain_max",
                                                 "adaptive_min_excitation_per_m",
                                                 "adaptive_measurement_sigma_per_m",
                                                 "adaptive_revalue_bend",
                                                 "pose_feedback",
                                                 "lead_out_from_steering",
                                                 "assignment_model_uncertainty",
                                                 "assignment_step_tolerance_mm",
                                                 "temperature_drift_K_per_min",
                                                 "reference_file"})) {
    if (r.number(se, "sensor", "wavelength_noise_pm", v, 0.0, 1000.0)) {
      s.noise.wavelength_noise_pm = v;
      s.sensor.wavelength_noise_pm = std::max(v, 0.1);
    }
    r.number(se, "sensor", "temperature_offset_K", s.noise.temperature_offset_K, -100.0, 100.0);
    r.number(se, "sensor", "temperature_drift_K_per_min", s.sim.temperature_drift_K_per_min, -10.0, 10.0);
    r.number(se, "sensor", "drop_probability", s.noise.drop_probability, 0.0, 1.0, false, true);
    r.number(se, "sensor", "spurious_per_channel", s.noise.spurious_per_channel, 0.0, 100.0);
    double d[4];
    if (r.numbers(se, "sensor", "dead_core", d, 4, -1.0, kMaxCores - 1))
      for (int i = 0; i < 4; ++i) s.noise.dead_core[static_cast<std::size_t>(i)] = static_cast<int>(d[i]);
    r.boolean(se, "sensor", "grating_average", s.sensor.grating_reads_mean);
    r.boolean(se, "sensor", "lead_out_from_steering", s.sensor.lead_out_from_steering);
    r.number(se, "sensor", "assignment_model_uncertainty", s.sensor.assignment_model_uncertainty, 0.0, 2.0);
    if (r.number(se, "sensor", "assignment_step_tolerance_mm", v, 0.0, 1.0)) s.sensor.assignment_step_tolerance_m = mm_to_m(v);
    std::string ref;
    if (r.string(se, "sensor", "reference_file", ref, {})) {
      s.reference_file = ref.empty() || ref[0] == '/' ? ref : base_dir + "/" + ref;
      try {
        ReferenceWavelengths::load(s.reference_file, s.sensor);
      } catch (const std::exception& e) {
        r.fail(se->get("reference_file"), std::string("sensor.reference_file: ") + e.what());
      }
    }
    if (r.number(se, "sensor", "lead_out_mm", v, 0.0, 100.0)) s.sensor.lead_out_m = mm_to_m(v);
    if (r.number(se, "sensor", "memory_cell_mm", v, 0.0, 5.0, true)) s.sensor.memory_cell_m = mm_to_m(v);
    if (r.number(se, "sensor", "memory_length_mm", v, 0.0, 5000.0, true)) s.sensor.memory_length_m = mm_to_m(v);
    r.number(se, "sensor", "memory_process_noise", s.sensor.memory_process_noise, 0.0, 1e6);
    if (r.number(se, "sensor", "memory_update_spacing_mm", v, 0.0, 5.0)) s.sensor.memory_update_spacing_m = mm_to_m(v);
    r.boolean(se, "sensor", "memory_first_pass", s.sensor.memory_first_pass);
    std::string str;
    if (r.string(se, "sensor", "curvature_feedback", str, {"potential", "reconstructed", "model_corrected", "adaptive"}))
      s.run.curvature_feedback = str == "potential"       ? CurvatureFeedback::kPotential
                                 : str == "reconstructed" ? CurvatureFeedback::kReconstructed
                                 : str == "adaptive"      ? CurvatureFeedback::kAdaptive
                                                          : CurvatureFeedback::kModelCorrected;
    GainBiasEstimatorConfig& ad = s.run.adaptive;
    if (r.number(se, "sensor", "adaptive_memory_mm", v, 1.0, 10000.0)) ad.memory_m = mm_to_m(v);
    if (r.number(se, "sensor", "adaptive_spacing_mm", v, 0.0, 10.0, true)) ad.spacing_m = mm_to_m(v);
    r.number(se, "sensor", "adaptive_gain_min", ad.b_min, 0.0, 1.0, true, true);
    r.number(se, "sensor", "adaptive_gain_max", ad.b_max, 1.0, 100.0, true);
    r.number(se, "sensor", "adaptive_min_excitation_per_m", ad.min_excitation_per_m, 0.0, 100.0);
    r.number(se, "sensor", "adaptive_measurement_sigma_per_m", ad.measurement_sigma_per_m, 0.0, 100.0, true);
    r.boolean(se, "sensor", "adaptive_revalue_bend", ad.revalue_bend);
    r.number(se, "sensor", "residual_alpha", s.run.residual_alpha, 0.0, 1.0, true);
    if (r.string(se, "sensor", "reconstructed_prediction", str, {"smith_fitted", "smith", "none"}))
      s.run.reconstructed_prediction = str == "none"    ? ReconstructedPrediction::kNone
                                       : str == "smith" ? ReconstructedPrediction::kSmith
                                                        : ReconstructedPrediction::kSmithFitted;
    if (r.string(se, "sensor", "pose_feedback", str, {"reconstructed", "true"}))
      s.sim.pose_feedback = str == "true" ? PoseFeedback::kTrue : PoseFeedback::kReconstructed;
  }

  // [disturbance]
  if (const toml::table* di = r.table(
          "disturbance", {"bias_per_m", "bias_correlation_mm", "layer_depth_mm", "layer_step_per_m", "layer_b", "tendon_per_m_per_mm"})) {
    r.number(di, "disturbance", "bias_per_m", s.plant.bias_per_m, 0.0, 1000.0);
    if (r.number(di, "disturbance", "bias_correlation_mm", v, 0.0, 1e6, true)) s.plant.bias_correlation_m = mm_to_m(v);
    if (r.number(di, "disturbance", "layer_depth_mm", v, 0.0, 1e5)) s.plant.layer_depth_m = mm_to_m(v);
    double st[2];
    if (r.numbers(di, "disturbance", "layer_step_per_m", st, 2, -1000.0, 1000.0)) s.plant.layer_step_per_m = Eigen::Vector2d(st[0], st[1]);
    r.number(di, "disturbance", "layer_b", s.plant.layer_b, 0.0, 100.0, true);
    r.number(di, "disturbance", "tendon_per_m_per_mm", s.plant.tendon_per_m_per_mm, -100.0, 100.0);
  }

  // [run]
  if (const toml::table* ru =
          r.table("run", {"seed", "settle_mm", "insertion_mm", "sample_hz", "max_programming_s", "llc_tolerance_per_m", "llc_min_s"})) {
    if (const toml::node* n = ru->get("seed")) {
      if (!n->is_integer() || n->value<std::int64_t>().value() < 0) r.fail(n, "run.seed must be a non-negative integer");
      s.sim.seed = static_cast<std::uint64_t>(n->value<std::int64_t>().value());
    }
    if (r.number(ru, "run", "settle_mm", v, 0.0, 1e5)) s.run.settle_m = mm_to_m(v);
    if (r.number(ru, "run", "insertion_mm", v, 0.0, 1e5, true)) s.run.insertion_m = mm_to_m(v);
    r.number(ru, "run", "sample_hz", s.run.sample_hz, 0.0, 100000.0, true);
    r.number(ru, "run", "max_programming_s", s.run.max_programming_s, 0.0, 1e4, true);
    r.number(ru, "run", "llc_tolerance_per_m", s.run.llc_tolerance_per_m, 0.0, 1000.0, true);
    r.number(ru, "run", "llc_min_s", s.run.llc_min_s, 0.0, 1e4);
  }

  // [safety]
  if (const toml::table* sf = r.table("safety", {"needle_radius_mm", "margin_mm", "zone"})) {
    if (r.number(sf, "safety", "needle_radius_mm", v, 0.0, 10.0, true, true)) s.safety.needle_radius_m = mm_to_m(v);
    if (r.number(sf, "safety", "margin_mm", v, 0.0, 50.0, false, true)) s.safety.margin_m = mm_to_m(v);
    if (const toml::node* zn = sf->get("zone")) {
      const toml::array* arr = zn->as_array();
      if (arr == nullptr) r.fail(zn, "safety.zone must be an array of tables ([[safety.zone]])");
      for (std::size_t i = 0; i < arr->size(); ++i) {
        const toml::table* t = arr->get(i)->as_table();
        const std::string p = "safety.zone[" + std::to_string(i) + "]";
        if (t == nullptr) r.fail(arr->get(i), p + " must be a table");
        r.check_keys(*t, p, {"name", "type", "center_mm", "radius_mm", "half_extents_mm", "rotation_deg", "a_mm", "b_mm", "points_mm"});
        NoGoZone z;
        r.string(t, p, "name", z.name, {});
        std::string type;
        if (!r.string(t, p, "type", type, {"sphere", "box", "capsule", "hull"}))
          r.fail(arr->get(i), p + ".type is required (sphere, box, capsule or hull)");
        double q[3];
        auto vec = [&](const char* key, Eigen::Vector3d& out, bool required) {
          if (r.numbers(t, p, key, q, 3, -kBig, kBig))
            out = Eigen::Vector3d(mm_to_m(q[0]), mm_to_m(q[1]), mm_to_m(q[2]));
          else if (required)
            r.fail(arr->get(i), p + "." + key + " is required for type = \"" + type + "\"");
        };
        auto radius = [&]() {
          if (!r.number(t, p, "radius_mm", v, 0.0, 1000.0, true, true))
            r.fail(arr->get(i), p + ".radius_mm is required for type = \"" + type + "\"");
          z.radius_m = mm_to_m(v);
        };
        if (type == "sphere") {
          z.kind = NoGoZone::Kind::kSphere;
          vec("center_mm", z.center_m, true);
          radius();
        } else if (type == "box") {
          z.kind = NoGoZone::Kind::kBox;
          vec("center_mm", z.center_m, true);
          vec("half_extents_mm", z.half_extents_m, true);
          if (r.numbers(t, p, "rotation_deg", q, 3, -360.0, 360.0))
            z.rotation = (Eigen::AngleAxisd(deg_to_rad(q[2]), Eigen::Vector3d::UnitZ()) *
                          Eigen::AngleAxisd(deg_to_rad(q[1]), Eigen::Vector3d::UnitY()) *
                          Eigen::AngleAxisd(deg_to_rad(q[0]), Eigen::Vector3d::UnitX()))
                             .toRotationMatrix();
        } else if (type == "capsule") {
          z.kind = NoGoZone::Kind::kCapsule;
          vec("a_mm", z.a_m, true);
          vec("b_mm", z.b_m, true);
          radius();
        } else {
          z.kind = NoGoZone::Kind::kHull;
          const toml::node* pn = t->get("points_mm");
          const toml::array* pa = pn ? pn->as_array() : nullptr;
          if (pa == nullptr) r.fail(arr->get(i), p + ".points_mm (an array of [x, y, z]) is required for type = \"hull\"");
          for (std::size_t k = 0; k < pa->size(); ++k) {
            const toml::array* xyz = pa->get(k)->as_array();
            if (xyz == nullptr || xyz->size() != 3) r.fail(pa->get(k), p + ".points_mm[" + std::to_string(k) + "] must be [x, y, z]");
            Eigen::Vector3d pt;
            for (int c = 0; c < 3; ++c) {
              const toml::node* e = xyz->get(static_cast<std::size_t>(c));
              const double v = e->is_number() ? config::Reader::number_of(*e) : std::numeric_limits<double>::quiet_NaN();
              if (!std::isfinite(v)) r.fail(e, p + ".points_mm[" + std::to_string(k) + "] must hold numbers");
              pt(c) = mm_to_m(v);
            }
            z.points_m.push_back(pt);
          }
        }
        s.safety.zones.push_back(z);
      }
    }
  }

  // Every component's own range checks, located at their key.
  try {
    validate(s);
  } catch (const std::exception& e) {
    const std::string msg = e.what();
    const toml::node* at = nullptr;
    const auto dot = msg.find('.');
    if (dot != std::string::npos) {
      const auto end = msg.find_first_of(" :=[", dot);
      at = r.find(msg.substr(0, end));
    }
    r.fail(at, msg);
  }
  return s;
}

Scenario load_scenario(const std::string& file) {
  const config::ConfigFile f = config::read_config_file(file, "scenario file");
  return parse_scenario(f.text, file, f.dir);
}

Mission load_mission(const std::string& file) { return load_scenario(file).mission(); }

std::string to_toml(const Scenario& s) {
  std::ostringstream o;
  o.precision(10);
  auto vec3 = [&](const Eigen::Vector3d& v) {
    std::ostringstream t;
    t.precision(10);
    t << "[" << m_to_mm(v.x()) << ", " << m_to_mm(v.y()) << ", " << m_to_mm(v.z()) << "]";
    return t.str();
  };
  if (s.target.enabled) {
    o << "[target]\nstart_mm = " << vec3(s.target.start_m) << "\ndirection_deg = " << rad_to_deg(s.target.direction_rad)
      << "\nratio = " << s.target.ratio << "\npredict = \"" << to_string(s.target.prediction) << "\"\n\n";
  } else {
    o << "[path]\nsample_mm = " << m_to_mm(s.sample_m) << "\n";
    if (!s.csv.empty()) {
      o << "csv = \"" << s.csv << "\"\n\n";
    } else {
      o << "sections = [\n";
      for (const PathSection& sec : s.sections)
        o << "  { length_mm = " << m_to_mm(sec.length_m) << ", curvature_per_m = " << sec.curvature_per_m
          << ", plane_deg = " << rad_to_deg(sec.plane_rad) << " },\n";
      o << "]\n\n";
    }
  }
  o << "[start]\noffset_mm = " << vec3(s.start_offset_m) << "\n";
  if (s.has_heading) o << "heading_deg = [" << rad_to_deg(s.heading_rad.x()) << ", " << rad_to_deg(s.heading_rad.y()) << "]\n";
  const ControllerConfig& c = s.controller;
  o << "\n[needle]\neta_per_m_per_mm = " << units::per_m2_to_per_m_per_mm(c.needle.eta_per_m2)
    << "\no_max_mm = " << m_to_mm(c.needle.o_max_m) << "\nb = " << s.plant.b
    << "\ncentroid_radius_mm = " << m_to_mm(c.needle.centroid_radius_m) << "\nbending_deg = [";
  for (int i = 0; i < 4; ++i) o << (i ? ", " : "") << rad_to_deg(c.needle.bending_rad[static_cast<std::size_t>(i)]);
  o << "]\nposition_deg = [";
  for (int i = 0; i < 4; ++i) o << (i ? ", " : "") << rad_to_deg(c.needle.position_rad[static_cast<std::size_t>(i)]);
  o << "]\n\n[controller]\nkind = \"" << (c.adrc.kind == EsoKind::kLinear ? "ladrc" : "nadrc")
    << "\"\nsphere_radius_mm = " << m_to_mm(c.guidance.sphere_radius_m) << "\nstep_mm = " << m_to_mm(c.guidance.step_m)
    << "\nkp = " << c.adrc.kp << "\nh_s = " << c.adrc.h_s << "\nb0 = " << c.adrc.b0 << "\nomega_o = " << c.adrc.omega_o
    << "\neso_gains = \"" << (c.adrc.linear_gains == LinearEsoGains::kPaper ? "paper" : "bandwidth") << "\"\nalpha1 = " << c.adrc.alpha1
    << "\nalpha2 = " << c.adrc.alpha2 << "\ndelta = " << c.adrc.delta_per_m << "\nbeta1 = " << c.adrc.beta1_n
    << "\nbeta2 = " << c.adrc.beta2_n << "\nzeta2_update = \""
    << (c.adrc.zeta2_update == NonlinearZeta2Update::kAsWritten ? "as_written" : "scaled_by_h") << "\"\nqp_method = \""
    << (c.qp.method == QpMethod::kExact ? "exact" : "nlopt") << "\"\nq_diag = [" << c.qp.Q(0, 0) << ", " << c.qp.Q(1, 1) << ", "
    << c.qp.Q(2, 2) << ", " << c.qp.Q(3, 3) << "]\nqp_target = \"" << (c.qp_increment == QpIncrement::kHTimesU ? "c_plus_h_u" : "c_plus_u")
    << "\"\nqp_base = \"" << (c.qp_base == QpTargetBase::kFeedback ? "feedback" : "commanded")
    << "\"\nnu_s_mm_s = " << m_to_mm(c.programming.nu_s_mps) << "\nnu_all_mm_s = " << m_to_mm(c.programming.nu_all_mps)
    << "\noverlap_phases = " << (c.programming.overlap_phases ? "true" : "false") << "\nguidance = \""
    << (c.authority_fraction > 0.0 ? "saturation_aware" : "paper") << "\"\nguidance_law = \"" << to_string(c.guidance.law)
    << "\"\nsphere_at_least_step = " << (c.guidance.sphere_at_least_step ? "true" : "false") << "\n";
  if (c.authority_fraction > 0.0) o << "authority_fraction = " << c.authority_fraction << "\n";
  o << "authority_follows_gain = " << (c.authority_follows_gain ? "true" : "false") << "\n";
  if (c.guidance.sphere_radius_max_m > 0.0) o << "sphere_radius_max_mm = " << m_to_mm(c.guidance.sphere_radius_max_m) << "\n";
  o << "\n[sensor]\nwavelength_noise_pm = " << s.noise.wavelength_noise_pm << "\ntemperature_offset_K = " << s.noise.temperature_offset_K
    << "\ntemperature_drift_K_per_min = " << s.sim.temperature_drift_K_per_min << "\ndrop_probability = " << s.noise.drop_probability
    << "\nspurious_per_channel = " << s.noise.spurious_per_channel << "\ndead_core = [" << s.noise.dead_core[0] << ", "
    << s.noise.dead_core[1] << ", " << s.noise.dead_core[2] << ", " << s.noise.dead_core[3]
    << "]\ngrating_average = " << (s.sensor.grating_reads_mean ? "true" : "false")
    << (s.reference_file.empty() ? "" : "\nreference_file = \"" + s.reference_file + "\"")
    << "\nlead_out_from_steering = " << (s.sensor.lead_out_from_steering ? "true" : "false")
    << "\nassignment_model_uncertainty = " << s.sensor.assignment_model_uncertainty
    << "\nassignment_step_tolerance_mm = " << m_to_mm(s.sensor.assignment_step_tolerance_m)
    << "\nlead_out_mm = " << m_to_mm(s.sensor.lead_out_m) << "\nmemory_cell_mm = " << m_to_mm(s.sensor.memory_cell_m)
    << "\nmemory_length_mm = " << m_to_mm(s.sensor.memory_length_m) << "\nmemory_process_noise = " << s.sensor.memory_process_noise
    << "\nmemory_update_spacing_mm = " << m_to_mm(s.sensor.memory_update_spacing_m)
    << "\nmemory_first_pass = " << (s.sensor.memory_first_pass ? "true" : "false") << "\ncurvature_feedback = \""
    << to_string(s.run.curvature_feedback) << "\"\nresidual_alpha = " << s.run.residual_alpha << "\nreconstructed_prediction = \""
    << to_string(s.run.reconstructed_prediction) << "\""
    << "\nadaptive_memory_mm = " << m_to_mm(s.run.adaptive.memory_m) << "\nadaptive_spacing_mm = " << m_to_mm(s.run.adaptive.spacing_m)
    << "\nadaptive_gain_min = " << s.run.adaptive.b_min << "\nadaptive_gain_max = " << s.run.adaptive.b_max
    << "\nadaptive_min_excitation_per_m = " << s.run.adaptive.min_excitation_per_m
    << "\nadaptive_measurement_sigma_per_m = " << s.run.adaptive.measurement_sigma_per_m
    << "\nadaptive_revalue_bend = " << (s.run.adaptive.revalue_bend ? "true" : "false") << "\npose_feedback = \""
    << (s.sim.pose_feedback == PoseFeedback::kTrue ? "true" : "reconstructed") << "\"\n";
  o << "\n[disturbance]\nbias_per_m = " << s.plant.bias_per_m << "\nbias_correlation_mm = " << m_to_mm(s.plant.bias_correlation_m) << "\n";
  if (s.plant.layer_depth_m >= 0.0) o << "layer_depth_mm = " << m_to_mm(s.plant.layer_depth_m) << "\n";
  o << "layer_step_per_m = [" << s.plant.layer_step_per_m.x() << ", " << s.plant.layer_step_per_m.y() << "]\nlayer_b = " << s.plant.layer_b
    << "\ntendon_per_m_per_mm = " << s.plant.tendon_per_m_per_mm << "\n";
  o << "\n[run]\nseed = " << s.sim.seed << "\nsettle_mm = " << m_to_mm(s.run.settle_m) << "\n";
  if (s.run.insertion_m > 0.0) o << "insertion_mm = " << m_to_mm(s.run.insertion_m) << "\n";
  o << "sample_hz = " << s.run.sample_hz << "\nmax_programming_s = " << s.run.max_programming_s
    << "\nllc_tolerance_per_m = " << s.run.llc_tolerance_per_m << "\nllc_min_s = " << s.run.llc_min_s << "\n";
  o << "\n[safety]\nneedle_radius_mm = " << m_to_mm(s.safety.needle_radius_m) << "\nmargin_mm = " << m_to_mm(s.safety.margin_m) << "\n";
  for (const NoGoZone& z : s.safety.zones) {
    o << "\n[[safety.zone]]\nname = \"" << z.name << "\"\n";
    switch (z.kind) {
      case NoGoZone::Kind::kSphere:
        o << "type = \"sphere\"\ncenter_mm = " << vec3(z.center_m) << "\nradius_mm = " << m_to_mm(z.radius_m) << "\n";
        break;
      case NoGoZone::Kind::kBox: {
        const Eigen::Vector3d e = z.rotation.eulerAngles(2, 1, 0);  // z, y, x
        o << "type = \"box\"\ncenter_mm = " << vec3(z.center_m) << "\nhalf_extents_mm = " << vec3(z.half_extents_m) << "\nrotation_deg = ["
          << rad_to_deg(e(2)) << ", " << rad_to_deg(e(1)) << ", " << rad_to_deg(e(0)) << "]\n";
        break;
      }
      case NoGoZone::Kind::kCapsule:
        o << "type = \"capsule\"\na_mm = " << vec3(z.a_m) << "\nb_mm = " << vec3(z.b_m) << "\nradius_mm = " << m_to_mm(z.radius_m) << "\n";
        break;
      case NoGoZone::Kind::kHull:
        o << "type = \"hull\"\npoints_mm = [";
        for (std::size_t k = 0; k < z.points_m.size(); ++k) o << (k ? ", " : "") << vec3(z.points_m[k]);
        o << "]\n";
        break;
    }
  }
  return o.str();
}

}  // namespace pbn
