#include "pbn/sensing/curvature_fit.hpp"

#include <Eigen/Cholesky>
#include <cmath>

namespace pbn {

void CurvatureFitter::configure(const SensorConfig& cfg) {
  cfg.validate();
  cores_ = cfg.cores;
  d_ = cfg.core_radius_m;
  for (int m = 0; m < cores_; ++m) {
    cos_[static_cast<std::size_t>(m)] = std::cos(cfg.core_angles_rad[static_cast<std::size_t>(m)]);
    sin_[static_cast<std::size_t>(m)] = std::sin(cfg.core_angles_rad[static_cast<std::size_t>(m)]);
  }
  for (unsigned mask = 0; mask < (1u << cores_); ++mask) {
    Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
    int n = 0;
    for (int m = 0; m < cores_; ++m) {
      if (!(mask & (1u << m))) continue;
      const Eigen::Vector3d a(cos_[static_cast<std::size_t>(m)], sin_[static_cast<std::size_t>(m)], 1.0);
      AtA += a * a.transpose();
      ++n;
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(AtA);
    // Cores (nearly) collinear in angle cannot separate bending from eps0.
    const bool ok = n >= 3 && ldlt.info() == Eigen::Success && ldlt.vectorD().minCoeff() > 1e-6 * ldlt.vectorD().maxCoeff();
    usable_[mask] = ok ? 1 : 0;
    inv_[mask] = ok ? Eigen::Matrix3d(ldlt.solve(Eigen::Matrix3d::Identity())) : Eigen::Matrix3d::Zero();
  }
}

void CurvatureFitter::fit(const std::array<double, kMaxCores>& eps, const std::array<std::uint8_t, kMaxCores>& valid, double sigma,
                          CurvatureFit& r) const noexcept {
  r = CurvatureFit{};
  unsigned mask = 0;
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (int m = 0; m < cores_; ++m) {
    const auto k = static_cast<std::size_t>(m);
    if (!valid[k] || !std::isfinite(eps[k])) continue;
    mask |= 1u << m;
    Atb += Eigen::Vector3d(cos_[k], sin_[k], 1.0) * eps[k];
    ++r.cores_used;
  }
  if (!usable_[mask]) return;
  const Eigen::Matrix3d& inv = inv_[mask];
  const Eigen::Vector3d x = inv * Atb;  // (p, q, eps0), the least-squares solution of eq. (17)
  double ss = 0.0;
  for (int m = 0; m < cores_; ++m) {
    const auto k = static_cast<std::size_t>(m);
    if (!(mask & (1u << m))) continue;
    const double e = x(0) * cos_[k] + x(1) * sin_[k] + x(2) - eps[k];
    ss += e * e;
  }
  const int dof = r.cores_used - 3;
  r.residual_ss = ss;
  r.kappa_fiber = Eigen::Vector2d(-x(0), -x(1)) / d_;  // kappa (cos psi, sin psi) with psi = -beta
  r.eps0 = x(2);
  // Cov(p, q) = s^2 (A^T A)^-1 (top-left block); s from the noise model, or from the residual
  // when redundant cores show more scatter than the model.
  double s2 = sigma * sigma;
  if (dof > 0) s2 = std::max(s2, dof == 1 ? ss : ss / dof);  // (x / 1 is x: four cores skip a division)
  r.variance = s2 * 0.5 * (inv(0, 0) + inv(1, 1)) / (d_ * d_);
  // With redundant cores, a residual far above the noise means one core's peak belongs to another
  // grating (or fiber): refuse the set rather than let it corrupt the shape memory. The RMS
  // residual against the gate, compared squared (no square root per fit).
  const double gate = kResidualGateSigmas * sigma;
  r.inconsistent = dof > 0 && ss > gate * gate * r.cores_used;
  r.valid = !r.inconsistent && r.kappa_fiber.allFinite() && std::isfinite(r.variance);
}

}  // namespace pbn
