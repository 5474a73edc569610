#pragma once
// No-go zones: convex obstacles (spheres, boxes, capsules, convex hulls of points) that the
// needle must not touch. The needle is a chain of capsules (its radius plus a safety margin)
// through points along its shape; every capsule is tested against every zone with libccd's
// MPR intersection test (GJK's Minkowski-portal cousin; no allocation). The bench checks the
// reconstructed needle and the next planned advance every cycle; the simulator checks a
// reference path before it runs.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace pbn {

struct NoGoZone {
  enum class Kind { kSphere, kBox, kCapsule, kHull };
  Kind kind = Kind::kSphere;
  std::string name;
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();                            ///< sphere, box
  double radius_m = 0.0;                                                         ///< sphere, capsule
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Zero();                      ///< box
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();                        ///< box orientation (world from box)
  Eigen::Vector3d a_m = Eigen::Vector3d::Zero(), b_m = Eigen::Vector3d::Zero();  ///< capsule axis ends
  std::vector<Eigen::Vector3d> points_m;                                         ///< hull vertices (>= 4, not coplanar)
};

struct NoGoHit {
  bool hit = false;
  int zone = -1;     ///< index into the zones
  int segment = -1;  ///< capsule i spans points i and i+1
};

class NoGoZones {
 public:
  /// Validates (throws std::invalid_argument naming safety.zone[i] and the field) and keeps the
  /// zones. needle_radius_m + margin_m is the capsule radius of the needle.
  void configure(const std::vector<NoGoZone>& zones, double needle_radius_m, double margin_m);
  bool empty() const { return zones_.empty(); }
  const std::vector<NoGoZone>& zones() const { return zones_; }
  double capsule_radius_m() const { return radius_; }

  /// Tests the chain of capsules through points [0, n). Real-time safe.
  NoGoHit check_chain(const Eigen::Vector3d* points, int n) const noexcept;
  /// Tests one capsule from a to b of radius r against every zone: a zone whose bounding ball the
  /// capsule cannot reach is skipped without the MPR test (same answer, a distance's cost).
  NoGoHit check_capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) const noexcept;
  /// Tests the needle's arc from pose (4x4) over length_m at the constant curvature pair c
  /// [1/m] (eq. 1-2), as capsules of at most step_m. Real-time safe.
  NoGoHit check_arc(const Eigen::Matrix4d& pose, const Eigen::Vector2d& c_per_m, double length_m, double step_m) const noexcept;

 private:
  struct Bound {
    Eigen::Vector3d center_m;
    double radius_m;
  };
  std::vector<NoGoZone> zones_;
  std::vector<Bound> bounds_;  // per zone, a ball holding it
  double radius_ = 0.0;
};

}  // namespace pbn
