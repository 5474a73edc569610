#include "pbn/bench/bench_controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "pbn/geometry/ptf.hpp"
#include "pbn/needle/permissibility.hpp"
#include "pbn/units.hpp"

namespace pbn {

const char* to_string(BenchState s) noexcept {
  switch (s) {
    case BenchState::kConnect: return "connect";
    case BenchState::kHome: return "home";
    case BenchState::kReady: return "ready";
    case BenchState::kProgramming: return "programming";
    case BenchState::kAdvancing: return "advancing";
    case BenchState::kHolding: return "holding";
    case BenchState::kDone: return "done";
    case BenchState::kFault: return "fault";
    case BenchState::kAborted: return "aborted";
  }
  return "?";
}

BenchCommand parse_command(const char* t) noexcept {
  if (std::strcmp(t, "start") == 0) return BenchCommand::kStart;
  if (std::strcmp(t, "pause") == 0) return BenchCommand::kPause;
  if (std::strcmp(t, "resume") == 0) return BenchCommand::kResume;
  if (std::strcmp(t, "abort") == 0) return BenchCommand::kAbort;
  return BenchCommand::kNone;
}

namespace {
constexpr std::int8_t kKindStart = 0, kKindGuide = 1, kKindCommand = 2, kKindObserve = 3, kKindAdvance = 4;
void copy2(double* d, const ptf::Curvature& c) { d[0] = c.x(), d[1] = c.y(); }
void copy4(double* d, const Offsets& o) {
  for (int i = 0; i < 4; ++i) d[i] = o(i);
}
}  // namespace

void BenchController::configure(const BenchConfig& cfg, can::Bus& bus, interrogator::Receiver& receiver, TelemetryRing& ring,
                                const ReferenceWavelengths* reference) {
  cfg_ = cfg;
  const Mission& sc = cfg_.mission;
  path_.emplace(sc.build_path());
  const CycleRules rules = sc.cycle_rules(&*path_);
  model_.configure(sc.controller.needle);
  ReferenceWavelengths ref = reference ? *reference : ReferenceWavelengths::nominal(sc.sensor);
  if (!reference && !sc.reference_file.empty()) ref = ReferenceWavelengths::load(sc.reference_file, sc.sensor);
  have_reference_ = reference != nullptr || !sc.reference_file.empty();
  pipe_.configure(sc.sensor, ref, sc.start_pose());
  tare_.configure(sc.sensor);
  feedback_.configure(sc.run.curvature_feedback, model_, sc.run.residual_alpha, pipe_);
  seq_.configure(sc.controller, &*path_, rules, feedback_);
  zones_ = sc.no_go_zones();
  net_.configure(cfg_.master, cfg_.drives, bus);
  bus_ = &bus;
  rx_ = &receiver;
  ring_ = &ring;
  can_period_ = 1.0 / cfg_.can_cycle_hz;
}

void BenchController::begin(double t) noexcept {
  t_begin_ = t;
  next_can_t_ = t;
  next_shape_t_ = next_drives_t_ = next_stats_t_ = t;
  metrics_ = BenchMetrics{};
  net_.begin(t);
  enter(BenchState::kConnect, t);
}

TelemetryRecord* BenchController::claim(TelemetryRecord::Kind k, double t) noexcept {
  TelemetryRecord* r = ring_->claim();
  if (r == nullptr) return nullptr;
  r->kind = k;
  r->t_s = t - t_begin_;
  std::snprintf(r->state, sizeof r->state, "%s", to_string(state_));
  return r;
}

void BenchController::event(double t, int severity, const char* code, const char* fmt, ...) noexcept {
  TelemetryRecord* r = claim(TelemetryRecord::kEvent, t);
  if (r == nullptr) return;
  r->event.severity = static_cast<std::int8_t>(severity);
  std::snprintf(r->event.code, sizeof r->event.code, "%s", code);
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(r->event.text, sizeof r->event.text, fmt, ap);
  va_end(ap);
  ring_->commit();
}

void BenchController::enter(BenchState s, double t) noexcept {
  const BenchState from = state_;
  state_ = s;
  state_atomic_.store(static_cast<std::uint8_t>(s), std::memory_order_release);
  t_state_ = t;
  if (from != s || s == BenchState::kConnect) event(t, 0, "state", "%s -> %s", to_string(from), to_string(s));
}

void BenchController::fault(double t, const char* code, const char* fmt, ...) noexcept {
  if (state_ == BenchState::kFault) return;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(fault_text_, sizeof fault_text_, fmt, ap);
  va_end(ap);
  net_.quick_stop_all();
  metrics_.fault_t_s = t - t_begin_;
  moving_ = false;
  event(t, 2, code, "%s", fault_text_);
  enter(BenchState::kFault, t);
}

Offsets BenchController::actual_insertion() const noexcept {
  Offsets l;
  for (int i = 0; i < kSegments; ++i) l(i) = net_.link(i).status().position_m - home_m_[static_cast<std::size_t>(i)];
  return l;
}

bool BenchController::settled(const Offsets& distal_target) const noexcept {
  return (actual_distal() - distal_target).cwiseAbs().maxCoeff() <= cfg_.safety.position_tolerance_m;
}

void BenchController::on_sample(double t) noexcept {
  // The sample goes to the tare while homing, to the pipeline from ready on.
  if (state_ == BenchState::kHome) {
    if (tare_state_.load(std::memory_order_acquire) == 1) {
      tare_.add_tare_sample(sample_);
      if (++tare_count_ >= cfg_.watchdog.tare_samples) tare_state_.store(2, std::memory_order_release);
    }
    return;
  }
  if (state_ == BenchState::kConnect) return;
  const Offsets depths = seq_.distal_from_insertion(actual_insertion());
  const ShapeEstimate& e = pipe_.update(sample_, depths, t - t_begin_);
  feedback_.on_estimate(e);
  if (TelemetryRecord* r = claim(TelemetryRecord::kPeaks, t)) {
    PeaksRecord& p = r->peaks;
    p.sample_number = static_cast<std::int64_t>(sample_.sequence);
    p.channels = sample_.channels;
    p.n = 0;
    p.truncated = false;
    for (int c = 0; c < sample_.channels; ++c) {
      int k = sample_.peak_count[static_cast<std::size_t>(c)];
      if (p.n + k > kTelemetryPeaks) k = kTelemetryPeaks - p.n, p.truncated = true;
      p.counts[c] = static_cast<std::int16_t>(k);
      for (int i = 0; i < k; ++i) p.nm[p.n++] = sample_.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(i)];
    }
    copy4(p.depths_m, depths);
    ring_->commit();
  }
  // Metrics: the reconstructed tip's distance to the path (Table III's e_pos).
  const double e_pos = path_->closest_point(e.tip_pose.block<3, 1>(0, 3)).distance_m;
  metrics_.final_e_m = e_pos;
  if (e.tip_depth_m >= cfg_.mission.run.settle_m && (state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing)) {
    metrics_.sum_e += e_pos;
    metrics_.sum_e2 += e_pos * e_pos;
    metrics_.max_e = std::max(metrics_.max_e, e_pos);
    ++metrics_.e_samples;
  }
}

void BenchController::push_controller(double t, std::int8_t kind) noexcept {
  TelemetryRecord* r = claim(TelemetryRecord::kController, t);
  if (r == nullptr) return;
  ControllerRecord& c = r->controller;
  const LlcResult& l = seq_.last_llc();
  c.kind = kind;
  c.cycle = metrics_.cycles;
  c.tick = seq_.ticks();
  copy2(c.cd, cd_);
  copy2(c.c_meas, c_meas_);
  copy2(c.zeta1, l.zeta1);
  copy2(c.zeta2, l.zeta2);
  copy2(c.u, l.adrc.u);
  copy2(c.u_ach, u_ach_);
  copy4(c.od, l.qp.o);
  copy4(c.o, o_before_);
  copy4(c.s, s_cmd_);
  copy4(c.l_set, l_set_);
  const Eigen::Vector3d& ps = seq_.controller().last_guidance().pseudo_target;
  for (int i = 0; i < 3; ++i) c.pseudo[i] = ps(i);
  c.e_pos = metrics_.final_e_m;
  c.adv_from = depth_;
  c.adv_to = depth_ + adv_len_;
  c.saturated = l.qp.saturated;
  ring_->commit();
}

void BenchController::push_drives(double t) noexcept {
  TelemetryRecord* r = claim(TelemetryRecord::kDrives, t);
  if (r == nullptr) return;
  DrivesRecord& d = r->drives;
  for (int i = 0; i < kSegments; ++i) {
    const canopen::DriveStatus& s = net_.link(i).status();
    d.node[i] = static_cast<std::int16_t>(net_.link(i).config().node_id);
    d.statusword[i] = static_cast<std::int16_t>(s.statusword);
    d.controlword[i] = static_cast<std::int16_t>(s.controlword);
    d.emcy[i] = static_cast<std::int16_t>(s.last_emcy);
    d.phase[i] = static_cast<std::uint8_t>(s.phase);
    d.cia[i] = static_cast<std::uint8_t>(s.state);
    d.pos_m[i] = s.position_m - home_m_[static_cast<std::size_t>(i)];
    d.target_m[i] = s.target_m - home_m_[static_cast<std::size_t>(i)];
    d.hb_age_s[i] = s.last_heartbeat_s < 0 ? -1.0 : t - s.last_heartbeat_s;
  }
  const can::BusCounters& bc = bus_->counters();
  d.bus_state = static_cast<std::uint8_t>(bus_->state());
  d.tx = static_cast<std::int64_t>(bc.tx);
  d.rx = static_cast<std::int64_t>(bc.rx);
  d.tx_full = static_cast<std::int64_t>(bc.tx_queue_full);
  d.err_frames = static_cast<std::int64_t>(bc.error_frames);
  ring_->commit();
}

void BenchController::push_shape(double t) noexcept {
  const ShapeEstimate& e = pipe_.estimate();
  const int n = pipe_.memory().sample_shape(pipe_.entry_pose(), e.tip_depth_m, 5e-3, shape_pts_.data(), kTelemetryShapePoints);
  // The reconstructed needle against the no-go zones.
  if (!zones_.empty() && e.valid && n >= 2) {
    const NoGoHit h = zones_.check_chain(shape_pts_.data(), n);
    if (h.hit)
      fault(t, "no-go-contact", "the reconstructed needle is within %.2f mm of no-go zone %d (\"%s\") at %.1f mm along the needle",
            units::m_to_mm(zones_.capsule_radius_m()), h.zone, zones_.zones()[static_cast<std::size_t>(h.zone)].name.c_str(),
            5.0 * h.segment);
  }
  TelemetryRecord* r = claim(TelemetryRecord::kShape, t);
  if (r == nullptr) return;
  ShapeRecord& s = r->shape;
  s.valid = e.valid;
  for (int i = 0; i < 3; ++i) s.tip_p[i] = e.tip_pose(i, 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s.tip_R[3 * i + j] = e.tip_pose(i, j);
  copy2(s.tip_c, e.tip_curvature);
  s.depth_m = e.tip_depth_m;
  s.e_pos_m = metrics_.final_e_m;
  s.n = n;
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < 3; ++i) s.pts[k][i] = shape_pts_[static_cast<std::size_t>(k)](i);
  ring_->commit();
}

void BenchController::push_stats(double t) noexcept {
  if (loop_stats_ == nullptr) return;
  TelemetryRecord* r = claim(TelemetryRecord::kStats, t);
  if (r == nullptr) return;
  StatsRecord& s = r->stats;
  const rt::ExecutiveStats& x = *loop_stats_;
  s.rate_hz = cfg_.executive.rate_hz * cfg_.time_scale;
  s.cycles = static_cast<std::int64_t>(x.cycles);
  s.overruns = static_cast<std::int64_t>(x.overruns);
  s.p50 = x.latency.quantile(0.5);
  s.p99 = x.latency.quantile(0.99);
  s.p999 = x.latency.quantile(0.999);
  s.max = x.latency.max_ns();
  s.max_cycle = x.max_cycle_ns;
  std::int64_t over = 0;
  for (int i = 0; i <= rt::LatencyHistogram::kBins; ++i) {
    const auto v = static_cast<std::int64_t>(x.latency.bins()[static_cast<std::size_t>(i)]);
    if (i < 200)
      s.bins[i] = v;
    else
      over += v;
  }
  s.bins[200] = over;
  const interrogator::ReceiverCounters& rc = rx_->counters();
  s.dropped = static_cast<std::int64_t>(ring_->dropped());
  s.accepted = static_cast<std::int64_t>(rc.accepted);
  s.invalid = static_cast<std::int64_t>(rc.invalid + rc.wrong_source);
  s.lost = static_cast<std::int64_t>(rc.lost);
  s.stale = static_cast<std::int64_t>(rc.stale + rc.duplicates);
  s.fifo = false;
  s.locked = false;
  ring_->commit();
}

void BenchController::start_cycle(double t) noexcept {
  // Section VI's stop rule: the goal on the tip's normal plane; or the stop depth.
  const Eigen::Matrix4d pose = pipe_.estimate().tip_pose;
  const Eigen::Vector3d goal = path_->end();
  const double lead = s_cmd_.maxCoeff();
  const CycleStart& cs = seq_.start(pose, goal, lead);  // the stop rule, then Algorithm 1
  if (cs.done()) {
    metrics_.stopped_by_rule = cs.stop == CycleStop::kGoalReached;
    metrics_.goal_distance_m = (pose.block<3, 1>(0, 3) - goal).norm();
    metrics_.depth_m = lead;
    metrics_.duration_s = t - t_begin_;
    net_.quick_stop_all();
    event(t, 0, "done", "insertion complete at %.2f mm (%s); quick stop, holding", units::m_to_mm(lead), to_string(cs.stop));
    enter(BenchState::kDone, t);
    return;
  }
  cd_ = seq_.cd();
  cd_reach_ = seq_.cd_reachable();
  adv_len_ = cs.advance_m;
  // The next advance, predicted with c^d from the estimated pose, against the no-go zones.
  if (!zones_.empty()) {
    ptf::Frame F = ptf::Frame::from_pose(pose);
    const int n = std::max(1, static_cast<int>(std::ceil(adv_len_ / cfg_.safety.advance_check_step_m)));
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3d a = F.p;
      ptf::advance(F, cd_reach_, adv_len_ / n);
      const NoGoHit h = zones_.check_capsule(a, F.p, zones_.capsule_radius_m());
      if (h.hit) {
        fault(t, "no-go-predicted",
              "the next advance (%.2f mm with c^d = (%.2f, %.2f) 1/m) would bring the needle within %.2f mm of no-go zone %d (\"%s\"); "
              "stopped before it",
              units::m_to_mm(adv_len_), cd_.x(), cd_.y(), units::m_to_mm(zones_.capsule_radius_m()), h.zone,
              zones_.zones()[static_cast<std::size_t>(h.zone)].name.c_str());
        return;
      }
    }
  }
  push_controller(t, kKindGuide);
  enter(BenchState::kProgramming, t);
  start_tick(t);
}

void BenchController::start_tick(double t) noexcept {
  o_before_ = relative_offsets(actual_distal());
  const TickAction action = seq_.tick(o_before_, &s_cmd_);  // the feedback, eq. (7)-(13), Algorithm 2
  c_meas_ = seq_.c_meas();
  metrics_.saturated_ticks = seq_.counters().saturated_ticks;
  if (action == TickAction::kAdvance) {
    metrics_.llc_ticks = seq_.counters().llc_ticks;
    metrics_.programming_s = seq_.counters().programming_s;
    start_advance(t);
    return;
  }
  const TipProgram& prog = seq_.last_program();
  if (action == TickAction::kRefused) {
    fault(t, "tip-program-refused", "Algorithm 2 refused the plan (%s, %s): no motion sent", to_string(prog.status),
          to_string(prog.violation.verdict));
    return;
  }
  tick_t0_ = t;
  tick_active_ = true;
  moving_ = true;
  push_controller(t, kKindCommand);
}

void BenchController::end_tick(double t) noexcept {
  tick_active_ = false;
  Offsets p, v;
  const TipProgram& prog = seq_.last_program();
  seq_.controller().programmer().state_at(prog, std::min(cfg_.mission.controller.adrc.h_s, prog.programming_s), p, v);
  s_cmd_ = p;
  const Offsets o_after = relative_offsets(actual_distal());
  seq_.observe(o_after);  // the ESO with the achieved u (anti-windup on the physical input)
  u_ach_ = seq_.u_achieved();
  o_before_ = o_after;
  push_controller(t, kKindObserve);
  start_tick(t);
}

void BenchController::start_advance(double t) noexcept {
  const double lead = s_cmd_.maxCoeff();
  seq_.begin_advance(lead, s_cmd_);  // the lead-out and the estimator learn what is steered with
  depth_ = lead;
  adv_start_ = s_cmd_;
  adv_t0_ = t;
  settling_ = false;
  moving_ = true;
  push_controller(t, kKindAdvance);
  enter(BenchState::kAdvancing, t);
}

bool BenchController::setpoints(double t, Offsets& p, Offsets& v) noexcept {
  if (state_ == BenchState::kProgramming && tick_active_) {
    const TipProgram& prog = seq_.last_program();
    seq_.controller().programmer().state_at(prog, std::min(t - tick_t0_, prog.programming_s), p, v);
    return true;
  }
  if (state_ == BenchState::kAdvancing) {
    const double nu = cfg_.mission.controller.programming.nu_all_mps;
    const double ds = std::min(adv_len_, nu * (t - adv_t0_));
    p = adv_start_ + Offsets::Constant(ds);
    v = Offsets::Constant(ds < adv_len_ ? nu : 0.0);
    return true;
  }
  p = s_cmd_;
  v.setZero();
  return true;
}

bool BenchController::guard(double t, const Offsets& p, const Offsets& v, const Offsets& l) noexcept {
  const PbnModel& model = model_;
  const double o_max = cfg_.mission.controller.needle.o_max_m;
  const Offsets o = relative_offsets(p);
  const char* why = nullptr;
  char* detail = guard_text_;
  constexpr std::size_t kDetail = sizeof guard_text_;
  detail[0] = '\0';
  for (int i = 0; i < kSegments; ++i)
    if (!std::isfinite(p(i)) || !std::isfinite(v(i))) why = "non-finite setpoint";
  if (why == nullptr && o.maxCoeff() > o_max + cfg_.safety.offset_tolerance_m) {
    why = "offset beyond o_max";
    std::snprintf(detail, kDetail, "max offset %.4f mm > o_max %.4f mm", units::m_to_mm(o.maxCoeff()), units::m_to_mm(o_max));
  }
  if (why == nullptr) {
    const double vmax =
        std::max(cfg_.mission.controller.programming.nu_s_mps, cfg_.mission.controller.programming.nu_all_mps) * cfg_.safety.speed_margin;
    const double step = (p - s_sent_).cwiseAbs().maxCoeff(), elapsed = std::max(t - sent_t_, 0.0);
    if (step > vmax * elapsed + 1e-9) {
      why = "speed limit";
      std::snprintf(detail, kDetail, "a setpoint step of %.4f mm in %.2f ms (limit %.3f mm/s)", units::m_to_mm(step), elapsed * 1e3,
                    units::m_to_mm(vmax));
    }
  }
  if (why == nullptr) {
    const PermissibilityCheck chk = check_permissibility(model, p, v, 2.0 * kPermissibilityTolerance_m);
    if (!chk.ok()) {
      why = "permissibility";
      std::snprintf(detail, kDetail, "%s (segment %d)", to_string(chk.verdict), chk.segment + 1);
    }
  }
  if (why == nullptr)
    for (int i = 0; i < kSegments; ++i) {
      const canopen::DriveConfig& d = cfg_.drives[static_cast<std::size_t>(i)];
      const double abs_pos = l(i) + home_m_[static_cast<std::size_t>(i)];
      if (abs_pos < d.min_position_m || abs_pos > d.max_position_m) {
        why = "software limit";
        std::snprintf(detail, kDetail, "segment %d setpoint %.3f mm outside [%.3f, %.3f] mm", i + 1, units::m_to_mm(abs_pos),
                      units::m_to_mm(d.min_position_m), units::m_to_mm(d.max_position_m));
        break;
      }
    }
  if (why == nullptr) return true;
  guard_why_ = why;
  ++metrics_.guard_rejections;
  return false;
}

void BenchController::send_cycle(double t) noexcept {
  Offsets p, v;
  if (moving_ && (state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing)) {
    setpoints(t, p, v);
    const Offsets l = seq_.insertion_from_distal(p);
    if (!guard(t, p, v, l)) {
      fault(t, "command-guard", "command guard: %s: %s; nothing was sent", guard_why_, guard_text_);
    } else {
      for (int i = 0; i < kSegments; ++i) net_.link(i).set_target(l(i) + home_m_[static_cast<std::size_t>(i)]);
      s_sent_ = p;
      sent_t_ = t;
      l_set_ = l;
    }
  }
  net_.cycle(t);
}

void BenchController::service() {
  if (tare_state_.load(std::memory_order_acquire) != 2) return;
  try {
    const TareResult r = tare_.finish_tare();
    tare_result_ = r.reference;
    tare_state_.store(3, std::memory_order_release);
  } catch (const std::exception&) {
    tare_state_.store(4, std::memory_order_release);
  }
}

bool BenchController::cycle(double t) noexcept {
  // Operator commands.
  const auto cmd = static_cast<BenchCommand>(pending_.exchange(0, std::memory_order_acq_rel));
  // Inputs: the interrogator, then the CAN bus.
  if (rx_->poll(sample_)) {
    last_sample_t_ = t;
    have_sample_ = true;
    on_sample(t);
  }
  net_.poll(t);
  const bool terminal = state_ == BenchState::kDone || state_ == BenchState::kFault || state_ == BenchState::kAborted;

  if (!terminal) {
    if (net_.any_fault()) {
      const int i = net_.first_fault();
      fault(t, canopen::to_string(net_.link(i).status().fault), "%s", net_.link(i).status().message);
    } else if (state_ != BenchState::kConnect) {
      const double silent = have_sample_ ? t - last_sample_t_ : t - t_state_;
      if (silent > cfg_.watchdog.silence_fault_s)
        fault(t, "interrogator-silent", "no valid interrogator sample for %.2f s (limit %.2f s; %llu invalid, %llu from other sources)",
              silent, cfg_.watchdog.silence_fault_s, static_cast<unsigned long long>(rx_->counters().invalid),
              static_cast<unsigned long long>(rx_->counters().wrong_source));
    }
    if (cmd == BenchCommand::kAbort && state_ != BenchState::kFault) {
      net_.quick_stop_all();
      moving_ = false;
      event(t, 1, "abort", "operator abort: quick stop of every drive");
      enter(BenchState::kAborted, t);
    }
  }

  const bool fresh = have_sample_ && t - last_sample_t_ <= cfg_.watchdog.freshness_s;
  switch (state_) {
    case BenchState::kConnect:
      if (net_.all_operational()) {
        for (int i = 0; i < kSegments; ++i) home_m_[static_cast<std::size_t>(i)] = net_.link(i).status().position_m;
        event(t, 0, "homed", "drives operational; insertion lengths zeroed at the current positions");
        tare_count_ = 0;
        if (have_reference_) {
          tare_state_.store(0);
        } else {
          tare_.begin_tare();
          tare_state_.store(1, std::memory_order_release);
        }
        enter(BenchState::kHome, t);
      }
      break;
    case BenchState::kHome: {
      const int ts = tare_state_.load(std::memory_order_acquire);
      if (ts == 4) {
        fault(t, "tare-failed", "the tare found no usable interrogator sample");
      } else if (ts == 3 || ts == 0) {
        if (ts == 3) pipe_.set_reference(tare_result_);
        pipe_.reset();
        feedback_.reset();
        if (TelemetryRecord* r = claim(TelemetryRecord::kReference, t)) {
          const SensorConfig& sc = cfg_.mission.sensor;
          const ReferenceWavelengths& ref = pipe_.assigner().reference();
          r->reference.fibers = sc.fibers, r->reference.gratings = sc.gratings, r->reference.cores = sc.cores;
          int k = 0;
          for (int f = 0; f < sc.fibers; ++f)
            for (int g = 0; g < sc.gratings; ++g)
              for (int c = 0; c < sc.cores; ++c)
                r->reference.nm[k++] = ref.nm[static_cast<std::size_t>(f)][static_cast<std::size_t>(c)][static_cast<std::size_t>(g)];
          ring_->commit();
        }
        s_cmd_ = s_sent_ = actual_distal();
        sent_t_ = t;
        seq_.reset(pipe_.estimate().tip_curvature);
        event(t, 0, "tared", ts == 3 ? "references from %d samples of the straight needle" : "references loaded (%d)",
              ts == 3 ? tare_count_ : 0);
        enter(BenchState::kReady, t);
      }
      break;
    }
    case BenchState::kReady:
      if ((cmd == BenchCommand::kStart || auto_start_) && fresh) {
        push_controller(t, kKindStart);
        start_cycle(t);
      }
      break;
    case BenchState::kProgramming:
    case BenchState::kAdvancing:
      if (cmd == BenchCommand::kPause || !fresh) {
        paused_ = cmd == BenchCommand::kPause;
        stale_ = !fresh;
        held_from_ = state_;
        hold_t0_ = t;
        ++metrics_.holds;
        event(t, 1, paused_ ? "paused" : "interrogator-stale",
              paused_ ? "operator pause; holding" : "no valid interrogator sample for %.0f ms; holding", (t - last_sample_t_) * 1e3);
        enter(BenchState::kHolding, t);
        break;
      }
      if (state_ == BenchState::kProgramming) {
        if (tick_active_ && t - tick_t0_ >= cfg_.mission.controller.adrc.h_s - 1e-9) end_tick(t);
      } else {
        const double nu = cfg_.mission.controller.programming.nu_all_mps;
        const Offsets target = adv_start_ + Offsets::Constant(adv_len_);
        if (nu * (t - adv_t0_) >= adv_len_) {
          if (!settling_) settling_ = true, settle_t0_ = t;
          if (settled(target)) {
            s_cmd_ = target;
            moving_ = false;
            seq_.end_advance();
            metrics_.advance_s += t - adv_t0_;
            metrics_.cycles = seq_.counters().cycles;
            start_cycle(t);
          } else if (t - settle_t0_ > cfg_.safety.settle_timeout_s) {
            fault(t, "settle-timeout", "the drives did not reach the advance's end within %.2f mm in %.1f s",
                  units::m_to_mm(cfg_.safety.position_tolerance_m), cfg_.safety.settle_timeout_s);
          }
        }
      }
      break;
    case BenchState::kHolding: {
      if (cmd == BenchCommand::kPause) paused_ = true;
      if (cmd == BenchCommand::kResume) paused_ = false;
      stale_ = !fresh;
      if (!paused_ && !stale_) {
        const double held = t - hold_t0_;
        metrics_.held_s += held;
        tick_t0_ += held;  // the plan continues where it stopped
        adv_t0_ += held;
        settle_t0_ += held;
        event(t, 0, "resumed", "held for %.3f s", held);
        enter(held_from_, t);
      }
      break;
    }
    case BenchState::kDone:
    case BenchState::kAborted:
    case BenchState::kFault: {
      // The safe state: every drive reports a non-enabled state (quick stop active, fault, ...)
      // in feedback that arrived after the fault.
      bool all = true;
      for (int i = 0; i < kSegments; ++i) {
        const canopen::DriveStatus& s = net_.link(i).status();
        const bool fresh_fb = s.last_feedback_s > t_state_ + 1e-9;
        if (!(fresh_fb && net_.link(i).safe())) all = false;
      }
      if (all) {
        metrics_.safe_t_s = t - t_begin_;
        metrics_.duration_s = metrics_.duration_s > 0 ? metrics_.duration_s : t - t_begin_;
        const int code = state_ == BenchState::kDone      ? exit_code::kDone
                         : state_ == BenchState::kAborted ? exit_code::kAborted
                                                          : exit_code::kFaultSafe;
        event(t, state_ == BenchState::kFault ? 2 : 0, "safe-state", "every drive stopped and holding %.0f ms after the %s",
              (t - t_state_) * 1e3,
              state_ == BenchState::kDone      ? "end"
              : state_ == BenchState::kAborted ? "abort"
                                               : "fault");
        exit_code_.store(code, std::memory_order_release);
        if (claim(TelemetryRecord::kEnd, t) != nullptr) ring_->commit();
        return false;
      }
      if (t - t_state_ > cfg_.safety.safe_state_timeout_s) {
        metrics_.duration_s = metrics_.duration_s > 0 ? metrics_.duration_s : t - t_begin_;
        event(t, 2, "safe-state-unconfirmed",
              "not every drive confirmed a stop within %.2f s; the drives stop on their own when the master heartbeat ends (%.0f ms)",
              cfg_.safety.safe_state_timeout_s, cfg_.master.consumer_timeout_s * 1e3);
        exit_code_.store(exit_code::kFaultUnconfirmed, std::memory_order_release);
        if (claim(TelemetryRecord::kEnd, t) != nullptr) ring_->commit();
        return false;
      }
      break;
    }
  }

  if (t >= next_can_t_) {
    send_cycle(t);
    next_can_t_ += can_period_;
    if (next_can_t_ < t) next_can_t_ = t + can_period_;
  }
  if (cfg_.lcm.shape_hz > 0 && t >= next_shape_t_ && state_ != BenchState::kConnect && state_ != BenchState::kHome) {
    push_shape(t);
    next_shape_t_ = t + 1.0 / cfg_.lcm.shape_hz;
  }
  if (cfg_.lcm.drives_hz > 0 && t >= next_drives_t_) {
    push_drives(t);
    next_drives_t_ = t + 1.0 / cfg_.lcm.drives_hz;
  }
  if (cfg_.lcm.stats_hz > 0 && t >= next_stats_t_) {
    push_stats(t);
    next_stats_t_ = t + 1.0 / cfg_.lcm.stats_hz;
  }
  return true;
}

}  // namespace pbn
