#pragma once
// The FBG forward model: a true needle shape -> the interrogator's peak wavelengths, with
// wavelength noise [pm], temperature drift and dropped or spurious peaks. The tests and the
// simulator share it. Each FBG set reads the curvature at its centre (point-wise, as the
// paper's simulation), or its mean over the grating length (SensorConfig::grating_reads_mean).

#include <Eigen/Core>
#include <functional>

#include "pbn/random.hpp"
#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/interrogator_sample.hpp"
#include "pbn/sensing/peak_assignment.hpp"

namespace pbn {

struct FbgNoiseConfig {
  double wavelength_noise_pm = 0.0;           ///< standard deviation of each peak
  double temperature_offset_K = 0.0;          ///< uniform temperature change of every grating
  double thermal_sensitivity_per_K = 6.7e-6;  ///< (alpha_lambda + alpha_n) of eq. (15), silica
  double drop_probability = 0.0;              ///< each peak independently missing
  double spurious_per_channel = 0.0;          ///< mean number of extra in-band peaks per channel
  /// Cores that never report (fiber, core), e.g. a dead core; -1 = none.
  std::array<int, kMaxFibers> dead_core{{-1, -1, -1, -1}};
};

class FbgForwardModel {
 public:
  /// The needle's true curvature pair in the needle frame at arc length s from the entry [1/m].
  using ShapeFunction = std::function<ptf::Curvature(double s_m)>;

  /// `reference` are the true unstrained wavelengths (the pipeline learns them by tare).
  void configure(const SensorConfig& cfg, const ReferenceWavelengths& reference, const FbgNoiseConfig& noise, std::uint64_t seed);
  void set_noise(const FbgNoiseConfig& noise) { noise_ = noise; }

  /// Fills one sample for segment tip depths [m] along the shape. A set outside the tissue
  /// (s < 0) sees a straight fiber. Peaks are sorted ascending per channel.
  void sample(const ShapeFunction& shape, const Offsets& segment_tip_depth_m, InterrogatorSample& out);

  /// The strain that eq. (17) predicts for fiber f's core c under curvature k (needle frame).
  double core_strain(int f, int c, const ptf::Curvature& k_needle) const noexcept;

 private:
  // core_strain in two parts: what fiber f's cores share under k (the curvature in the fiber
  // frame, the axial strain of its offset), then core c's strain from that.
  struct FiberBending {
    Eigen::Vector2d kf;  ///< the curvature in the fiber frame [1/m]
    double axial;        ///< the strain of a fiber bonded off the bending axis
  };
  FiberBending fiber_bending(int f, const ptf::Curvature& k_needle) const noexcept;
  double core_strain(const FiberBending& b, int c) const noexcept;

  SensorConfig cfg_;
  ReferenceWavelengths ref_;
  FbgNoiseConfig noise_;
  std::array<double, kMaxFibers> mount_cos_{}, mount_sin_{}, radial_cos_{}, radial_sin_{};
  std::array<double, kMaxCores> core_cos_{}, core_sin_{};
  Rng rng_;
  std::uint64_t sequence_ = 0;
};

// Inline: sample() calls them for every grating and core, and a call there spills the loop's
// state (the generator's among it) to the stack and reloads it.
inline FbgForwardModel::FiberBending FbgForwardModel::fiber_bending(int f, const ptf::Curvature& k) const noexcept {
  const auto fk = static_cast<std::size_t>(f);
  // Into the fiber frame: rotate the needle-frame curvature by -mount.
  const double cm = mount_cos_[fk], sm = mount_sin_[fk];
  // The axial strain of a fiber bonded off the bending axis, -(k . r_fiber), the same for all its cores.
  return {Eigen::Vector2d(cm * k.x() + sm * k.y(), -sm * k.x() + cm * k.y()),
          -cfg_.fiber[fk].radial_m * (k.x() * radial_cos_[fk] + k.y() * radial_sin_[fk])};
}

inline double FbgForwardModel::core_strain(const FiberBending& b, int c) const noexcept {
  const auto ck = static_cast<std::size_t>(c);
  // eq. (17): -kappa d cos(theta - psi) = -d (kf . u_theta); plus the fiber's axial strain.
  const double bending = -cfg_.core_radius_m * (b.kf.x() * core_cos_[ck] + b.kf.y() * core_sin_[ck]);
  return bending + b.axial;
}

}  // namespace pbn
