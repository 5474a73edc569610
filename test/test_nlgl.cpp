// The nonlinear guidance law, Algorithm 1.
#include "pbn/control/nlgl.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "pbn/geometry/reference_path.hpp"
#include "pbn/geometry/se3.hpp"
#include "pbn/paper.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

const NlglConfig kCfg{5e-3, 5e-3};

ReferencePath straight_path() { return ReferencePath::from_points({{0, 0, 0}, {0, 0, 0.1}}, 50e-6); }

TEST(Nlgl, GivenTwoIntersectionsItPicksTheFurtherForwardOne) {
  const ReferencePath path = straight_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const GuidanceResult r = g.step(ptf::make_pose({0.001, 0, 0.02}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_EQ(r.which, GuidanceCase::kForwardIntersection);
  EXPECT_EQ(r.n, 2);
  EXPECT_NEAR(r.pseudo_target.z(), 0.02 + std::sqrt(25e-6 - 1e-6), 1e-12);
  EXPECT_TRUE(r.valid);
  // Off-path toward +N1 (= +x): steer back toward -N1, no N2 component.
  EXPECT_LT(r.cd.x(), 0.0);
  EXPECT_NEAR(r.cd.y(), 0.0, 1e-12);
}

TEST(Nlgl, OnThePathAndAlignedItAsksForNoCurvature) {
  const ReferencePath path = straight_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const GuidanceResult r = g.step(ptf::make_pose({0, 0, 0.05}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_LT(r.cd.norm(), 1e-12);
}

TEST(Nlgl, CurvatureIsTheAngleToThePseudoTargetOverTheStep) {
  // Target straight to +N1 side at 30 deg from T: rotation about N2 by 30 deg -> kappa1 = angle / m.
  Nlgl g;
  g.configure_target_mode(kCfg);
  const double a = 30.0 * 3.14159265358979 / 180.0;
  const GuidanceResult r = g.step_to_target(Eigen::Matrix4d::Identity(), {std::cos(a) * 0.01, std::sin(a) * 0.01, 0.0});
  EXPECT_NEAR(r.cd.x(), a / 5e-3, 1e-9);  // positive kappa1 bends T toward N1
  EXPECT_NEAR(r.cd.y(), 0.0, 1e-12);
  const GuidanceResult q = g.step_to_target(Eigen::Matrix4d::Identity(), {std::cos(a) * 0.01, 0.0, std::sin(a) * 0.01});
  EXPECT_NEAR(q.cd.x(), 0.0, 1e-12);
  EXPECT_NEAR(q.cd.y(), a / 5e-3, 1e-9);  // toward N2: positive kappa2
}

// Line 19 reads only the rotational part of line 18's SE(3) log, so the guidance computes the
// SO(3) log of R^T R^d alone: the same c^d as the whole log, for poses and targets anywhere.
TEST(Nlgl, TheDesiredCurvatureIsLine18sWholeSe3LogRead) {
  Nlgl g;
  g.configure_target_mode(kCfg);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 500; ++k) {
    const Eigen::Matrix4d X = ptf::make_pose({u(rng), u(rng), u(rng)}, {u(rng), u(rng), 1.5 + u(rng)}, {1.0, u(rng), u(rng)});
    const Eigen::Vector3d target = X.block<3, 1>(0, 3) + 0.02 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const GuidanceResult r = g.step_to_target(X, target);
    ASSERT_TRUE(r.valid);
    const ptf::Curvature whole = ptf::curvature_of_twist(se3::log(se3::inverse(X) * r.desired_pose) / kCfg.step_m);
    ASSERT_FALSE(r.limited) << "no curvature limit in target mode";
    ASSERT_LT(test::max_abs_diff(r.cd, whole), 1e-9 * (1.0 + whole.norm())) << k;
  }
}

TEST(Nlgl, FollowingTheDesiredCurvatureTurnsTheTangentToTheDesiredOne) {
  // For a pseudo-target in the plane of T and N1, X^-1 X^d is a rotation about N2 alone, so
  // advancing by m at c^d turns T exactly onto T^d. (Out of that plane, line 14's N1^d adds a
  // rotation about T that line 19 drops: Algorithm 1 as written.)
  Nlgl g;
  g.configure_target_mode(kCfg);
  const Eigen::Matrix4d X = ptf::make_pose({0.001, 0, 0}, {0.1, 0.2, 1.0}, {1, 0, 0});
  const Eigen::Vector3d target = X.block<3, 1>(0, 3) + 0.008 * X.block<3, 1>(0, 0).normalized() - 0.003 * X.block<3, 1>(0, 1);
  const GuidanceResult r = g.step_to_target(X, target);
  const Eigen::Matrix4d Y = ptf::advance(X, r.cd, kCfg.step_m);
  const Eigen::Vector3d Td = (target - X.block<3, 1>(0, 3)).normalized();
  const Eigen::Vector3d T1 = Y.block<3, 1>(0, 0);
  EXPECT_NEAR(T1.dot(Td), 1.0, 1e-9);
}

TEST(Nlgl, TheArcLawCommandsTheCircleThroughThePseudoTarget) {
  // A pseudo-target on a circle of curvature k tangent to T at the tip: the arc law returns k.
  NlglConfig cfg = kCfg;
  cfg.law = GuidanceLaw::kArc;
  Nlgl g;
  g.configure_target_mode(cfg);
  const double k = 20.0, phi = 0.3;                                                  // arc angle
  const Eigen::Vector3d on_circle(std::sin(phi) / k, (1 - std::cos(phi)) / k, 0.0);  // body x = T, y = N1
  const GuidanceResult r = g.step_to_target(Eigen::Matrix4d::Identity(), on_circle);
  EXPECT_NEAR(r.cd.x(), k, 1e-9);
  EXPECT_NEAR(r.cd.y(), 0.0, 1e-12);
  // Following it for the arc length reaches the pseudo-target exactly.
  const Eigen::Matrix4d Y = ptf::advance(Eigen::Matrix4d::Identity(), r.cd, phi / k);
  EXPECT_LT((Y.block<3, 1>(0, 3) - on_circle).norm(), 1e-12);
}

TEST(Nlgl, TheCrossTrackLawFeedsThePathCurvatureForwardAndClosesOnThePath) {
  const ReferencePath path = ReferencePath::from_sections({{0.1, 5.0, 0.0}}, paper::start_pose());  // bends toward +x
  NlglConfig cfg{20e-3, 5e-3};
  cfg.law = GuidanceLaw::kCrossTrack;
  cfg.max_curvature_per_m = 8.0;
  Nlgl g;
  g.configure(cfg, &path);
  // On the path and tangent: exactly the path's curvature, toward N1 = +x.
  const GuidanceResult on = g.step(paper::start_pose());
  EXPECT_NEAR(on.cd.x(), 5.0, 0.05);
  EXPECT_NEAR(on.cd.y(), 0.0, 0.05);
  // 1 mm off toward -y (N2 negative side), heading along the path: steer toward +N2.
  const GuidanceResult off = g.step(ptf::make_pose({0.0, -1e-3, 0.0}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_GT(off.cd.y(), 0.5);
  EXPECT_LE(off.cd.norm(), 8.0 + 1e-9);  // within the authority it was given
}

TEST(Nlgl, SingleIntersectionNearTheStartUsesIt) {
  const ReferencePath path = straight_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const GuidanceResult r = g.step(ptf::make_pose({0.001, 0, -0.001}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_EQ(r.n, 1);
  EXPECT_EQ(r.which, GuidanceCase::kSingleIntersection);
  EXPECT_NEAR((r.pseudo_target - Eigen::Vector3d(0.001, 0, -0.001)).norm(), 5e-3, 1e-12);
}

TEST(Nlgl, SingleIntersectionNearTheEndAimsAtTheEndPoint) {
  const ReferencePath path = straight_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const GuidanceResult r = g.step(ptf::make_pose({0.001, 0, 0.098}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_EQ(r.n, 1);
  EXPECT_EQ(r.which, GuidanceCase::kPathEnd);
  EXPECT_LT((r.pseudo_target - path.end()).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(r.pseudo_target_s_m, path.length_m());
}

TEST(Nlgl, NoIntersectionAimsAtThePathPointClosestToTheSphere) {
  const ReferencePath path = straight_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const GuidanceResult r = g.step(ptf::make_pose({0.01, 0, 0.03}, {0, 0, 1}, {1, 0, 0}));
  EXPECT_EQ(r.n, 0);
  EXPECT_EQ(r.which, GuidanceCase::kClosestToSphere);
  EXPECT_NEAR(r.pseudo_target.z(), 0.03, 1e-12);
  EXPECT_LT(r.cd.x(), 0.0);  // 90 deg to the path: steer hard toward -N1
}

TEST(Nlgl, DegenerateFrameWhenN2IsParallelToTheDesiredTangent) {
  Nlgl g;
  g.configure_target_mode(kCfg);
  // Target straight along N2 (body z = world y here): line 14's cross product vanishes.
  const Eigen::Matrix4d X = ptf::make_pose({0, 0, 0}, {0, 0, 1}, {1, 0, 0});  // N2 = T x N1 = +y
  const GuidanceResult r = g.step_to_target(X, {0.0, 0.01, 0.0});
  EXPECT_TRUE(r.degenerate_frame);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.cd.x(), 0.0, 1e-9);
  EXPECT_NEAR(r.cd.y(), (3.14159265358979 / 2) / 5e-3, 1e-6);  // a 90 deg turn toward N2
  const Eigen::Matrix3d Rd = r.desired_pose.topLeftCorner<3, 3>();
  EXPECT_LT(se3::orthogonality_error(Rd), 1e-12);
}

TEST(Nlgl, PseudoTargetAtTheTipIsInvalidAndAsksForNothing) {
  Nlgl g;
  g.configure_target_mode(kCfg);
  const GuidanceResult r = g.step_to_target(Eigen::Matrix4d::Identity(), Eigen::Vector3d::Zero());
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.cd, ptf::Curvature::Zero());
}

TEST(Nlgl, SphereRadiusMustBeBelowTheInverseOfThePathCurvature) {
  const ReferencePath path = paper::table2_path();  // kappa_max 6.67 1/m -> 1/kappa = 150 mm
  Nlgl g;
  EXPECT_NO_THROW(g.configure({0.149, 5e-3}, &path));
  try {
    g.configure({0.151, 5e-3}, &path);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller.sphere_radius_mm"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("1/kappa_max"), std::string::npos);
  }
  EXPECT_THROW(g.configure({0.0, 5e-3}, &path), std::invalid_argument);
  EXPECT_THROW(g.configure({5e-3, -1.0}, &path), std::invalid_argument);
}

TEST(Nlgl, ASphereNarrowerThanTheStepIsWidenedToTheStepUnlessAlgorithm1IsAskedForLiterally) {
  const ReferencePath path = straight_path();
  const Eigen::Matrix4d X = ptf::make_pose({1e-3, 0, 0.02}, {0, 0, 1}, {1, 0, 0});
  Nlgl g;
  NlglConfig c{4e-3, 5e-3};  // Table IV's NADRC: r = 4 mm, m = 5 mm
  g.configure(c, &path);
  const GuidanceResult wide = g.step(X);
  EXPECT_DOUBLE_EQ(wide.sphere_radius_m, 5e-3);
  EXPECT_NEAR(wide.pseudo_target.z(), 0.02 + std::sqrt(25e-6 - 1e-6), 1e-12);
  c.sphere_at_least_step = false;
  g.configure(c, &path);
  const GuidanceResult literal = g.step(X);
  EXPECT_DOUBLE_EQ(literal.sphere_radius_m, 4e-3);
  EXPECT_NEAR(literal.pseudo_target.z(), 0.02 + std::sqrt(16e-6 - 1e-6), 1e-12);
  EXPECT_GT(literal.cd.norm(), wide.cd.norm());  // the nearer pseudo-target asks for a sharper turn
  // A sphere wider than the step is left alone.
  c = {6e-3, 5e-3};
  g.configure(c, &path);
  EXPECT_DOUBLE_EQ(g.step(X).sphere_radius_m, 6e-3);
  // The step-aware sphere is still held to r < 1/kappa_max, and the message names the step.
  const ReferencePath table2 = paper::table2_path();
  try {
    g.configure({5e-3, 0.151}, &table2);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller.step_mm"), std::string::npos);
  }
}

TEST(Nlgl, TableIIPathFromThePaperStartSteersBackTowardThePath) {
  const ReferencePath path = paper::table2_path();
  Nlgl g;
  g.configure(kCfg, &path);
  const Eigen::Matrix4d X = ptf::make_pose({1.5e-3, 1.5e-3, 0}, {0, 0, 1}, {1, 0, 0});
  const GuidanceResult r = g.step(X);
  EXPECT_EQ(r.n, 1);  // the sphere around the off-path start crosses the path once, forward
  EXPECT_LT(r.cd.x(), 0.0);
  EXPECT_LT(r.cd.y(), 0.0);
  // ../shared/docs/paper-notes.md: about 90 1/m in the first cycle.
  EXPECT_NEAR(r.cd.norm(), 90.0, 15.0);
}

// The saturation-aware widening as it was first written: every sphere of the bisection evaluated
// in full (lines 1-19), from the public pieces. Nlgl::step decides most spheres in the tip frame.
GuidanceResult widened_in_full(const ReferencePath& path, const NlglConfig& c, double r_max, const Eigen::Matrix4d& X) {
  const Eigen::Vector3d pT = X.block<3, 1>(0, 3);
  auto eval = [&](double r) {
    GuidanceResult out;
    out.sphere_radius_m = r;
    const SphereIntersections hits = path.intersect_sphere(pT, r);
    out.n = hits.n;
    PathPoint ps;
    if (hits.n >= 2) {
      out.which = GuidanceCase::kForwardIntersection, ps = hits.forward;
    } else if (hits.n == 1 && (pT - path.start()).norm() < (pT - path.end()).norm()) {
      out.which = GuidanceCase::kSingleIntersection, ps = hits.forward;
    } else if (hits.n == 1) {
      out.which = GuidanceCase::kPathEnd, ps = {path.end(), path.length_m(), (path.end() - pT).norm()};
    } else {
      out.which = GuidanceCase::kClosestToSphere, ps = path.closest_to_sphere(pT, r);
    }
    out.pseudo_target_s_m = ps.s_m;
    Nlgl::desired_curvature(X, ps.point, c.step_m, out);
    return out;
  };
  const double kmax = c.max_curvature_per_m;
  GuidanceResult out = eval(c.sphere_radius_m);
  if (!(out.valid && out.cd.norm() > kmax)) return out;
  GuidanceResult hi = eval(r_max);
  if (hi.valid && hi.cd.norm() <= kmax) {
    double a = c.sphere_radius_m, b = r_max;
    for (int i = 0; i < 8 && b - a > 1e-5; ++i) {
      const double mid = 0.5 * (a + b);
      const GuidanceResult g = eval(mid);
      if (g.valid && g.cd.norm() <= kmax)
        hi = g, b = mid;
      else
        a = mid;
    }
  }
  if (hi.valid) out = hi;
  if (out.cd.norm() > kmax) out.cd *= kmax / out.cd.norm(), out.limited = true;
  return out;
}

TEST(Nlgl, TheWideningDecidesItsSpheresInTheTipFrameAndChoosesTheRadiusFullEvaluationsChoose) {
  // Tips scattered about the Table II path in every direction, limits from tight to loose: the
  // widened result must be the full evaluations' to the bit (radius, case, p_s, c^d).
  const ReferencePath path = paper::table2_path();
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int widened = 0, bisected = 0;
  for (const double kmax : {8.0, 20.0, 45.0, 72.0, 150.0}) {
    NlglConfig c{5e-3, 5e-3};
    c.max_curvature_per_m = kmax;
    c.sphere_radius_max_m = 0.04;
    Nlgl g;
    g.configure(c, &path);
    for (int k = 0; k < 1500; ++k) {
      const double s = U(rng) * path.length_m();
      const Eigen::Vector3d p = path.at(s) + 0.012 * U(rng) * test::random_unit(rng);
      const Eigen::Vector3d ahead = (path.at(std::min(path.length_m(), s + 1e-3)) - path.at(std::max(0.0, s - 1e-3))).normalized();
      // Mostly along the path, some across it, a few backwards.
      const Eigen::Vector3d T = k % 5 == 0 ? test::random_unit(rng) : (ahead + 0.4 * test::random_unit(rng)).normalized();
      const Eigen::Matrix4d X = ptf::make_pose(p, T, test::random_unit(rng));
      const GuidanceResult want = widened_in_full(path, c, 0.04, X), got = g.step(X);
      ASSERT_EQ(got.sphere_radius_m, want.sphere_radius_m) << "kmax " << kmax << " tip " << k;
      ASSERT_EQ(got.which, want.which);
      ASSERT_EQ(got.n, want.n);
      ASSERT_EQ(got.valid, want.valid);
      ASSERT_EQ(got.limited, want.limited);
      ASSERT_EQ(got.pseudo_target_s_m, want.pseudo_target_s_m);
      ASSERT_EQ(got.cd, want.cd);
      widened += got.sphere_radius_m != 5e-3;
      bisected += got.sphere_radius_m != 5e-3 && got.sphere_radius_m != 0.04;
    }
  }
  EXPECT_GT(widened, 5000);  // the comparison covered the widening, not just the first sphere
  EXPECT_GT(bisected, 1000);
}

}  // namespace
}  // namespace pbn
