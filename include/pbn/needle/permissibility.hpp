#pragma once
// The permissibility conditions of a 4-segment PBN (Section III.B.3, after the paper's
// reference [12]): conditions under which the interlocked segments act as a single body.
// docs/permissibility.md states them precisely; this is their one implementation.
//
//  P1 (offset range): at every instant max_i s_i - min_i s_i <= o_max (eq. 13's o_i <= o_max,
//     "the limitation to eliminate the risk of separation of segments").
//  P2 (diagonal pair): when both segments of a diagonal pair are ahead of both segments of the
//     other pair, neither of them may be driven forward relative to the other pair
//     ("two diagonal segments not to be driven forward (together or individually) in the case
//     when they are ahead of the other two").
//  P3 (fixed tip, tip programming only): the leading tip max_i s_i does not move while the tip is
//     being programmed ("the PBN tip should be kept fixed even during the programming";
//     "L is not pulled back before L^d is driven next to it").

#include <Eigen/Core>

#include "pbn/needle/pbn_model.hpp"

namespace pbn {

enum class Permissibility {
  kOk,
  kOffsetRange,   ///< P1
  kDiagonalPair,  ///< P2
  kTipMoved,      ///< P3
};

const char* to_string(Permissibility p) noexcept;

struct PermissibilityCheck {
  Permissibility verdict = Permissibility::kOk;
  int segment = -1;  ///< the segment that broke the rule (-1 when none or not one)
  bool ok() const { return verdict == Permissibility::kOk; }
};

/// Tolerance for "ahead" and for the ranges [m]: 1 um, below encoder resolution.
constexpr double kPermissibilityTolerance_m = 1e-6;

/// P1 and P2 for distal tip positions s [m] moving at velocities v [m/s] (forward positive).
/// velocity_tolerance_m_s: how much faster than the other pair a segment of the pair ahead may move
/// before it counts as "driven forward": 0 for planned motion (the default); measured drive
/// positions need a little, since drives that follow the same ramp lag by slightly different amounts.
PermissibilityCheck check_permissibility(const PbnModel& model, const Offsets& s, const Offsets& v,
                                         double tolerance_m = kPermissibilityTolerance_m, double velocity_tolerance_m_s = 0.0) noexcept;

}  // namespace pbn
