#include "pbn/geometry/se3.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace pbn::se3 {
namespace {

// Below this angle the closed-form coefficients lose digits to cancellation and their Taylor
// series (to theta^4, error O(theta^6) < 1e-18 here) are used instead.
constexpr double kSmallAngle = 1e-3;

// Coefficients of exp: R = I + a W + b W^2, V = I + b W + c W^2 (W = [w]x, theta = |w|).
struct ExpCoefficients {
  double a, b, c;
};

ExpCoefficients exp_coefficients(double theta) {
  const double t2 = theta * theta;
  if (theta < kSmallAngle) {
    return {1.0 - t2 / 6.0 + t2 * t2 / 120.0,            // sin(t)/t
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,           // (1-cos t)/t^2
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0};  // (t - sin t)/t^3
  }
  const double s = std::sin(theta), co = std::cos(theta);
  return {s / theta, (1.0 - co) / t2, (theta - s) / (t2 * theta)};
}

// V^-1 = I - W/2 + d W^2 with d = (1 - theta sin t / (2 (1 - cos t))) / theta^2.
double vinv_coefficient(double theta) {
  const double t2 = theta * theta;
  if (theta < kSmallAngle) return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
  return (1.0 - theta * std::sin(theta) / (2.0 * (1.0 - std::cos(theta)))) / t2;
}

}  // namespace

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return W;
}

Eigen::Matrix4d hat(const Vector6d& xi) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = skew(xi.tail<3>());
  X.topRightCorner<3, 1>() = xi.head<3>();
  return X;
}

Vector6d vee(const Eigen::Matrix4d& X) {
  Vector6d xi;
  xi.head<3>() = X.topRightCorner<3, 1>();
  xi.tail<3>() << 0.5 * (X(2, 1) - X(1, 2)), 0.5 * (X(0, 2) - X(2, 0)), 0.5 * (X(1, 0) - X(0, 1));
  return xi;
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const ExpCoefficients k = exp_coefficients(w.norm());
  const Eigen::Matrix3d W = skew(w);
  return Eigen::Matrix3d::Identity() + k.a * W + k.b * W * W;
}

double orthogonality_error(const Eigen::Matrix3d& R) { return (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(); }

Eigen::Matrix3d orthonormalize(const Eigen::Matrix3d& R) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0.0) U.col(2) = -U.col(2);
  return U * V.transpose();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& R_in) {
  return log_so3_orthonormal(orthogonality_error(R_in) > kOrthonormalTolerance ? orthonormalize(R_in) : R_in);
}

Eigen::Vector3d log_so3_orthonormal(const Eigen::Matrix3d& R) {
  // 2 sin(theta) n = vee(R - R^T), 2 cos(theta) = trace(R) - 1; atan2 keeps theta accurate
  // over the whole range [0, pi] (acos loses half the digits near 0 and pi).
  const Eigen::Vector3d s2(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double sin_t = 0.5 * s2.norm();
  const double cos_t = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  const double theta = std::atan2(sin_t, cos_t);
  if (cos_t > -0.5) {
    // theta < 2pi/3: n sin(theta) is well conditioned. theta / sin(theta) with its series.
    const double t2 = theta * theta;
    const double k = theta < kSmallAngle ? 0.5 * (1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0) : 0.5 * theta / sin_t;
    return k * s2;
  }
  // Near pi: sin(theta) -> 0 loses the axis; read it from the symmetric part
  // (R + R^T)/2 = cos(t) I + (1 - cos t) n n^T, taking the best-conditioned column.
  const Eigen::Matrix3d nnT = (0.5 * (R + R.transpose()) - cos_t * Eigen::Matrix3d::Identity()) / (1.0 - cos_t);
  Eigen::Index i = 0;
  nnT.diagonal().maxCoeff(&i);
  Eigen::Vector3d n = nnT.col(i) / std::sqrt(std::max(nnT(i, i), 1e-300));
  n.normalize();
  if (n.dot(s2) < 0.0) n = -n;  // the sign of sin(theta) n; at theta = pi either sign is valid
  return theta * n;
}

Eigen::Matrix4d exp(const Vector6d& xi) {
  const Eigen::Vector3d w = xi.tail<3>();
  const ExpCoefficients k = exp_coefficients(w.norm());
  const Eigen::Matrix3d W = skew(w);
  const Eigen::Matrix3d W2 = W * W;
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() += k.a * W + k.b * W2;
  X.topRightCorner<3, 1>() = (Eigen::Matrix3d::Identity() + k.b * W + k.c * W2) * xi.head<3>();
  return X;
}

Vector6d log(const Eigen::Matrix4d& X) {
  const Eigen::Vector3d w = log_so3(X.topLeftCorner<3, 3>());
  const Eigen::Matrix3d W = skew(w);
  const double d = vinv_coefficient(w.norm());
  Vector6d xi;
  xi.head<3>() = (Eigen::Matrix3d::Identity() - 0.5 * W + d * W * W) * X.topRightCorner<3, 1>();
  xi.tail<3>() = w;
  return xi;
}

Eigen::Matrix4d inverse(const Eigen::Matrix4d& X) {
  Eigen::Matrix4d Y = Eigen::Matrix4d::Identity();
  Y.topLeftCorner<3, 3>() = X.topLeftCorner<3, 3>().transpose();
  Y.topRightCorner<3, 1>() = -Y.topLeftCorner<3, 3>() * X.topRightCorner<3, 1>();
  return Y;
}

}  // namespace pbn::se3
