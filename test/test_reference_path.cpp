// Reference paths: Table II construction, CSV loading, closest point and sphere intersections.
#include "pbn/geometry/reference_path.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "pbn/paper.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

// Independent composition of planar arcs: each arc rotates the whole frame about its binormal
// T x b by kappa L (parallel transport along a circle), and moves the point by the chord.
Eigen::Vector3d compose_arcs(const std::vector<PathSection>& secs) {
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), T = Eigen::Vector3d::UnitZ(), N1 = Eigen::Vector3d::UnitX(), N2 = Eigen::Vector3d::UnitY();
  for (const PathSection& s : secs) {
    const double k = s.curvature_per_m, L = s.length_m;
    if (k == 0.0) {
      p += L * T;
      continue;
    }
    const Eigen::Vector3d b = std::cos(s.plane_rad) * N1 + std::sin(s.plane_rad) * N2;
    p += T * std::sin(k * L) / k + b * (1.0 - std::cos(k * L)) / k;
    const Eigen::AngleAxisd rot(k * L, T.cross(b).normalized());
    T = rot * T;
    N1 = rot * N1;
    N2 = rot * N2;
  }
  return p;
}

TEST(ReferencePath, TableIIEndPointMatchesAnIndependentCompositionOfItsThreeArcs) {
  const ReferencePath path = paper::table2_path();
  const Eigen::Vector3d expected = compose_arcs(paper::table2_sections());
  EXPECT_LT(test::max_abs_diff(path.end(), expected), 1e-12);
  // ../shared/docs/paper-notes.md: "ends near (26.5, 14.9, 114.5) mm".
  EXPECT_NEAR(path.end().x(), 26.5e-3, 0.05e-3);
  EXPECT_NEAR(path.end().y(), 14.9e-3, 0.05e-3);
  EXPECT_NEAR(path.end().z(), 114.5e-3, 0.05e-3);
  EXPECT_NEAR(path.length_m(), 0.120, 1e-15);
  EXPECT_EQ(path.size(), 2401u);  // 120 mm at 50 um, both ends
  EXPECT_DOUBLE_EQ(path.kappa_max_per_m(), 6.67);
}

TEST(ReferencePath, SectionsWithBadValuesAreRejectedNamingTheField) {
  auto secs = paper::table2_sections();
  secs[1].length_m = -1e-3;
  try {
    ReferencePath::from_sections(secs, paper::start_pose());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("path.sections[1].length_mm must be > 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReferencePath::from_sections({}, paper::start_pose()), std::invalid_argument);
  EXPECT_THROW(ReferencePath::from_sections(paper::table2_sections(), paper::start_pose(), 0.0), std::invalid_argument);
}

// A sample so fine that the path would hold more than kMaxSamples points is refused naming
// path.sample_mm and the finest it allows (a hang the config fuzzer can reach: 1e-5 mm on a 120 mm path
// is 12 million samples and tens of seconds under ASan); the finest allowed still builds.
TEST(ReferencePath, ASampleTooFineForThePathsLengthIsRefusedNamingTheFinestAllowed) {
  const std::vector<PathSection> straight = {{1.0, 0.0, 0.0}};  // 1 m
  try {
    (void)ReferencePath::from_sections(straight, paper::start_pose(), 1e-8);
    FAIL() << "a 1 m path at 1e-5 mm was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("path.sample_mm = 1e-05 mm"), std::string::npos) << m;
    EXPECT_NE(m.find("100000001 times; at most 200000 (path.sample_mm >= 0.00500003 mm)"), std::string::npos) << m;
  }
  EXPECT_THROW((void)ReferencePath::from_points({Eigen::Vector3d::Zero(), Eigen::Vector3d(1.0, 0.0, 0.0)}, 1e-8), std::invalid_argument);
  const ReferencePath finest =
      ReferencePath::from_sections(straight, paper::start_pose(), 1.0 / static_cast<double>(ReferencePath::kMaxSamples - 1));
  EXPECT_LE(finest.size(), ReferencePath::kMaxSamples);
  EXPECT_NEAR(finest.length_m(), 1.0, 1e-12);
}

// Brute force on a much finer sampling of the same polyline.
PathPoint brute_closest(const ReferencePath& p, const Eigen::Vector3d& q) {
  PathPoint best;
  best.distance_m = 1e9;
  for (std::size_t i = 0; i + 1 < p.size(); ++i)
    for (int k = 0; k <= 50; ++k) {
      const double t = k / 50.0;
      const Eigen::Vector3d x = p.point(i) + t * (p.point(i + 1) - p.point(i));
      if ((x - q).norm() < best.distance_m) best = {x, p.arc_length(i) + t * (p.arc_length(i + 1) - p.arc_length(i)), (x - q).norm()};
    }
  return best;
}

TEST(ReferencePath, ClosestPointAgreesWithBruteForce) {
  const ReferencePath path = paper::table2_path(0.5e-3);  // coarser so brute force stays fast
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-0.03, 0.03), z(-0.01, 0.13);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d q(u(rng) + 0.01, u(rng), z(rng));
    const PathPoint a = path.closest_point(q), b = brute_closest(path, q);
    ASSERT_LE(a.distance_m, b.distance_m + 1e-12);
    ASSERT_NEAR(a.distance_m, b.distance_m, 1e-6);
    ASSERT_NEAR((path.at(a.s_m) - a.point).norm(), 0.0, 1e-12);
  }
}

// The simulator and the bench search from the chunk of the last answer: whatever that hint (a
// tip that jumped across the path, a hint out of range), the answer is the cold search's to the
// bit, and the hint ends at the answer's chunk.
TEST(ReferencePath, AWarmStartedClosestPointIsTheColdSearchsToTheBit) {
  const ReferencePath path = paper::table2_path();
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-2e-3, 2e-3), jump(0.0, 1.0);
  std::size_t hint = 0;
  for (double s = 0.0; s < path.length_m(); s += 0.37e-3) {
    const Eigen::Vector3d q =
        jump(rng) < 0.05 ? path.at(jump(rng) * path.length_m()) : path.at(s) + Eigen::Vector3d(u(rng), u(rng), u(rng));
    if (jump(rng) < 0.02) hint = path.chunk_count() + 7;  // out of range: starts at chunk 0
    const PathPoint cold = path.closest_point(q), warm = path.closest_point(q, hint);
    ASSERT_EQ(warm.distance_m, cold.distance_m) << s;
    ASSERT_EQ(warm.s_m, cold.s_m) << s;
    ASSERT_EQ(warm.point, cold.point) << s;
    ASSERT_LT(hint, path.chunk_count());
    std::size_t again = hint;
    ASSERT_EQ(path.closest_point(q, again).s_m, cold.s_m);
    ASSERT_EQ(again, hint) << "the answer's chunk";
  }
}

TEST(ReferencePath, SphereIntersectionsAreExactAndCountEachCrossingOnce) {
  const ReferencePath path = paper::table2_path();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> s(0.0, 0.12), off(-2e-3, 2e-3);
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d c = path.at(s(rng)) + Eigen::Vector3d(off(rng), off(rng), off(rng));
    const double r = 5e-3;
    const SphereIntersections hits = path.intersect_sphere(c, r);
    // Independent count: sign changes of |x - c| - r over the vertices (no tangencies here).
    int changes = 0;
    for (std::size_t i = 0; i + 1 < path.size(); ++i)
      if (((path.point(i) - c).norm() - r) * ((path.point(i + 1) - c).norm() - r) < 0.0) ++changes;
    ASSERT_EQ(hits.n, changes) << "k = " << k;
    if (hits.n > 0) {
      EXPECT_NEAR((hits.forward.point - c).norm(), r, 1e-15);
      EXPECT_NEAR((hits.backward.point - c).norm(), r, 1e-15);
      EXPECT_GE(hits.forward.s_m, hits.backward.s_m);
      EXPECT_NEAR((path.at(hits.forward.s_m) - hits.forward.point).norm(), 0.0, 1e-12);
    }
  }
}

// The widening's search (Nlgl::step) intersects many spheres about one tip through a shell of the
// path's chunks, narrowed as its bracket shrinks: every answer must be the full search's, bit for
// bit, or the guidance would change.
TEST(ReferencePath, ASphereShellNarrowedLikeABisectionGivesTheFullSearchsCrossingsToTheBit) {
  const ReferencePath path = paper::table2_path();
  SphereShell shell;
  EXPECT_FALSE(path.begin_shell(Eigen::Vector3d::Zero(), 1e-3, 2e-3, shell)) << "an unreserved shell is refused";
  shell.reserve(path.chunk_count(), path.size());
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> s(0.0, 0.13), off(-4e-3, 4e-3), u(0.0, 1.0);
  int crossings = 0, smaller = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3d c = path.at(s(rng)) + Eigen::Vector3d(off(rng), off(rng), off(rng));
    double a = 5e-3, b = 60e-3;
    ASSERT_TRUE(path.begin_shell(c, a, b, shell));
    for (int i = 0; i < 8; ++i) {
      path.narrow_shell(a, b, shell);
      const double mid = 0.5 * (a + b);
      const SphereIntersections full = path.intersect_sphere(c, mid), part = path.intersect_sphere(shell, mid);
      ASSERT_EQ(part.n, full.n) << "k = " << k << ", r = " << mid;
      if (full.n > 0) {
        ++crossings;
        ASSERT_EQ(part.forward.s_m, full.forward.s_m);
        ASSERT_EQ(part.backward.s_m, full.backward.s_m);
        ASSERT_TRUE(part.forward.point == full.forward.point && part.backward.point == full.backward.point);
      }
      if (shell.size() < path.chunk_count()) ++smaller;
      (u(rng) < 0.5 ? a : b) = mid;
    }
  }
  EXPECT_GT(crossings, 8000);
  EXPECT_GT(smaller, 15000) << "the shell must leave chunks out";
}

// The search leaves most segments before their square root (ReferencePath::cross_segment): the
// crossings must still be those of the plain quadratic over every segment, written out here,
// to the bit, also for the spheres where a shortcut could go wrong: through a vertex, touching
// a segment, and a hair inside or outside either.
SphereIntersections every_segments_roots(const ReferencePath& path, const Eigen::Vector3d& c, double r) {
  SphereIntersections out;
  double last_s = -1.0;
  const std::size_t n = path.size();
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const Eigen::Vector3d ab = path.point(i + 1) - path.point(i), ac = path.point(i) - c;
    const double A = ab.squaredNorm(), B = ac.dot(ab), C = ac.squaredNorm() - r * r;
    if (A <= 0.0) continue;
    const double disc = B * B - A * C;
    if (disc < 0.0) continue;
    const double sq = std::sqrt(disc), qv = -(B + std::copysign(sq, B));
    double t1 = qv / A, t2 = qv != 0.0 ? C / qv : t1;
    if (t1 > t2) std::swap(t1, t2);
    const double t_hi = i == n - 2 ? 1.0 : std::nextafter(1.0, 0.0);
    for (int k = 0; k < 2; ++k) {
      const double t = k == 0 ? t1 : t2;
      if (!(t >= 0.0 && t <= t_hi) || (k == 1 && !(disc > 0.0 || !(t1 >= 0.0 && t1 <= t_hi)))) continue;
      const PathPoint p{path.point(i) + t * ab, path.arc_length(i) + t * (path.arc_length(i + 1) - path.arc_length(i)), r};
      if (out.n > 0 && std::abs(p.s_m - last_s) < 1e-9) continue;
      last_s = p.s_m;
      if (out.n == 0 || p.s_m > out.forward.s_m) out.forward = p;
      if (out.n == 0 || p.s_m < out.backward.s_m) out.backward = p;
      ++out.n;
    }
  }
  return out;
}

TEST(ReferencePath, SegmentsLeftBeforeTheirRootsChangeNoCrossingEvenThroughAVertexOrATangent) {
  const ReferencePath path = paper::table2_path();
  SphereShell shell;
  shell.reserve(path.chunk_count(), path.size());
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> s(0.0, path.length_m()), off(-4e-3, 4e-3), u(0.0, 1.0);
  std::uniform_int_distribution<std::size_t> vertex(0, path.size() - 2);
  int crossings = 0;
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector3d c = path.at(s(rng)) + Eigen::Vector3d(off(rng), off(rng), off(rng));
    const std::size_t i = vertex(rng);
    const Eigen::Vector3d a = path.point(i), ab = path.point(i + 1) - a;
    const double t = std::clamp((c - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    double r = 5e-3 + 55e-3 * u(rng);                   // any sphere
    if (k % 3 == 1) r = (a - c).norm();                 // through a vertex
    if (k % 3 == 2) r = (a + t * ab - c).norm();        // touching (or ending on) a segment
    if (k % 2 == 1) r *= 1.0 + (u(rng) - 0.5) * 1e-13;  // a hair inside or outside it
    const SphereIntersections want = every_segments_roots(path, c, r), full = path.intersect_sphere(c, r);
    ASSERT_TRUE(path.begin_shell(c, std::min(r, 5e-3), std::max(r, 60e-3), shell));
    const SphereIntersections part = path.intersect_sphere(shell, r);
    for (const SphereIntersections* got : {&full, &part}) {
      ASSERT_EQ(got->n, want.n) << "k = " << k << ", r = " << r;
      if (want.n == 0) continue;
      ASSERT_EQ(got->forward.s_m, want.forward.s_m) << "k = " << k;
      ASSERT_EQ(got->backward.s_m, want.backward.s_m) << "k = " << k;
      ASSERT_TRUE(got->forward.point == want.forward.point && got->backward.point == want.backward.point) << "k = " << k;
    }
    crossings += want.n;
  }
  EXPECT_GT(crossings, 4000);
}

TEST(ReferencePath, TipOnTheStraightSectionSeesTwoIntersectionsSymmetricAboutIt) {
  const ReferencePath path = paper::table2_path();
  const SphereIntersections hits = path.intersect_sphere({0.0, 0.0, 0.006}, 0.003);
  ASSERT_EQ(hits.n, 2);
  EXPECT_NEAR(hits.forward.s_m, 0.009, 1e-12);
  EXPECT_NEAR(hits.backward.s_m, 0.003, 1e-12);
}

TEST(ReferencePath, ATangentSphereTouchesOnce) {
  const ReferencePath path = ReferencePath::from_points({{0, 0, 0}, {0, 0, 0.01}}, 1e-3);
  const SphereIntersections hits = path.intersect_sphere({0.002, 0.0, 0.0055}, 0.002);
  EXPECT_EQ(hits.n, 1);
  EXPECT_NEAR(hits.forward.s_m, 0.0055, 1e-9);
}

TEST(ReferencePath, ASphereFarFromThePathHasNoIntersectionAndTheClosestPointToItIsTheNearestPoint) {
  const ReferencePath path = ReferencePath::from_points({{0, 0, 0}, {0, 0, 0.02}}, 1e-3);
  EXPECT_EQ(path.intersect_sphere({0.01, 0.0, 0.01}, 0.003).n, 0);
  const PathPoint p = path.closest_to_sphere({0.01, 0.0, 0.01}, 0.003);
  EXPECT_NEAR(p.s_m, 0.01, 1e-12);
  // A sphere that contains the whole path: the farthest point is closest to its surface.
  const PathPoint q = path.closest_to_sphere({0.0, 0.0, 0.001}, 0.05);
  EXPECT_NEAR(q.s_m, 0.02, 1e-12);
}

TEST(ReferencePath, PathCsvIsResampledByArcLength) {
  const std::string file = ::testing::TempDir() + "/pbn_path.csv";
  {
    std::ofstream out(file);
    out << "x_mm,y_mm,z_mm\n0,0,0\n0,0,10\n0,10,10\n";
  }
  const ReferencePath p = ReferencePath::from_csv(file, 0.05e-3);
  EXPECT_NEAR(p.length_m(), 0.020, 1e-12);
  EXPECT_EQ(p.size(), 401u);
  EXPECT_LT(test::max_abs_diff(p.at(0.015), Eigen::Vector3d(0, 0.005, 0.010)), 1e-12);
  EXPECT_GT(p.kappa_max_per_m(), 1000.0);  // a corner: huge discrete curvature
}

TEST(ReferencePath, BadCsvNamesTheFileLineAndColumn) {
  const std::string file = ::testing::TempDir() + "/pbn_bad.csv";
  {
    std::ofstream out(file);
    out << "x_mm,y_mm,z_mm\n0,0,0\n0,abc,10\n";
  }
  try {
    ReferencePath::from_csv(file);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(file + ":3: column y_mm"), std::string::npos) << e.what();
  }
  {
    std::ofstream out(file);
    out << "x,y,z\n0,0,0\n";
  }
  EXPECT_THROW(ReferencePath::from_csv(file), std::runtime_error);
  EXPECT_THROW(ReferencePath::from_csv(file + ".missing"), std::runtime_error);
  {
    std::ofstream out(file);
    out << "x_mm,y_mm,z_mm\n1,1,1\n1,1,1\n";
  }
  EXPECT_THROW(ReferencePath::from_csv(file), std::runtime_error);  // fewer than two distinct points
}

}  // namespace
}  // namespace pbn
