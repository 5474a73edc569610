// The end of a run, the recovery after a fault and the retract (docs/bench.md, "Recovery after a
// fault", "Retract"): the safe state's verdict and the release of the drives; with [operator]'s
// waits, the console's reset (the drives brought back where they stopped), the resume from where
// the needle is, and the retract to home for a new run. Part of BenchController: real-time safe
// like the rest of its cycle.

#include <cstring>

#include "pbn/bench/bench_controller.hpp"
#include "pbn/units.hpp"

namespace pbn {

using units::m_to_mm;
using units::s_to_ms;

bool safety_rule(const char* fault_code) noexcept {
  // Not the hardware's: the needle off its path or near a no-go zone, a setpoint or a plan refused.
  static constexpr const char* kSafetyRules[] = {"tracking-error", "no-go-contact", "no-go-predicted", "command-guard",
                                                 "tip-program-refused"};
  for (const char* rule : kSafetyRules)
    if (std::strcmp(fault_code, rule) == 0) return true;
  return false;
}

bool BenchController::recoverable_fault() const noexcept {
  if (!cfg_.session.wait_after_fault || gave_up_ || bring_up_failed_) return false;
  if (fault_from_ != BenchState::kReady && fault_from_ != BenchState::kProgramming && fault_from_ != BenchState::kAdvancing &&
      fault_from_ != BenchState::kRetracting)
    return false;
  return net_.first_unrecoverable() < 0;  // a safety rule's fault too: reset and retract, not resume
}

void BenchController::finish(double t) noexcept {
  // The safe state: every drive reports a non-enabled state in feedback that arrived after the stop.
  if (verdict_code_ == exit_code::kError) {
    const SafeStateVerdict v = safe_.check(t, net_);
    if (v == SafeStateVerdict::kPending) return;
    if (v == SafeStateVerdict::kConfirmed) {
      const char* end = state_ == BenchState::kDone ? "end" : state_ == BenchState::kAborted ? "abort" : "fault";
      metrics_.safe_t_s = t - t_begin_s_;
      sink_.event(t, state_, state_ == BenchState::kFault ? Severity::kFault : Severity::kInfo, "safe-state",
                  "every drive stopped and holding %.0f ms after the %s", s_to_ms(safe_.since_stop_s(t)), end);
      // The drives stay stopped under the master (its heartbeat on) while the operator decides.
      if (state_ == BenchState::kFault && recoverable_fault()) {
        awaiting_operator_ = true;
        sink_.event(t, state_, Severity::kWarning, "awaiting-operator",
                    "'reset' clears the fault and enables the drives where they stopped, then holds ('resume'%s, 'retract'); "
                    "'retract' at once; 'abort' ends the run",
                    resumable_ ? "" : " refused after this fault");
        return;
      }
      if (state_ == BenchState::kDone && cfg_.session.wait_after_done && !gave_up_) {
        awaiting_operator_ = true;
        sink_.event(t, state_, Severity::kInfo, "awaiting-operator",
                    "the needle is in: 'retract' brings it out to home for a new run; 'stop' ends the session");
        return;
      }
      metrics_.duration_s = metrics_.duration_s > 0 ? metrics_.duration_s : t - t_begin_s_;
      verdict_code_ = exit_code::safe_end(state_, bring_up_failed_);
      net_.release_all(t);  // then disabled and pre-operational: the master's heartbeat may end
    } else {
      metrics_.duration_s = metrics_.duration_s > 0 ? metrics_.duration_s : t - t_begin_s_;
      sink_.event(t, state_, Severity::kFault, "safe-state-unconfirmed",
                  "not every drive confirmed a stop within %.2f s; the drives stop on their own when the master heartbeat ends (%.0f ms)",
                  safe_.timeout_s(), s_to_ms(cfg_.master.consumer_timeout_s));
      verdict_code_ = exit_code::kFaultUnconfirmed;
    }
  }
  if (net_.releasing()) return;
  if (verdict_code_ != exit_code::kFaultUnconfirmed)
    sink_.event(t, state_, net_.released_count() == kSegments ? Severity::kInfo : Severity::kWarning, "released",
                "%d of %d drives disabled, heartbeat consumer off, NMT pre-operational (a faulted drive keeps its fault)",
                net_.released_count(), kSegments);
  exit_code_.store(verdict_code_, std::memory_order_release);
  if (sink_.claim(TelemetryRecord::kEnd, t, state_) != nullptr) sink_.commit();
}

bool BenchController::recover(double t, BenchCommand cmd) noexcept {
  if (!awaiting_operator_) return false;
  const bool fault = state_ == BenchState::kFault;
  if (cmd == BenchCommand::kAbort || cmd == BenchCommand::kStop) {  // the end after all: stopped again, confirmed, released
    awaiting_operator_ = resetting_ = false;
    gave_up_ = true;
    net_.quick_stop_all();
    safe_.begin(t);
    sink_.event(t, state_, Severity::kWarning, to_string(cmd), "while the operator was awaited: quick stop of every drive, then the end");
    return false;
  }
  if (resetting_) {
    if (net_.any_fault()) {  // the reset did not clear it, or a drive did not enable: stopped again
      const canopen::DriveStatus& s = net_.link(net_.first_fault()).status();
      resetting_ = awaiting_operator_ = false;
      fault_text_ = s.message;
      fault_code_ = canopen::to_string(s.fault);
      net_.quick_stop_all();
      safe_.begin(t);
      sink_.event(t, state_, Severity::kFault, "reset-failed", s.message);
      if (!fault) enter(BenchState::kFault, t);  // after done: a fault now
      return false;
    }
    if (!net_.all_operational()) return true;
    resetting_ = awaiting_operator_ = false;
    if (fault) ++metrics_.recoveries;
    fault_text_.clear();
    sink_.event(t, state_, Severity::kInfo, "reset-done", "every drive enabled again where it stopped, %.0f ms after the reset",
                s_to_ms(t - reset_t_s_));
    if (after_reset_ == BenchState::kRetracting) {
      begin_retract(t);
      return true;
    }
    s_cmd_m_ = actual_distal();
    guard_.reset(s_cmd_m_, t);
    if (fault_from_ == BenchState::kReady) {
      enter(BenchState::kReady, t);
      return true;
    }
    held_from_ = fault_from_;
    paused_ = recovered_ = true;
    hold_t0_s_ = t;
    sink_.event(t, state_, Severity::kInfo, "holding", "%s",
                resumable_ ? "'resume' continues from where the needle is, 'retract' brings it out"
                           : "'retract' brings the needle out ('resume' is refused after this fault)");
    enter(BenchState::kHolding, t);
    return true;
  }
  if ((cmd == BenchCommand::kReset && fault) || cmd == BenchCommand::kRetract) {
    if (const int i = net_.first_unrecoverable(); i >= 0) {
      sink_.event(t, state_, Severity::kWarning, "reset-refused", "node %d is %s (%s): pbn cannot bring it back; 'abort' ends the run",
                  net_.link(i).node(), canopen::to_string(net_.link(i).status().phase), canopen::to_string(net_.link(i).status().fault));
      return true;
    }
    resetting_ = true;
    reset_t_s_ = t;
    after_reset_ = cmd == BenchCommand::kRetract ? BenchState::kRetracting : BenchState::kHolding;
    const int n = net_.recover_all(t);
    sink_.event(t, state_, Severity::kInfo, cmd == BenchCommand::kRetract ? "retract" : "reset",
                "after '%s': a fault reset of each faulted drive and the enable sequence, on %d drives at their positions%s",
                fault ? fault_code_ : "done", n, cmd == BenchCommand::kRetract ? "; then the retract" : "");
  } else if (cmd != BenchCommand::kNone) {
    sink_.event(t, state_, Severity::kWarning, "command-ignored", "'%s' while the operator is awaited: %s", to_string(cmd),
                fault ? "'reset', 'retract' or 'abort'" : "'retract' or 'stop'");
  }
  return true;
}

void BenchController::resume_after_fault(double t) noexcept {
  recovered_ = false;
  metrics_.held_s += t - hold_t0_s_;
  const Offsets s = actual_distal();
  guard_.reset(s, t);
  sink_.event(t, state_, Severity::kInfo, "resumed", "after the fault, %s from where the needle is", to_string(held_from_));
  if (held_from_ == BenchState::kAdvancing) {
    profile_.resume_advance(s, t);  // the advance's end is kept; its ramp restarts at the segments' progress
    enter(BenchState::kAdvancing, t);
    return;
  }
  // The tick the fault interrupted: the observer with the input the segments achieved, then a
  // new tick planned from where they are.
  s_cmd_m_ = s;
  seq_.observe(relative_offsets(s));
  push_controller(t, DecisionKind::kObserve);
  enter(BenchState::kProgramming, t);
  start_tick(t);
}

void BenchController::begin_retract(double t) noexcept {
  const Offsets l = actual_insertion();
  const double speed = cfg_.mission.controller.programming.nu_all_mps;
  retract_.start(l, speed, t);
  profile_.stop();
  paused_ = recovered_ = false;
  guard_.reset(seq_.distal_from_insertion(l), t);
  sink_.event(t, state_, Severity::kInfo, "retract",
              "every segment back together at %.2f mm/s from %.2f mm (the offsets kept while the needle is in tissue), then to home",
              m_to_mm(speed), m_to_mm(l.maxCoeff()));
  enter(BenchState::kRetracting, t);
}

void BenchController::send_retract(double t) noexcept {
  Offsets l, v;
  bool in_tissue = true;
  retract_.at(t, l, v, in_tissue);
  const Offsets p = seq_.distal_from_insertion(l);  // the offsets unchanged: the same bend correction for all
  if (!guard_.check(t, p, v, l, home_m_, in_tissue)) {
    fault_with(t, "command-guard", guard_.why());
    return;
  }
  for (int i = 0; i < kSegments; ++i) net_.link(i).set_target(l(i) + home_m_[static_cast<std::size_t>(i)]);
  guard_.sent(p, t);
  l_set_m_ = l;
}

void BenchController::run_retract(double t) noexcept {
  if (!retract_.over(t)) return;
  const double off = actual_insertion().cwiseAbs().maxCoeff();
  if (off <= cfg_.safety.position_tolerance_m) {
    ++metrics_.retracts;
    sink_.event(t, state_, Severity::kInfo, "retracted", "every segment at home (within %.3f mm); a new run: the tare, then ready",
                m_to_mm(off));
    tare_.begin(!have_reference_);  // the needle out and straight: the references again
    enter(BenchState::kHome, t);
  } else if (retract_.over(t - cfg_.safety.settle_timeout_s)) {  // the ramp over for the settle timeout, the drives not home
    fault(t, "settle-timeout", "the retract did not bring every segment home within %.2f mm in %.1f s (%.3f mm off)",
          m_to_mm(cfg_.safety.position_tolerance_m), cfg_.safety.settle_timeout_s, m_to_mm(off));
  }
}

}  // namespace pbn
