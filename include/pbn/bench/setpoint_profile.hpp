#pragma once
// The setpoints the four drives follow, as functions of time: a tick's Algorithm 2 plan while
// the tip is programmed, the advance by m at nu_all, or rest. It owns the phase's start time
// (shifted by a hold, so that motion continues exactly where it stopped) and the advance's
// arrival test (within a position tolerance, or a settle timeout). Real-time safe.

#include <algorithm>

#include "pbn/control/tip_programming.hpp"

namespace pbn {

enum class AdvanceProgress : std::uint8_t {
  kMoving,    ///< the ramp has not reached the advance's end
  kSettling,  ///< it has; the drives are not there yet
  kReached,   ///< every segment within the tolerance of the end: the profile rests there
  kTimedOut,  ///< not reached within the settle timeout
};

/// The retract, in insertion lengths (the drives' frame): every segment back together at speed v
/// until the lead segment is at 0, so the offsets do not change while any part of the needle is
/// in tissue (P1-P3 hold as in an advance); then the segments behind it forward to 0, out of
/// tissue. Real-time safe.
class RetractProfile {
 public:
  void start(const Offsets& from_m, double speed_mps, double t_s) noexcept { from_m_ = from_m, v_ = speed_mps, t0_s_ = t_s; }
  /// The lengths l [m] and velocities v [m/s] at t; in_tissue: still in the first phase.
  void at(double t_s, Offsets& l, Offsets& v, bool& in_tissue) const noexcept {
    const double lead = std::max(from_m_.maxCoeff(), 0.0), s = v_ * std::max(t_s - t0_s_, 0.0);
    in_tissue = s < lead;
    if (in_tissue) {
      l = from_m_ - Offsets::Constant(s);
      v = Offsets::Constant(-v_);
      return;
    }
    for (int i = 0; i < kSegments; ++i) {
      const double behind = from_m_(i) - lead + (s - lead);  // forward from where phase 1 left it (<= 0)
      l(i) = std::min(behind, 0.0);
      v(i) = behind < 0.0 ? v_ : 0.0;
    }
  }
  /// Both phases are over at t.
  bool over(double t_s) const noexcept {
    const double lead = std::max(from_m_.maxCoeff(), 0.0);
    return v_ * (t_s - t0_s_) >= lead + std::max(0.0, lead - from_m_.minCoeff());
  }

 private:
  Offsets from_m_ = Offsets::Zero();
  double v_ = 0.0, t0_s_ = 0.0;
};

class SetpointProfile {
 public:
  /// programmer must outlive the profile.
  void configure(const TipProgrammer& programmer, double nu_all_mps, double position_tolerance_m, double settle_timeout_s) noexcept {
    programmer_ = &programmer;
    nu_all_mps_ = nu_all_mps;
    tolerance_m_ = position_tolerance_m;
    settle_timeout_s_ = settle_timeout_s;
    stop();
  }
  /// A tick's plan runs from time t (plan must stay valid while it runs).
  void program(const TipProgram& plan, double t_s) noexcept { phase_ = Phase::kProgram, plan_ = &plan, t0_s_ = t_s, moving_ = true; }
  /// The tick of period h that started the plan is over.
  [[nodiscard]] bool tick_elapsed(double t_s, double h_s) const noexcept { return phase_ == Phase::kProgram && t_s - t0_s_ >= h_s - 1e-9; }
  /// The advance of every segment by length_m from distal positions from_m, from time t.
  void advance(const Offsets& from_m, double length_m, double t_s) noexcept {
    phase_ = Phase::kAdvance, from_m_ = from_m, length_m_ = length_m, t0_s_ = t_s, settling_ = false, moving_ = true;
  }
  /// The advance a fault interrupted goes on to the same end, its ramp restarted at time t from
  /// the least progress among the segments at actual_m (a segment that went on a little while
  /// another stopped is brought back to it, not the other ahead in one step).
  void resume_advance(const Offsets& actual_m, double t_s) noexcept {
    const double ds = std::clamp((actual_m - from_m_).minCoeff(), 0.0, length_m_);
    phase_ = Phase::kAdvance, t0_s_ = t_s - ds / nu_all_mps_, settling_ = false, moving_ = true;
  }
  [[nodiscard]] AdvanceProgress advance_progress(double t_s, const Offsets& actual_distal_m) noexcept {
    if (phase_ != Phase::kAdvance || nu_all_mps_ * (t_s - t0_s_) < length_m_) return AdvanceProgress::kMoving;
    if (!settling_) settling_ = true, settle_t0_s_ = t_s;
    if ((actual_distal_m - advance_end()).cwiseAbs().maxCoeff() <= tolerance_m_) {
      stop();
      return AdvanceProgress::kReached;
    }
    return t_s - settle_t0_s_ > settle_timeout_s_ ? AdvanceProgress::kTimedOut : AdvanceProgress::kSettling;
  }
  Offsets advance_end() const noexcept { return from_m_ + Offsets::Constant(length_m_); }
  /// Time since the phase began [s].
  double elapsed_s(double t_s) const noexcept { return t_s - t0_s_; }
  /// A hold of held_s ended: the phase continues where it stopped.
  void shift(double held_s) noexcept {
    t0_s_ += held_s;
    settle_t0_s_ += held_s;
  }
  /// Nothing moves any more (the end, a fault, an abort).
  void stop() noexcept { phase_ = Phase::kRest, moving_ = false; }
  bool moving() const noexcept { return moving_; }

  /// The setpoint at t: positions p [m] and velocities v [m/s]; at rest, rest_m.
  void at(double t_s, const Offsets& rest_m, Offsets& p, Offsets& v) const noexcept {
    if (phase_ == Phase::kProgram) {
      programmer_->state_at(*plan_, std::min(t_s - t0_s_, plan_->programming_s), p, v);
    } else if (phase_ == Phase::kAdvance) {
      const double ds = std::min(length_m_, nu_all_mps_ * (t_s - t0_s_));
      p = from_m_ + Offsets::Constant(ds);
      v = Offsets::Constant(ds < length_m_ ? nu_all_mps_ : 0.0);
    } else {
      p = rest_m;
      v.setZero();
    }
  }

 private:
  enum class Phase : std::uint8_t { kRest, kProgram, kAdvance };
  const TipProgrammer* programmer_ = nullptr;
  const TipProgram* plan_ = nullptr;
  Phase phase_ = Phase::kRest;
  Offsets from_m_ = Offsets::Zero();
  double nu_all_mps_ = 0.0, tolerance_m_ = 0.0, settle_timeout_s_ = 0.0;
  double length_m_ = 0.0, t0_s_ = 0.0, settle_t0_s_ = 0.0;
  bool settling_ = false, moving_ = false;
};

}  // namespace pbn
