#pragma once
// Parallel transport frame kinematics, eq. (1)-(2).
//
// The frame X = [T N1 N2 p] (columns) moves along arc length s with
//   dp/ds = T,  dT/ds = k1 N1 + k2 N2,  dN1/ds = -k1 T,  dN2/ds = -k2 T          (eq. 1)
// which, in the body frame, is the constant twist xi = [v; w] with v = (1, 0, 0) and
// w = (0, -k2, k1): the rotation about N2 (body z) turns T toward N1, the rotation about N1 is
// zero (no torsion). For a curvature pair held constant over a length ds the motion is therefore
// exactly X(s + ds) = X(s) exp(ds xi), with no Euler error.

#include <Eigen/Core>

#include "pbn/geometry/se3.hpp"

namespace pbn::ptf {

/// Curvature pair c = [k1, k2] in the tip frame [1/m] (eq. 2: k1 = k cos(beta), k2 = k sin(beta)).
using Curvature = Eigen::Vector2d;

/// eq. (2): the curvature pair of curvature kappa [1/m] in the bending plane at beta [rad] from N1.
Curvature curvature_pair(double kappa_per_m, double beta_rad);

/// The body twist per unit arc length of eq. (1) for the curvature pair c.
se3::Vector6d unit_twist(const Curvature& c);

/// The curvature pair that the body twist xi (per unit length) carries: c = (w_z, -w_y).
/// This is the inverse of unit_twist on its range and is the read-out of Algorithm 1, line 19.
Curvature curvature_of_twist(const se3::Vector6d& xi);

/// The frame of eq. (1) as four vectors: the same as the pose [T N1 N2 p], for loops that step
/// it many times.
struct Frame {
  Eigen::Vector3d T, N1, N2, p;
  static Frame from_pose(const Eigen::Matrix4d& X);
  Eigen::Matrix4d pose() const;
};

/// Advances the frame by arc length ds_m [m] at the constant curvature pair c (eq. 1, exact).
void advance(Frame& F, const Curvature& c, double ds_m) noexcept;
/// The same for a pose matrix.
Eigen::Matrix4d advance(const Eigen::Matrix4d& X, const Curvature& c, double ds_m);

/// The pose with position p and frame columns T, N1 (N2 = T x N1).
Eigen::Matrix4d make_pose(const Eigen::Vector3d& p, const Eigen::Vector3d& T, const Eigen::Vector3d& N1);

}  // namespace pbn::ptf
