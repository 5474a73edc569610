// The end of a run and the recovery after a fault (docs/bench.md, "Recovery after a fault"):
// the safe state's verdict, the release of the drives, and with safety.recovery = "operator" the
// wait for the console's reset, the drives brought back where they stopped, and the resume from
// where the needle is. Part of BenchController: real-time safe like the rest of its cycle.

#include <cstring>

#include "pbn/bench/bench_controller.hpp"
#include "pbn/units.hpp"

namespace pbn {

using units::s_to_ms;

bool BenchController::recoverable_fault() const noexcept {
  if (!cfg_.safety.operator_recovery || gave_up_ || bring_up_failed_) return false;
  if (fault_from_ != BenchState::kReady && fault_from_ != BenchState::kProgramming && fault_from_ != BenchState::kAdvancing) return false;
  // A safety rule's fault is not the hardware's: the needle off its path or near a no-go zone, a
  // setpoint or a plan refused. A reset does not clear it.
  static constexpr const char* kSafetyRules[] = {"tracking-error", "no-go-contact", "no-go-predicted", "command-guard",
                                                 "tip-program-refused"};
  for (const char* rule : kSafetyRules)
    if (std::strcmp(fault_code_, rule) == 0) return false;
  return net_.first_unrecoverable() < 0;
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
      if (state_ == BenchState::kFault && recoverable_fault()) {  // the drives stay stopped, the heartbeat on
        awaiting_operator_ = true;
        sink_.event(t, state_, Severity::kWarning, "awaiting-operator",
                    "'reset' clears the fault and enables the drives where they stopped, then holds; 'abort' ends the run");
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
  if (cmd == BenchCommand::kAbort) {  // the fault ends the run after all: stopped again, confirmed, released
    awaiting_operator_ = resetting_ = false;
    gave_up_ = true;
    net_.quick_stop_all();
    safe_.begin(t);
    sink_.event(t, state_, Severity::kWarning, "abort", "operator abort of the fault's recovery: quick stop of every drive, then the end");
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
      return false;
    }
    if (!net_.all_operational()) return true;
    resetting_ = awaiting_operator_ = false;
    ++metrics_.recoveries;
    fault_text_.clear();
    s_cmd_m_ = actual_distal();
    guard_.reset(s_cmd_m_, t);
    sink_.event(t, state_, Severity::kInfo, "reset-done", "every drive enabled again where it stopped, %.0f ms after the reset%s",
                s_to_ms(t - reset_t_s_), fault_from_ == BenchState::kReady ? "" : "; holding: 'resume' continues from where the needle is");
    if (fault_from_ == BenchState::kReady) {
      enter(BenchState::kReady, t);
      return true;
    }
    held_from_ = fault_from_;
    paused_ = recovered_ = true;
    hold_t0_s_ = t;
    enter(BenchState::kHolding, t);
    return true;
  }
  if (cmd == BenchCommand::kReset) {
    if (const int i = net_.first_unrecoverable(); i >= 0) {
      sink_.event(t, state_, Severity::kWarning, "reset-refused", "node %d is %s (%s): a reset cannot clear that; 'abort' ends the run",
                  net_.link(i).node(), canopen::to_string(net_.link(i).status().phase), canopen::to_string(net_.link(i).status().fault));
      return true;
    }
    resetting_ = true;
    reset_t_s_ = t;
    const int n = net_.recover_all(t);
    sink_.event(t, state_, Severity::kInfo, "reset", "'%s': the fault reset and the enable sequence on %d drives, at their positions",
                fault_code_, n);
  } else if (cmd != BenchCommand::kNone) {
    sink_.event(t, state_, Severity::kWarning, "command-ignored", "'%s' while the fault waits: 'reset' or 'abort'", to_string(cmd));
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

}  // namespace pbn
