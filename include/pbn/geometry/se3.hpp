#pragma once
// SE(3) exponential and logarithm in closed form.
//
// Conventions (used throughout pbn):
//  - A pose X is a 4x4 homogeneous transform [R p; 0 1]. The needle tip frame has the columns
//    of R = [T N1 N2] (Algorithm 1, line 16): body x is the tangent T, y is N1, z is N2.
//  - A twist xi = [v; w] in R^6: linear part v first, angular part w second (manif's order).
//    hat(xi) = [[w]x v; 0 0], and exp(hat(xi)) is the pose reached after unit "time".
//
// References: closed forms for exp/log of SE(3), e.g. Murray, Li, Sastry (1994) Ch. 2 and
// Sola et al., "A micro Lie theory" (2018) eq. (172)-(174); the series are their Taylor
// expansions in the rotation angle theta.

#include <Eigen/Core>

namespace pbn::se3 {

using Vector6d = Eigen::Matrix<double, 6, 1>;

/// [w]x: the skew-symmetric matrix with [w]x a = w x a.
Eigen::Matrix3d skew(const Eigen::Vector3d& w);
/// hat(xi) = [[w]x v; 0 0].
Eigen::Matrix4d hat(const Vector6d& xi);
/// vee(hat(xi)) = xi (reads the 4x4 twist matrix, ignores its symmetric part).
Vector6d vee(const Eigen::Matrix4d& xi_hat);

/// SO(3) exponential (Rodrigues), with series for small angles.
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w);
/// SO(3) logarithm: theta in [0, pi]. Robust near pi (axis from the symmetric part) and near 0
/// (series). Input that is slightly non-orthogonal is projected onto SO(3) first.
Eigen::Vector3d log_so3(const Eigen::Matrix3d& R);
/// The same for R the caller knows to be orthonormal within kOrthonormalTolerance: log_so3
/// without its check (the same result, to the bit, for such R).
Eigen::Vector3d log_so3_orthonormal(const Eigen::Matrix3d& R);

/// SE(3) exponential exp(hat(xi)), closed form.
Eigen::Matrix4d exp(const Vector6d& xi);
/// SE(3) logarithm: the twist xi with exp(xi) == X and |w| <= pi. At exactly pi the axis sign
/// is ambiguous; the positive-sign branch is returned (both are valid logarithms).
Vector6d log(const Eigen::Matrix4d& X);

/// Inverse of a homogeneous transform, [R^T -R^T p; 0 1].
Eigen::Matrix4d inverse(const Eigen::Matrix4d& X);

/// The rotation nearest to R in the Frobenius norm (polar decomposition via a fixed-size SVD),
/// with det = +1. Used on input whose orthogonality error exceeds kOrthonormalTolerance.
Eigen::Matrix3d orthonormalize(const Eigen::Matrix3d& R);
/// max |R^T R - I|, the orthogonality error.
double orthogonality_error(const Eigen::Matrix3d& R);
constexpr double kOrthonormalTolerance = 1e-12;

}  // namespace pbn::se3
