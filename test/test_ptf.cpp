// Parallel transport frame kinematics (eq. 1-2): the exact advance against a fine numerical
// integration of eq. (1).
#include "pbn/geometry/ptf.hpp"

#include <cmath>

#include "test_util.hpp"

namespace pbn {
namespace {

// Independent reference: eq. (1) integrated with RK4 on [p, T, N1, N2].
Eigen::Matrix4d integrate_eq1(const Eigen::Matrix4d& X0, const ptf::Curvature& c, double L, int steps) {
  using State = Eigen::Matrix<double, 3, 4>;  // columns p, T, N1, N2
  auto f = [&](const State& x) {
    State d;
    d.col(0) = x.col(1);
    d.col(1) = c.x() * x.col(2) + c.y() * x.col(3);
    d.col(2) = -c.x() * x.col(1);
    d.col(3) = -c.y() * x.col(1);
    return d;
  };
  State x;
  x << X0.block<3, 1>(0, 3), X0.block<3, 3>(0, 0);
  const double h = L / steps;
  for (int i = 0; i < steps; ++i) {
    const State k1 = f(x), k2 = f(x + 0.5 * h * k1), k3 = f(x + 0.5 * h * k2), k4 = f(x + h * k3);
    x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.block<3, 3>(0, 0) = x.rightCols<3>();
  X.block<3, 1>(0, 3) = x.col(0);
  return X;
}

TEST(Ptf, AdvanceIsTheExactSolutionOfEquation1) {
  const Eigen::Matrix4d X0 = ptf::make_pose({0.01, -0.02, 0.0}, {0.2, 0.1, 1.0}, {1.0, 0.0, 0.0});
  for (const ptf::Curvature& c :
       {ptf::Curvature(6.67, 0.0), ptf::Curvature(-3.0, 4.0), ptf::Curvature(0.0, 0.0), ptf::Curvature(50.0, -20.0)}) {
    const Eigen::Matrix4d exact = ptf::advance(X0, c, 0.055);
    EXPECT_LT(test::max_abs_diff(exact, integrate_eq1(X0, c, 0.055, 4000)), 1e-11) << c.transpose();
  }
}

TEST(Ptf, AdvanceEqualsTheSe3ExponentialOfTheBodyTwist) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-300.0, 300.0), len(0.0, 0.02);
  const Eigen::Matrix4d X0 = ptf::make_pose({0.01, -0.02, 0.03}, {0.3, -0.2, 1.0}, {0.0, 1.0, 0.0});
  for (int k = 0; k < 20000; ++k) {
    const ptf::Curvature c(k % 3 == 0 ? 1e-3 * u(rng) : u(rng), u(rng));
    const double ds = k % 5 == 0 ? 1e-6 * len(rng) : len(rng);
    const Eigen::Matrix4d ref = X0 * se3::exp(ds * ptf::unit_twist(c));
    ASSERT_LT(test::max_abs_diff(ptf::advance(X0, c, ds), ref), 1e-14) << c.transpose() << " ds " << ds;
  }
}

TEST(Ptf, ManySmallStepsCompose) {
  // 4800 steps of 25 um equal one step of 120 mm at constant curvature.
  const ptf::Curvature c(4.0, -3.0);
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 4800; ++i) X = ptf::advance(X, c, 25e-6);
  EXPECT_LT(test::max_abs_diff(X, ptf::advance(Eigen::Matrix4d::Identity(), c, 0.12)), 1e-12);
}

TEST(Ptf, PositiveKappa1BendsTheTangentTowardN1) {
  const Eigen::Matrix4d X = ptf::advance(Eigen::Matrix4d::Identity(), {10.0, 0.0}, 0.01);
  EXPECT_GT(X(1, 0), 0.0);           // T gained a component along the initial N1 (body y)
  EXPECT_NEAR(X(2, 0), 0.0, 1e-15);  // and none along N2
  const Eigen::Matrix4d Y = ptf::advance(Eigen::Matrix4d::Identity(), {0.0, 10.0}, 0.01);
  EXPECT_GT(Y(2, 0), 0.0);  // positive kappa2 bends toward N2
}

TEST(Ptf, ZeroCurvatureIsAStraightLineWithoutTorsion) {
  const Eigen::Matrix4d X0 = ptf::make_pose({1, 2, 3}, {0, 0, 1}, {1, 0, 0});
  const Eigen::Matrix4d X = ptf::advance(X0, ptf::Curvature::Zero(), 0.12);
  EXPECT_LT(test::max_abs_diff(X.block<3, 1>(0, 3), Eigen::Vector3d(1, 2, 3.12)), 1e-15);
  EXPECT_LT(test::max_abs_diff(X.block<3, 3>(0, 0), X0.block<3, 3>(0, 0)), 1e-15);
}

TEST(Ptf, CurvaturePairFollowsEquation2AndRoundTripsThroughTheTwist) {
  const ptf::Curvature c = ptf::curvature_pair(5.0, 0.3);
  EXPECT_NEAR(c.x(), 5.0 * std::cos(0.3), 1e-15);
  EXPECT_NEAR(c.y(), 5.0 * std::sin(0.3), 1e-15);
  EXPECT_EQ(ptf::curvature_of_twist(ptf::unit_twist(c)), c);
}

TEST(Ptf, ConstantCurvatureTracesACircleOfRadiusOneOverKappa) {
  const double k = 6.67;
  const double L = 3.14159265358979 / k;  // half a turn
  const Eigen::Matrix4d X = ptf::advance(Eigen::Matrix4d::Identity(), ptf::curvature_pair(k, 0.0), L);
  EXPECT_NEAR(X(0, 3), 0.0, 1e-12);
  EXPECT_NEAR(X(1, 3), 2.0 / k, 1e-12);  // diameter along N1
  EXPECT_NEAR(X(0, 0), -1.0, 1e-12);     // T reversed
}

}  // namespace
}  // namespace pbn
