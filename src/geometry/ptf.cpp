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

Eigen::Matrix4d advance(const Eigen::Matrix4d& X, const Curvature& c, double ds_m) {
  return X * se3::exp(ds_m * unit_twist(c));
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
