#include "pbn/sensing/pipeline.hpp"
#include "pbn/units.hpp"

#include <cmath>

namespace pbn {

namespace {

// Needle frame -> fiber frame: R^T k for the fiber's mount rotation R, the same products and sums
// as Eigen's, written out so that the result stays in registers (Eigen's product stores each
// coefficient and the next use reloads both at once, a store-forwarding stall on every grating).
Eigen::Vector2d to_fiber(const Eigen::Matrix2d& R, const ptf::Curvature& k) noexcept {
  return {R(0, 0) * k.x() + R(1, 0) * k.y(), R(0, 1) * k.x() + R(1, 1) * k.y()};
}

}  // namespace

void SensingPipeline::configure(const SensorConfig& cfg, const ReferenceWavelengths& reference, const Eigen::Matrix4d& entry_pose) {
  cfg.validate();
  assigner_.configure(cfg);
  cfg_ = cfg;
  set_reference(reference);
  fitter_.configure(cfg);
  memory_.configure(cfg.memory_cell_m, cfg.memory_length_m, cfg.memory_process_noise);
  for (int f = 0; f < cfg.fibers; ++f) {
    const double a = cfg.fiber[static_cast<std::size_t>(f)].mount_rad;
    mount_[static_cast<std::size_t>(f)] << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  }
  // One core's strain noise from the wavelength noise (eq. 16) at the middle of the bands.
  const double mid_nm = 0.5 * (cfg.nominal_nm(0, 0) + cfg.nominal_nm(cfg.fibers - 1, cfg.gratings - 1));
  strain_sigma_ = units::pm_to_nm(cfg.wavelength_noise_pm) / (mid_nm * cfg.gauge_factor);
  for (int c = 0; c < cfg.cores; ++c) {
    core_cos_[static_cast<std::size_t>(c)] = std::cos(cfg.core_angles_rad[static_cast<std::size_t>(c)]);
    core_sin_[static_cast<std::size_t>(c)] = std::sin(cfg.core_angles_rad[static_cast<std::size_t>(c)]);
  }
  entry_ = entry_pose;
  reset();
}

void SensingPipeline::set_reference(const ReferenceWavelengths& reference) noexcept {
  assigner_.set_reference(reference);
  for (int f = 0; f < cfg_.fibers; ++f)
    for (int c = 0; c < cfg_.cores; ++c)
      for (int g = 0; g < cfg_.gratings; ++g) strain_per_nm_[f][c][g] = 1.0 / (reference.nm[f][c][g] * cfg_.gauge_factor);
  // The largest reference wavelength [nm]: nm_max G r bounds every grating's shift per 1/m of
  // curvature, for update()'s bound on a step's spread (squared, with a 1e-6 margin).
  double nm_max = 0.0;
  for (int f = 0; f < cfg_.fibers; ++f)
    for (int c = 0; c < cfg_.cores; ++c)
      for (int g = 0; g < cfg_.gratings; ++g) nm_max = std::max(nm_max, reference.nm[f][c][g]);
  const double G = cfg_.gauge_factor, r = cfg_.core_radius_m;
  spread_scale_ = nm_max * G * r * (nm_max * G * r) * (1.0 + 1e-6);
}

void SensingPipeline::reset() noexcept {
  memory_.reset();
  for (auto& f : updated_at_m_) f.fill(-1.0);
  for (auto& f : deepest_update_m_) f.fill(-1.0);
  steered_.clear();
  assigner_.reset_tracking();
  estimate_ = ShapeEstimate{};
  estimate_.tip_pose = entry_;
  counters_ = SensingCounters{};
}

ptf::Curvature SensingPipeline::predicted_curvature(double s, ptf::Curvature* unmeasured) const noexcept {
  // The model read as the grating reads: at its centre, or averaged over its length.
  ptf::Curvature k = ptf::Curvature::Zero();
  // One point si >= 0: the memory's cell where measured (true), else the steered curvature, else
  // the value held from behind.
  auto model_at = [&](double si, ptf::Curvature& ki) {
    if (memory_.measured(si, ki)) return true;
    if (!(cfg_.lead_out_from_steering && steered_.at(si, ki))) ki = memory_.at(si);
    return false;
  };
  if (!cfg_.grating_reads_mean) {  // one point: the loop below with kPoints = 1 (x / 1 is x)
    if (s < 0.0) return k;
    ptf::Curvature ki = ptf::Curvature::Zero();
    if (!model_at(s, ki) && unmeasured != nullptr) *unmeasured += ki;
    return k += ki;
  }
  const int kPoints = 5;
  for (int i = 0; i < kPoints; ++i) {
    const double si = s + cfg_.grating_length_m * ((i + 0.5) / kPoints - 0.5);
    if (si < 0.0) continue;  // outside the tissue: straight
    ptf::Curvature ki = ptf::Curvature::Zero();
    const bool measured = model_at(si, ki);
    k += ki / kPoints;
    if (!measured && unmeasured != nullptr) *unmeasured += ki / kPoints;
  }
  return k;
}

const ShapeEstimate& SensingPipeline::update(const InterrogatorSample& sample, const Offsets& depth, double t) noexcept {
  ShapeEstimate& est = estimate_;
  est.valid_sets = 0;
  est.sets_in_tissue = 0;
  // Predict every grating's wavelength from what is known of the shape at its set's arc
  // position: the memory where that cell was measured, else the steered curvature (new
  // tissue), else the curvature held from behind; straight outside the tissue (eq. 15-17);
  // plus the set's last common-mode strain.
  // Depths come from encoders (or a log): beyond the memory's reach by a metre they are garbage.
  const bool have_depth = depth.allFinite() && depth.cwiseAbs().maxCoeff() < cfg_.memory_length_m + 1.0;
  if (have_depth) {
    const ReferenceWavelengths& rf = assigner_.reference();
    const double G = cfg_.gauge_factor, r = cfg_.core_radius_m, half_window = 0.5 * cfg_.assignment_window_nm;
    const double model_uncertainty = cfg_.assignment_model_uncertainty, w = cfg_.assignment_step_tolerance_m;
    const double half_window2 = half_window * half_window;
    for (int f = 0; f < cfg_.fibers; ++f) {
      const Eigen::Matrix2d& R = mount_[static_cast<std::size_t>(f)];
      for (int g = 0; g < cfg_.gratings; ++g) {
        const double s = depth(f) - cfg_.set_distance_from_tip_m(cfg_.set_of_grating(g));
        ptf::Curvature k_unmeasured = ptf::Curvature::Zero();  // the part only the model (or a held value) predicts
        // Where a one-point grating's three positions are all measured (the common case), the
        // memory's cells are what predicted_curvature() returns (0 + x), without its calls.
        ptf::Curvature m_at = ptf::Curvature::Zero(), m_before = m_at, m_after = m_at;
        const bool measured = !cfg_.grating_reads_mean && memory_.measured(s, m_at) &&
                              (w <= 0.0 || (memory_.measured(s - w, m_before) && memory_.measured(s + w, m_after)));
        auto predicted = [&](double si, const ptf::Curvature& m, ptf::Curvature* unmeasured) -> ptf::Curvature {
          return measured ? ptf::Curvature(ptf::Curvature::Zero() + m) : predicted_curvature(si, unmeasured);
        };
        const ptf::Curvature k = predicted(s, m_at, &k_unmeasured);
        // A curvature step within the registration tolerance of the grating: the step may really
        // lie on either side of it, so either side's wavelength is a prediction.
        ptf::Curvature k_before = k, k_after = k;
        if (w > 0.0) k_before = predicted(s - w, m_before, nullptr), k_after = predicted(s + w, m_after, nullptr);
        const bool step_near = k_before != k || k_after != k;  // else either side predicts what k does
        // A core's three predictions differ by at most nm0 G r |k_i - k_j| (its direction is a unit
        // vector; the fiber frame's rotation keeps the distances, and the bound's 1e-6 margin
        // covers the rounding). Where that is well inside the half window for the largest nm0
        // (spread_scale_), no core widens and each predicts nm_of(kf): the other two are not
        // needed (the common case: the memory's neighbouring cells differ by noise).
        const bool spread_wide =
            step_near &&
            !(spread_scale_ * std::max({(k_before - k).squaredNorm(), (k_after - k).squaredNorm(), (k_after - k_before).squaredNorm()}) <
              half_window2);
        const Eigen::Vector2d kf = to_fiber(R, k), kf_unmeasured = to_fiber(R, k_unmeasured);
        const Eigen::Vector2d kf_before = spread_wide ? to_fiber(R, k_before) : kf, kf_after = spread_wide ? to_fiber(R, k_after) : kf;
        // The set's common-mode strain (temperature, axial load) from its last fit: eps0 of eq. (17).
        const CurvatureFit& last = fits_[static_cast<std::size_t>(f)][static_cast<std::size_t>(cfg_.set_of_grating(g))];
        const double eps0 = last.valid ? last.eps0 : 0.0;
        for (int c = 0; c < cfg_.cores; ++c) {
          const double cc = core_cos_[static_cast<std::size_t>(c)], cs = core_sin_[static_cast<std::size_t>(c)];
          const double nm0 = rf.nm[f][c][g];
          auto nm_of = [&](const Eigen::Vector2d& k) { return nm0 * (1.0 + G * (eps0 - r * (k.x() * cc + k.y() * cs))); };
          double p = nm_of(kf), u = 0.0;
          if (spread_wide) {
            const double p_before = nm_of(kf_before), p_after = nm_of(kf_after);
            const double a = std::min({p, p_before, p_after}), b = std::max({p, p_before, p_after});
            if (b - a > half_window) p = 0.5 * (a + b), u = -0.5 * (b - a);  // < 0: wide at every sample
          }
          predicted_nm_[f][c][g] = p;
          if (u < 0.0 || model_uncertainty <= 0.0) {
            uncertainty_nm_[f][c][g] = u;
            continue;
          }
          // The model's share of the shift is uncertain by the needle's gain.
          const double shift_unmeasured_nm = nm0 * G * r * (kf_unmeasured.x() * cc + kf_unmeasured.y() * cs);
          uncertainty_nm_[f][c][g] = model_uncertainty * std::abs(shift_unmeasured_nm);
        }
      }
    }
  }
  const bool widen = cfg_.assignment_model_uncertainty > 0.0 || cfg_.assignment_step_tolerance_m > 0.0;
  est.quality =
      assigner_.assign(sample, assigned_, have_depth ? &predicted_nm_ : nullptr, have_depth && widen ? &uncertainty_nm_ : nullptr);
  ++counters_.samples;
  counters_.peaks.accumulate(est.quality);
  if (est.quality.rejected || !have_depth) {
    ++counters_.rejected_samples;
    return est;  // nothing of this sample is used; the last estimate stands
  }
  const ReferenceWavelengths& ref = assigner_.reference();
  for (int f = 0; f < cfg_.fibers; ++f) {
    const auto fk = static_cast<std::size_t>(f);
    for (int g = 0; g < cfg_.gratings; ++g) {
      std::array<double, kMaxCores> eps{};
      std::array<std::uint8_t, kMaxCores> ok{};
      for (int c = 0; c < cfg_.cores; ++c) {
        ok[static_cast<std::size_t>(c)] = assigned_.valid[f][c][g];
        if (ok[static_cast<std::size_t>(c)])  // eq. (16), fbg_strain() with the reciprocal precomputed
          eps[static_cast<std::size_t>(c)] = (assigned_.nm[f][c][g] - ref.nm[f][c][g]) * strain_per_nm_[f][c][g];
      }
      const int set = cfg_.set_of_grating(g);
      CurvatureFit& fit = fits_[fk][static_cast<std::size_t>(set)];
      fitter_.fit(eps, ok, strain_sigma_, fit);  // eq. (17)
      if (!fit.valid) {
        ++counters_.invalid_sets;
        continue;
      }
      ++est.valid_sets;
      const double s = depth(f) - cfg_.set_distance_from_tip_m(set);
      if (s < 0.0) continue;  // not yet in the tissue
      ++est.sets_in_tissue;
      double& at = updated_at_m_[fk][static_cast<std::size_t>(set)];
      if (at >= 0.0 && std::abs(s - at) < cfg_.memory_update_spacing_m) continue;  // parked: it counted once
      double& deepest = deepest_update_m_[fk][static_cast<std::size_t>(set)];
      if (cfg_.memory_first_pass && s <= deepest) continue;  // ground this set has read
      at = s;
      deepest = std::max(deepest, s);
      const ptf::Curvature k_needle = mount_[fk] * fit.kappa_fiber;  // fiber frame -> (N1, N2)
      memory_.update(s, k_needle, fit.variance, t);
    }
  }
  est.tip_depth_m = std::max(0.0, depth.maxCoeff());
  est.deepest_measured_m = memory_.deepest_m();
  est.valid = est.deepest_measured_m >= 0.0;
  est.tip_curvature = memory_.tip_curvature();
  est.tip_pose = memory_.integrate(entry_, est.tip_depth_m, cfg_.lead_out_from_steering ? &steered_ : nullptr);
  return est;
}

}  // namespace pbn
