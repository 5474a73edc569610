#include "pbn/geometry/ptf.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace pbn::ptf {

Curvature curvature_pair(double kappa_per_m, double beta_rad) {
  return {kappa_per_m * std::cos(beta_rad), kappa_per_m * std::sin(beta_rad)};  // eq. (2)
}

se3::Vector6d unit_twist(const Curvature& c) {
  se3::Vector6d xi;
  xi << 1.0, 0.0, 0.0, 0.0, -c.y(), c.x();  // eq. (1) in the body frame
  return xi;
}

Curvature curvature_of_twist(const se3::Vector6d& xi) { return {xi(5), -xi(4)}; }

Frame Frame::from_pose(const Eigen::Matrix4d& X) {
  return {X.block<3, 1>(0, 0), X.block<3, 1>(0, 1), X.block<3, 1>(0, 2), X.block<3, 1>(0, 3)};
}

Eigen::Matrix4d Frame::pose() const {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.block<3, 1>(0, 0) = T;
  X.block<3, 1>(0, 1) = N1;
  X.block<3, 1>(0, 2) = N2;
  X.block<3, 1>(0, 3) = p;
  return X;
}

void advance(Frame& F, const Curvature& c, double ds_m) noexcept {
  // X exp(ds xi) for the twist of eq. (1), written out: the frame turns by theta = kappa ds in
  // the plane of T and w = k1 N1 + k2 N2. With A = sin(theta) / kappa and
  // B = (1 - cos(theta)) / kappa^2 (no division: their series in theta^2 for small angles):
  //   p' = p + A T + B w,   T' = (1 - kappa^2 B) T + A w,   n' = n - (n . w)(A T + B w)
  // for n = N1, N2, where n . w is k1 and k2. Equal to X * se3::exp(ds * unit_twist(c)).
  const double k2sq = c.squaredNorm();
  const double t2 = k2sq * ds_m * ds_m;  // theta^2
  double A, B;
  if (t2 < 1e-2) {
    // Multiplied by the reciprocals (constants), not divided: eight divisions a step made the
    // steps divider-bound. Each term is below 2e-3, so a last-bit difference in one is far below
    // the last bit of A and B.
    A = ds_m * (1.0 - t2 * (1.0 / 6.0) * (1.0 - t2 * (1.0 / 20.0) * (1.0 - t2 * (1.0 / 42.0) * (1.0 - t2 * (1.0 / 72.0)))));
    B = ds_m * ds_m * 0.5 * (1.0 - t2 * (1.0 / 12.0) * (1.0 - t2 * (1.0 / 30.0) * (1.0 - t2 * (1.0 / 56.0) * (1.0 - t2 * (1.0 / 90.0)))));
  } else {
    const double k = std::sqrt(k2sq), th = k * ds_m;
    A = std::sin(th) / k;
    B = (1.0 - std::cos(th)) / k2sq;
  }
  const Eigen::Vector3d w = c.x() * F.N1 + c.y() * F.N2;
  const Eigen::Vector3d turn = A * F.T + B * w;
  F.p += turn;
  F.T = (1.0 - k2sq * B) * F.T + A * w;
  F.N1 -= c.x() * turn;
  F.N2 -= c.y() * turn;
}

Eigen::Matrix4d advance(const Eigen::Matrix4d& X, const Curvature& c, double ds_m) {
  Frame F = Frame::from_pose(X);
  advance(F, c, ds_m);
  return F.pose();
}

Eigen::Matrix4d make_pose(const Eigen::Vector3d& p, const Eigen::Vector3d& T, const Eigen::Vector3d& N1) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  const Eigen::Vector3d t = T.normalized();
  const Eigen::Vector3d n1 = (N1 - N1.dot(t) * t).normalized();
  X.block<3, 1>(0, 0) = t;
  X.block<3, 1>(0, 1) = n1;
  X.block<3, 1>(0, 2) = t.cross(n1);
  X.block<3, 1>(0, 3) = p;
  return X;
}

}  // namespace pbn::ptf
