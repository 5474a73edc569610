// No-go zones as the bench uses them: the needle as a chain of capsules, a predicted arc, and
// zones that are refused at configuration with the field named.
#include "pbn/safety/no_go.hpp"

#include <gtest/gtest.h>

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
