#include "pbn/control/adrc.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>
#include <string>

namespace pbn {
namespace {

struct Gains {
  double beta1, beta2;
};

Gains observer_gains(const AdrcConfig& c) {
  if (c.kind == EsoKind::kLinear) {
    const double w = c.omega_o;
    return c.linear_gains == LinearEsoGains::kPaper ? Gains{3.0 * w, 3.0 * w * w} : Gains{2.0 * w, w * w};  // eq. (9)
  }
  const double b2 = c.beta2_n > 0.0 ? c.beta2_n : 2.0 / (25.0 * std::pow(c.h_s, 1.2));  // beta2^N = 2/(5^2 h^1.2)
  return {c.beta1_n, b2};
}

// Per-step observer gains k1 (on zeta1) and k2 (on zeta2) of the linearised discrete ESO.
Gains step_gains(const AdrcConfig& c, const Gains& g) {
  if (c.kind == EsoKind::kLinear) return {c.h_s * g.beta1, c.h_s * g.beta2};
  const double l1 = g.beta1 / std::pow(c.delta_per_m, 1.0 - c.alpha1);  // fal slope inside |e| <= delta
  const double l2 = g.beta2 / std::pow(c.delta_per_m, 1.0 - c.alpha2);
  return {c.h_s * l1, c.zeta2_update == NonlinearZeta2Update::kScaledByH ? c.h_s * l2 : l2};
}

void require(bool ok, const std::string& key, const std::string& range, double got) {
  if (!ok || !std::isfinite(got))
    throw std::invalid_argument("controller." + key + " must be " + range + " (got " + std::to_string(got) + ")");
}

}  // namespace

double fal(double e, double alpha, double delta) noexcept {  // eq. (11)
  const double a = std::abs(e);
  if (a <= delta) return e / std::pow(delta, 1.0 - alpha);
  return std::pow(a, alpha) * (e > 0.0 ? 1.0 : -1.0);
}

std::array<std::complex<double>, 5> ladrc_closed_loop_poles(double kp, double beta1, double beta2) {
  // eq. (24): (s^2 + beta1 s + beta2)^2, each quadratic root twice; eq. (25) adds -kp.
  const std::complex<double> disc = std::sqrt(std::complex<double>(beta1 * beta1 - 4.0 * beta2, 0.0));
  const std::complex<double> r1 = 0.5 * (-beta1 + disc), r2 = 0.5 * (-beta1 - disc);
  return {r1, r2, r1, r2, std::complex<double>(-kp, 0.0)};
}

StabilityReport analyse_stability(const AdrcConfig& c, double b_over_b0) {
  StabilityReport rep;
  const Gains g = observer_gains(c);
  Gains gl = g;  // continuous equivalents for the Appendix test (NESO: fal slopes)
  if (c.kind == EsoKind::kNonlinear) {
    const Gains k = step_gains(c, g);
    gl = {k.beta1 / c.h_s, k.beta2 / c.h_s};
  }
  rep.max_real_pole = -1e300;
  for (const auto& p : ladrc_closed_loop_poles(c.kp, gl.beta1, gl.beta2)) rep.max_real_pole = std::max(rep.max_real_pole, p.real());
  rep.continuous_stable = rep.max_real_pole < 0.0;

  // Discrete loop per channel, state [x1, zeta1, zeta2] (a constant disturbance x2 is the
  // uncontrollable mode at 1 and is left out): plant x1' = x1 + h g b0 u with g = b / b0,
  // u = (-kp zeta1 - zeta2) / b0, ESO zeta1' = zeta1 + h (zeta2 + b0 u) + k1 (x1 - zeta1),
  // zeta2' = zeta2 + k2 (x1 - zeta1).
  const Gains k = step_gains(c, g);
  const double h = c.h_s, kp = c.kp, gr = b_over_b0;
  Eigen::Matrix3d M;
  M << 1.0, -h * gr * kp, -h * gr,           //
      k.beta1, 1.0 - h * kp - k.beta1, 0.0,  //
      k.beta2, -k.beta2, 1.0;
  const Eigen::EigenSolver<Eigen::Matrix3d> es(M, false);
  rep.spectral_radius = es.eigenvalues().cwiseAbs().maxCoeff();
  rep.discrete_stable = rep.spectral_radius < 1.0;
  return rep;
}

void Adrc::configure(const AdrcConfig& c) {
  require(c.h_s > 0.0 && c.h_s <= 10.0, "h_s", "in (0, 10] s", c.h_s);
  require(c.kp > 0.0, "kp", "> 0", c.kp);
  require(c.b0 > 0.0, "b0", "> 0", c.b0);
  if (c.kind == EsoKind::kLinear) {
    require(c.omega_o > 0.0, "omega_o", "> 0", c.omega_o);
  } else {
    require(c.alpha1 > 0.0 && c.alpha1 < 1.0, "alpha1", "in (0, 1)", c.alpha1);
    require(c.alpha2 > 0.0 && c.alpha2 < 1.0, "alpha2", "in (0, 1)", c.alpha2);
    require(c.delta_per_m > 0.0, "delta", "> 0 (1/m)", c.delta_per_m);
    require(c.beta1_n > 0.0, "beta1", "> 0", c.beta1_n);
    require(c.beta2_n >= 0.0, "beta2", ">= 0 (0 = the paper's 2/(5^2 h^1.2))", c.beta2_n);
  }
  const StabilityReport rep = analyse_stability(c);
  if (!rep.stable())
    throw std::invalid_argument("controller: kp = " + std::to_string(c.kp) + ", h_s = " + std::to_string(c.h_s) +
                                (c.kind == EsoKind::kLinear
                                     ? ", omega_o = " + std::to_string(c.omega_o)
                                     : ", beta1 = " + std::to_string(c.beta1_n) + ", delta = " + std::to_string(c.delta_per_m)) +
                                " give an unstable loop (Appendix test: max pole real part " + std::to_string(rep.max_real_pole) +
                                " must be < 0; sampled at h: spectral radius " + std::to_string(rep.spectral_radius) + " must be < 1)");
  config_ = c;
  const Gains g = observer_gains(c);
  beta1_ = g.beta1;
  beta2_ = g.beta2;
  reset(ptf::Curvature::Zero());
}

void Adrc::reset(const ptf::Curvature& c0) noexcept {
  zeta1_ = c0;
  zeta2_.setZero();
}

AdrcOutput Adrc::control(const ptf::Curvature& cd) const noexcept {
  AdrcOutput out;
  out.e_kappa = cd - zeta1_;               // e_kappa = c^d - zeta1
  out.u0 = config_.kp * out.e_kappa;       // eq. (8)
  out.u = (out.u0 - zeta2_) / config_.b0;  // eq. (7)
  return out;
}

void Adrc::observe(const ptf::Curvature& c, const ptf::Curvature& u) noexcept {
  const double h = config_.h_s, b0 = config_.b0;
  const ptf::Curvature e = c - zeta1_;
  if (config_.kind == EsoKind::kLinear) {  // eq. (9)
    const ptf::Curvature z1 = zeta1_ + h * (zeta2_ + b0 * u + beta1_ * e);
    zeta2_ += h * beta2_ * e;
    zeta1_ = z1;
    return;
  }
  ptf::Curvature f1, f2;  // eq. (10), fal of eq. (11) element-wise
  for (int i = 0; i < 2; ++i) {
    f1(i) = fal(e(i), config_.alpha1, config_.delta_per_m);
    f2(i) = fal(e(i), config_.alpha2, config_.delta_per_m);
  }
  const ptf::Curvature z1 = zeta1_ + h * (zeta2_ + b0 * u + beta1_ * f1);
  const double k2 = config_.zeta2_update == NonlinearZeta2Update::kScaledByH ? h * beta2_ : beta2_;
  zeta2_ += k2 * f2;
  zeta1_ = z1;
}

}  // namespace pbn
