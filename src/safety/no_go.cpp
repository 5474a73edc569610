#include "pbn/safety/no_go.hpp"

#include "pbn/geometry/ptf.hpp"

#include <ccd/ccd.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pbn {
namespace {

struct Capsule {
  Eigen::Vector3d a, b;
  double r;
};

void put(const Eigen::Vector3d& v, ccd_vec3_t* out) { ccdVec3Set(out, v.x(), v.y(), v.z()); }
Eigen::Vector3d dir_of(const ccd_vec3_t* d) { return Eigen::Vector3d(ccdVec3X(d), ccdVec3Y(d), ccdVec3Z(d)); }
Eigen::Vector3d unit(const Eigen::Vector3d& d) {
  const double n = d.norm();
  return n > 1e-300 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::UnitX();
}

// The mean of a hull's vertices: libccd's centre of it, the origin of its non-coplanarity test
// and the centre of its bounding ball.
Eigen::Vector3d centroid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  return c / static_cast<double>(points.size());
}

void support_zone(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const auto& z = *static_cast<const NoGoZone*>(obj);
  const Eigen::Vector3d d = dir_of(dir);
  switch (z.kind) {
    case NoGoZone::Kind::kSphere: put(z.center_m + z.radius_m * unit(d), out); return;
    case NoGoZone::Kind::kBox: {
      const Eigen::Vector3d local = z.rotation.transpose() * d;
      const Eigen::Vector3d corner(std::copysign(z.half_extents_m.x(), local.x()), std::copysign(z.half_extents_m.y(), local.y()),
                                   std::copysign(z.half_extents_m.z(), local.z()));
      put(z.center_m + z.rotation * corner, out);
      return;
    }
    case NoGoZone::Kind::kCapsule: put((d.dot(z.b_m - z.a_m) > 0.0 ? z.b_m : z.a_m) + z.radius_m * unit(d), out); return;
    case NoGoZone::Kind::kHull: {
      std::size_t best = 0;
      double bd = -1e300;
      for (std::size_t i = 0; i < z.points_m.size(); ++i) {
        const double v = z.points_m[i].dot(d);
        if (v > bd) bd = v, best = i;
      }
      put(z.points_m[best], out);
      return;
    }
  }
}
void center_zone(const void* obj, ccd_vec3_t* out) {
  const auto& z = *static_cast<const NoGoZone*>(obj);
  switch (z.kind) {
    case NoGoZone::Kind::kSphere:
    case NoGoZone::Kind::kBox: put(z.center_m, out); return;
    case NoGoZone::Kind::kCapsule: put(0.5 * (z.a_m + z.b_m), out); return;
    case NoGoZone::Kind::kHull: put(centroid(z.points_m), out); return;
  }
}
void support_capsule(const void* obj, const ccd_vec3_t* dir, ccd_vec3_t* out) {
  const auto& c = *static_cast<const Capsule*>(obj);
  const Eigen::Vector3d d = dir_of(dir);
  put((d.dot(c.b - c.a) > 0.0 ? c.b : c.a) + c.r * unit(d), out);
}
void center_capsule(const void* obj, ccd_vec3_t* out) {
  const auto& c = *static_cast<const Capsule*>(obj);
  put(0.5 * (c.a + c.b), out);
}

std::string where(std::size_t i, const NoGoZone& z) {
  return "safety.zone[" + std::to_string(i) + "]" + (z.name.empty() ? "" : " (\"" + z.name + "\")");
}

}  // namespace

void NoGoZones::configure(const std::vector<NoGoZone>& zones, double needle_radius_m, double margin_m) {
  if (!(needle_radius_m > 0.0 && needle_radius_m < 0.01)) throw std::invalid_argument("safety.needle_radius_mm must be in (0, 10) mm");
  if (!(margin_m >= 0.0 && margin_m < 0.05)) throw std::invalid_argument("safety.margin_mm must be in [0, 50) mm");
  for (std::size_t i = 0; i < zones.size(); ++i) {
    const NoGoZone& z = zones[i];
    switch (z.kind) {
      case NoGoZone::Kind::kSphere:
        if (!(z.radius_m > 0.0 && z.radius_m < 1.0)) throw std::invalid_argument(where(i, z) + ": radius_mm must be in (0, 1000) mm");
        break;
      case NoGoZone::Kind::kBox:
        if (!(z.half_extents_m.minCoeff() > 0.0)) throw std::invalid_argument(where(i, z) + ": half_extents_mm must all be > 0");
        if (!(z.rotation.transpose() * z.rotation).isIdentity(1e-9))
          throw std::invalid_argument(where(i, z) + ": rotation is not a rotation");
        break;
      case NoGoZone::Kind::kCapsule:
        if (!(z.radius_m > 0.0 && z.radius_m < 1.0)) throw std::invalid_argument(where(i, z) + ": radius_mm must be in (0, 1000) mm");
        break;
      case NoGoZone::Kind::kHull: {
        if (z.points_m.size() < 4 || z.points_m.size() > 256)
          throw std::invalid_argument(where(i, z) + ": points_mm needs 4 to 256 points");
        // Not coplanar: the points span 3-D.
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        const Eigen::Vector3d c = centroid(z.points_m);
        for (const auto& p : z.points_m) cov += (p - c) * (p - c).transpose();
        const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues().minCoeff();
        if (!(smallest > 1e-14)) throw std::invalid_argument(where(i, z) + ": points_mm are coplanar (a hull needs volume)");
        break;
      }
    }
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(z.center_m(k)) || !std::isfinite(z.a_m(k)) || !std::isfinite(z.b_m(k)))
        throw std::invalid_argument(where(i, z) + ": non-finite coordinates");
  }
  zones_ = zones;
  radius_ = needle_radius_m + margin_m;
  bounds_.clear();
  for (const NoGoZone& z : zones_) {
    Bound b{z.center_m, 0.0};
    switch (z.kind) {
      case NoGoZone::Kind::kSphere: b.radius_m = z.radius_m; break;
      case NoGoZone::Kind::kBox: b.radius_m = z.half_extents_m.norm(); break;
      case NoGoZone::Kind::kCapsule:
        b.center_m = 0.5 * (z.a_m + z.b_m);
        b.radius_m = 0.5 * (z.b_m - z.a_m).norm() + z.radius_m;
        break;
      case NoGoZone::Kind::kHull:
        b.center_m = centroid(z.points_m);
        for (const auto& p : z.points_m) b.radius_m = std::max(b.radius_m, (p - b.center_m).norm());
        break;
    }
    // Inflated well beyond rounding and MPR's tolerance, so that the skip never hides a touch.
    b.radius_m = b.radius_m * (1.0 + 1e-9) + 1e-7;
    bounds_.push_back(b);
  }
}

NoGoHit NoGoZones::check_capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) const noexcept {
  NoGoHit h;
  const Capsule cap{a, b, r};
  ccd_t ccd;
  CCD_INIT(&ccd);
  ccd.support1 = support_capsule;
  ccd.center1 = center_capsule;
  ccd.support2 = support_zone;
  ccd.center2 = center_zone;
  ccd.max_iterations = 100;
  ccd.mpr_tolerance = 1e-9;
  const Eigen::Vector3d ab = b - a;
  const double ab2 = ab.squaredNorm();
  for (std::size_t i = 0; i < zones_.size(); ++i) {
    // The capsule reaches the zone's ball only if its axis comes within r + the ball's radius.
    const Eigen::Vector3d ac = bounds_[i].center_m - a;
    const double t = ab2 > 0.0 ? std::clamp(ac.dot(ab) / ab2, 0.0, 1.0) : 0.0;
    const double reach = r + bounds_[i].radius_m;
    if ((ac - t * ab).squaredNorm() > reach * reach) continue;
    if (ccdMPRIntersect(&cap, &zones_[i], &ccd)) {
      h.hit = true;
      h.zone = static_cast<int>(i);
      return h;
    }
  }
  return h;
}

NoGoHit NoGoZones::check_chain(const Eigen::Vector3d* p, int n) const noexcept {
  for (int i = 0; i + 1 < n; ++i) {
    NoGoHit h = check_capsule(p[i], p[i + 1], radius_);
    if (h.hit) {
      h.segment = i;
      return h;
    }
  }
  if (n == 1) return check_capsule(p[0], p[0], radius_);
  return NoGoHit{};
}

NoGoHit NoGoZones::check_arc(const Eigen::Matrix4d& pose, const Eigen::Vector2d& c, double length_m, double step_m) const noexcept {
  ptf::Frame F = ptf::Frame::from_pose(pose);
  const int n = std::max(1, static_cast<int>(std::ceil(length_m / step_m)));
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d a = F.p;
    ptf::advance(F, c, length_m / n);
    const NoGoHit h = check_capsule(a, F.p, radius_);
    if (h.hit) return h;
  }
  return NoGoHit{};
}

}  // namespace pbn
