#pragma once
// From the wavelengths of one FBG set to the fiber's curvature: strain (eq. 14-16) and the
// least-squares solution of eq. (17) for kappa, beta and the bias eps0 from all valid cores.
//
// eq. (17), for core m at angle theta_1m from core 1:  eps_m = -kappa d cos(beta + theta_1m) + eps0,
// beta being the angle from the curvature vector to core 1. Written as
//   eps_m = p cos(theta_1m) + q sin(theta_1m) + eps0,  p = -kappa d cos(beta), q = kappa d sin(beta),
// it is linear in (p, q, eps0); three or more cores determine it, redundant cores improve it.
// A temperature change shifts every core of a set alike and lands in eps0 (Section IV.1).

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

#include "pbn/sensing/sensor_config.hpp"

namespace pbn {

/// eq. (16): strain from a Bragg wavelength and its unstrained reference (Delta T accounted in eps0).
inline double fbg_strain(double lambda_nm, double reference_nm, double gauge_factor) noexcept {
  return (lambda_nm - reference_nm) / (reference_nm * gauge_factor);
}

struct CurvatureFit {
  bool valid = false;         ///< three or more cores, a well-conditioned fit, residual consistent with noise
  bool inconsistent = false;  ///< redundant cores disagree far beyond the noise: a mis-assigned peak
  int cores_used = 0;
  double eps0 = 0.0;         ///< strain bias (temperature, axial load, fiber off the neutral axis)
  double residual_ss = 0.0;  ///< sum of the squared strain residuals of the fit (0 with exactly three cores)
  /// The curvature vector in the fiber's cross-section frame (x toward core 1) [1/m].
  Eigen::Vector2d kappa_fiber = Eigen::Vector2d::Zero();
  /// Variance of each component of kappa_fiber [(1/m)^2]: the wavelength noise propagated
  /// through the fit, inflated by the residual when redundant cores show more scatter.
  double variance = 0.0;
  /// kappa of eq. (17) [1/m], beta of eq. (17) (the angle from the curvature vector to core 1)
  /// [rad] and the RMS strain residual: computed on demand, the pipeline needs none of them.
  double kappa_per_m() const noexcept { return kappa_fiber.norm(); }
  double beta_rad() const noexcept { return -std::atan2(kappa_fiber.y(), kappa_fiber.x()); }
  double residual() const noexcept { return cores_used > 0 ? std::sqrt(residual_ss / cores_used) : 0.0; }
};

/// Solves eq. (17). configure() precomputes the core directions and, for every subset of valid
/// cores, the inverse normal matrix, so fit() is a few multiply-adds and never allocates.
class CurvatureFitter {
 public:
  /// A fit whose RMS residual exceeds this many strain sigmas is refused (with redundant cores).
  static constexpr double kResidualGateSigmas = 6.0;
  void configure(const SensorConfig& cfg);
  /// One set from the strains of its cores (valid[m] != 0 marks usable ones); strain_sigma is
  /// the standard deviation of one core's strain from the wavelength noise.
  CurvatureFit fit(const std::array<double, kMaxCores>& strain, const std::array<std::uint8_t, kMaxCores>& valid,
                   double strain_sigma) const noexcept {
    CurvatureFit r;
    fit(strain, valid, strain_sigma, r);
    return r;
  }
  /// The same, into r (the pipeline's per-set record: a returned fit copied into it would be read
  /// back wider than it was written, a store-forwarding stall on every set).
  void fit(const std::array<double, kMaxCores>& strain, const std::array<std::uint8_t, kMaxCores>& valid, double strain_sigma,
           CurvatureFit& r) const noexcept;

 private:
  int cores_ = 0;
  double d_ = 0.0;
  std::array<double, kMaxCores> cos_{}, sin_{};
  std::array<Eigen::Matrix3d, 1 << kMaxCores> inv_{};  // (A^T A)^-1 per validity mask
  std::array<std::uint8_t, 1 << kMaxCores> usable_{};  // the mask determines (p, q, eps0)
};

}  // namespace pbn
