// The follow-the-leader curvature memory and its Kalman fusion.
#include "pbn/sensing/shape_memory.hpp"

#include "test_util.hpp"

namespace pbn {
namespace {

TEST(ShapeMemory, RepeatedMeasurementsOfAPointAverageByInverseVariance) {
  ShapeMemory m;
  m.configure(0.25e-3, 0.2, 0.0);
  m.update(0.010, {1.0, 0.0}, 1.0, 0.0);  // fiber A
  m.update(0.010, {4.0, 0.0}, 0.5, 0.0);  // fiber B, twice as good
  EXPECT_NEAR(m.at(0.010).x(), (1.0 / 1.0 + 4.0 / 0.5) / (1.0 / 1.0 + 1.0 / 0.5), 1e-12);
  EXPECT_NEAR(m.variance_at(0.010), 1.0 / (1.0 + 2.0), 1e-12);
}

TEST(ShapeMemory, ProcessNoiseLetsANewerMeasurementCountMore) {
  ShapeMemory still, moving;
  still.configure(0.25e-3, 0.2, 0.0);
  moving.configure(0.25e-3, 0.2, 1.0);
  for (ShapeMemory* m : {&still, &moving}) {
    m->update(0.02, {0.0, 0.0}, 0.1, 0.0);
    m->update(0.02, {1.0, 0.0}, 0.1, 10.0);  // ten seconds later the tissue has moved
  }
  EXPECT_NEAR(still.at(0.02).x(), 0.5, 1e-12);
  EXPECT_GT(moving.at(0.02).x(), 0.95);
}

TEST(ShapeMemory, GapsHoldTheLastMeasuredCurvatureAndTheLeadOutTakesTheTipValue) {
  ShapeMemory m;
  m.configure(1e-3, 0.2, 0.0);
  m.update(0.0105, {5.0, 0.0}, 0.1, 0.0);
  m.update(0.0305, {0.0, 5.0}, 0.1, 0.0);
  EXPECT_EQ(m.at(0.020), ptf::Curvature(5.0, 0.0));  // gap: hold
  EXPECT_EQ(m.at(0.005), ptf::Curvature::Zero());    // before anything was measured
  EXPECT_EQ(m.tip_curvature(), ptf::Curvature(0.0, 5.0));
  EXPECT_DOUBLE_EQ(m.deepest_m(), 0.0305);
}

TEST(ShapeMemory, ArcNoSetMeasuredTakesTheSteeredCurvatureNotAStraightLine) {
  // The tip set's first readings were refused (their peaks were ambiguous at tissue entry), so
  // the memory starts at 5 mm. The needle was steered with 40 1/m over the first 5 mm: the
  // shape must bend there, as the steering says, not run straight and move the tip by millimetres.
  ShapeMemory m;
  m.configure(0.25e-3, 0.2, 0.0);
  for (double s = 5.125e-3; s < 0.012; s += 0.25e-3) m.update(s, {0.0, 0.0}, 0.1, 0.0);
  LeadOutHistory steered;
  steered.add(0.0, 5e-3, {40.0, 0.0});
  steered.add(5e-3, 0.02, {0.0, 0.0});
  const double tip = 0.017;
  Eigen::Matrix4d expected = ptf::advance(Eigen::Matrix4d::Identity(), {40.0, 0.0}, 5e-3);
  expected = ptf::advance(expected, {0.0, 0.0}, tip - 5e-3);
  EXPECT_LT(test::max_abs_diff(m.integrate(Eigen::Matrix4d::Identity(), tip, &steered), expected), 1e-12);
  // Without the steering record, nothing is known of that arc: straight, as the paper's lead-out.
  const Eigen::Matrix4d straight = ptf::advance(Eigen::Matrix4d::Identity(), {0.0, 0.0}, tip);
  EXPECT_LT(test::max_abs_diff(m.integrate(Eigen::Matrix4d::Identity(), tip), straight), 1e-12);
  // The bend over 5 mm moves the tip by about 3 mm: what the straight arc got wrong.
  EXPECT_GT((expected.topRightCorner<3, 1>() - straight.topRightCorner<3, 1>()).norm(), 2.5e-3);
}

TEST(ShapeMemory, IntegrationEqualsSteppingEveryCellWithTheCacheWarmOrCold) {
  ShapeMemory m;
  m.configure(0.25e-3, 0.2, 0.0);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-8.0, 8.0);
  for (int i = 0; i < 480; ++i) m.update((i + 0.5) * 0.25e-3, {u(rng), u(rng)}, 0.1, 0.0);
  // Reference: every cell stepped with ptf::advance.
  auto reference = [&](double tip) {
    Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
    const int n = static_cast<int>(m.deepest_m() / 0.25e-3);
    for (int i = 0; i < n; ++i) X = ptf::advance(X, m.at((i + 0.5) * 0.25e-3), 0.25e-3);
    X = ptf::advance(X, m.at(m.deepest_m()), m.deepest_m() - n * 0.25e-3);
    return ptf::advance(X, m.tip_curvature(), tip - m.deepest_m());
  };
  const double tip = 0.131;
  EXPECT_LT(test::max_abs_diff(m.integrate(Eigen::Matrix4d::Identity(), tip), reference(tip)), 1e-12);
  m.update(0.050, {3.0, 3.0}, 0.01, 1.0);  // one block changes; the others come from the cache
  EXPECT_LT(test::max_abs_diff(m.integrate(Eigen::Matrix4d::Identity(), tip), reference(tip)), 1e-12);
  EXPECT_LT(test::max_abs_diff(m.integrate(Eigen::Matrix4d::Identity(), tip), reference(tip)), 1e-12);
}

TEST(ShapeMemory, AnIntegrationResumedAfterTheUnchangedBlocksIsAColdOnesToTheBit) {
  // One memory integrated after every update (it resumes after the leading blocks no update
  // touched since), against a memory given the same updates and integrated once, cold: an
  // insertion with gaps, the sets behind the tip re-measuring, tips short of the deepest
  // measurement, and a second entry pose now and then.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-8.0, 8.0), unit(0.0, 1.0);
  struct Update {
    double s;
    ptf::Curvature z;
  };
  std::vector<Update> updates;
  ShapeMemory warm;
  warm.configure(0.25e-3, 0.2, 0.0);
  const Eigen::Matrix4d entry_a = Eigen::Matrix4d::Identity();
  const Eigen::Matrix4d entry_b = ptf::make_pose({0.01, -0.02, 0.003}, {0.1, 0.2, 1.0}, {1.0, 0.0, 0.0});
  double depth = 0.0;
  for (int k = 0; k < 600; ++k) {
    depth += 0.15e-3 * unit(rng);
    const double s = unit(rng) < 0.3 ? depth * unit(rng) : depth;  // mostly the tip set, some sets behind
    if (unit(rng) < 0.97) {                                        // some samples lost: gaps
      const Update up{s, {u(rng), u(rng)}};
      updates.push_back(up);
      warm.update(up.s, up.z, 0.1, 0.0);
    }
    const Eigen::Matrix4d& entry = k % 17 == 0 ? entry_b : entry_a;
    const double tip = unit(rng) < 0.2 ? depth * unit(rng) : depth + 5e-3;
    ShapeMemory cold;
    cold.configure(0.25e-3, 0.2, 0.0);
    for (const Update& up : updates) cold.update(up.s, up.z, 0.1, 0.0);
    const Eigen::Matrix4d want = cold.integrate(entry, tip), got = warm.integrate(entry, tip);
    ASSERT_TRUE(got == want) << "update " << k << ": differs by " << test::max_abs_diff(got, want);
  }
}

TEST(ShapeMemory, OutOfRangeOrInvalidMeasurementsAreIgnored) {
  ShapeMemory m;
  m.configure(0.25e-3, 0.1, 0.0);
  m.update(-0.001, {1.0, 0.0}, 0.1, 0.0);
  m.update(0.5, {1.0, 0.0}, 0.1, 0.0);
  m.update(0.01, {std::nan(""), 0.0}, 0.1, 0.0);
  m.update(0.01, {1.0, 0.0}, -1.0, 0.0);
  EXPECT_LT(m.deepest_m(), 0.0);
}

}  // namespace
}  // namespace pbn
