// No-go zones as the bench uses them: the needle as a chain of capsules, a predicted arc, and
// zones that are refused at configuration with the field named.
#include "pbn/safety/no_go.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "alloc_counter.hpp"
#include "pbn/geometry/ptf.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

NoGoZone sphere(const Eigen::Vector3d& c, double r, const char* name) {
  NoGoZone z;
  z.kind = NoGoZone::Kind::kSphere;
  z.center_m = c;
  z.radius_m = r;
  z.name = name;
  return z;
}

TEST(NoGo, TheNeedlesCapsulesTouchAZoneOnlyWithinItsRadiusAndTheMargin) {
  NoGoZones zones;
  NoGoZone box;
  box.kind = NoGoZone::Kind::kBox;
  box.name = "bone";
  box.center_m = {0.0, 0.02, 0.05};
  box.half_extents_m = {0.005, 0.005, 0.005};
  zones.configure({sphere({0.004, 0.0, 0.05}, 1e-3, "vessel"), box}, 1.25e-3, 0.5e-3);
  EXPECT_DOUBLE_EQ(zones.capsule_radius_m(), 1.75e-3);
  // A straight needle along z at x = 0: 4 mm from the sphere's centre, 3 mm from its surface.
  const Eigen::Vector3d pts[3] = {{0, 0, 0}, {0, 0, 0.05}, {0, 0, 0.1}};
  EXPECT_FALSE(zones.check_chain(pts, 3).hit);
  // 2 mm from the centre: 1 mm from the surface, inside radius + margin.
  const Eigen::Vector3d near[2] = {{0.002, 0, 0.04}, {0.002, 0, 0.06}};
  test::AllocationScope scope;
  const NoGoHit h = zones.check_chain(near, 2);
  EXPECT_EQ(scope.count(), 0u);
  ASSERT_TRUE(h.hit);
  EXPECT_EQ(h.zone, 0);
  EXPECT_TRUE(zones.check_capsule({0, 0.0135, 0.05}, {0, 0.0135, 0.051}, 1.75e-3).hit) << "1.5 mm from the box's face";
  EXPECT_FALSE(zones.check_capsule({0, 0.012, 0.05}, {0, 0.012, 0.051}, 1.75e-3).hit) << "3 mm from the box's face";
}

// The bounding-ball skip in check_capsule must never hide a touch: random capsules about a
// sphere, a capsule and a hull (a cube's corners, the tightest case: its ball passes through every
// vertex) agree with the exact distance wherever it is clear of the surface by more than 1 um.
TEST(NoGo, TheBoundingBallSkipAgreesWithTheExactDistanceForEveryKindOfZone) {
  auto seg_point = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& p) {
    const Eigen::Vector3d ab = b - a;
    const double t = ab.squaredNorm() > 0.0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
    return (a + t * ab - p).norm();
  };
  auto seg_seg = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c, const Eigen::Vector3d& d) {
    double best = 1e300;  // dense enough for 1 um on 10 mm segments
    for (int k = 0; k <= 20000; ++k) best = std::min(best, seg_point(c, d, a + (b - a) * (k / 20000.0)));
    return best;
  };
  NoGoZone cap;
  cap.kind = NoGoZone::Kind::kCapsule;
  cap.a_m = {0.0, 0.0, 0.0};
  cap.b_m = {0.0, 0.0, 0.01};
  cap.radius_m = 2e-3;
  NoGoZone cube;
  cube.kind = NoGoZone::Kind::kHull;
  for (int k = 0; k < 8; ++k) cube.points_m.push_back(Eigen::Vector3d(k & 1 ? 3e-3 : -3e-3, k & 2 ? 3e-3 : -3e-3, k & 4 ? 3e-3 : -3e-3));
  const NoGoZone ball = sphere({0.0, 0.0, 0.0}, 4e-3, "ball");
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.012, 0.012);
  int hits[3] = {0, 0, 0}, misses[3] = {0, 0, 0};
  for (int which = 0; which < 3; ++which) {
    const NoGoZone& z = which == 0 ? ball : which == 1 ? cap : cube;
    NoGoZones zones;
    zones.configure({z}, 0.5e-3, 0.5e-3);
    const double r = zones.capsule_radius_m();
    for (int trial = 0; trial < 1000; ++trial) {
      const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b = a + Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.4;
      const bool hit = zones.check_capsule(a, b, r).hit;
      if (which == 2) {
        // A capsule whose axis passes within r of a vertex touches the hull; one farther than r
        // from the ball through the vertices cannot.
        double vertex = 1e300;
        for (const auto& p : cube.points_m) vertex = std::min(vertex, seg_point(a, b, p));
        if (vertex < r - 1e-6) {
          EXPECT_TRUE(hit) << trial;
        }
        if (seg_point(a, b, Eigen::Vector3d::Zero()) > r + 3e-3 * std::sqrt(3.0) + 1e-6) {
          EXPECT_FALSE(hit) << trial;
        }
      } else {
        const double gap = which == 0 ? seg_point(a, b, z.center_m) - z.radius_m : seg_seg(a, b, z.a_m, z.b_m) - z.radius_m;
        if (std::abs(gap - r) < 1e-6) continue;
        EXPECT_EQ(hit, gap < r) << "zone " << which << " trial " << trial << " gap " << gap;
      }
      ++(hit ? hits : misses)[which];
    }
    EXPECT_GT(hits[which], 40) << which;  // both answers are exercised
    EXPECT_GT(misses[which], 40) << which;
  }
}

TEST(NoGo, APredictedArcThatBendsIntoAZoneHitsItAndAStraightOneDoesNot) {
  NoGoZones zones;
  // The arc of curvature 10 1/m in x over 40 mm ends 8 mm off the axis (x = 1 - cos(0.4) / 10).
  const double x_end = (1.0 - std::cos(0.4)) / 10.0;
  zones.configure({sphere({x_end, 0.0, std::sin(0.4) / 10.0}, 1e-3, "target-side")}, 1.25e-3, 0.5e-3);
  const Eigen::Matrix4d pose = ptf::make_pose({0, 0, 0}, {0, 0, 1}, {1, 0, 0});
  EXPECT_TRUE(zones.check_arc(pose, Eigen::Vector2d(10.0, 0.0), 0.04, 1e-3).hit);
  EXPECT_FALSE(zones.check_arc(pose, Eigen::Vector2d(0.0, 0.0), 0.04, 1e-3).hit);
  EXPECT_FALSE(zones.check_arc(pose, Eigen::Vector2d(-10.0, 0.0), 0.04, 1e-3).hit);
}

TEST(NoGo, AZoneWithoutItsSizeIsRefusedNamingTheField) {
  NoGoZones zones;
  EXPECT_THROW_MSG(zones.configure({sphere({0, 0, 0}, 0.0, "x")}, 1.25e-3, 0.5e-3), "safety.zone[0]");
  NoGoZone hull;
  hull.kind = NoGoZone::Kind::kHull;
  hull.points_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_THROW_MSG(zones.configure({hull}, 1.25e-3, 0.5e-3), "safety.zone[0]");
}

}  // namespace
}  // namespace pbn
