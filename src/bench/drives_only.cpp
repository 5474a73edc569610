#include "pbn/bench/drives_only.hpp"

#include <algorithm>
#include <cmath>

#include "pbn/units.hpp"

namespace pbn {

using units::m_to_mm;
using units::s_to_ms;

void DrivesOnly::configure(const BenchConfig& cfg, can::Bus& bus, TelemetryRing& ring) {
  cfg_ = cfg;
  net_.configure(cfg_.master, cfg_.drives, bus);
  bus_ = &bus;
  sink_.attach(ring);
  safe_ = SafeStateMonitor(cfg_.safety.safe_state_timeout_s);
  can_period_s_ = 1.0 / cfg_.can_cycle_hz;
}

void DrivesOnly::begin(double t) noexcept {
  t_begin_s_ = next_can_t_s_ = drives_every_.next_s = t;
  sink_.set_epoch(t);
  net_.begin(t);
  enter(BenchState::kConnect, t);
  sink_.event(t, state_, Severity::kInfo, "state", "drives only (no interrogator, no insertion): booting and homing the drives");
}

void DrivesOnly::enter(BenchState s, double t) noexcept {
  const BenchState from = state_;
  state_ = s;
  state_atomic_.store(static_cast<std::uint8_t>(s), std::memory_order_release);
  if (from != s) sink_.event(t, state_, Severity::kInfo, "state", "%s -> %s", to_string(from), to_string(s));
}

void DrivesOnly::stop_all(BenchState s, double t) noexcept {
  net_.quick_stop_all();
  jog_segment_ = -1;
  enter(s, t);
  safe_.begin(t);
}

Offsets DrivesOnly::lengths_m() const noexcept {
  Offsets l;
  for (int i = 0; i < kSegments; ++i) l(i) = net_.link(i).status().position_m - home_m_[static_cast<std::size_t>(i)];
  return l;
}

void DrivesOnly::start_jog(double t, const OperatorCommand& c) noexcept {
  const int i = c.segment - 1;
  const canopen::DriveConfig& d = cfg_.drives[static_cast<std::size_t>(i)];
  const double at = net_.link(i).status().position_m, end = at + c.distance_m;  // the drive's counter (0x607D's frame)
  Offsets l = lengths_m();
  l(i) += c.distance_m;
  const double offset = relative_offsets(l).maxCoeff(), o_max = cfg_.mission.controller.needle.o_max_m;
  if (end < d.min_position_m || end > d.max_position_m) {
    ++n_.refused;
    sink_.event(t, state_, Severity::kWarning, "jog-refused",
                "segment %d by %.3f mm would end at %.3f mm, beyond its software limits %.1f .. %.1f mm (drives.min_position_mm, "
                "drives.max_position_mm); nothing moved",
                c.segment, m_to_mm(c.distance_m), m_to_mm(end), m_to_mm(d.min_position_m), m_to_mm(d.max_position_m));
  } else if (offset > o_max + cfg_.safety.offset_tolerance_m) {
    ++n_.refused;
    sink_.event(t, state_, Severity::kWarning, "jog-refused",
                "segment %d by %.3f mm would part the segments by %.3f mm, beyond the needle's o_max %.3f mm (needle.o_max_mm); "
                "nothing moved",
                c.segment, m_to_mm(c.distance_m), m_to_mm(offset), m_to_mm(o_max));
  } else {
    jog_segment_ = i;
    jog_from_m_ = at;
    jog_distance_m_ = c.distance_m;
    jog_t0_s_ = t;
    sink_.event(t, state_, Severity::kInfo, "jog", "segment %d by %.3f mm at %.2f mm/s, from %.3f mm", c.segment, m_to_mm(c.distance_m),
                m_to_mm(cfg_.jog_speed_mps), m_to_mm(at - home_m_[static_cast<std::size_t>(i)]));
    enter(BenchState::kAdvancing, t);
  }
}

void DrivesOnly::send_cycle(double t) noexcept {
  if (state_ == BenchState::kAdvancing && jog_segment_ >= 0) {
    const double ds = std::min(std::abs(jog_distance_m_), cfg_.jog_speed_mps * (t - jog_t0_s_));
    net_.link(jog_segment_).set_target(jog_from_m_ + std::copysign(ds, jog_distance_m_));
  }
  net_.cycle(t);
}

void DrivesOnly::finish(double t) noexcept {
  if (verdict_code_ == exit_code::kError) {
    const SafeStateVerdict v = safe_.check(t, net_);
    if (v == SafeStateVerdict::kPending) return;
    if (v == SafeStateVerdict::kConfirmed) {
      sink_.event(t, state_, state_ == BenchState::kFault ? Severity::kFault : Severity::kInfo, "safe-state",
                  "every drive stopped and holding %.0f ms after the stop", s_to_ms(safe_.since_stop_s(t)));
      verdict_code_ = exit_code::safe_end(state_, bring_up_failed_);
      net_.release_all(t);
    } else {
      sink_.event(t, state_, Severity::kFault, "safe-state-unconfirmed", "not every drive confirmed a stop within %.2f s",
                  safe_.timeout_s());
      verdict_code_ = exit_code::kFaultUnconfirmed;
    }
  }
  if (net_.releasing()) return;
  if (verdict_code_ != exit_code::kFaultUnconfirmed)
    sink_.event(t, state_, Severity::kInfo, "released",
                "%d of %d drives disabled, heartbeat consumer off, NMT pre-operational (a faulted drive keeps its fault)",
                net_.released_count(), kSegments);
  exit_code_.store(verdict_code_, std::memory_order_release);
  if (sink_.claim(TelemetryRecord::kEnd, t, state_) != nullptr) sink_.commit();
}

bool DrivesOnly::cycle(double t) noexcept {
  unsigned packed = 0;
  const OperatorCommand op = box_.take(&packed);
  const auto [cmd, refused] = take_command(packed, cfg_.lcm.accept_commands);
  if (refused != BenchCommand::kNone)
    sink_.event(t, state_, Severity::kWarning, "command-refused", "'%s' from LCM: not in lcm.accept_commands", to_string(refused));
  net_.poll(t);
  if (!terminal(state_)) {
    if (net_.any_fault()) {
      const canopen::DriveStatus& s = net_.link(net_.first_fault()).status();
      bring_up_failed_ = s.phase == canopen::LinkPhase::kFailed;
      fault_text_ = s.message;
      sink_.event(t, state_, Severity::kFault, canopen::to_string(s.fault), fault_text_);
      stop_all(BenchState::kFault, t);
    } else if (cmd == BenchCommand::kAbort || cmd == BenchCommand::kStop) {
      sink_.event(t, state_, Severity::kInfo, cmd == BenchCommand::kStop ? "stop" : "abort", "quick stop of every drive, then the release");
      stop_all(cmd == BenchCommand::kStop ? BenchState::kDone : BenchState::kAborted, t);
    }
  }
  const BenchState at = state_;
  switch (state_) {
    case BenchState::kConnect:
      if (net_.all_operational()) {
        for (int i = 0; i < kSegments; ++i) home_m_[static_cast<std::size_t>(i)] = net_.link(i).status().position_m;
        sink_.event(t, state_, Severity::kInfo, "homed",
                    "drives operational (homed unless drives.homing = \"none\"); 'jog SEGMENT MM', 'stop'");
        enter(BenchState::kReady, t);
      }
      break;
    case BenchState::kReady:
      if (cmd == BenchCommand::kJog) start_jog(t, op);
      break;
    case BenchState::kAdvancing: {
      const double ramp_end_s = jog_t0_s_ + std::abs(jog_distance_m_) / cfg_.jog_speed_mps;
      const double error = std::abs(net_.link(jog_segment_).status().position_m - (jog_from_m_ + jog_distance_m_));
      if (t >= ramp_end_s && error <= cfg_.safety.position_tolerance_m) {
        ++n_.jogs;
        sink_.event(t, state_, Severity::kInfo, "jogged", "segment %d at %.3f mm from home", jog_segment_ + 1,
                    m_to_mm(lengths_m()(jog_segment_)));
        jog_segment_ = -1;
        enter(BenchState::kReady, t);
      } else if (t - ramp_end_s > cfg_.safety.settle_timeout_s) {
        fault_text_.set("segment %d did not reach its jog's end within %.3f mm in %.1f s (%.3f mm off)", jog_segment_ + 1,
                        m_to_mm(cfg_.safety.position_tolerance_m), cfg_.safety.settle_timeout_s, m_to_mm(error));
        sink_.event(t, state_, Severity::kFault, "settle-timeout", fault_text_);
        stop_all(BenchState::kFault, t);
      }
      break;
    }
    default:
      if (terminal(state_)) {
        finish(t);
        if (exit_code_.load(std::memory_order_relaxed) != exit_code::kError) return false;
      }
      break;
  }
  if (cmd == BenchCommand::kJog ? at != BenchState::kReady
                                : cmd != BenchCommand::kNone && cmd != BenchCommand::kStop && cmd != BenchCommand::kAbort)
    sink_.event(t, state_, Severity::kWarning, "command-ignored", "'%s' with --drives-only: 'jog SEGMENT MM' when ready, 'stop', 'abort'",
                to_string(cmd));
  if (t >= next_can_t_s_) {
    send_cycle(t);
    next_can_t_s_ += can_period_s_;
    if (next_can_t_s_ < t) next_can_t_s_ = t + can_period_s_;
  }
  if (drives_every_.due(t, cfg_.lcm.drives_hz))
    sink_.put(TelemetryRecord::kDrives, t, state_, [&](TelemetryRecord& r) { telemetry::pack_drives(r.drives, net_, *bus_, home_m_, t); });
  return true;
}

}  // namespace pbn
