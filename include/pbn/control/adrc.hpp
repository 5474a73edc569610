#pragma once
// Active disturbance rejection control of the curvature pair (Section III.B.1): the linear and
// nonlinear extended state observers (eq. 9, eq. 10-11), the control law (eq. 7-8) on two
// channels (MIMO, one per curvature component), and the Appendix's stability test.

#include <Eigen/Core>
#include <array>
#include <complex>

#include "pbn/geometry/ptf.hpp"

namespace pbn {

enum class EsoKind { kLinear, kNonlinear };

/// beta1, beta2 of the linear ESO from the observer bandwidth w0 (eq. 9).
enum class LinearEsoGains {
  kPaper,      ///< beta1 = 3 w0, beta2 = 3 w0^2 (the paper, after [36])
  kBandwidth,  ///< beta1 = 2 w0, beta2 = w0^2 (both observer poles at -w0)
};

/// The zeta2 update of eq. (10): as written it has no factor h.
enum class NonlinearZeta2Update {
  kAsWritten,  ///< zeta2 += beta2 fal(e, alpha2, delta)
  kScaledByH,  ///< zeta2 += h beta2 fal(e, alpha2, delta) (Han's usual discrete form)
};

struct AdrcConfig {
  EsoKind kind = EsoKind::kLinear;
  double h_s = 0.076;  ///< h, the sampling period [s] (Table IV: 0.076 LADRC, 0.11 NADRC)
  double kp = 2.48;    ///< k_p of eq. (8) [1/s]
  double b0 = 1.0;     ///< b_0, the estimate of the control gain b
  // Linear ESO (eq. 9)
  double omega_o = 1.32;  ///< w0, the observer bandwidth [rad/s] (Table IV)
  LinearEsoGains linear_gains = LinearEsoGains::kPaper;
  // Nonlinear ESO (eq. 10-11)
  double alpha1 = 0.7;
  double alpha2 = 0.45;
  double delta_per_m = 0.56;  ///< delta of fal, in curvature units [1/m]
  double beta1_n = 1.74;      ///< beta1^N [1/s]
  double beta2_n = 0.0;       ///< beta2^N; 0 means the paper's 2 / (5^2 h^1.2)
  NonlinearZeta2Update zeta2_update = NonlinearZeta2Update::kAsWritten;
};

/// fal of eq. (11), element-wise.
double fal(double e, double alpha, double delta) noexcept;

/// Closed-loop poles of the continuous LADRC (Appendix): the roots of
/// (s^2 + beta1 s + beta2)^2 (eq. 24) and -kp (eq. 25), per curvature channel.
std::array<std::complex<double>, 5> ladrc_closed_loop_poles(double kp, double beta1, double beta2);

/// The result of the stability test applied at configure.
struct StabilityReport {
  bool continuous_stable = false;  ///< Appendix: every pole of eq. (24)-(25) in the left half-plane
  double max_real_pole = 0.0;      ///< largest real part of those poles [1/s]
  bool discrete_stable = false;    ///< the sampled loop at h: spectral radius < 1
  double spectral_radius = 0.0;    ///< of the linearised discrete closed loop (plant, ESO, eq. 7-8)
  bool stable() const { return continuous_stable && discrete_stable; }
};

/// The Appendix's test, plus the same loop sampled at h (for the NESO: fal linearised for
/// |e| <= delta) with a plant gain ratio b / b0. The discrete test is what decides whether the
/// loop at period h converges; the Appendix's continuous test alone passes for any positive gains.
StabilityReport analyse_stability(const AdrcConfig& config, double b_over_b0 = 1.0);

/// One step of the observer + control law, for telemetry.
struct AdrcOutput {
  ptf::Curvature u0 = ptf::Curvature::Zero();       ///< eq. (8): k_p e_kappa [1/(m s)]
  ptf::Curvature u = ptf::Curvature::Zero();        ///< eq. (7): (u0 - zeta2) / b0 [1/(m s)]
  ptf::Curvature e_kappa = ptf::Curvature::Zero();  ///< c^d - zeta1 [1/m]
};

class Adrc {
 public:
  /// Validates every gain (finite, in range, stable by analyse_stability). Throws
  /// std::invalid_argument naming the key and the allowed range.
  void configure(const AdrcConfig& config);
  /// zeta1 = c0, zeta2 = 0.
  void reset(const ptf::Curvature& c0) noexcept;

  /// eq. (7)-(8) from the current estimates.
  AdrcOutput control(const ptf::Curvature& cd) const noexcept;
  /// One ESO step (eq. 9 or 10) with the measured curvature c and the input u that the
  /// actuators actually achieved (anti-windup: never the unsaturated command).
  void observe(const ptf::Curvature& c, const ptf::Curvature& u_achieved) noexcept;

  const ptf::Curvature& zeta1() const { return zeta1_; }
  const ptf::Curvature& zeta2() const { return zeta2_; }
  const AdrcConfig& config() const { return config_; }
  double beta1() const { return beta1_; }
  double beta2() const { return beta2_; }

 private:
  AdrcConfig config_;
  double beta1_ = 0.0, beta2_ = 0.0;
  ptf::Curvature zeta1_ = ptf::Curvature::Zero();
  ptf::Curvature zeta2_ = ptf::Curvature::Zero();
};

}  // namespace pbn
