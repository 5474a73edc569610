// Extended state observers (eq. 9-11), the control law (eq. 7-8) and the Appendix's test.
#include "pbn/control/adrc.hpp"

#include <cmath>

#include "pbn/paper.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

TEST(Fal, IsLinearInsideDeltaAndAPowerOutsideAndContinuousAtDelta) {
  EXPECT_NEAR(fal(0.1, 0.5, 0.56), 0.1 / std::pow(0.56, 0.5), 1e-15);
  EXPECT_NEAR(fal(-2.0, 0.5, 0.56), -std::sqrt(2.0), 1e-15);
  EXPECT_NEAR(fal(0.56, 0.7, 0.56), fal(0.56 + 1e-12, 0.7, 0.56), 1e-11);
  EXPECT_EQ(fal(0.0, 0.7, 0.56), 0.0);
}

TEST(Adrc, LinearGainsArePaperOrBandwidthParametrised) {
  AdrcConfig c = paper::table4_ladrc().adrc;
  Adrc a;
  a.configure(c);
  EXPECT_DOUBLE_EQ(a.beta1(), 3.0 * 1.32);
  EXPECT_DOUBLE_EQ(a.beta2(), 3.0 * 1.32 * 1.32);
  c.linear_gains = LinearEsoGains::kBandwidth;
  a.configure(c);
  EXPECT_DOUBLE_EQ(a.beta1(), 2.0 * 1.32);
  EXPECT_DOUBLE_EQ(a.beta2(), 1.32 * 1.32);
}

TEST(Adrc, NonlinearBeta2IsThePaperFunctionOfH) {
  Adrc a;
  a.configure(paper::table4_nadrc().adrc);
  EXPECT_NEAR(a.beta2(), 2.0 / (25.0 * std::pow(0.11, 1.2)), 1e-15);
}

// The ESO on the plant c' = c + h (b u + f): zeta1 -> c, zeta2 -> (b - b0) u + f for constant f.
template <typename Plant>
void run_observer(Adrc& a, Plant&& u_of_t, double f, double b, int steps, ptf::Curvature& c) {
  const double h = a.config().h_s;
  for (int k = 0; k < steps; ++k) {
    const ptf::Curvature u = u_of_t(k);
    a.observe(c, u);
    c += h * (b * u + ptf::Curvature::Constant(f));
  }
}

TEST(Adrc, LinearObserverEstimatesAConstantDisturbance) {
  Adrc a;
  a.configure(paper::table4_ladrc().adrc);
  ptf::Curvature c(1.0, -2.0);
  a.reset(ptf::Curvature::Zero());
  run_observer(
      a, [](int) { return ptf::Curvature(0.5, 0.5); }, 0.8, 1.0, 600, c);
  EXPECT_NEAR(a.zeta2().x(), 0.8, 1e-3);
  EXPECT_NEAR(a.zeta2().y(), 0.8, 1e-3);
  EXPECT_NEAR(a.zeta1().x(), c.x(), 0.05);
}

TEST(Adrc, NonlinearObserverEstimatesAConstantDisturbanceInBothZeta2Readings) {
  for (const auto mode : {NonlinearZeta2Update::kAsWritten, NonlinearZeta2Update::kScaledByH}) {
    AdrcConfig cfg = paper::table4_nadrc().adrc;
    cfg.zeta2_update = mode;
    Adrc a;
    a.configure(cfg);
    ptf::Curvature c(0.0, 0.0);
    a.reset(c);
    run_observer(
        a, [](int) { return ptf::Curvature::Zero(); }, 0.3, 1.0, 3000, c);
    EXPECT_NEAR(a.zeta2().x(), 0.3, 5e-3) << static_cast<int>(mode);
  }
}

TEST(Adrc, ControlLawCancelsTheEstimatedDisturbance) {
  Adrc a;
  AdrcConfig cfg = paper::table4_ladrc().adrc;
  cfg.b0 = 2.0;
  a.configure(cfg);
  a.reset(ptf::Curvature(1.0, 1.0));
  const AdrcOutput out = a.control(ptf::Curvature(3.0, 1.0));
  EXPECT_DOUBLE_EQ(out.e_kappa.x(), 2.0);
  EXPECT_DOUBLE_EQ(out.u0.x(), 2.48 * 2.0);       // eq. (8)
  EXPECT_DOUBLE_EQ(out.u.x(), 2.48 * 2.0 / 2.0);  // eq. (7) with zeta2 = 0
  EXPECT_DOUBLE_EQ(out.u.y(), 0.0);
}

TEST(AdrcStability, AppendixPolesAreTheRootsOfEquation24AndMinusKp) {
  const auto poles = ladrc_closed_loop_poles(2.48, 3.96, 5.2272);
  for (int i = 0; i < 4; ++i) {
    const std::complex<double> s = poles[static_cast<std::size_t>(i)];
    EXPECT_LT(std::abs(s * s + 3.96 * s + 5.2272), 1e-12);
  }
  EXPECT_EQ(poles[4], std::complex<double>(-2.48, 0.0));
}

TEST(AdrcStability, TableIVParametersAreStableAtTheirSamplingPeriod) {
  const StabilityReport l = analyse_stability(paper::table4_ladrc().adrc);
  EXPECT_TRUE(l.stable());
  EXPECT_LT(l.spectral_radius, 0.95);
  const StabilityReport n = analyse_stability(paper::table4_nadrc().adrc);
  EXPECT_TRUE(n.stable());
}

TEST(AdrcStability, AnObserverTooFastForItsSamplingPeriodIsRefusedAtConfigure) {
  AdrcConfig c = paper::table4_ladrc().adrc;
  c.omega_o = 20.0;  // h beta1 = 4.6: the discrete observer diverges
  EXPECT_FALSE(analyse_stability(c).stable());
  Adrc a;
  try {
    a.configure(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unstable"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("omega_o"), std::string::npos);
  }
  c = paper::table4_ladrc().adrc;
  c.kp = 30.0;  // 1 - h kp < -1
  EXPECT_THROW(a.configure(c), std::invalid_argument);
}

TEST(AdrcStability, ThePlantGainRatioEntersTheDiscreteTest) {
  const AdrcConfig c = paper::table4_ladrc().adrc;
  EXPECT_TRUE(analyse_stability(c, 1.0).discrete_stable);
  EXPECT_FALSE(analyse_stability(c, 20.0).discrete_stable);
}

// Independent check of the discrete test: run the sampled loop itself (plant c' = c + h g b0 u,
// g = b / b0) and see whether it decays or grows.
double simulate_loop(const AdrcConfig& c, double g, int steps) {
  Adrc a;
  a.configure(c);
  a.reset(ptf::Curvature::Zero());
  double x = 1.0;
  for (int k = 0; k < steps; ++k) {
    const AdrcOutput out = a.control(ptf::Curvature::Zero());
    a.observe(ptf::Curvature(x, 0.0), out.u);
    x += c.h_s * g * c.b0 * out.u.x();
  }
  return std::abs(x) + std::abs(a.zeta1().x()) + std::abs(a.zeta2().x());
}

TEST(AdrcStability, TheDiscreteTestAgreesWithTheSimulatedLoop) {
  const AdrcConfig c = paper::table4_ladrc().adrc;
  for (const double g : {0.5, 1.0, 3.0, 8.0, 20.0}) {
    const StabilityReport rep = analyse_stability(c, g);
    const double mag = simulate_loop(c, g, 600);
    if (rep.spectral_radius < 0.99) {
      EXPECT_LT(mag, 1e-3) << "g = " << g;
    } else if (rep.spectral_radius > 1.01) {
      EXPECT_GT(mag, 1e3) << "g = " << g;
    }
  }
}

TEST(Adrc, BadGainsNameTheKey) {
  Adrc a;
  AdrcConfig c = paper::table4_nadrc().adrc;
  c.alpha1 = 1.5;
  try {
    a.configure(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller.alpha1 must be in (0, 1)"), std::string::npos) << e.what();
  }
  c = paper::table4_ladrc().adrc;
  c.h_s = std::nan("");
  EXPECT_THROW(a.configure(c), std::invalid_argument);
}

}  // namespace
}  // namespace pbn
