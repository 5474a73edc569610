#include "pbn/canopen/simulated_drive.hpp"
#include "pbn/units.hpp"

#include <algorithm>
#include <cmath>

namespace pbn::canopen {
namespace {
constexpr double kIncrementsPerTurn = 2048.0;  // 4 x 512 CPT (the EC20 flat's MR encoder)
bool is_map_value_allowed(std::uint32_t v) {
  return v == 0x60400010u || v == 0x607A0020u || v == 0x60410010u || v == 0x60640020u || v == 0x60610008u;
}
}  // namespace

SimulatedDrive::SimulatedDrive(const SimulatedDriveConfig& cfg) : cfg_(cfg) {
  const auto id = static_cast<std::uint32_t>(cfg.node_id);
  const std::uint32_t modes =
      cfg.supports_csp ? ((1u << 0) | (1u << 2) | (1u << 5) | (1u << 7)) : ((1u << 0) | (1u << 2) | (1u << 5) | (1u << 6));
  auto e = [&](std::uint16_t i, std::uint8_t s, std::uint8_t size, bool w, bool preop, std::uint32_t v) {
    od_[static_cast<std::size_t>(n_od_++)] = Entry{i, s, size, w, preop, v, v};
  };
  e(0x1000, 0, 4, false, false, 0x00020192u);
  e(od::kIdentity, 1, 4, false, false, cfg.vendor_id);
  e(od::kIdentity, 2, 4, false, false, cfg.product_code);
  e(od::kErrorRegister, 0, 1, false, false, 0);
  e(od::kConsumerHeartbeat, 1, 4, true, false, 0);
  e(od::kProducerHeartbeat, 0, 2, true, false, 0);
  e(od::kRpdo1Comm, 1, 4, true, false, kRpdo1Base + id);
  e(od::kRpdo1Comm, 2, 1, true, false, 255);
  e(od::kRpdo1Map, 0, 1, true, true, 1);
  e(od::kRpdo1Map, 1, 4, true, true, 0x60400010u);
  e(od::kRpdo1Map, 2, 4, true, true, 0);
  e(od::kTpdo1Comm, 1, 4, true, false, kTpdo1Base + id);
  e(od::kTpdo1Comm, 2, 1, true, false, 255);
  e(od::kTpdo1Map, 0, 1, true, true, 1);
  e(od::kTpdo1Map, 1, 4, true, true, 0x60410010u);
  e(od::kTpdo1Map, 2, 4, true, true, 0);
  e(od::kControlword, 0, 2, true, false, 0);
  e(od::kStatusword, 0, 2, false, false, 0);
  e(od::kModes, 0, 1, true, false, 0);
  e(od::kModesDisplay, 0, 1, false, false, 0);
  e(od::kPositionActual, 0, 4, false, false, 0);
  e(od::kFollowingWindow, 0, 4, true, false, 2000);
  e(od::kTargetPosition, 0, 4, true, false, 0);
  e(od::kSoftwareLimits, 1, 4, true, false, 0x80000000u);
  e(od::kSoftwareLimits, 2, 4, true, false, 0x7FFFFFFFu);
  e(od::kProfileVelocity, 0, 4, true, false, 1000);
  e(od::kProfileAcceleration, 0, 4, true, false, 10000);
  e(od::kProfileDeceleration, 0, 4, true, false, 10000);
  e(od::kQuickStopDeceleration, 0, 4, true, false, 10000);
  e(od::kInterpolationPeriod, 1, 1, true, false, 1);
  e(od::kInterpolationPeriod, 2, 1, true, false, 0xFD);
  e(od::kSupportedModes, 0, 4, false, false, modes);
  e(od::kHomingMethod, 0, 1, true, false, 0);
  e(od::kHomeOffset, 0, 4, true, false, 0);
  e(od::kHomingSpeeds, 1, 4, true, false, 100);
  e(od::kHomingSpeeds, 2, 4, true, false, 10);
  e(od::kHomingAcceleration, 0, 4, true, false, 1000);
  pos_ = cfg.initial_position_inc;
}

SimulatedDrive::Entry* SimulatedDrive::find(std::uint16_t index, std::uint8_t sub) noexcept {
  for (int i = 0; i < n_od_; ++i)
    if (od_[static_cast<std::size_t>(i)].index == index && od_[static_cast<std::size_t>(i)].sub == sub)
      return &od_[static_cast<std::size_t>(i)];
  return nullptr;
}

std::uint32_t SimulatedDrive::get(std::uint16_t index, std::uint8_t sub) const noexcept {
  for (int i = 0; i < n_od_; ++i)
    if (od_[static_cast<std::size_t>(i)].index == index && od_[static_cast<std::size_t>(i)].sub == sub)
      return od_[static_cast<std::size_t>(i)].value;
  return 0;
}

std::int32_t SimulatedDrive::encoder_inc() const { return static_cast<std::int32_t>(std::floor(pos_)); }

std::uint16_t SimulatedDrive::statusword() const {
  std::uint16_t s = 0;
  switch (state_) {
    case DriveState::kNotReadyToSwitchOn: s = 0x0000; break;
    case DriveState::kSwitchOnDisabled: s = 0x0040; break;
    case DriveState::kReadyToSwitchOn: s = 0x0031; break;
    case DriveState::kSwitchedOn: s = 0x0033; break;
    case DriveState::kOperationEnabled: s = 0x0037; break;
    case DriveState::kQuickStopActive: s = 0x0017; break;
    case DriveState::kFaultReactionActive: s = 0x001F; break;
    case DriveState::kFault: s = 0x0008; break;
    case DriveState::kUnknown: break;
  }
  s |= sw::kRemote;
  if (target_reached_) s |= sw::kTargetReached;
  if (limit_active_) s |= sw::kInternalLimit;
  if (following_error_) s |= sw::kFollowingError;
  if (mode_ == 1 && setpoint_ack_) s |= sw::kSetpointAck;
  if (mode_ == 8 && state_ == DriveState::kOperationEnabled) s |= sw::kSetpointAck;  // CSP: drive follows the command
  if (mode_ == 6) {
    s &= static_cast<std::uint16_t>(~(sw::kHomingAttained | sw::kHomingError | sw::kTargetReached));
    if (homed_ && !homing_) s |= sw::kHomingAttained | sw::kTargetReached;
    if (homing_error_) s |= sw::kHomingError | sw::kTargetReached;
  }
  return s;
}

void SimulatedDrive::send(const can::Frame& f, can::Bus& bus) noexcept {
  if (!silent_) (void)bus.send(f);  // a simulated drive's frame lost on a full bus is lost, as on a real bus
}

void SimulatedDrive::power_on(double t) noexcept {
  nmt_ = NmtState::kUnknown;
  boot_at_s_ = t + cfg_.boot_time_s;
}

void SimulatedDrive::reset_communication(double t) noexcept {
  for (int i = 0; i < n_od_; ++i) {
    Entry& e = od_[static_cast<std::size_t>(i)];
    if (e.index >= 0x1000 && e.index < 0x2000) e.value = e.reset_value;
  }
  last_master_hb_s_ = -1.0;
  next_heartbeat_s_ = t;
}

bool SimulatedDrive::rpdo_enabled() const noexcept {
  return (get(od::kRpdo1Comm, 1) & 0x80000000u) == 0 && get(od::kRpdo1Map, 0) == 2 && get(od::kRpdo1Map, 1) == 0x60400010u &&
         get(od::kRpdo1Map, 2) == 0x607A0020u;
}
bool SimulatedDrive::tpdo_enabled() const noexcept {
  return (get(od::kTpdo1Comm, 1) & 0x80000000u) == 0 && get(od::kTpdo1Map, 0) == 2 && get(od::kTpdo1Map, 1) == 0x60410010u &&
         get(od::kTpdo1Map, 2) == 0x60640020u;
}

void SimulatedDrive::fault(std::uint16_t code, double t, can::Bus& bus) noexcept {
  (void)t;
  if (state_ == DriveState::kFault) return;
  state_ = DriveState::kFault;
  fault_code_ = code;
  vel_ = 0.0;  // the lead screw is self-locking: a disabled axis stands
  Entry* er = find(od::kErrorRegister, 0);
  const std::uint8_t reg =
      static_cast<std::uint8_t>(0x01 | ((code & 0xF000) == 0x8000 ? 0x10 : 0) | ((code & 0xF000) == 0x2000 ? 0x02 : 0));
  if (er) er->value = reg;
  Emcy e;
  e.code = code;
  e.reg = reg;
  if (nmt_ == NmtState::kOperational || nmt_ == NmtState::kPreOperational) send(emcy(static_cast<std::uint8_t>(cfg_.node_id), e), bus);
}

void SimulatedDrive::inject_fault(std::uint16_t code, bool persistent, double t, can::Bus& bus) noexcept {
  persistent_fault_ = persistent;
  fault(code, t, bus);
}

void SimulatedDrive::apply_controlword(std::uint16_t c, double t, can::Bus& bus) noexcept {
  const bool reset_edge = (c & 0x80) && !(controlword_ & 0x80);
  const bool new_setpoint_edge = (c & cw::kNewSetpoint) && !(controlword_ & cw::kNewSetpoint);
  controlword_ = c;
  const bool shutdown = (c & 0x87) == 0x06, switch_on = (c & 0x8F) == 0x07, enable = (c & 0x8F) == 0x0F,
             disable_voltage = (c & 0x82) == 0x00, quick_stop = (c & 0x86) == 0x02;
  const DriveState before = state_;
  switch (state_) {
    case DriveState::kSwitchOnDisabled:
      if (shutdown) state_ = DriveState::kReadyToSwitchOn;
      break;
    case DriveState::kReadyToSwitchOn:
      if (switch_on)
        state_ = DriveState::kSwitchedOn;
      else if (enable)
        state_ = DriveState::kOperationEnabled;
      else if (disable_voltage || quick_stop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kSwitchedOn:
      if (enable)
        state_ = DriveState::kOperationEnabled;
      else if (shutdown)
        state_ = DriveState::kReadyToSwitchOn;
      else if (disable_voltage || quick_stop)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kOperationEnabled:
      if (quick_stop)
        state_ = DriveState::kQuickStopActive;
      else if (switch_on)
        state_ = DriveState::kSwitchedOn;
      else if (shutdown)
        state_ = DriveState::kReadyToSwitchOn;
      else if (disable_voltage)
        state_ = DriveState::kSwitchOnDisabled;
      break;
    case DriveState::kQuickStopActive:
      if (disable_voltage)
        state_ = DriveState::kSwitchOnDisabled;
      else if (enable)
        state_ = DriveState::kOperationEnabled;
      break;
    case DriveState::kFault:
      if (reset_edge && !persistent_fault_) {
        state_ = DriveState::kSwitchOnDisabled;
        fault_code_ = 0;
        following_error_ = false;
        if (Entry* er = find(od::kErrorRegister, 0)) er->value = 0;
        send(emcy(static_cast<std::uint8_t>(cfg_.node_id), Emcy{}), bus);  // error reset
      }
      break;
    default: break;
  }
  if (state_ == DriveState::kOperationEnabled && before != DriveState::kOperationEnabled) {
    demand_ = pos_;
    target_ = encoder_inc();
    vel_ = 0.0;
  }
  // Profile position: a rising edge of bit 4 takes the target and acknowledges (bit 12).
  if (mode_ == 1) {
    if (state_ == DriveState::kOperationEnabled && new_setpoint_edge) {
      target_ = rx_target_;
      setpoint_ack_ = true;
    }
    if (!(c & cw::kNewSetpoint)) setpoint_ack_ = false;
  }
  // Homing: a rising edge of bit 4 in operation enabled starts the method in 0x6098.
  if (mode_ == 6 && state_ == DriveState::kOperationEnabled && new_setpoint_edge) {
    homing_ = true;
    homed_ = homing_error_ = false;
  }
  if (mode_ == 6 && !(c & cw::kHomingStart)) homing_ = false;  // bit 4 low: the homing stops
  (void)t;
}

void SimulatedDrive::on_frame(const can::Frame& f, double t, can::Bus& bus) noexcept {
  if (silent_ || nmt_ == NmtState::kUnknown) return;
  const auto id = static_cast<std::uint8_t>(cfg_.node_id);
  NmtCommand cmd{};
  if (decode_nmt(f, id, cmd)) {
    switch (cmd) {
      case NmtCommand::kStart: nmt_ = NmtState::kOperational; break;
      case NmtCommand::kStop: nmt_ = NmtState::kStopped; break;
      case NmtCommand::kPreOperational: nmt_ = NmtState::kPreOperational; break;
      case NmtCommand::kResetNode:
        for (int i = 0; i < n_od_; ++i) od_[static_cast<std::size_t>(i)].value = od_[static_cast<std::size_t>(i)].reset_value;
        state_ = persistent_fault_ ? DriveState::kFault : DriveState::kNotReadyToSwitchOn;
        mode_ = 0;
        [[fallthrough]];
      case NmtCommand::kResetComm:
        nmt_ = NmtState::kUnknown;
        boot_at_s_ = t + cfg_.boot_time_s;
        break;
    }
    return;
  }
  std::uint8_t who = 0;
  NmtState ns{};
  if (decode_heartbeat(f, who, ns)) {
    if (who == ((get(od::kConsumerHeartbeat, 1) >> 16) & 0x7F)) last_master_hb_s_ = t;
    return;
  }
  if (f.id == kSyncId && f.len == 0 && !(f.flags & can::Frame::kError)) {
    if (nmt_ != NmtState::kOperational) return;
    if (rx_pending_) {
      rx_pending_ = false;
      apply_controlword(rx_controlword_, t, bus);
      if (mode_ == 8 && state_ == DriveState::kOperationEnabled) {
        target_ = rx_target_;
        demand_ = static_cast<double>(rx_target_);
      }
    }
    if (tpdo_enabled()) send(tpdo1(id, statusword(), encoder_inc()), bus);
    return;
  }
  std::uint16_t c = 0;
  std::int32_t tgt = 0;
  if (decode_rpdo1(f, id, c, tgt)) {
    if (nmt_ != NmtState::kOperational || !rpdo_enabled()) return;
    rx_controlword_ = c;
    rx_target_ = tgt;
    if (get(od::kRpdo1Comm, 2) >= 254) {
      apply_controlword(c, t, bus);
      if (mode_ == 8 && state_ == DriveState::kOperationEnabled) demand_ = static_cast<double>(tgt);
    } else {
      rx_pending_ = true;
    }
    return;
  }
  Sdo r;
  if (!decode_sdo(f, id, false, r)) return;
  if (nmt_ == NmtState::kStopped) return;
  Entry* e = find(r.index, r.sub);
  auto abort = [&](std::uint32_t code) { send(sdo_abort(id, r.index, r.sub, code, true), bus); };
  if (r.kind == SdoKind::kUnsupported) return abort(abort_code::kBadCommand);
  if (e == nullptr) return abort(find(r.index, 0) || find(r.index, 1) ? abort_code::kNoSubindex : abort_code::kNoObject);
  if (r.kind == SdoKind::kUploadRequest) {
    std::uint32_t v = e->value;
    if (r.index == od::kStatusword)
      v = statusword();
    else if (r.index == od::kModesDisplay)
      v = static_cast<std::uint8_t>(mode_);
    else if (r.index == od::kPositionActual)
      v = static_cast<std::uint32_t>(encoder_inc());
    send(sdo_upload_response(id, r.index, r.sub, v, e->size), bus);
    return;
  }
  if (r.kind != SdoKind::kDownloadRequest) return;
  if (!e->writable) return abort(abort_code::kReadOnly);
  if (r.size != 0 && r.size != e->size) return abort(abort_code::kLengthMismatch);
  const bool rpdo_map = r.index == od::kRpdo1Map, tpdo_map = r.index == od::kTpdo1Map;
  if (rpdo_map || tpdo_map) {
    const std::uint32_t cob = get(rpdo_map ? od::kRpdo1Comm : od::kTpdo1Comm, 1);
    if (nmt_ != NmtState::kPreOperational || !(cob & 0x80000000u)) return abort(abort_code::kDeviceState);
    if (r.sub == 0 && r.value > 2) return abort(abort_code::kValueRange);
    if (r.sub > 0 && !is_map_value_allowed(r.value)) return abort(abort_code::kNotMappable);
  }
  if (r.index == od::kModes) {
    const auto m = static_cast<std::int8_t>(r.value & 0xFF);
    if (!(m == 1 || m == 6 || (m == 8 && cfg_.supports_csp))) return abort(abort_code::kValueRange);
    mode_ = m;
    demand_ = pos_;  // a new mode starts where the motor is
    target_ = rx_target_ = encoder_inc();
    homing_ = homing_error_ = false;
  }
  if (r.index == od::kSoftwareLimits && r.sub == 2 &&
      static_cast<std::int32_t>(r.value) <= static_cast<std::int32_t>(get(od::kSoftwareLimits, 1)))
    return abort(abort_code::kValueRange);
  e->value = r.value;
  if (r.index == od::kControlword) apply_controlword(static_cast<std::uint16_t>(r.value), t, bus);
  if (r.index == od::kTargetPosition) rx_target_ = static_cast<std::int32_t>(r.value);
  send(sdo_download_response(id, r.index, r.sub), bus);
}

void SimulatedDrive::step(double t, double dt, can::Bus& bus) noexcept {
  if (nmt_ == NmtState::kUnknown) {
    if (boot_at_s_ >= 0.0 && t >= boot_at_s_) {
      boot_at_s_ = -1.0;
      reset_communication(t);
      nmt_ = NmtState::kPreOperational;
      if (state_ == DriveState::kNotReadyToSwitchOn) state_ = DriveState::kSwitchOnDisabled;
      send(heartbeat(static_cast<std::uint8_t>(cfg_.node_id), NmtState::kBootUp), bus);
    }
    return;
  }
  // Heartbeat producer (0x1017) and consumer (0x1016).
  const std::uint32_t producer_ms = get(od::kProducerHeartbeat, 0);
  if (producer_ms > 0 && t >= next_heartbeat_s_) {
    send(heartbeat(static_cast<std::uint8_t>(cfg_.node_id), nmt_), bus);
    next_heartbeat_s_ = t + units::ms_to_s(producer_ms);
  }
  const std::uint32_t consumer = get(od::kConsumerHeartbeat, 1);
  const double consumer_s = units::ms_to_s(consumer & 0xFFFF);
  if (consumer_s > 0.0 && last_master_hb_s_ >= 0.0 && t - last_master_hb_s_ > consumer_s) {
    last_master_hb_s_ = -1.0;
    fault(0x8130, t, bus);
  }
  // Motion.
  const double qs_decel = get(od::kQuickStopDeceleration, 0) / 60.0 * kIncrementsPerTurn;  // rpm/s -> inc/s^2
  const auto lo = static_cast<double>(static_cast<std::int32_t>(get(od::kSoftwareLimits, 1)));
  const auto hi = static_cast<double>(static_cast<std::int32_t>(get(od::kSoftwareLimits, 2)));
  if (state_ == DriveState::kOperationEnabled && mode_ == 6) {
    home_step(dt);
  } else if (state_ == DriveState::kOperationEnabled) {
    double desired = mode_ == 8 ? demand_ : static_cast<double>(target_);
    limit_active_ = desired < lo || desired > hi;
    desired = std::clamp(desired, lo, hi);
    double vmax = cfg_.max_speed_inc_per_s;
    if (mode_ == 1) vmax = std::min(vmax, get(od::kProfileVelocity, 0) / 60.0 * kIncrementsPerTurn);
    vel_ = std::clamp((desired - pos_) / std::max(cfg_.lag_time_constant_s, dt), -vmax, vmax);
    pos_ += vel_ * dt;
    target_reached_ = std::abs(desired - pos_) < 2.0;
    const double window = get(od::kFollowingWindow, 0);
    following_error_ = mode_ == 8 && std::abs(desired - pos_) > window;
    if (following_error_) {
      ++following_faults_;
      fault(0x8611, t, bus);
    }
  } else if (state_ == DriveState::kQuickStopActive) {
    const double dv = qs_decel * dt;
    vel_ = std::abs(vel_) <= dv ? 0.0 : vel_ - std::copysign(dv, vel_);
    pos_ += vel_ * dt;
    target_reached_ = vel_ == 0.0;
  } else {
    vel_ = 0.0;
  }
}

void SimulatedDrive::home_step(double dt) noexcept {
  vel_ = 0.0;
  if (!homing_) return;
  const auto method = static_cast<std::int8_t>(get(od::kHomingMethod, 0) & 0xFF);
  const auto offset = static_cast<double>(static_cast<std::int32_t>(get(od::kHomeOffset, 0)));
  auto attained_here = [&] {  // the counter reads the home offset where the motor is now
    shift_ += pos_ - offset;
    pos_ = demand_ = offset;
    target_ = rx_target_ = encoder_inc();
    homing_ = false;
    homed_ = true;
  };
  if (method == homing::kCurrentPosition || method == 35) return attained_here();  // 35: the number before CiA 402-2 v4
  if (method == homing::kNegativeLimitSwitch || method == homing::kPositiveLimitSwitch) {
    const double sw_inc = method == homing::kNegativeLimitSwitch ? cfg_.negative_switch_inc : cfg_.positive_switch_inc;
    if (std::isnan(sw_inc)) return;                                              // no switch: it searches until the master's timeout
    const double speed = get(od::kHomingSpeeds, 1) / 60.0 * kIncrementsPerTurn;  // rpm -> inc/s
    const double here = pos_ + shift_, dir = method == homing::kNegativeLimitSwitch ? -1.0 : 1.0;
    const double step = std::min(speed * dt, std::abs(sw_inc - here));
    vel_ = dir * speed;
    pos_ += dir * step;
    if (std::abs(sw_inc - (pos_ + shift_)) < 0.5) attained_here(), vel_ = 0.0;
    return;
  }
  homing_ = false;  // a method this drive does not have
  homing_error_ = true;
}

}  // namespace pbn::canopen
