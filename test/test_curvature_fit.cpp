// Strain (eq. 14-16) and the least-squares solution of eq. (17).
#include "pbn/sensing/curvature_fit.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "pbn/sensing/forward_model.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// Strains of eq. (17) for a curvature vector (fiber frame) and a bias.
std::array<double, kMaxCores> strains(const SensorConfig& cfg, const Eigen::Vector2d& k, double eps0) {
  std::array<double, kMaxCores> e{};
  for (int m = 0; m < cfg.cores; ++m) {
    const double th = cfg.core_angles_rad[static_cast<std::size_t>(m)];
    const double kappa = k.norm(), beta = -std::atan2(k.y(), k.x());
    e[static_cast<std::size_t>(m)] = -kappa * cfg.core_radius_m * std::cos(beta + th) + eps0;  // eq. (17) as printed
  }
  return e;
}

TEST(CurvatureFit, StrainIsTheRelativeWavelengthShiftOverTheGaugeFactor) {
  EXPECT_NEAR(fbg_strain(1550.0 * (1 + 0.737e-3), 1550.0, 0.737), 1e-3, 1e-15);  // eq. (16)
}

TEST(CurvatureFit, RecoversKappaBetaAndBiasFromFourCores) {
  const SensorConfig cfg;
  CurvatureFitter fitter;
  fitter.configure(cfg);
  std::array<std::uint8_t, kMaxCores> all{{1, 1, 1, 1, 0, 0}};
  for (const double beta_deg : {0.0, 37.0, 145.0, -100.0}) {
    const Eigen::Vector2d k = 8.0 * Eigen::Vector2d(std::cos(-beta_deg * kDeg), std::sin(-beta_deg * kDeg));
    const CurvatureFit f = fitter.fit(strains(cfg, k, 3e-5), all, 1e-6);
    ASSERT_TRUE(f.valid);
    EXPECT_EQ(f.cores_used, 4);
    EXPECT_NEAR(f.kappa_per_m(), 8.0, 1e-9);
    EXPECT_NEAR(std::remainder(f.beta_rad() - beta_deg * kDeg, 2 * 3.14159265358979), 0.0, 1e-9);
    EXPECT_NEAR(f.eps0, 3e-5, 1e-15);
    EXPECT_LT(f.residual(), 1e-15);
  }
}

TEST(CurvatureFit, ThreeCoresAreEnoughAndTwoAreNot) {
  const SensorConfig cfg;
  CurvatureFitter fitter;
  fitter.configure(cfg);
  const auto e = strains(cfg, {3.0, -4.0}, 0.0);
  const CurvatureFit three = fitter.fit(e, {{1, 0, 1, 1, 0, 0}}, 1e-6);
  ASSERT_TRUE(three.valid);
  EXPECT_NEAR(three.kappa_fiber.x(), 3.0, 1e-9);
  EXPECT_NEAR(three.kappa_fiber.y(), -4.0, 1e-9);
  EXPECT_FALSE(fitter.fit(e, {{1, 1, 0, 0, 0, 0}}, 1e-6).valid);
}

TEST(CurvatureFit, CollinearCoresCannotSeparateBendingFromBias) {
  SensorConfig cfg;
  cfg.core_angles_rad = {0.0, 3.14159265358979, 0.0, 3.14159265358979, 0.0, 0.0};  // one axis only
  CurvatureFitter fitter;
  fitter.configure(cfg);
  EXPECT_FALSE(fitter.fit(strains(cfg, {1.0, 0.0}, 0.0), {{1, 1, 1, 1, 0, 0}}, 1e-6).valid);
}

TEST(CurvatureFit, RedundantCoresReduceTheVarianceAndAResidualInflatesIt) {
  const SensorConfig cfg;
  CurvatureFitter fitter;
  fitter.configure(cfg);
  const auto e = strains(cfg, {5.0, 1.0}, 0.0);
  const CurvatureFit four = fitter.fit(e, {{1, 1, 1, 1, 0, 0}}, 1.75e-6);
  const CurvatureFit three = fitter.fit(e, {{1, 1, 1, 0, 0, 0}}, 1.75e-6);
  EXPECT_LT(four.variance, three.variance);
  // 1.75 microstrain per core is about 0.05 1/m per core (../shared/docs/paper-notes.md): a few 1e-3 (1/m)^2.
  EXPECT_GT(four.variance, 1e-4);
  EXPECT_LT(four.variance, 1e-2);
  auto bad = e;
  bad[2] += 2e-5;  // one core off by 20 microstrain
  EXPECT_GT(fitter.fit(bad, {{1, 1, 1, 1, 0, 0}}, 1.75e-6).variance, 10 * four.variance);
}

TEST(CurvatureFit, ACoreFarOffTheOthersMakesTheFitRefuseTheSet) {
  // One core's peak taken from another grating: 100 microstrain off, against 1.75 of noise.
  const SensorConfig cfg;
  CurvatureFitter fitter;
  fitter.configure(cfg);
  auto e = strains(cfg, {5.0, 1.0}, 0.0);
  ASSERT_TRUE(fitter.fit(e, {{1, 1, 1, 1, 0, 0}}, 1.75e-6).valid);
  e[1] += 1e-4;
  const CurvatureFit f = fitter.fit(e, {{1, 1, 1, 1, 0, 0}}, 1.75e-6);
  EXPECT_TRUE(f.inconsistent);
  EXPECT_FALSE(f.valid);
  // With exactly three cores nothing can be checked, and the fit stands.
  EXPECT_TRUE(fitter.fit(e, {{1, 1, 1, 0, 0, 0}}, 1.75e-6).valid);
}

TEST(CurvatureFit, AgreesWithTheForwardModelsStrains) {
  SensorConfig cfg;
  cfg.fiber[1].mount_rad = 30 * kDeg;
  FbgForwardModel fwd;
  fwd.configure(cfg, ReferenceWavelengths::nominal(cfg), {}, 1);
  CurvatureFitter fitter;
  fitter.configure(cfg);
  const ptf::Curvature k_needle(2.0, 6.0);
  std::array<double, kMaxCores> e{};
  for (int c = 0; c < 4; ++c) e[static_cast<std::size_t>(c)] = fwd.core_strain(1, c, k_needle);
  const CurvatureFit f = fitter.fit(e, {{1, 1, 1, 1, 0, 0}}, 1e-6);
  // In the fiber frame the curvature is the needle's rotated by -30 deg.
  const Eigen::Rotation2Dd rot(-30 * kDeg);
  EXPECT_LT((f.kappa_fiber - rot * k_needle).norm(), 1e-9);
}

}  // namespace
}  // namespace pbn
