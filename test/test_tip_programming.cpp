// PBN tip programming, Algorithm 2, and the distal/proximal discrepancy model.
#include "pbn/control/tip_programming.hpp"

#include <cmath>
#include <set>

#include "pbn/control/offset_qp.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

constexpr double kMm = 1e-3;

struct Fixture {
  PbnModel model;
  TipProgrammer prog;
  OffsetQp qp;
  explicit Fixture(bool overlap = false) {  // tests of the lines themselves: the paper's sequence
    model.configure(PbnConfig{});
    ProgrammingConfig c;
    c.overlap_phases = overlap;
    prog.configure(model, c);
    qp.configure(model, QpConfig{});
  }
};

// Dense re-check of a finished program, independent of the planner's own verification.
void expect_permissible_throughout(const Fixture& f, const TipProgram& p) {
  const double lead = p.start_m.maxCoeff();
  const int n = 2000;
  for (int k = 0; k <= n; ++k) {
    const double t = p.programming_s * k / n;
    Offsets pos, vel;
    f.prog.state_at(p, t, pos, vel);
    ASSERT_TRUE(check_permissibility(f.model, pos, vel).ok()) << "t = " << t;
    ASSERT_NEAR(pos.maxCoeff(), lead, kPermissibilityTolerance_m) << "the leading tip moved at t = " << t;
  }
}

TEST(TipProgramming, SameLeaderKeepsItFixedAndRetractsTheDiagonalFirst) {
  Fixture f;
  const Offsets s(10 * kMm, 4 * kMm, 6 * kMm, 0.0);  // L = 1 (index 0), D = index 2
  const Offsets od(12 * kMm, 0.0, 0.0, 3 * kMm);
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok()) << to_string(p.violation.verdict);
  EXPECT_EQ(p.branch, 1);
  EXPECT_EQ(p.leading, 0);
  ASSERT_GE(p.phase_count, 1);
  EXPECT_EQ(p.phases[0].line, 4);  // line 4: retract D
  EXPECT_EQ(p.phases[0].moves[0].segment, 2);
  EXPECT_LT((relative_offsets(p.end_m) - od).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_DOUBLE_EQ(p.end_m(0), 10 * kMm);  // the leader did not move
  expect_permissible_throughout(f, p);
}

// Two segments level to a fraction of a micron, the offsets asking the lower one to lead: the
// plan holds the true leader and brings the other level with it. Holding the lower one instead
// (the tie it used to be within 1 um) dropped the lead by the gap in every tick, and over one
// cycle by more than 1 um (target-hitting, seed 9, P3 in the simulator's self-check).
TEST(TipProgramming, ASegmentAHairBelowTheLeaderIsNotHeldInItsPlaceSoTheLeadDoesNotDrop) {
  Fixture f;
  const Offsets s(10 * kMm - 0.4e-6, 10 * kMm, 4 * kMm, 6 * kMm);
  const Offsets od(6 * kMm, 5 * kMm, 0.0, 2 * kMm);
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok()) << to_string(p.violation.verdict);
  EXPECT_EQ(p.leading, 1) << "the true leader, 0.4 um ahead";
  EXPECT_EQ(p.desired_leading, 0);
  EXPECT_EQ(p.end_m.maxCoeff(), s.maxCoeff()) << "the lead held to the bit";
  EXPECT_LT((relative_offsets(p.end_m) - od).cwiseAbs().maxCoeff(), 1e-12);
  expect_permissible_throughout(f, p);
}

TEST(TipProgramming, SameLeaderPositionsTheOthersOneAfterTheOtherTheHindOneLast) {
  Fixture f;
  const Offsets s(10 * kMm, 2 * kMm, 0.0, 1 * kMm);
  const Offsets od(10 * kMm, 0.0, 0.0, 6 * kMm);
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.branch, 1);
  ASSERT_EQ(p.phase_count, 2);
  EXPECT_EQ(p.phases[0].moves[0].segment, 3);  // ends further forward: moves first
  EXPECT_EQ(p.phases[1].moves[0].segment, 1);  // the one to be back moves after
  EXPECT_EQ(p.phases[0].line, 7);
  expect_permissible_throughout(f, p);
}

TEST(TipProgramming, DiagonalBecomingLeaderFollowsLines13To17) {
  Fixture f;
  const Offsets s(10 * kMm, 3 * kMm, 0.0, 5 * kMm);  // L = 0, D = 2, S_a = 3 (further), S_b = 1
  const Offsets od(0.0, 2 * kMm, 8 * kMm, 0.0);      // L^d = 2 = D
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok()) << to_string(p.violation.verdict);
  EXPECT_EQ(p.branch, 2);
  ASSERT_EQ(p.phase_count, 5);
  const int lines[] = {13, 14, 15, 16, 17}, segs[] = {3, 2, 0, 1, 3};
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(p.phases[static_cast<std::size_t>(k)].line, lines[k]);
    EXPECT_EQ(p.phases[static_cast<std::size_t>(k)].moves[0].segment, segs[k]);
  }
  EXPECT_DOUBLE_EQ(p.phases[0].moves[0].to_m, 10 * kMm);  // S_a to the tip of L
  EXPECT_LT((relative_offsets(p.end_m) - od).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_DOUBLE_EQ(p.end_m.maxCoeff(), 10 * kMm);
  expect_permissible_throughout(f, p);
}

TEST(TipProgramming, NeighbourBecomingLeaderFollowsLines19To22) {
  Fixture f;
  const Offsets s(10 * kMm, 3 * kMm, 0.0, 5 * kMm);  // L = 0
  const Offsets od(0.0, 9 * kMm, 4 * kMm, 0.0);      // L^d = 1, a neighbour of 0
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok()) << to_string(p.violation.verdict);
  EXPECT_EQ(p.branch, 3);
  EXPECT_EQ(p.desired_leading, 1);
  EXPECT_EQ(p.phases[0].line, 19);
  EXPECT_EQ(p.phases[p.phase_count - 1].line, 22);  // L retracted last
  expect_permissible_throughout(f, p);
}

TEST(TipProgramming, DurationsAreDistanceOverSpeed) {
  Fixture f;
  const Offsets s(10 * kMm, 2 * kMm, 0.0, 1 * kMm);
  const Offsets od(10 * kMm, 0.0, 0.0, 6 * kMm);
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  ASSERT_TRUE(p.ok());
  // Segment 3 from 1 to 6 mm (5 mm), then segment 1 from 2 to 0 (2 mm), at 5.5 mm/s.
  EXPECT_NEAR(p.programming_s, 7.0 / 5.5, 1e-12);
  EXPECT_NEAR(p.advance_s, 5.0, 1e-12);  // 5 mm at 1 mm/s
  EXPECT_NEAR(p.total_s(), 7.0 / 5.5 + 5.0, 1e-12);
  Offsets pos, vel;
  f.prog.state_at(p, p.programming_s + 2.0, pos, vel);  // 2 s into the advance
  EXPECT_NEAR(pos(0), 12 * kMm, 1e-12);
  EXPECT_DOUBLE_EQ(vel(2), 1e-3);
}

TEST(TipProgramming, LevelSegmentsWithNothingToDoGiveAnEmptyProgram) {
  Fixture f;
  const TipProgram p = f.prog.plan(Offsets::Constant(0.02), Offsets::Zero(), 5 * kMm);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.phase_count, 0);
  EXPECT_EQ(p.programming_s, 0.0);
}

TEST(TipProgramming, EveryQpSolutionIsReachedPermissiblyFromEveryReachableConfiguration) {
  // Property test: random current configurations (as the QP produces them) to random demands.
  Fixture f;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-120.0, 120.0), lead(0.0, 0.1);
  std::set<int> branches;
  for (int k = 0; k < 5000; ++k) {
    const Offsets o_now = f.qp.solve({u(rng), u(rng)}).o;
    const Offsets s = Offsets::Constant(lead(rng) - o_now.maxCoeff()) + o_now;
    const Offsets od = f.qp.solve({u(rng), u(rng)}).o;
    const TipProgram p = f.prog.plan(s, od, 5 * kMm);
    ASSERT_TRUE(p.ok()) << "k " << k << ": " << to_string(p.violation.verdict) << " at t = " << p.violation_time_s << "\ns  "
                        << s.transpose() << "\nod " << od.transpose();
    ASSERT_LT((relative_offsets(p.end_m) - od).cwiseAbs().maxCoeff(), 1e-11);
    ASSERT_NEAR(p.end_m.maxCoeff(), s.maxCoeff(), 1e-15);
    branches.insert(p.branch);
    if (k < 200) expect_permissible_throughout(f, p);
  }
  EXPECT_EQ(branches, (std::set<int>{1, 2, 3}));
}

TEST(TipProgramming, DrivingADiagonalPairFurtherAheadIsRefused) {
  Fixture f;
  const Offsets s(10 * kMm, 0.0, 8 * kMm, 0.0);    // 1 and 3 (a diagonal pair) ahead of 2 and 4
  const Offsets od(10 * kMm, 0.0, 10 * kMm, 0.0);  // would drive 3 forward while they lead
  const TipProgram p = f.prog.plan(s, od, 5 * kMm);
  EXPECT_EQ(p.status, PlanStatus::kNotPermissible);
  EXPECT_EQ(p.violation.verdict, Permissibility::kDiagonalPair);
  EXPECT_EQ(p.violation.segment, 2);
}

TEST(TipProgramming, InvalidInputIsRefusedWithoutAProgram) {
  Fixture f;
  EXPECT_EQ(f.prog.plan(Offsets::Zero(), Offsets(0.04, 0, 0, 0), 5 * kMm).status, PlanStatus::kInvalidInput);
  EXPECT_EQ(f.prog.plan(Offsets(std::nan(""), 0, 0, 0), Offsets::Zero(), 5 * kMm).status, PlanStatus::kInvalidInput);
  EXPECT_EQ(f.prog.plan(Offsets(0.031, 0, 0, 0), Offsets::Zero(), 5 * kMm).status, PlanStatus::kInvalidInput);
}

TEST(TipProgramming, OverlappingPhasesSavesTimeAndStaysPermissible) {
  Fixture seq(false), ovl(true);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-90.0, 90.0);
  double t_seq = 0.0, t_ovl = 0.0;
  Offsets s = Offsets::Zero();
  for (int k = 0; k < 500; ++k) {
    const Offsets od = seq.qp.solve({u(rng), u(rng)}).o;
    const TipProgram a = seq.prog.plan(s, od, 5 * kMm), b = ovl.prog.plan(s, od, 5 * kMm);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_LT((b.end_m - a.end_m).cwiseAbs().maxCoeff(), 1e-12);
    ASSERT_LE(b.programming_s, a.programming_s + 1e-12);
    if (k < 100) expect_permissible_throughout(ovl, b);
    t_seq += a.programming_s;
    t_ovl += b.programming_s;
    s = a.end_m;
  }
  EXPECT_LT(t_ovl, 0.9 * t_seq);
}

TEST(OffsetDiscrepancy, StraightNeedleHasNone) {
  PbnModel m;
  m.configure(PbnConfig{});
  OffsetDiscrepancy d;
  d.configure(m);
  d.accumulate(ptf::Curvature::Zero(), 0.1);
  EXPECT_EQ(d.correction_m(), Offsets::Zero());
}

TEST(OffsetDiscrepancy, SegmentsOnTheInsideOfABendNeedLessInsertion) {
  PbnModel m;
  m.configure(PbnConfig{});
  OffsetDiscrepancy d;
  d.configure(m);
  // A 90 deg bend toward N1 (kappa1 = 10 1/m over pi/20 m).
  const double L = 3.14159265358979 / 20.0;
  d.accumulate({10.0, 0.0}, L);
  // Segment 1 sits at 45 deg: distance toward the centre of curvature rho cos 45.
  const double delta = 0.75e-3 * std::sqrt(0.5);
  const Offsets corr = d.correction_m();
  EXPECT_NEAR(corr(0), delta * 3.14159265358979 / 2.0, 1e-12);  // an arc of length L (1 - kappa delta)
  EXPECT_NEAR(corr(1), -corr(0), 1e-12);                        // segment 2 at 135 deg: outside
  const Offsets s(0.05, 0.05, 0.05, 0.05);
  EXPECT_LT((d.distal_from_insertion(d.insertion_from_distal(s)) - s).norm(), 1e-15);
  EXPECT_LT(d.insertion_from_distal(s)(0), s(0));
}

}  // namespace
}  // namespace pbn
