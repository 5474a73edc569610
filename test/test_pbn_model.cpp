// The PBN model (eq. 3-4) and the permissibility conditions.
#include "pbn/needle/pbn_model.hpp"

#include <cmath>

#include "pbn/needle/permissibility.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

PbnModel paper_model() {
  PbnModel m;
  m.configure(PbnConfig{});
  return m;
}

TEST(PbnModel, PiHoldsTheSegmentBendingDirectionsOfEquation4) {
  const PbnModel m = paper_model();
  const double r = std::sqrt(0.5);
  EXPECT_NEAR(m.pi()(0, 0), -r, 1e-15);  // theta_1 = pi/4 + pi
  EXPECT_NEAR(m.pi()(1, 0), -r, 1e-15);
  EXPECT_NEAR(m.pi()(0, 2), r, 1e-15);  // theta_3 = 5pi/4 + pi = pi/4 (mod 2 pi)
  EXPECT_TRUE(m.antipodal());
  EXPECT_EQ(m.diagonal(0), 2);
  EXPECT_EQ(m.diagonal(1), 3);
  EXPECT_EQ(m.diagonal(3), 1);
}

TEST(PbnModel, ForwardModelIsLinearInTheOffsets) {
  const PbnModel m = paper_model();  // eta 3 (1/m)/mm
  Offsets o;
  o << 0.010, 0.0, 0.0, 0.0;
  const ptf::Curvature c = m.curvature(o);
  EXPECT_NEAR(c.norm(), 30.0, 1e-12);  // 10 mm * 3 (1/m)/mm
  // Segment 1 ahead bends toward theta_1 = 225 deg.
  EXPECT_NEAR(std::atan2(c.y(), c.x()), -3.0 * 3.14159265358979 / 4.0, 1e-12);
  // Null space: diagonal pairs level -> no curvature (eq. 3-4).
  EXPECT_LT(m.curvature(Offsets(0.01, 0.02, 0.01, 0.02)).norm(), 1e-12);
  EXPECT_LT((m.curvature_change(o, 2 * o) - c).norm(), 1e-12);
}

TEST(PbnModel, BadConfigurationNamesTheKey) {
  PbnModel m;
  PbnConfig c;
  c.eta_per_m2 = -1.0;
  try {
    m.configure(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("needle.eta_per_m_per_mm must be > 0"), std::string::npos);
  }
  c = PbnConfig{};
  c.o_max_m = 0.0;
  EXPECT_THROW(m.configure(c), std::invalid_argument);
  c = PbnConfig{};
  c.position_rad = {0.0, 0.1, 0.2, 3.0};  // no two mutual diagonal pairs
  EXPECT_THROW(m.configure(c), std::invalid_argument);
}

TEST(Permissibility, AnySpreadUpToOmaxIsAllowedAndBeyondIsNot) {
  const PbnModel m = paper_model();
  const Offsets still = Offsets::Zero();
  EXPECT_TRUE(check_permissibility(m, Offsets(0.030, 0.0, 0.0, 0.0), still).ok());
  const PermissibilityCheck c = check_permissibility(m, Offsets(0.0305, 0.0, 0.0, 0.0), still);
  EXPECT_EQ(c.verdict, Permissibility::kOffsetRange);
}

TEST(Permissibility, ADiagonalPairAheadOfTheOthersMustNotBeDrivenForward) {
  const PbnModel m = paper_model();
  const Offsets s(0.010, 0.002, 0.008, 0.0);  // segments 1 and 3 (a diagonal pair) both ahead
  Offsets v = Offsets::Zero();
  EXPECT_TRUE(check_permissibility(m, s, v).ok());  // the configuration itself is allowed
  v(2) = 5.5e-3;                                    // drive segment 3 forward
  const PermissibilityCheck c = check_permissibility(m, s, v);
  EXPECT_EQ(c.verdict, Permissibility::kDiagonalPair);
  EXPECT_EQ(c.segment, 2);
  v.setZero();
  v(0) = -5.5e-3;  // retracting one of them is fine
  EXPECT_TRUE(check_permissibility(m, s, v).ok());
  v = Offsets::Constant(1e-3);  // the advance: everything together
  EXPECT_TRUE(check_permissibility(m, s, v).ok());
}

TEST(Permissibility, MeasuredDrivesThatLagUnequallyDuringAnAdvanceAreNotAPairDrivenForward) {
  // Seen on the virtual bench: segment 3 leads by 3 mm, segment 1 is 32 um ahead of 2 and 4, and
  // in the advance segment 1's drive runs 10 um/s faster than the others (they lag unequally).
  const PbnModel m = paper_model();
  const Offsets s(0.066575, 0.066534, 0.069552, 0.066543);
  const Offsets v(1.127224e-3, 1.117315e-3, 1.108692e-3, 1.118605e-3);
  EXPECT_EQ(check_permissibility(m, s, v, 20e-6).verdict, Permissibility::kDiagonalPair);  // as planned motion
  EXPECT_TRUE(check_permissibility(m, s, v, 20e-6, 20e-6).ok());                           // as measured motion
  Offsets pushed = v;
  pushed(0) += 0.5e-3;  // but driving it forward for real is still refused
  EXPECT_EQ(check_permissibility(m, s, pushed, 20e-6, 20e-6).verdict, Permissibility::kDiagonalPair);
}

TEST(Permissibility, NeighboursAheadMayMove) {
  const PbnModel m = paper_model();
  const Offsets s(0.010, 0.008, 0.0, 0.0);  // 1 and 2 are neighbours
  Offsets v = Offsets::Zero();
  v(1) = 5.5e-3;
  EXPECT_TRUE(check_permissibility(m, s, v).ok());
}

}  // namespace
}  // namespace pbn
