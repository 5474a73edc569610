#include "pbn/bench/bench_controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>

#include "pbn/bench/telemetry_pack.hpp"
#include "pbn/geometry/ptf.hpp"
#include "pbn/units.hpp"

namespace pbn {

using units::m_to_mm;
using units::s_to_ms;

void BenchController::configure(const BenchConfig& cfg, can::Bus& bus, interrogator::SampleSource& receiver, TelemetryRing& ring,
                                const ReferenceWavelengths* reference) {
  cfg_ = cfg;
  const Mission& sc = cfg_.mission;
  target_mode_ = sc.target.enabled;  // Section VI.C: the goal is the target read on PBN_TARGET (bench_target.cpp)
  if (!target_mode_) path_.emplace(sc.build_path());
  const ReferencePath* path = target_mode_ ? nullptr : &*path_;
  target_.configure(cfg_.target);
  predictor_ = TargetPredictor(sc.target.prediction);
  model_.configure(sc.controller.needle);
  ReferenceWavelengths ref = reference ? *reference : ReferenceWavelengths::nominal(sc.sensor);
  if (!reference && !sc.reference_file.empty()) ref = ReferenceWavelengths::load(sc.reference_file, sc.sensor);
  have_reference_ = reference != nullptr || !sc.reference_file.empty();
  pipe_.configure(sc.sensor, ref, sc.start_pose());
  tare_.configure(sc.sensor, cfg_.watchdog.tare_samples);
  feedback_.configure(sc.run.curvature_feedback, model_, sc.run.residual_alpha, sc.run.adaptive, pipe_, sc.run.reconstructed_prediction);
  seq_.configure(sc.controller, path, sc.cycle_rules(path), feedback_);
  guard_.configure(model_, cfg_.command_guard());
  profile_.configure(seq_.controller().programmer(), sc.controller.programming.nu_all_mps, cfg_.safety.position_tolerance_m,
                     cfg_.safety.settle_timeout_s);
  safe_ = SafeStateMonitor(cfg_.safety.safe_state_timeout_s);
  zones_ = sc.no_go_zones();
  net_.configure(cfg_.master, cfg_.drives, bus);
  bus_ = &bus;
  rx_ = &receiver;
  sink_.attach(ring);
  can_period_s_ = 1.0 / cfg_.can_cycle_hz;
}

void BenchController::begin(double t) noexcept {
  t_begin_s_ = t;
  sink_.set_epoch(t);
  next_can_t_s_ = t;
  shape_every_.next_s = drives_every_.next_s = stats_every_.next_s = t;
  metrics_ = BenchMetrics{};
  metrics_.errors.reset(cfg_.mission.run.settle_m);
  net_.begin(t);
  aligner_.reset();
  state_ = BenchState::kConnect;
  state_atomic_.store(static_cast<std::uint8_t>(state_), std::memory_order_release);
  t_state_s_ = t;
  sink_.event(t, state_, Severity::kInfo, "state", "start: %s (booting the drives)", to_string(state_));
}

void BenchController::enter(BenchState s, double t) noexcept {
  const BenchState from = state_;
  state_ = s;
  state_atomic_.store(static_cast<std::uint8_t>(s), std::memory_order_release);
  t_state_s_ = t;
  if (from != s) sink_.event(t, state_, Severity::kInfo, "state", "%s -> %s", to_string(from), to_string(s));
}

void BenchController::fault_with(double t, const char* code, const rt::DeferredText& text) noexcept {
  if (state_ == BenchState::kFault) return;
  fault_text_ = text;
  fault_code_ = code;
  fault_from_ = state_ == BenchState::kHolding ? held_from_ : state_;
  resumable_ = (recovered_ ? resumable_ : true) && fault_from_ != BenchState::kRetracting && !safety_rule(code);
  net_.quick_stop_all();
  metrics_.fault_t_s = t - t_begin_s_;
  profile_.stop();
  sink_.event(t, state_, Severity::kFault, code, fault_text_);
  enter(BenchState::kFault, t);
  safe_.begin(t);
}

void BenchController::fault(double t, const char* code, const char* fmt, ...) noexcept {
  rt::DeferredText text;
  va_list ap;
  va_start(ap, fmt);
  text.vset(fmt, ap);
  va_end(ap);
  fault_with(t, code, text);
}

Offsets BenchController::actual_insertion() const noexcept {
  Offsets l;
  for (int i = 0; i < kSegments; ++i) l(i) = net_.link(i).status().position_m - home_m_[static_cast<std::size_t>(i)];
  return l;
}

void BenchController::on_sample(double t) noexcept {
  // The sample goes to the tare while homing, to the pipeline from ready on.
  if (state_ == BenchState::kHome) {
    tare_.add(sample_);
    return;
  }
  if (state_ == BenchState::kConnect || state_ == BenchState::kRetracting) return;  // the needle going out is not sensed
  // The depths at the sample's own time, not at its arrival (sample_alignment.hpp).
  const Offsets now_m = actual_insertion();
  const Offsets depths = seq_.distal_from_insertion(aligner_.at_sample(sample_.timestamp_ns, t, now_m));
  if (sample_.first_stamp_ns != 0) {  // an average of records: none may straddle a set's entry into tissue
    const std::int64_t last_ns = 2 * sample_.timestamp_ns - sample_.first_stamp_ns;  // the mean is mid-way
    const Offsets first = seq_.distal_from_insertion(aligner_.at_stamp(sample_.first_stamp_ns, t, now_m));
    const Offsets last = seq_.distal_from_insertion(aligner_.at_stamp(last_ns, t, now_m));
    if (pipe_.crosses_surface(first, last)) {
      ++metrics_.straddled_samples;
      return;
    }
  }
  const ShapeEstimate& e = pipe_.update(sample_, depths, t - t_begin_s_);
  feedback_.on_estimate(e);
  sink_.put(TelemetryRecord::kPeaks, t, state_, [&](TelemetryRecord& r) { telemetry::pack_peaks(r.peaks, sample_, depths); });
  // Metrics: the reconstructed tip's distance to the path (Table III's e_pos), or to the target.
  const double e_pos = tip_error_m(e.tip_pose.block<3, 1>(0, 3));
  metrics_.final_e_m = e_pos;
  if (target_mode_) return;  // no path to be off: the no-go zones and the depth limits still hold
  // Tracking-error supervision: a needle off its path is stopped, whatever its loop believes.
  if (e_pos > cfg_.safety.max_tracking_error_m && (state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing)) {
    fault(t, "tracking-error",
          "the reconstructed tip is %.2f mm from the path at %.1f mm depth (limit %.2f mm, safety.max_tracking_error_mm); quick stop",
          m_to_mm(e_pos), m_to_mm(e.tip_depth_m), m_to_mm(cfg_.safety.max_tracking_error_m));
    return;
  }
  if (state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing) metrics_.errors.add(e.tip_depth_m, e_pos);
}

void BenchController::push_controller(double t, DecisionKind kind) noexcept {
  TelemetryRecord* r = sink_.claim(TelemetryRecord::kController, t, state_);
  if (r == nullptr) return;
  const double from = depth_m_, to = depth_m_ + seq_.last_start().advance_m;
  telemetry::pack_controller(r->controller, kind, seq_, {&s_cmd_m_, &l_set_m_, &goal_m_, &aim_m_, metrics_.final_e_m, from, to});
  sink_.commit();
}

void BenchController::push_shape(double t) noexcept {
  const ShapeEstimate& e = pipe_.estimate();
  const int n = pipe_.memory().sample_shape(pipe_.entry_pose(), e.tip_depth_m, 5e-3, shape_pts_.data(), kTelemetryShapePoints);
  // The reconstructed needle against the no-go zones.
  if (!zones_.empty() && e.valid && n >= 2) {
    const NoGoHit h = zones_.check_chain(shape_pts_.data(), n);
    if (h.hit)
      fault(t, "no-go-contact", "the reconstructed needle is within %.2f mm of no-go zone %d (\"%s\") at %.1f mm along the needle",
            m_to_mm(zones_.capsule_radius_m()), h.zone, zones_.zones()[static_cast<std::size_t>(h.zone)].name.c_str(), 5.0 * h.segment);
  }
  sink_.put(TelemetryRecord::kShape, t, state_,
            [&](TelemetryRecord& r) { telemetry::pack_shape(r.shape, e, shape_pts_.data(), n, metrics_.final_e_m); });
}

void BenchController::home(double t) noexcept {
  const TareState ts = tare_.state();
  if (ts == TareState::kFailed) {
    fault(t, "tare-failed", "the tare found no usable interrogator sample");
    return;
  }
  if (ts != TareState::kDone && ts != TareState::kIdle) return;
  if (ts == TareState::kDone) pipe_.set_reference(tare_.result());
  pipe_.reset();
  feedback_.reset();
  sink_.put(TelemetryRecord::kReference, t, state_,
            [&](TelemetryRecord& r) { telemetry::pack_reference(r.reference, cfg_.mission.sensor, pipe_.assigner().reference()); });
  seq_.reset(pipe_.estimate().tip_curvature);  // a new insertion (after a retract too): no bend, no counts
  predictor_.reset();
  s_cmd_m_ = actual_distal();
  guard_.reset(s_cmd_m_, t);
  if (ts == TareState::kDone)
    sink_.event(t, state_, Severity::kInfo, "tared", "references from %d samples of the straight needle", tare_.samples_taken());
  else
    sink_.event(t, state_, Severity::kInfo, "tared", "references loaded");
  enter(BenchState::kReady, t);
}

void BenchController::start_cycle(double t) noexcept {
  const Eigen::Matrix4d pose = pipe_.estimate().tip_pose;
  const double lead = s_cmd_m_.maxCoeff();
  choose_goal(pose, lead);  // the path's end, or the target and its prediction
  const Eigen::Vector3d& goal = goal_m_;
  const CycleStart& cs = seq_.start(pose, goal, lead, target_mode_ ? &aim_m_ : nullptr);  // the stop rule, then Algorithm 1
  if (cs.done()) {
    metrics_.stopped_by_rule = cs.stop == CycleStop::kGoalReached;
    metrics_.goal_distance_m = (pose.block<3, 1>(0, 3) - goal).norm();
    metrics_.depth_m = lead;
    metrics_.duration_s = t - t_begin_s_;
    net_.quick_stop_all();
    sink_.event(t, state_, Severity::kInfo, "done", "insertion complete at %.2f mm (%s); quick stop, holding", m_to_mm(lead),
                to_string(cs.stop));
    enter(BenchState::kDone, t);
    safe_.begin(t);
    return;
  }
  // The next advance, predicted with c^d from the estimated pose, against the no-go zones.
  const double len = cs.advance_m;
  if (const NoGoHit h = zones_.check_arc(pose, seq_.cd_reachable(), len, cfg_.safety.advance_check_step_m); h.hit) {
    fault(t, "no-go-predicted",
          "the next advance (%.2f mm with c^d = (%.2f, %.2f) 1/m) would bring the needle within %.2f mm of no-go zone %d (\"%s\"); "
          "stopped before it",
          m_to_mm(len), seq_.cd().x(), seq_.cd().y(), m_to_mm(zones_.capsule_radius_m()), h.zone,
          zones_.zones()[static_cast<std::size_t>(h.zone)].name.c_str());
    return;
  }
  push_controller(t, DecisionKind::kGuide);
  enter(BenchState::kProgramming, t);
  start_tick(t);
}

void BenchController::start_tick(double t) noexcept {
  const TickAction action = seq_.tick(relative_offsets(actual_distal()), &s_cmd_m_);  // the feedback, eq. (7)-(13), Algorithm 2
  if (action == TickAction::kAdvance) {
    start_advance(t);
    return;
  }
  const TipProgram& prog = seq_.last_program();
  if (action == TickAction::kRefused) {
    fault(t, "tip-program-refused", "Algorithm 2 refused the plan (%s, %s): no motion sent", to_string(prog.status),
          to_string(prog.violation.verdict));
    return;
  }
  profile_.program(prog, t);
  push_controller(t, DecisionKind::kCommand);
}

void BenchController::end_tick(double t) noexcept {
  const TipProgram& prog = seq_.last_program();
  Offsets v;
  seq_.controller().programmer().state_at(prog, std::min(cfg_.mission.controller.adrc.h_s, prog.programming_s), s_cmd_m_, v);
  seq_.observe(relative_offsets(actual_distal()));  // the ESO with the achieved u (anti-windup on the physical input)
  push_controller(t, DecisionKind::kObserve);
  start_tick(t);
}

void BenchController::start_advance(double t) noexcept {
  depth_m_ = s_cmd_m_.maxCoeff();
  seq_.begin_advance(depth_m_, s_cmd_m_);  // the lead-out and the estimator learn what is steered with
  profile_.advance(s_cmd_m_, seq_.last_start().advance_m, t);
  push_controller(t, DecisionKind::kAdvance);
  enter(BenchState::kAdvancing, t);
}

void BenchController::run_phase(double t) noexcept {
  if (state_ == BenchState::kProgramming) {
    if (profile_.tick_elapsed(t, cfg_.mission.controller.adrc.h_s)) end_tick(t);
    return;
  }
  switch (profile_.advance_progress(t, actual_distal())) {  // advancing: done when the drives reach its end
    case AdvanceProgress::kReached:
      s_cmd_m_ = profile_.advance_end();
      seq_.end_advance();
      metrics_.advance_s += profile_.elapsed_s(t);
      start_cycle(t);
      break;
    case AdvanceProgress::kTimedOut:
      fault(t, "settle-timeout", "the drives did not reach the advance's end within %.2f mm in %.1f s",
            m_to_mm(cfg_.safety.position_tolerance_m), cfg_.safety.settle_timeout_s);
      break;
    default: break;
  }
}

void BenchController::hold(double t, bool paused) noexcept {
  paused_ = paused;
  held_from_ = state_;
  hold_t0_s_ = t;
  ++metrics_.holds;
  if (paused)
    sink_.event(t, state_, Severity::kWarning, "paused", "operator pause; holding");
  else if (!sample_fresh(t))
    sink_.event(t, state_, Severity::kWarning, "interrogator-stale", "no valid interrogator sample for %.0f ms; holding",
                s_to_ms(t - last_sample_t_s_));
  else
    sink_.event(t, state_, Severity::kWarning, "target-stale", "no valid target reading for %.0f ms (target.freshness_ms); holding",
                s_to_ms(target_.silent_s(t, t_state_s_)));
  enter(BenchState::kHolding, t);
}

void BenchController::send_cycle(double t) noexcept {
  if (state_ == BenchState::kRetracting) send_retract(t);
  if (profile_.moving() && (state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing)) {
    Offsets p, v;
    profile_.at(t, s_cmd_m_, p, v);
    const Offsets l = seq_.insertion_from_distal(p);
    if (!guard_.check(t, p, v, l, home_m_)) {
      fault_with(t, "command-guard", guard_.why());  // nothing was sent
    } else {
      for (int i = 0; i < kSegments; ++i) net_.link(i).set_target(l(i) + home_m_[static_cast<std::size_t>(i)]);
      guard_.sent(p, t);
      l_set_m_ = l;
    }
  }
  net_.cycle(t);
  aligner_.on_sync(t);
}

void BenchController::publish(double t) noexcept {
  if (t >= next_can_t_s_) {
    send_cycle(t);
    next_can_t_s_ += can_period_s_;
    if (next_can_t_s_ < t) next_can_t_s_ = t + can_period_s_;
  }
  if (state_ != BenchState::kConnect && state_ != BenchState::kHome && shape_every_.due(t, cfg_.lcm.shape_hz)) push_shape(t);
  if (drives_every_.due(t, cfg_.lcm.drives_hz))
    sink_.put(TelemetryRecord::kDrives, t, state_, [&](TelemetryRecord& r) { telemetry::pack_drives(r.drives, net_, *bus_, home_m_, t); });
  if (stats_every_.due(t, cfg_.lcm.stats_hz) && loop_stats_ != nullptr)
    sink_.put(TelemetryRecord::kStats, t, state_, [&](TelemetryRecord& r) {
      telemetry::pack_stats(r.stats, *loop_stats_, loop_setup_, cfg_.executive.rate_hz * cfg_.time_scale, rx_->counters(), sink_.dropped());
    });
}

bool BenchController::cycle(double t) noexcept {
  unsigned packed = 0;
  (void)box_.take(&packed);  // no command of the insertion takes an argument
  const auto [cmd, refused] = take_command(packed, cfg_.lcm.accept_commands);
  if (refused != BenchCommand::kNone)
    sink_.event(t, state_, Severity::kWarning, "command-refused", "'%s' from LCM: not in lcm.accept_commands", to_string(refused));
  if (cmd == BenchCommand::kJog || (cmd == BenchCommand::kStop && !awaiting_operator_))
    sink_.event(t, state_, Severity::kWarning, "command-ignored", "'%s' is for pbn-controller --drives-only", to_string(cmd));
  // Inputs: the CAN bus (the positions), then the interrogator (paired with them).
  net_.poll(t);
  aligner_.on_feedback(net_, actual_insertion());
  if (rx_->poll(sample_)) {
    last_sample_t_s_ = t;
    have_sample_ = true;
    on_sample(t);
  }
  (void)target_.poll(t);  // target mode: the newest reading from PBN_TARGET
  // Supervision: drive faults, interrogator silence, the operator's abort.
  if (!terminal(state_)) {
    if (net_.any_fault()) {
      const canopen::DriveStatus& s = net_.link(net_.first_fault()).status();
      bring_up_failed_ = s.phase == canopen::LinkPhase::kFailed;  // boot, configure, start or enable: exit 2
      fault_with(t, canopen::to_string(s.fault), s.message);
    } else if (state_ != BenchState::kConnect) {
      const double silent = have_sample_ ? t - last_sample_t_s_ : t - t_state_s_;
      if (silent > cfg_.watchdog.silence_fault_s)
        fault(t, "interrogator-silent", "no valid interrogator sample for %.2f s (limit %.2f s; %llu invalid, %llu from other sources)",
              silent, cfg_.watchdog.silence_fault_s, static_cast<unsigned long long>(rx_->counters().invalid),
              static_cast<unsigned long long>(rx_->counters().wrong_source));
    }
    if (cmd == BenchCommand::kAbort && state_ != BenchState::kFault) {
      net_.quick_stop_all();
      profile_.stop();
      sink_.event(t, state_, Severity::kWarning, "abort", "operator abort: quick stop of every drive");
      enter(BenchState::kAborted, t);
      safe_.begin(t);
    }
  }

  supervise_target(t);
  const bool fresh = sample_fresh(t) && (!target_mode_ || target_.fresh(t));
  switch (state_) {
    case BenchState::kConnect:
      if (net_.all_operational()) {
        for (int i = 0; i < kSegments; ++i) home_m_[static_cast<std::size_t>(i)] = net_.link(i).status().position_m;
        aligner_.rezero();
        sink_.event(t, state_, Severity::kInfo, "homed", "drives operational (homed unless drives.homing = \"none\"); lengths zeroed here");
        tare_.begin(!have_reference_);
        enter(BenchState::kHome, t);
      }
      break;
    case BenchState::kHome: home(t); break;
    case BenchState::kReady:
      if (cmd == BenchCommand::kRetare) {  // the operator says the needle is straight: its references again
        sink_.event(t, state_, Severity::kInfo, "retare", "taring the straight needle again (%d samples)", cfg_.watchdog.tare_samples);
        tare_.begin(true);
        enter(BenchState::kHome, t);
      } else if ((cmd == BenchCommand::kStart || auto_start_) && fresh) {
        if (metrics_.runs++ > 0) metrics_.errors.reset(cfg_.mission.run.settle_m), metrics_.stopped_by_rule = false;  // the new run's own
        push_controller(t, DecisionKind::kStart);
        start_cycle(t);
      }
      break;
    case BenchState::kProgramming:
    case BenchState::kAdvancing:
      if (cmd == BenchCommand::kPause || !fresh)
        hold(t, cmd == BenchCommand::kPause);
      else
        run_phase(t);
      break;
    case BenchState::kRetracting: run_retract(t); break;
    case BenchState::kHolding:
      if (cmd == BenchCommand::kRetract) {
        begin_retract(t);
        break;
      }
      if (cmd == BenchCommand::kResume && recovered_ && !resumable_) {
        sink_.event(t, state_, Severity::kWarning, "resume-refused",
                    "the fault ('%s') was a safety rule's or came in a retract: 'retract' or 'abort'", fault_code_);
        break;
      }
      if (cmd == BenchCommand::kPause) paused_ = true;
      if (cmd == BenchCommand::kResume) paused_ = false;
      if (!paused_ && fresh && recovered_) {
        resume_after_fault(t);
      } else if (!paused_ && fresh) {
        const double held = t - hold_t0_s_;
        metrics_.held_s += held;
        profile_.shift(held);  // the plan continues where it stopped
        sink_.event(t, state_, Severity::kInfo, "resumed", "held for %.3f s", held);
        enter(held_from_, t);
      }
      break;
    case BenchState::kDone:
    case BenchState::kAborted:
    case BenchState::kFault:
      if (recover(t, cmd)) break;  // the operator is awaited (bench_recovery.cpp)
      finish(t);
      if (exit_code_.load(std::memory_order_relaxed) != exit_code::kError) return false;
      break;
  }
  publish(t);
  return true;
}

}  // namespace pbn
