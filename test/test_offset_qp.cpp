// Offset allocation, eq. (12)-(13): exact closed form against NLopt SLSQP.
#include "pbn/control/offset_qp.hpp"

#include <cmath>

#include "test_util.hpp"

namespace pbn {
namespace {

struct Fixture {
  PbnModel model;
  OffsetQp exact, nlopt;
  Fixture() {
    model.configure(PbnConfig{});
    exact.configure(model, {QpMethod::kExact, Eigen::Matrix4d::Identity(), 2000});
    nlopt.configure(model, {QpMethod::kNlopt, Eigen::Matrix4d::Identity(), 2000});
  }
};

TEST(OffsetQp, ExactAndNloptAgreeTo1e9Over10000RandomDemands) {
  Fixture f;
  std::mt19937_64 rng(1);
  // 3 (1/m)/mm * 30 mm = 90 1/m per axis: draw up to 150 1/m so about half saturate.
  std::uniform_real_distribution<double> u(-150.0, 150.0);
  int saturated = 0;
  double worst = 0.0;
  for (int k = 0; k < 10000; ++k) {
    const ptf::Curvature t(u(rng), u(rng));
    const QpResult a = f.exact.solve(t), b = f.nlopt.solve(t);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a.saturated, b.saturated) << t.transpose();
    worst = std::max(worst, (a.o - b.o).cwiseAbs().maxCoeff());
    ASSERT_LT((a.o - b.o).cwiseAbs().maxCoeff(), 1e-9)
        << "k " << k << " target " << t.transpose() << "\nexact " << a.o.transpose() << "\nnlopt " << b.o.transpose();
    saturated += a.saturated;
  }
  EXPECT_GT(saturated, 2000);
  EXPECT_LT(saturated, 8000);
  RecordProperty("worst_difference_m", test::sci(worst));
}

TEST(OffsetQp, AReachableDemandIsMetExactlyWithOneSegmentOfEachDiagonalPairAtZero) {
  Fixture f;
  const QpResult r = f.exact.solve({20.0, -35.0});
  ASSERT_FALSE(r.saturated);
  EXPECT_LT((r.achieved - ptf::Curvature(20.0, -35.0)).norm(), 1e-12);
  EXPECT_EQ(std::min(r.o(0), r.o(2)), 0.0);
  EXPECT_EQ(std::min(r.o(1), r.o(3)), 0.0);
  EXPECT_GE(r.o.minCoeff(), 0.0);
}

TEST(OffsetQp, TheExactSolutionHasTheLeastNormAmongFeasibleOffsets) {
  // Brute force over the null space of Pi: o + a (1,0,1,0) + b (0,1,0,1), a, b >= 0.
  Fixture f;
  const QpResult r = f.exact.solve({12.0, 7.0});
  for (double a = 0.0; a < 0.01; a += 0.001)
    for (double b = 0.0; b < 0.01; b += 0.001) {
      const Offsets o = r.o + Offsets(a, b, a, b);
      EXPECT_GE(o.squaredNorm(), r.o.squaredNorm() - 1e-18);
    }
}

TEST(OffsetQp, AnUnreachableDemandSaturatesToTheNearestReachableCurvature) {
  Fixture f;
  // Along segment 1's bending direction, beyond eta * o_max = 90 1/m.
  const ptf::Curvature dir = f.model.pi().col(0);
  const QpResult r = f.exact.solve(200.0 * dir);
  EXPECT_TRUE(r.saturated);
  EXPECT_NEAR(r.o(0), 0.030, 1e-15);
  EXPECT_LT((r.achieved - 90.0 * dir).norm(), 1e-9);
  // The result is the nearest point of the reachable square: no other corner is closer.
  const ptf::Curvature t(300.0, 10.0);
  const QpResult q = f.exact.solve(t);
  EXPECT_TRUE(q.saturated);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0.0, 0.030);
  for (int k = 0; k < 5000; ++k) {
    const Offsets o(u(rng), u(rng), u(rng), u(rng));
    EXPECT_GE((f.model.eta_pi() * o - t).norm(), (q.achieved - t).norm() - 1e-9);
  }
}

TEST(OffsetQp, ZeroDemandGivesLevelSegments) {
  Fixture f;
  EXPECT_EQ(f.exact.solve(ptf::Curvature::Zero()).o, Offsets::Zero());
}

TEST(OffsetQp, NonFiniteDemandIsAnErrorNotAResult) {
  Fixture f;
  const QpResult r = f.exact.solve({std::nan(""), 1.0});
  EXPECT_EQ(r.error, QpError::kInvalidInput);
  EXPECT_FALSE(r.ok());
}

TEST(OffsetQp, NloptHandlesAFullWeightMatrixThatTheExactSolverRefuses) {
  PbnModel model;
  model.configure(PbnConfig{});
  Eigen::Matrix4d Q = Eigen::Matrix4d::Identity();
  Q(0, 1) = Q(1, 0) = 0.3;
  OffsetQp exact, nlopt;
  EXPECT_THROW(exact.configure(model, {QpMethod::kExact, Q, 2000}), std::invalid_argument);
  nlopt.configure(model, {QpMethod::kNlopt, Q, 2000});
  const QpResult r = nlopt.solve({20.0, 10.0});
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.achieved - ptf::Curvature(20.0, 10.0)).norm(), 1e-8);
  Eigen::Matrix4d bad = Eigen::Matrix4d::Identity();
  bad(2, 2) = -1.0;
  EXPECT_THROW(nlopt.configure(model, {QpMethod::kNlopt, bad, 2000}), std::invalid_argument);
}

TEST(OffsetQp, NloptAllocatesForAnyLayoutWhileExactNeedsAntipodalPairs) {
  PbnConfig c;
  c.bending_rad = {0.0, 1.0, 3.0, 4.0};  // not antipodal
  PbnModel model;
  model.configure(c);
  EXPECT_FALSE(model.antipodal());
  OffsetQp exact, nlopt;
  EXPECT_THROW(exact.configure(model, {QpMethod::kExact, Eigen::Matrix4d::Identity(), 2000}), std::invalid_argument);
  nlopt.configure(model, {QpMethod::kNlopt, Eigen::Matrix4d::Identity(), 2000});
  const QpResult r = nlopt.solve({10.0, 5.0});
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.achieved - ptf::Curvature(10.0, 5.0)).norm(), 1e-8);
}

}  // namespace
}  // namespace pbn
