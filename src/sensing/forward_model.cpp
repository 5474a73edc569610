#include "pbn/sensing/forward_model.hpp"
#include "pbn/units.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace pbn {

void FbgForwardModel::configure(const SensorConfig& cfg, const ReferenceWavelengths& reference, const FbgNoiseConfig& noise,
                                std::uint64_t seed) {
  cfg.validate();
  cfg_ = cfg;
  ref_ = reference;
  noise_ = noise;
  for (int f = 0; f < cfg.fibers; ++f) {
    const FiberConfig& fc = cfg.fiber[static_cast<std::size_t>(f)];
    mount_cos_[static_cast<std::size_t>(f)] = std::cos(fc.mount_rad);
    mount_sin_[static_cast<std::size_t>(f)] = std::sin(fc.mount_rad);
    radial_cos_[static_cast<std::size_t>(f)] = std::cos(fc.radial_angle_rad);
    radial_sin_[static_cast<std::size_t>(f)] = std::sin(fc.radial_angle_rad);
  }
  for (int c = 0; c < cfg.cores; ++c) {
    core_cos_[static_cast<std::size_t>(c)] = std::cos(cfg.core_angles_rad[static_cast<std::size_t>(c)]);
    core_sin_[static_cast<std::size_t>(c)] = std::sin(cfg.core_angles_rad[static_cast<std::size_t>(c)]);
  }
  rng_.seed(seed);
  sequence_ = 0;
}

double FbgForwardModel::core_strain(int f, int c, const ptf::Curvature& k) const noexcept { return core_strain(fiber_bending(f, k), c); }

void FbgForwardModel::sample(const ShapeFunction& shape, const Offsets& depth, InterrogatorSample& out) {
  out.clear();
  out.channels = cfg_.cores;
  out.sequence = sequence_++;
  const double sigma_nm = units::pm_to_nm(noise_.wavelength_noise_pm);
  const double thermal = noise_.thermal_sensitivity_per_K * noise_.temperature_offset_K;
  for (int f = 0; f < cfg_.fibers; ++f) {
    for (int g = 0; g < cfg_.gratings; ++g) {
      const double s = depth(f) - cfg_.set_distance_from_tip_m(cfg_.set_of_grating(g));
      ptf::Curvature k = ptf::Curvature::Zero();
      if (s >= 0.0 || (cfg_.grating_reads_mean && s > -cfg_.grating_length_m)) {
        if (cfg_.grating_reads_mean) {
          const int n = 9;
          for (int i = 0; i < n; ++i) {
            const double si = s + cfg_.grating_length_m * ((i + 0.5) / n - 0.5);
            if (si >= 0.0) k += shape(si) / n;  // the part outside the tissue is straight
          }
        } else {
          k = shape(s);
        }
      }
      const FiberBending bending = fiber_bending(f, k);
      for (int c = 0; c < cfg_.cores; ++c) {
        if (noise_.dead_core[static_cast<std::size_t>(f)] == c) continue;
        if (noise_.drop_probability > 0.0 && rng_.uniform() < noise_.drop_probability) continue;
        const double lb = ref_.nm[f][c][g];
        // eq. (15): d_lambda = lambda_B ((1 - p_e) eps + (alpha_lambda + alpha_n) dT)
        const double nm = lb * (1.0 + cfg_.gauge_factor * core_strain(bending, c) + thermal) + sigma_nm * rng_.normal();
        out.add_peak(c, nm);
      }
    }
  }
  const double lo = cfg_.nominal_nm(0, 0), hi = cfg_.nominal_nm(cfg_.fibers - 1, cfg_.gratings - 1);
  for (int c = 0; c < cfg_.cores; ++c) {
    if (noise_.spurious_per_channel > 0.0) {
      std::poisson_distribution<int> extra(noise_.spurious_per_channel);
      for (int e = extra(rng_); e > 0; --e) out.add_peak(c, lo + (hi - lo) * rng_.uniform());
    }
    // Ascending, as interrogators report them. The bands are pushed in order, so the peaks are
    // sorted already unless a spurious one or a strain beyond a neighbour's band came in.
    auto& p = out.peaks_nm[static_cast<std::size_t>(c)];
    const auto end = p.begin() + out.peak_count[static_cast<std::size_t>(c)];
    if (!std::is_sorted(p.begin(), end)) std::sort(p.begin(), end);
  }
}

}  // namespace pbn
