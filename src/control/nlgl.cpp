#include "pbn/control/nlgl.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "pbn/geometry/reference_path.hpp"
#include "pbn/geometry/se3.hpp"
#include "pbn/units.hpp"

namespace pbn {
namespace {

void check_common(const NlglConfig& c) {
  if (!(c.sphere_radius_m > 0.0) || !std::isfinite(c.sphere_radius_m))
    throw std::invalid_argument("controller.sphere_radius_mm must be > 0 (got " + std::to_string(units::m_to_mm(c.sphere_radius_m)) + ")");
  if (!(c.step_m > 0.0) || !std::isfinite(c.step_m))
    throw std::invalid_argument("controller.step_mm must be > 0 (got " + std::to_string(units::m_to_mm(c.step_m)) + ")");
}

// The sphere Algorithm 1 intersects with the path: r, or the step where it is longer and the sphere
// is step-aware (NlglConfig::sphere_at_least_step). The cross-track law has no sphere: its r is a
// look-ahead along the path and stays as given.
double sphere_radius_used(const NlglConfig& c) noexcept {
  const bool widen = c.sphere_at_least_step && c.law != GuidanceLaw::kCrossTrack;
  return widen ? std::max(c.sphere_radius_m, c.step_m) : c.sphere_radius_m;
}

}  // namespace

const char* to_string(GuidanceLaw law) noexcept {
  switch (law) {
    case GuidanceLaw::kTwist: return "twist";
    case GuidanceLaw::kArc: return "arc";
    case GuidanceLaw::kCrossTrack: return "cross_track";
    case GuidanceLaw::kAuto: return "auto";
  }
  return "?";
}

void Nlgl::configure(const NlglConfig& config, const ReferencePath* path) {
  check_common(config);
  if (path == nullptr) throw std::invalid_argument("Nlgl::configure: no reference path");
  const double kmax = path->kappa_max_per_m();
  const double r = sphere_radius_used(config);
  if (kmax > 0.0 && !(r < 1.0 / kmax))
    throw std::invalid_argument(
        std::string(r > config.sphere_radius_m ? "controller.step_mm (the step-aware sphere's radius, controller.sphere_at_least_step)"
                                               : "controller.sphere_radius_mm") +
        " = " + std::to_string(units::m_to_mm(r)) + " must be < 1/kappa_max = " + std::to_string(units::m_to_mm(1.0 / kmax)) +
        " mm of the reference path (Section III.A)");
  if (!(config.max_curvature_per_m >= 0.0) || !(config.sphere_radius_max_m >= 0.0))
    throw std::invalid_argument("controller.max_curvature_per_m and sphere_radius_max_mm must be >= 0");
  config_ = config;
  kmax_per_m_ = config.max_curvature_per_m;
  path_ = path;
  r_m_ = r;
  r_max_m_ = config.sphere_radius_max_m > 0.0 ? config.sphere_radius_max_m : 0.06;
  if (kmax > 0.0) r_max_m_ = std::min(r_max_m_, 0.9 / kmax);
  r_max_m_ = std::max(r_max_m_, r_m_);
  shell_.reserve(path->chunk_count(), path->size());
}

void Nlgl::configure_target_mode(const NlglConfig& config) {
  check_common(config);
  config_ = config;
  kmax_per_m_ = config.max_curvature_per_m;
  r_m_ = sphere_radius_used(config);
  path_ = nullptr;
}

void Nlgl::desired_curvature(const Eigen::Matrix4d& X, const Eigen::Vector3d& ps, double step_m, GuidanceResult& out,
                             bool tip_orthonormal) noexcept {
  const Eigen::Vector3d pT = X.block<3, 1>(0, 3);
  const Eigen::Vector3d N1 = X.block<3, 1>(0, 1), N2 = X.block<3, 1>(0, 2);
  const Eigen::Vector3d d = ps - pT;
  const double dist = d.norm();
  out.pseudo_target = ps;
  if (!(dist > 1e-12) || !std::isfinite(dist)) {  // p_s at the tip: no direction to steer to
    out.valid = false;
    out.cd.setZero();
    return;
  }
  const Eigen::Vector3d Td = d / dist;  // line 13
  Eigen::Vector3d n1 = N2.cross(Td);    // line 14
  double n1_norm = n1.norm();
  out.degenerate_frame = n1_norm < 1e-9;
  if (out.degenerate_frame) {
    // N2 parallel to T^d: line 14 is undefined. N1 is then orthogonal to T^d; keep it.
    n1 = N1 - N1.dot(Td) * Td;
    n1_norm = n1.norm();
  }
  const Eigen::Vector3d N1d = n1 / n1_norm;
  const Eigen::Vector3d N2d = Td.cross(N1d).normalized();  // line 15
  Eigen::Matrix4d Xd = Eigen::Matrix4d::Identity();        // line 17
  Xd.block<3, 1>(0, 0) = Td;
  Xd.block<3, 1>(0, 1) = N1d;
  Xd.block<3, 1>(0, 2) = N2d;
  Xd.block<3, 1>(0, 3) = ps;
  out.desired_pose = Xd;
  // Line 18, A = log(X^-1 X^d) / m, and line 19 reads entries (1,0) and (2,0) of its twist
  // matrix: the rotational part alone, which is the SO(3) log of R^T R^d (the translation's
  // V^-1 p, half of se3::log's work, is not needed).
  se3::Vector6d A = se3::Vector6d::Zero();
  const Eigen::Matrix3d R = X.topLeftCorner<3, 3>().transpose() * Xd.topLeftCorner<3, 3>();
  A.tail<3>() = (tip_orthonormal ? se3::log_so3_orthonormal(R) : se3::log_so3(R)) / step_m;
  out.cd = ptf::curvature_of_twist(A);
  out.valid = out.cd.allFinite();
  if (!out.valid) out.cd.setZero();
}

void Nlgl::arc_curvature(const Eigen::Matrix4d& X, const Eigen::Vector3d& ps, GuidanceResult& out) noexcept {
  // The arc tangent to T through p_s has curvature 2 sin(eta) / L in the plane of T and d:
  // in the body frame that is 2 (d . N1, d . N2) / |d|^2 (positive kappa1 toward N1, eq. 1).
  const Eigen::Vector3d d = ps - X.block<3, 1>(0, 3);
  const double L2 = d.squaredNorm();
  if (!(L2 > 0.0)) return;
  out.cd = ptf::Curvature(d.dot(X.block<3, 1>(0, 1)), d.dot(X.block<3, 1>(0, 2))) * (2.0 / L2);
}

Eigen::Vector3d Nlgl::path_curvature_at(double s) const noexcept {
  // Turning of the tangent over +-1 mm (one-sided at the ends).
  const double L = path_->length_m(), a = std::max(0.0, s - 1e-3), b = std::min(L, s + 1e-3), m = 0.5 * (a + b);
  const Eigen::Vector3d ta = (path_->at(m) - path_->at(a)).normalized();
  const Eigen::Vector3d tb = (path_->at(b) - path_->at(m)).normalized();
  return (tb - ta) / (0.5 * (b - a));
}

Eigen::Vector3d Nlgl::path_tangent_at(double s) const noexcept {
  const double d = path_->sample_m(), L = path_->length_m();
  return (path_->at(std::min(L, s + d)) - path_->at(std::max(0.0, s - d))).normalized();
}

void Nlgl::cross_track_curvature(const Eigen::Matrix4d& X, GuidanceResult& out) const noexcept {
  const Eigen::Vector3d p = X.block<3, 1>(0, 3), T = X.block<3, 1>(0, 0);
  const Eigen::Vector3d N1 = X.block<3, 1>(0, 1), N2 = X.block<3, 1>(0, 2);
  const PathPoint q = path_->closest_point(p, closest_chunk_);
  const double s0 = q.s_m;
  const Eigen::Vector3d tp = path_tangent_at(s0);
  const Eigen::Vector3d kappa_path = path_curvature_at(s0);
  const Eigen::Vector3d e = (p - q.point) - (p - q.point).dot(tp) * tp;  // cross-track error
  const Eigen::Vector3d v = T - T.dot(tp) * tp;                          // its rate d e / ds
  const double kmax = kmax_per_m_ > 0.0 ? kmax_per_m_ : 1e3;
  // The braking margin: the authority left over the path's own curvature, at the worst point of
  // the path ahead within the look-ahead r (the approach must still be brakeable there).
  double worst = 0.0;
  for (double a = 0.0; a <= config_.sphere_radius_m + 1e-9; a += 2e-3) worst = std::max(worst, path_curvature_at(s0 + a).norm());
  const double margin = std::max(0.05 * kmax, kmax - worst);
  const double en = e.norm();
  const double v_close = std::min(std::sqrt(2.0 * 0.5 * margin * en), en / config_.sphere_radius_m);
  const Eigen::Vector3d v_des = en > 0.0 ? Eigen::Vector3d(-v_close * e / en) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d turn = kappa_path + (v_des - v) / config_.step_m;  // heading to v_des within one step
  out.cd = ptf::Curvature(turn.dot(N1), turn.dot(N2));
  out.pseudo_target = q.point;
  out.pseudo_target_s_m = q.s_m;
}

void Nlgl::limit(GuidanceResult& out) const noexcept {
  const double kmax = kmax_per_m_, k = out.cd.norm();
  if (kmax > 0.0 && k > kmax) {
    out.cd *= kmax / k;
    out.limited = true;
  }
}

GuidanceResult Nlgl::step(const Eigen::Matrix4d& X) const noexcept {
  if (config_.law == GuidanceLaw::kCrossTrack && path_ != nullptr) {
    // No sphere and no pseudo-target ahead: the law works from the closest path point.
    GuidanceResult out;
    out.sphere_radius_m = config_.sphere_radius_m;
    cross_track_curvature(X, out);
    out.valid = out.cd.allFinite();
    if (!out.valid) out.cd.setZero();
    limit(out);
    return out;
  }
  // Saturation-aware, every sphere of the step is about the tip with a radius in [r, r_max]: the
  // chunks of the path none of them can cross are left out once, and more as the bracket narrows.
  SphereShell* shell = kmax_per_m_ > 0.0 && path_->begin_shell(X.block<3, 1>(0, 3), r_m_, r_max_m_, shell_) ? &shell_ : nullptr;
  // The widening intersects up to ten spheres about one tip and may run lines 13-19 for several
  // (r, the radius chosen, any sphere near the limit): the tip's rotation is checked once.
  const Eigen::Matrix3d R = X.topLeftCorner<3, 3>();
  const bool ortho = shell != nullptr && se3::orthogonality_error(R) <= kTipOrthonormal;
  GuidanceResult out = step_with_radius(X, r_m_, shell, ortho);
  if (kmax_per_m_ > 0.0 && out.valid && out.cd.norm() > kmax_per_m_) {
    // The smallest sphere (between r and r_max) whose demand fits the authority, by bisection.
    // Only the decisions are needed on the way; lines 13-19 run in full for the radius chosen.
    // A right-handed orthonormal tip frame lets fits_limit() decide in the tip frame.
    const Eigen::Matrix3d Rt = R.transpose();
    const Eigen::Matrix3d* tip_Rt = ortho && R.col(0).dot(R.col(1).cross(R.col(2))) > 0.0 ? &Rt : nullptr;
    const Eigen::Vector3d pT = X.block<3, 1>(0, 3);
    Located best = locate(pT, r_max_m_, shell);
    double b = r_max_m_;
    const Fit at_max = fits_limit(X, tip_Rt, ortho, r_max_m_, best);
    if (at_max == Fit::kFits) {
      double a = r_m_;
      for (int i = 0; i < 8 && b - a > 1e-5; ++i) {  // radius to (r_max - r) / 256
        const double mid = 0.5 * (a + b);
        if (shell != nullptr) path_->narrow_shell(a, b, shell_);
        const Located g = locate(pT, mid, shell);
        if (fits_limit(X, tip_Rt, ortho, mid, g) == Fit::kFits)
          best = g, b = mid;
        else
          a = mid;
      }
    }
    if (at_max != Fit::kInvalid) out = finish(X, b, best, ortho);
    limit(out);
  }
  return out;
}

GuidanceResult Nlgl::step_with_radius(const Eigen::Matrix4d& X, double r, SphereShell* shell, bool tip_orthonormal) const noexcept {
  if (path_ == nullptr) {
    GuidanceResult out;
    out.sphere_radius_m = r;
    return out;
  }
  return finish(X, r, locate(X.block<3, 1>(0, 3), r, shell), tip_orthonormal);
}

Nlgl::Located Nlgl::locate(const Eigen::Vector3d& pT, double r, SphereShell* shell) const noexcept {
  Located at;
  const SphereIntersections hits = shell != nullptr ? path_->intersect_sphere(*shell, r) : path_->intersect_sphere(pT, r);  // line 1
  at.n = hits.n;
  if (hits.n >= 2) {  // line 2-3
    at.which = GuidanceCase::kForwardIntersection;
    at.ps = hits.forward;
  } else if (hits.n == 1) {  // lines 4-9
    if ((pT - path_->start()).norm() < (pT - path_->end()).norm()) {
      at.which = GuidanceCase::kSingleIntersection;
      at.ps = hits.forward;
    } else {
      at.which = GuidanceCase::kPathEnd;
      at.ps = {path_->end(), path_->length_m(), (path_->end() - pT).norm()};
    }
  } else {  // lines 10-11
    at.which = GuidanceCase::kClosestToSphere;
    at.ps = path_->closest_to_sphere(pT, r);
  }
  return at;
}

GuidanceResult Nlgl::finish(const Eigen::Matrix4d& X, double r, const Located& at, bool tip_orthonormal) const noexcept {
  GuidanceResult out;
  out.sphere_radius_m = r;
  out.n = at.n;
  out.which = at.which;
  out.pseudo_target_s_m = at.ps.s_m;
  desired_curvature(X, at.ps.point, config_.step_m, out, tip_orthonormal);  // lines 13-19
  if (config_.law == GuidanceLaw::kArc && out.valid) arc_curvature(X, at.ps.point, out);
  return out;
}

Nlgl::Fit Nlgl::fits_limit(const Eigen::Matrix4d& X, const Eigen::Matrix3d* tip_Rt, bool ortho, double r,
                           const Located& at) const noexcept {
  const double kmax = kmax_per_m_;
  if (tip_Rt != nullptr && config_.law == GuidanceLaw::kTwist) {
    // Lines 13-19 in the tip frame: with u = R^T (p_s - p_T) / |p_s - p_T| and rho = |(u_x, u_y)|,
    // R^T R^d = [u, (-u_y, u_x, 0) / rho, (-u_z u_x / rho, -u_z u_y / rho, rho)] (R^T (a x b) =
    // R^T a x R^T b for a rotation), so vee(R^T R^d - (R^T R^d)^T) = 2 sin(theta) n =
    // (u_z u_y / rho, -u_z (1 + u_x / rho), u_y (1 + 1 / rho)), 2 cos(theta) + 1 = u_x (1 + 1 / rho) + rho,
    // and |c^d| = theta / (2 sin theta) |(s_y, s_z)| / m. It differs from lines 13-19 by rounding
    // amplified at most 1/rho (1e3 here); within kDecide of the limit, or with the frame near
    // line 14's degenerate case or theta near pi, lines 13-19 decide.
    constexpr double kDecide = 1e-6;  // relative to the limit
    const Eigen::Vector3d d = at.ps.point - X.block<3, 1>(0, 3);
    const double dist = d.norm();
    if (dist > 1e-9 && std::isfinite(dist)) {
      const Eigen::Vector3d u = (*tip_Rt * d) / dist;
      const double rho = std::sqrt(u.x() * u.x() + u.y() * u.y());
      const double cos_t = rho > 1e-3 ? 0.5 * (u.x() * (1.0 + 1.0 / rho) + rho - 1.0) : -1.0;
      if (cos_t > -0.4) {
        const double sx = u.z() * u.y() / rho, sy = -u.z() * (1.0 + u.x() / rho), sz = u.y() * (1.0 + 1.0 / rho);
        const double syz = std::sqrt(sy * sy + sz * sz), sin_t = 0.5 * std::sqrt(sx * sx + syz * syz);
        // |c^d| = c0 theta / sin(theta). Below pi/2, 3 / (2 + cos) < theta / sin < cos^(-1/3)
        // (the Cusa-Huygens and Mitrinovic-Adamovic inequalities) decide most spheres without
        // the arctangent; the bracket is about theta^4 / 180 wide.
        const double c0 = 0.5 * syz / config_.step_m, lo = kmax * (1.0 - kDecide), hi = kmax * (1.0 + kDecide);
        if (cos_t > 0.0) {
          if (c0 * c0 * c0 < lo * lo * lo * cos_t) return Fit::kFits;
          if (3.0 * c0 > hi * (2.0 + cos_t)) return Fit::kExceeds;
        }
        const double c = sin_t > 1e-8 ? c0 * std::atan2(sin_t, cos_t) / sin_t : c0;
        if (c < lo) return Fit::kFits;
        if (c > hi) return Fit::kExceeds;
      }
    }
  }
  const GuidanceResult g = finish(X, r, at, ortho);
  if (!g.valid) return Fit::kInvalid;
  return g.cd.norm() <= kmax ? Fit::kFits : Fit::kExceeds;
}

GuidanceResult Nlgl::step_to_target(const Eigen::Matrix4d& X, const Eigen::Vector3d& target) const noexcept {
  GuidanceResult out;
  out.which = GuidanceCase::kTarget;
  desired_curvature(X, target, config_.step_m, out);
  if (config_.law == GuidanceLaw::kArc && out.valid) arc_curvature(X, target, out);
  limit(out);
  return out;
}

}  // namespace pbn
