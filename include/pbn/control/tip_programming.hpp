#pragma once
// PBN tip programming (Section III.B.3, Algorithm 2): a schedule of segment moves at nu_s that
// takes the segments from their current distal tip positions to the desired offsets o^d while
// the leading tip stays fixed and the permissibility conditions (pbn/needle/permissibility.hpp)
// hold at every instant; then the advance of all segments by m at nu_all. "Every instant" is
// checked exactly: between the times where a move ends or two segments cross, nothing changes.
//
// The planner works on distal tip positions s_i (along the needle axis). The drives command
// proximal insertion lengths l_i; on a curved needle the two differ (the paper's reference [12],
// Section V.C). OffsetDiscrepancy models that difference from the curvature history.

#include <Eigen/Core>
#include <array>

#include "pbn/geometry/ptf.hpp"
#include "pbn/needle/permissibility.hpp"
#include "pbn/needle/pbn_model.hpp"

namespace pbn {

struct ProgrammingConfig {
  double nu_s_mps = 5.5e-3;    ///< nu_s, segment speed while programming [m/s] (Table IV: 5.5 mm/s)
  double nu_all_mps = 1.0e-3;  ///< nu_all, speed of the advance [m/s] (Table IV: 1 mm/s)
  /// Merge consecutive phases into simultaneous moves where the merged motion still keeps every
  /// condition (verified exactly, like every phase). false: the paper's strictly sequential
  /// lines. On the paper's scenario this shortens the insertion from 219 s to 176 s.
  bool overlap_phases = true;
  /// Extra uniform samples per phase on top of the exact event-based verification.
  int samples_per_phase = 16;
};

struct SegmentMove {
  int segment = -1;
  double from_m = 0.0;  ///< distal position at the start of the phase [m]
  double to_m = 0.0;    ///< distal position at the end of the move [m]
};

/// Moves performed simultaneously ("The commands at each step are performed simultaneously"),
/// each at nu_s; the phase lasts as long as its longest move.
struct ProgramPhase {
  Offsets start_m = Offsets::Zero();  ///< distal positions of all segments when the phase starts [m]
  std::array<SegmentMove, kSegments> moves{};
  int count = 0;
  double duration_s = 0.0;
  int line = 0;  ///< the line of Algorithm 2 (the first one, for merged phases)
};

constexpr int kMaxProgramPhases = 6;

enum class PlanStatus {
  kOk,
  kInvalidInput,    ///< non-finite positions, or o^d outside [0, o_max], or current spread > o_max
  kNotPermissible,  ///< the schedule would break a permissibility condition (see violation)
};
const char* to_string(PlanStatus s) noexcept;

struct TipProgram {
  PlanStatus status = PlanStatus::kInvalidInput;
  /// 1: L^d = L (lines 2-9); 2: L^d = D (lines 10-17); 3: otherwise (lines 18-22).
  int branch = 0;
  int leading = -1;          ///< L
  int desired_leading = -1;  ///< L^d
  std::array<ProgramPhase, kMaxProgramPhases> phases{};
  int phase_count = 0;
  Offsets start_m = Offsets::Zero();  ///< distal positions before programming [m]
  Offsets end_m = Offsets::Zero();    ///< distal positions after programming (before the advance)
  double programming_s = 0.0;         ///< sum of the phase durations [s]
  double advance_m = 0.0;             ///< m [m]
  double advance_s = 0.0;             ///< m / nu_all [s]
  PermissibilityCheck violation;      ///< the first violation found by verification
  double violation_time_s = -1.0;
  double total_s() const { return programming_s + advance_s; }
  bool ok() const { return status == PlanStatus::kOk; }
};

class TipProgrammer {
 public:
  /// Validates the speeds (> 0) and keeps the model. Throws std::invalid_argument.
  void configure(const PbnModel& model, const ProgrammingConfig& config);

  /// Algorithm 2 from distal positions s [m] to the offsets o_desired [m] (keeping the leading
  /// tip where it is), then the advance by advance_m. The schedule is verified by sampling;
  /// a violation gives kNotPermissible and the caller must not execute it. Never throws.
  [[nodiscard]] TipProgram plan(const Offsets& s, const Offsets& o_desired, double advance_m) const noexcept;

  /// Positions and velocities at time t_s since the start of the program (phases, then advance).
  void state_at(const TipProgram& program, double t_s, Offsets& position_m, Offsets& velocity_mps) const noexcept;
  /// Positions and velocities at time t_s into one phase (after a move ends its velocity is 0).
  void phase_state(const ProgramPhase& phase, double t_s, Offsets& position_m, Offsets& velocity_mps) const noexcept;

  const ProgrammingConfig& config() const { return config_; }

 private:
  void add_phase(TipProgram& p, Offsets& pos, int line, std::initializer_list<std::pair<int, double>> moves) const noexcept;
  PermissibilityCheck verify_phase(const ProgramPhase& ph, double lead_m, double& t_bad) const noexcept;
  void merge_phases(TipProgram& p) const noexcept;

  const PbnModel* model_ = nullptr;
  ProgrammingConfig config_;
};

/// The discrepancy between distal offsets and proximal insertion lengths on a curved needle
/// (reference [12], Section V.C; model in docs/tip-programming.md). A segment whose centroid sits
/// at rho u_i in the cross-section follows an arc of length (1 - rho u_i . c(s)) ds, so
///     l_i = s_i - rho u_i . I,   I = integral of the curvature pair c(s) over the inserted length.
class OffsetDiscrepancy {
 public:
  void configure(const PbnModel& model) {
    model_ = &model;
    reset();
  }
  void reset() noexcept { bend_integral_.setZero(); }
  /// The bend integral of what is inserted now [rad] (a needle pulled back: its remaining part).
  void set_bend_integral(const Eigen::Vector2d& bend) noexcept { bend_integral_ = bend; }
  /// Adds a length ds_m travelled at curvature pair c.
  void accumulate(const ptf::Curvature& c, double ds_m) noexcept { bend_integral_ += c * ds_m; }
  /// rho u_i . I for each segment [m]: l_i = s_i - correction_i.
  Offsets correction_m() const noexcept { return correction_of(bend_integral_); }
  /// The same after a further ds_m at curvature pair c (an advance under way), I unchanged.
  Offsets correction_m(const ptf::Curvature& c, double ds_m) const noexcept { return correction_of(bend_integral_ + c * ds_m); }
  Offsets insertion_from_distal(const Offsets& s_m) const noexcept { return s_m - correction_m(); }
  Offsets distal_from_insertion(const Offsets& l_m) const noexcept { return l_m + correction_m(); }
  const Eigen::Vector2d& bend_integral() const { return bend_integral_; }  ///< I [rad]
  /// rho u_i . I for a bend integral I [rad] given from outside (a revalued one) [m].
  Offsets correction_of(const Eigen::Vector2d& bend_integral) const noexcept;

 private:
  const PbnModel* model_ = nullptr;
  Eigen::Vector2d bend_integral_ = Eigen::Vector2d::Zero();
};

}  // namespace pbn
