// SE(3) exp/log: closed forms, series near zero, the branch near pi, re-orthonormalisation.
#include "pbn/geometry/se3.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "pbn/control/nlgl.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

using se3::Vector6d;
using test::max_abs_diff;
constexpr double kPi = 3.14159265358979323846;

// The rotation angles the property test draws from: generic, tiny, and just below pi.
double draw_angle(std::mt19937_64& rng, int k) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  switch (k % 4) {
    case 0: return u(rng) * kPi * 0.999;                              // generic
    case 1: return std::pow(10.0, -12.0 + 9.0 * u(rng));              // 1e-12 .. 1e-3
    case 2: return kPi - std::pow(10.0, -9.0 + 7.0 * u(rng));         // pi - 1e-9 .. pi - 1e-2
    default: return k % 8 == 3 ? 0.0 : 1e-3 * (1.0 + u(rng) * 1e-3);  // exactly 0, the series boundary
  }
}

TEST(Se3, LogInvertsExpOver100000RandomTwistsIncludingNearZeroAndNearPi) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  double worst = 0.0;
  for (int k = 0; k < 100000; ++k) {
    Vector6d xi;
    xi.head<3>() << u(rng), u(rng), u(rng);
    xi.tail<3>() = draw_angle(rng, k) * test::random_unit(rng);
    const Vector6d back = se3::log(se3::exp(xi));
    const double err = max_abs_diff(back, xi);
    worst = std::max(worst, err);
    ASSERT_LT(err, 1e-8) << "k = " << k << ", theta = " << xi.tail<3>().norm();
  }
  RecordProperty("worst_error", test::sci(worst));
}

TEST(Se3, ExpInvertsLogOnRandomPoses) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 20000; ++k) {
    Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
    X.topLeftCorner<3, 3>() = Eigen::AngleAxisd(draw_angle(rng, k), test::random_unit(rng)).toRotationMatrix();
    X.topRightCorner<3, 1>() << u(rng), u(rng), u(rng);
    ASSERT_LT(max_abs_diff(se3::exp(se3::log(X)), X), 1e-9) << "k = " << k;
  }
}

TEST(Se3, ExpMatchesTheMatrixExponentialSeries) {
  // Independent check: the power series of the 4x4 twist matrix, summed to convergence.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    Vector6d xi;
    xi << u(rng), u(rng), u(rng), u(rng), u(rng), u(rng);
    const Eigen::Matrix4d A = se3::hat(xi);
    Eigen::Matrix4d sum = Eigen::Matrix4d::Identity(), term = Eigen::Matrix4d::Identity();
    for (int n = 1; n < 40; ++n) {
      term = term * A / n;
      sum += term;
    }
    ASSERT_LT(max_abs_diff(se3::exp(xi), sum), 1e-12);
  }
}

TEST(Se3, LogAtExactlyPiReturnsAValidLogarithm) {
  for (const Eigen::Vector3d& axis :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 1).normalized(), Eigen::Vector3d(-1, 2, 3).normalized()}) {
    Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
    X.topLeftCorner<3, 3>() = Eigen::AngleAxisd(kPi, axis).toRotationMatrix();
    X.topRightCorner<3, 1>() << 0.1, -0.2, 0.3;
    const Vector6d xi = se3::log(X);
    EXPECT_NEAR(xi.tail<3>().norm(), kPi, 1e-12);
    EXPECT_LT(max_abs_diff(se3::exp(xi), X), 1e-12);  // either sign of the axis is a valid log
  }
}

TEST(Se3, LogOfTheIdentityIsZero) { EXPECT_LT(se3::log(Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-300); }

TEST(Se3, SlightlyNonOrthogonalInputIsProjectedInsteadOfGivingNaN) {
  // A rotation near pi perturbed by 1e-7: acos-based logs return NaN on such input.
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() = Eigen::AngleAxisd(kPi - 1e-9, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  X(0, 0) -= 1e-7;
  X(1, 1) -= 1e-7;  // trace < -1: out of acos's domain
  ASSERT_GT(se3::orthogonality_error(X.topLeftCorner<3, 3>()), se3::kOrthonormalTolerance);
  const Vector6d xi = se3::log(X);
  ASSERT_TRUE(xi.allFinite());
  EXPECT_NEAR(xi.tail<3>().norm(), kPi, 1e-6);
  const Eigen::Matrix3d R = se3::orthonormalize(X.topLeftCorner<3, 3>());
  EXPECT_LT(se3::orthogonality_error(R), 1e-14);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
}

// The guidance checks the tip's rotation once per step and then takes log_so3_orthonormal of
// R^T R^d (Nlgl::kTipOrthonormal): a rotation within 1e-14 of SO(3), times one built orthonormal,
// must pass log_so3's own check, so that both give the same logarithm to the bit.
TEST(Se3, ARotationWithin1e14TimesAnOrthonormalOneNeedsNoProjection) {
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0.0;
  int near_limit = 0;
  for (int k = 0; k < 20000; ++k) {
    Eigen::Matrix3d R = Eigen::AngleAxisd(draw_angle(rng, k), test::random_unit(rng)).toRotationMatrix();
    Eigen::Matrix3d E;
    for (int i = 0; i < 9; ++i) E(i / 3, i % 3) = u(rng);
    R += 0.4 * Nlgl::kTipOrthonormal * E;  // off SO(3) by up to about the gate
    const double err = se3::orthogonality_error(R);
    if (!(err <= Nlgl::kTipOrthonormal)) continue;  // the guidance would take the checked log
    near_limit += err > 0.5 * Nlgl::kTipOrthonormal;
    const Eigen::Matrix3d Y = Eigen::AngleAxisd(draw_angle(rng, k + 1), test::random_unit(rng)).toRotationMatrix();
    const Eigen::Matrix3d P = R.transpose() * Y;
    worst = std::max(worst, se3::orthogonality_error(P));
    ASSERT_LE(se3::orthogonality_error(P), se3::kOrthonormalTolerance) << "k = " << k;
    const Eigen::Vector3d a = se3::log_so3(P), b = se3::log_so3_orthonormal(P);
    ASSERT_TRUE(a == b) << "k = " << k;
  }
  EXPECT_LT(worst, 1e-13) << "the bound of Nlgl::kTipOrthonormal: 9e-14 plus rounding";
  EXPECT_GT(near_limit, 1000) << "rotations near the gate's limit must be among them";
}

TEST(Se3, OrthonormalizeReturnsAProperRotationForAReflection) {
  const Eigen::Matrix3d M = Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal();
  EXPECT_NEAR(se3::orthonormalize(M).determinant(), 1.0, 1e-14);
}

TEST(Se3, HatAndVeeAreInverse) {
  Vector6d xi;
  xi << 1, 2, 3, 4, 5, 6;
  EXPECT_EQ(se3::vee(se3::hat(xi)), xi);
  EXPECT_LT(max_abs_diff(se3::inverse(se3::exp(xi)) * se3::exp(xi), Eigen::Matrix4d::Identity()), 1e-12);
}

}  // namespace
}  // namespace pbn
