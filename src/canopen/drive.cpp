#include "pbn/canopen/drive.hpp"
#include "pbn/units.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace pbn::canopen {

std::int32_t ActuatorUnits::to_increments(double m) const noexcept {
  const double v = std::round(polarity * m * increments_per_m());
  if (!(v > -2147483647.0)) return -2147483647;
  if (!(v < 2147483647.0)) return 2147483647;
  return static_cast<std::int32_t>(v);
}

const char* to_string(LinkPhase p) noexcept {
  switch (p) {
    case LinkPhase::kWaitBoot: return "wait-boot";
    case LinkPhase::kConfigure: return "configure";
    case LinkPhase::kStart: return "start";
    case LinkPhase::kEnable: return "enable";
    case LinkPhase::kHoming: return "homing";
    case LinkPhase::kOperational: return "operational";
    case LinkPhase::kQuickStop: return "quick-stop";
    case LinkPhase::kFaultReset: return "fault-reset";
    case LinkPhase::kFault: return "fault";
    case LinkPhase::kFailed: return "failed";
    case LinkPhase::kRelease: return "release";
    case LinkPhase::kReleased: return "released";
  }
  return "?";
}

const char* to_string(DriveFault f) noexcept {
  switch (f) {
    case DriveFault::kNone: return "none";
    case DriveFault::kBootTimeout: return "boot-timeout";
    case DriveFault::kSdoAbort: return "sdo-abort";
    case DriveFault::kSdoTimeout: return "sdo-timeout";
    case DriveFault::kReadBack: return "read-back-mismatch";
    case DriveFault::kModeUnsupported: return "mode-unsupported";
    case DriveFault::kEnableTimeout: return "enable-timeout";
    case DriveFault::kDriveFault: return "drive-fault";
    case DriveFault::kHeartbeatLost: return "heartbeat-lost";
    case DriveFault::kFeedbackLost: return "feedback-lost";
    case DriveFault::kResetFailed: return "fault-reset-failed";
    case DriveFault::kBusOff: return "bus-off";
    case DriveFault::kTxQueueFull: return "tx-queue-full";
    case DriveFault::kReleaseFailed: return "release-failed";
    case DriveFault::kHomingFailed: return "homing-failed";
  }
  return "?";
}

namespace {
void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}
std::uint32_t u32(double v) { return static_cast<std::uint32_t>(std::lround(v)); }
}  // namespace

void DriveLink::add(Step::Kind k, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size, const char* what,
                    std::uint32_t mask, const char* mismatch) {
  if (n_steps_ >= kMaxSteps) throw std::logic_error("DriveLink: too many SDO steps");
  steps_[static_cast<std::size_t>(n_steps_++)] = Step{k, index, sub, size, value, mask, what, mismatch};
}

void DriveLink::configure(const DriveConfig& d, const MasterConfig& m) {
  const std::string n = "drives.node " + std::to_string(d.node_id) + ": ";
  require(valid_node(d.node_id), "drives.node_ids: " + std::to_string(d.node_id) + " is out of range: allowed [1, 127]");
  require(valid_node(m.master_node_id) && m.master_node_id != d.node_id,
          "can.master_node_id = " + std::to_string(m.master_node_id) + " must be in [1, 127] and differ from every drive");
  require(d.units.counts_per_turn >= 1 && d.units.counts_per_turn <= 1e6, n + "drives.encoder_counts_per_turn must be in [1, 1e6]");
  require(d.units.gear_ratio >= 1 && d.units.gear_ratio <= 1000, n + "drives.gear_ratio must be in [1, 1000]");
  require(d.units.lead_m >= 1e-5 && d.units.lead_m <= 0.05, n + "drives.lead_mm must be in [0.01, 50] mm");
  require(d.units.polarity == 1 || d.units.polarity == -1, n + "drives.polarity must be 1 or -1");
  {
    char b[200];
    std::snprintf(b, sizeof b, "%.3g", d.units.increments_per_m() * 1e-3);
    require(d.units.increments_per_m() >= 1e3,
            n + "1 mm of travel is " + b +
                " increments (4 x drives.encoder_counts_per_turn x gear ratio for a motor encoder / drives.lead_mm): at least 1 is "
                "required; check drives.encoder_location, drives.encoder_counts_per_turn and drives.lead_mm");
  }
  require(d.min_position_m < d.max_position_m, n + "drives.min_position_mm must be below drives.max_position_mm");
  require(std::abs(d.max_position_m) * d.units.increments_per_m() < 2e9 && std::abs(d.min_position_m) * d.units.increments_per_m() < 2e9,
          n + "the software limits exceed the drive's 32-bit position range");
  require(d.max_speed_mps > 0 && d.max_speed_mps <= 0.05, n + "drives.max_speed_mm_s must be in (0, 50] mm/s");
  require(d.acceleration_mps2 > 0 && d.acceleration_mps2 <= 10, n + "drives.acceleration_mm_s2 must be in (0, 10000] mm/s^2");
  require(d.quick_stop_deceleration_mps2 > 0 && d.quick_stop_deceleration_mps2 <= 10,
          n + "drives.quick_stop_deceleration_mm_s2 must be in (0, 10000] mm/s^2");
  require(d.following_window_m > 0 && d.following_window_m <= 0.01, n + "drives.following_window_mm must be in (0, 10] mm");
  require(d.homing_method == homing::kNone || d.homing_method == homing::kCurrentPosition ||
              d.homing_method == homing::kNegativeLimitSwitch || d.homing_method == homing::kPositiveLimitSwitch,
          n + "drives.homing: method " + std::to_string(d.homing_method) + " is not one pbn runs (0 none, 17, 18, 37)");
  require(d.homing_speed_mps > 0 && d.homing_speed_mps <= d.max_speed_mps && d.homing_zero_speed_mps > 0 &&
              d.homing_zero_speed_mps <= d.homing_speed_mps,
          n + "drives.homing_speed_mm_s must be in (0, drives.max_speed_mm_s] and drives.homing_zero_speed_mm_s in (0, homing_speed_mm_s]");
  require(d.homing_acceleration_mps2 > 0 && d.homing_acceleration_mps2 <= d.acceleration_mps2,
          n + "drives.homing_acceleration_mm_s2 must be in (0, drives.acceleration_mm_s2]");
  require(d.homing_timeout_s >= 0.1 && d.homing_timeout_s <= 600, n + "drives.homing_timeout_s must be in [0.1, 600] s");
  require(m.drive_heartbeat_s >= 0.005 && m.drive_heartbeat_s <= 1.0, "can.drive_heartbeat_ms must be in [5, 1000] ms");
  require(m.master_heartbeat_s >= 0.005 && m.master_heartbeat_s <= 1.0, "can.master_heartbeat_ms must be in [5, 1000] ms");
  require(m.consumer_timeout_s > 1.5 * m.master_heartbeat_s && m.consumer_timeout_s <= 5.0,
          "can.consumer_timeout_ms must exceed 1.5 x can.master_heartbeat_ms and be at most 5000 ms");
  require(m.heartbeat_loss_factor >= 1.5 && m.heartbeat_loss_factor <= 10, "can.heartbeat_loss_factor must be in [1.5, 10]");
  require(m.sdo_timeout_s >= 0.001 && m.sdo_timeout_s <= 5.0, "can.sdo_timeout_ms must be in [1, 5000] ms");
  require(m.sdo_attempts >= 1 && m.sdo_attempts <= 10, "can.sdo_attempts must be in [1, 10]");
  require(m.boot_attempts >= 1 && m.boot_attempts <= 10, "can.boot_attempts must be in [1, 10]");
  require(m.boot_timeout_s >= 0.01 && m.boot_timeout_s <= 60, "can.boot_timeout_s must be in [0.01, 60] s");
  require(m.enable_timeout_s >= 0.01 && m.enable_timeout_s <= 60, "can.enable_timeout_s must be in [0.01, 60] s");
  require(m.feedback_timeout_cycles >= 1 && m.feedback_timeout_cycles <= 100, "can.feedback_timeout_cycles must be in [1, 100]");
  require(m.sync_period_s >= 0.001 && m.sync_period_s <= 0.1, "can.cycle_hz must be in [10, 1000] Hz");
  cfg_ = d;
  master_ = m;
  n_steps_ = 0;
  const std::uint8_t id = node();
  const ActuatorUnits& u = d.units;
  const auto mode = static_cast<std::uint8_t>(d.mode);
  // docs/canopen.md lists this sequence with the reasons.
  add(Step::kRead, od::kIdentity, 1, d.vendor_id, 4, "identity vendor-ID 0x1018:01", d.vendor_id != 0 ? 0xFFFFFFFFu : 0u,
      "another vendor's device than drives.vendor_id");
  add(Step::kRead, od::kIdentity, 2, d.product_code, 4, "identity product code 0x1018:02", d.product_code != 0 ? 0xFFFFFFFFu : 0u,
      "another product than drives.product_code");
  add(Step::kRead, od::kSupportedModes, 0, 1u << (mode - 1), 4, "supported drive modes 0x6502", 1u << (mode - 1),
      d.mode == Mode::kCyclicSynchronousPosition ? "no cyclic synchronous position (mode 8); set drives.mode = \"ppm\" for an EPOS2"
                                                 : "no profile position (mode 1)");
  add(Step::kWrite, od::kProducerHeartbeat, 0, u32(units::s_to_ms(m.drive_heartbeat_s)), 2, "producer heartbeat time 0x1017");
  add(Step::kWrite, od::kConsumerHeartbeat, 1,
      (static_cast<std::uint32_t>(m.master_node_id) << 16) | u32(units::s_to_ms(m.consumer_timeout_s)), 4,
      "consumer heartbeat time 0x1016:01");
  add(Step::kWrite, od::kModes, 0, mode, 1, "modes of operation 0x6060");
  add(Step::kRead, od::kModesDisplay, 0, mode, 1, "modes of operation display 0x6061", 0xFF, "the drive did not take 0x6060");
  add(Step::kWrite, od::kProfileVelocity, 0, u32(u.to_rpm(d.max_speed_mps)), 4, "profile velocity 0x6081");
  add(Step::kWrite, od::kProfileAcceleration, 0, u32(u.to_rpm(d.acceleration_mps2)), 4, "profile acceleration 0x6083");
  add(Step::kWrite, od::kProfileDeceleration, 0, u32(u.to_rpm(d.acceleration_mps2)), 4, "profile deceleration 0x6084");
  add(Step::kWrite, od::kQuickStopDeceleration, 0, u32(u.to_rpm(d.quick_stop_deceleration_mps2)), 4, "quick-stop deceleration 0x6085");
  add(Step::kWrite, od::kFollowingWindow, 0, u32(d.following_window_m * u.increments_per_m()), 4, "following error window 0x6065");
  // In increments the limits swap when the polarity is -1 (0x607D:01 must stay below :02).
  const std::int32_t lim_a = u.to_increments(d.min_position_m), lim_b = u.to_increments(d.max_position_m);
  add(Step::kWrite, od::kSoftwareLimits, 1, static_cast<std::uint32_t>(std::min(lim_a, lim_b)), 4, "software position limit min 0x607D:01");
  add(Step::kWrite, od::kSoftwareLimits, 2, static_cast<std::uint32_t>(std::max(lim_a, lim_b)), 4, "software position limit max 0x607D:02");
  if (d.homing_method != homing::kNone) {  // docs/canopen.md, Homing
    add(Step::kRead, od::kSupportedModes, 0, 1u << 5, 4, "supported drive modes 0x6502", 1u << 5,
        "no homing mode (6); set drives.homing = \"none\" and home the drive by other means");
    add(Step::kWrite, od::kHomingMethod, 0, static_cast<std::uint8_t>(d.homing_method), 1, "homing method 0x6098");
    add(Step::kWrite, od::kHomeOffset, 0, 0, 4, "home offset 0x607C = 0 (the counter reads 0 at home)");
    add(Step::kWrite, od::kHomingSpeeds, 1, u32(u.to_rpm(d.homing_speed_mps)), 4, "homing speed (switch search) 0x6099:01");
    add(Step::kWrite, od::kHomingSpeeds, 2, u32(u.to_rpm(d.homing_zero_speed_mps)), 4, "homing speed (zero search) 0x6099:02");
    add(Step::kWrite, od::kHomingAcceleration, 0, u32(u.to_rpm(d.homing_acceleration_mps2)), 4, "homing acceleration 0x609A");
  }
  homing_steps_[0] = Step{
      Step::kWrite, od::kModes, 0, 1, static_cast<std::uint32_t>(Mode::kHoming), 0xFFFFFFFFu, "modes of operation 0x6060 = 6 (homing)", ""};
  homing_steps_[1] = Step{Step::kRead,
                          od::kModesDisplay,
                          0,
                          1,
                          static_cast<std::uint32_t>(Mode::kHoming),
                          0xFF,
                          "modes of operation display 0x6061",
                          "the drive did not take homing mode"};
  homing_steps_[2] = Step{Step::kWrite, od::kModes, 0, 1, mode, 0xFFFFFFFFu, "modes of operation 0x6060 (back to the cyclic mode)", ""};
  homing_steps_[3] = Step{Step::kRead,
                          od::kModesDisplay,
                          0,
                          1,
                          mode,
                          0xFF,
                          "modes of operation display 0x6061",
                          "the drive did not go back to the cyclic mode"};
  if (d.mode == Mode::kCyclicSynchronousPosition) {
    add(Step::kWrite, od::kInterpolationPeriod, 1, u32(units::s_to_ms(m.sync_period_s)), 1, "interpolation period 0x60C2:01");
    add(Step::kWrite, od::kInterpolationPeriod, 2, 0xFD, 1, "interpolation period index 0x60C2:02");
  }
  const std::uint32_t rpdo = kRpdo1Base + id, tpdo = kTpdo1Base + id;
  add(Step::kWrite, od::kRpdo1Comm, 1, 0x80000000u | rpdo, 4, "RPDO1 COB-ID 0x1400:01 (disable)");
  add(Step::kWrite, od::kRpdo1Map, 0, 0, 1, "RPDO1 mapping count 0x1600:00 = 0");
  add(Step::kWrite, od::kRpdo1Map, 1, 0x60400010u, 4, "RPDO1 mapping 0x1600:01 = controlword");
  add(Step::kWrite, od::kRpdo1Map, 2, 0x607A0020u, 4, "RPDO1 mapping 0x1600:02 = target position");
  add(Step::kWrite, od::kRpdo1Map, 0, 2, 1, "RPDO1 mapping count 0x1600:00 = 2");
  add(Step::kWrite, od::kRpdo1Comm, 2, 1, 1, "RPDO1 transmission type 0x1400:02 = 1 (synchronous)");
  add(Step::kWrite, od::kRpdo1Comm, 1, rpdo, 4, "RPDO1 COB-ID 0x1400:01 (enable)");
  add(Step::kWrite, od::kTpdo1Comm, 1, 0x80000000u | tpdo, 4, "TPDO1 COB-ID 0x1800:01 (disable)");
  add(Step::kWrite, od::kTpdo1Map, 0, 0, 1, "TPDO1 mapping count 0x1A00:00 = 0");
  add(Step::kWrite, od::kTpdo1Map, 1, 0x60410010u, 4, "TPDO1 mapping 0x1A00:01 = statusword");
  add(Step::kWrite, od::kTpdo1Map, 2, 0x60640020u, 4, "TPDO1 mapping 0x1A00:02 = position actual value");
  add(Step::kWrite, od::kTpdo1Map, 0, 2, 1, "TPDO1 mapping count 0x1A00:00 = 2");
  add(Step::kWrite, od::kTpdo1Comm, 2, 1, 1, "TPDO1 transmission type 0x1800:02 = 1 (every SYNC)");
  add(Step::kWrite, od::kTpdo1Comm, 1, tpdo, 4, "TPDO1 COB-ID 0x1800:01 (enable)");
  st_ = DriveStatus{};
}

void DriveLink::enter(LinkPhase p, double t) noexcept {
  st_.phase = p;
  phase_t_ = t;
}

void DriveLink::failf(DriveFault f, const char* fmt, ...) noexcept {
  if (st_.fault == DriveFault::kNone) {
    st_.fault = f;
    va_list ap;
    va_start(ap, fmt);
    st_.message.vset_prefixed("node %d: ", cfg_.node_id, fmt, ap);  // recorded; formatted off the real-time path
    va_end(ap);
  }
  const bool boot = st_.phase == LinkPhase::kWaitBoot || st_.phase == LinkPhase::kConfigure || st_.phase == LinkPhase::kStart ||
                    st_.phase == LinkPhase::kEnable;
  st_.phase = boot && f != DriveFault::kDriveFault ? LinkPhase::kFailed : LinkPhase::kFault;
}

void DriveLink::fail(DriveFault f, const char* what) noexcept { failf(f, "%s", what); }

void DriveLink::send(const can::Frame& f, can::Bus& bus) noexcept {
  const can::SendStatus s = bus.send(f);
  if (s == can::SendStatus::kQueueFull) failf(DriveFault::kTxQueueFull, "CAN TX queue full (ENOBUFS) on %s", "the bus");
}

void DriveLink::begin(double t) noexcept {
  st_ = DriveStatus{};
  boot_seen_ = start_sent_ = reset_sent_ = ppm_pending_ = quick_stop_ = enable_begun_ = homed_ = false;
  homing_stage_ = homing_feedbacks_ = 0;
  step_ = 0;
  step_sent_ = false;
  attempts_ = 1;
  reset_stage_ = 0;
  cycles_without_feedback_ = 0;
  enter(LinkPhase::kWaitBoot, t);
}

void DriveLink::send_step(double t, can::Bus& bus) noexcept {
  const Step& s = step();
  send(s.kind == Step::kWrite ? sdo_download_request(node(), s.index, s.sub, s.value, s.size) : sdo_upload_request(node(), s.index, s.sub),
       bus);
  step_sent_ = true;
  step_t_ = t;
}

void DriveLink::on_frame(const can::Frame& f, double t) noexcept {
  std::uint8_t who = 0;
  NmtState ns{};
  if (decode_heartbeat(f, who, ns)) {
    if (who != node()) return;
    if (ns == NmtState::kBootUp && st_.phase != LinkPhase::kWaitBoot && st_.phase != LinkPhase::kFailed && st_.phase != LinkPhase::kFault)
      failf(DriveFault::kDriveFault, "rebooted unexpectedly (boot-up message in phase %s)", to_string(st_.phase));
    st_.nmt = ns;
    st_.last_heartbeat_s = t;
    if (st_.phase == LinkPhase::kWaitBoot) boot_seen_ = true;
    return;
  }
  std::uint16_t sw = 0;
  std::int32_t pos = 0;
  if (decode_tpdo1(f, node(), sw, pos)) {
    st_.standstill = (st_.feedback_valid && pos == st_.position_inc) ? st_.standstill + 1 : 0;
    st_.statusword = sw;
    st_.position_inc = pos;
    st_.position_m = cfg_.units.to_m(pos);
    st_.state = decode_statusword(sw);
    st_.last_feedback_s = t;
    st_.feedback_valid = true;
    feedback_this_cycle_ = true;
    if (st_.phase == LinkPhase::kHoming && homing_stage_ == 1 && (st_.controlword & cw::kHomingStart)) ++homing_feedbacks_;
    const bool supervising =
        st_.phase == LinkPhase::kOperational || st_.phase == LinkPhase::kQuickStop || st_.phase == LinkPhase::kHoming ||
        (st_.phase == LinkPhase::kEnable && st_.state != DriveState::kFault && st_.state != DriveState::kFaultReactionActive);
    if (supervising && (sw & sw::kFault) && st_.phase != LinkPhase::kEnable)
      failf(DriveFault::kDriveFault, "drive fault (statusword 0x%04X, %s; last EMCY 0x%04X %s)", sw, to_string(st_.state), st_.last_emcy,
            emcy_text(st_.last_emcy));
    return;
  }
  Emcy e;
  if (decode_emcy(f, who, e)) {
    if (who != node()) return;
    ++st_.emcy_count;
    if (e.code != 0) {
      st_.last_emcy = e.code;
      // Before the enable sequence (boot, configure, start) nothing can move, and an EMCY may
      // belong to the session before the master's NMT reset (a consumer that timed out when the
      // last master stopped): kept, not a fault; a fault the drive still has is reset, or
      // reported with this EMCY, by the enable sequence.
      const bool before_enable = st_.phase == LinkPhase::kWaitBoot || st_.phase == LinkPhase::kConfigure || st_.phase == LinkPhase::kStart;
      if (st_.phase != LinkPhase::kFaultReset && st_.phase != LinkPhase::kFailed && !before_enable)
        failf(DriveFault::kDriveFault, "EMCY 0x%04X (%s), error register 0x%02X", e.code, emcy_text(e.code), e.reg);
    }
    return;
  }
  Sdo r;
  if (!decode_sdo(f, node(), true, r)) return;
  if (st_.phase == LinkPhase::kRelease && step_sent_ && r.index == od::kConsumerHeartbeat && r.sub == 1) {
    if (r.kind == SdoKind::kAbort)
      failf(DriveFault::kReleaseFailed, "release: SDO write 0x1016:01 (heartbeat consumer off) aborted with 0x%08X: %s", r.value,
            sdo_abort_text(r.value));
    else if (r.kind == SdoKind::kDownloadResponse)
      release_acked_ = true;
    return;
  }
  const bool homing_sdo = st_.phase == LinkPhase::kHoming && homing_stage_ != 1;
  if ((st_.phase == LinkPhase::kConfigure || homing_sdo) && step_sent_) {
    const Step& s = step();
    const char* phase = homing_sdo ? "homing" : "configure";
    if (r.index != s.index || r.sub != s.sub) return;  // a late answer to an earlier attempt
    if (r.kind == SdoKind::kAbort) {
      failf(homing_sdo ? DriveFault::kHomingFailed : DriveFault::kSdoAbort, "%s: SDO %s 0x%04X:%02X (%s) aborted with 0x%08X: %s", phase,
            s.kind == Step::kWrite ? "write" : "read", s.index, s.sub, s.what, r.value, sdo_abort_text(r.value));
      return;
    }
    if (s.kind == Step::kWrite && r.kind != SdoKind::kDownloadResponse) return;
    if (s.kind == Step::kRead) {
      if (r.kind != SdoKind::kUploadResponse) return;
      if (s.index == od::kIdentity) (s.sub == 1 ? st_.vendor_id : st_.product_code) = r.value;  // reported
      if ((r.value & s.mask) != (s.value & s.mask)) {
        failf(s.index == od::kSupportedModes ? DriveFault::kModeUnsupported
              : homing_sdo                   ? DriveFault::kHomingFailed
                                             : DriveFault::kReadBack,
              "%s: %s: %s (read 0x%X, expected 0x%X)", phase, s.what, s.mismatch, r.value & s.mask, s.value & s.mask);
        return;
      }
    }
    ++step_;
    step_sent_ = false;
    attempts_ = 1;
    if (!homing_sdo && step_ >= n_steps_) enter(LinkPhase::kStart, t);
    if (homing_sdo && step_ == 2) homing_stage_ = 1, homing_feedbacks_ = 0, phase_t_ = t;  // in mode 6: start the homing
    if (homing_sdo && step_ >= 4) {  // back in the cyclic mode, the counter relative to home
      homed_ = true;
      st_.target_inc = st_.position_inc;
      st_.target_m = st_.position_m;
      ppm_last_target_ = st_.target_inc;
      enter(quick_stop_ ? LinkPhase::kQuickStop : LinkPhase::kOperational, t);
    }
  }
}

void DriveLink::tick(double t, can::Bus& bus) noexcept {
  const double waited = t - phase_t_;
  // Heartbeat supervision once the drive produces it at the configured period.
  if (st_.phase == LinkPhase::kStart || st_.phase == LinkPhase::kEnable || st_.phase == LinkPhase::kHoming ||
      st_.phase == LinkPhase::kOperational || st_.phase == LinkPhase::kQuickStop || st_.phase == LinkPhase::kFaultReset ||
      st_.phase == LinkPhase::kRelease) {
    const double limit = master_.heartbeat_loss_factor * master_.drive_heartbeat_s;
    if (st_.last_heartbeat_s >= 0.0 && t - st_.last_heartbeat_s > limit)
      failf(DriveFault::kHeartbeatLost, "heartbeat lost (none for %.3f s; period %.3f s, limit %.3f s)", t - st_.last_heartbeat_s,
            master_.drive_heartbeat_s, limit);
  }
  switch (st_.phase) {
    case LinkPhase::kWaitBoot:
      if (!boot_seen_ && !reset_sent_) {
        // A drive that is already up answers NMT reset communication with a prompt boot-up.
        send(nmt(NmtCommand::kResetComm, node()), bus);
        reset_sent_ = true;
        phase_t_ = t;
      }
      if (boot_seen_) {
        send(nmt(NmtCommand::kPreOperational, node()), bus);
        step_ = 0;
        step_sent_ = false;
        attempts_ = 1;
        enter(LinkPhase::kConfigure, t);
      } else if (waited > master_.boot_timeout_s) {
        if (attempts_ >= master_.boot_attempts) {
          failf(DriveFault::kBootTimeout, "boot: no boot-up or heartbeat within %.1f s (%d attempts, NMT reset node between them)",
                master_.boot_timeout_s, attempts_);
        } else {
          ++attempts_;
          send(nmt(NmtCommand::kResetNode, node()), bus);
          phase_t_ = t;
        }
      }
      break;
    case LinkPhase::kConfigure: tick_steps(t, bus, "configure"); break;
    case LinkPhase::kHoming: tick_homing(t, bus); break;
    case LinkPhase::kStart:
      if (!start_sent_) {
        send(nmt(NmtCommand::kStart, node()), bus);
        start_sent_ = true;
        phase_t_ = t;
      } else if (st_.nmt == NmtState::kOperational) {
        cycles_without_feedback_ = 0;
        st_.feedback_valid = false;
        enable_begun_ = true;
        enter(LinkPhase::kEnable, t);
      } else if (waited > master_.boot_timeout_s) {
        failf(DriveFault::kBootTimeout, "start: still %s %.1f s after NMT start", to_string(st_.nmt), waited);
      }
      break;
    case LinkPhase::kEnable:
      if (st_.feedback_valid && st_.state == DriveState::kOperationEnabled) {
        st_.target_inc = st_.position_inc;
        st_.target_m = st_.position_m;
        ppm_last_target_ = st_.target_inc;
        const bool home = cfg_.homing_method != homing::kNone && !homed_ && !quick_stop_;  // once a run: not after a fault reset
        if (home) step_ = 0, step_sent_ = false, attempts_ = 1, homing_stage_ = 0;
        enter(quick_stop_ ? LinkPhase::kQuickStop : home ? LinkPhase::kHoming : LinkPhase::kOperational, t);
      } else if (waited > master_.enable_timeout_s) {
        failf(DriveFault::kEnableTimeout, "enable: %s %.1f s after the CiA 402 sequence began (statusword 0x%04X; last EMCY 0x%04X %s)",
              st_.feedback_valid ? to_string(st_.state) : "no TPDO feedback", waited, st_.statusword, st_.last_emcy,
              emcy_text(st_.last_emcy));
      }
      break;
    case LinkPhase::kRelease:
      if (release_acked_) {
        send(nmt(NmtCommand::kPreOperational, node()), bus);
        enter(LinkPhase::kReleased, t);
      } else if (waited > master_.enable_timeout_s) {
        failf(DriveFault::kReleaseFailed, "release: %s %.1f s after the disable (statusword 0x%04X; the heartbeat consumer %s)",
              st_.feedback_valid ? to_string(st_.state) : "no TPDO feedback", waited, st_.statusword,
              step_sent_ ? "write 0x1016:01 unanswered" : "not yet written");
      } else if (st_.feedback_valid && (st_.state == DriveState::kSwitchOnDisabled || st_.state == DriveState::kFault) &&
                 (!step_sent_ || t - step_t_ > master_.sdo_timeout_s)) {           // disabled, or in its own fault
        send(sdo_download_request(node(), od::kConsumerHeartbeat, 1, 0, 4), bus);  // 0: the consumer is off
        step_sent_ = true;
        step_t_ = t;
      }
      break;
    case LinkPhase::kFaultReset:
      if (reset_stage_ >= 3 && st_.feedback_valid && !(st_.statusword & sw::kFault)) {
        st_.fault = DriveFault::kNone;
        st_.message.clear();
        reset_stage_ = 0;
        enter(LinkPhase::kEnable, t);
      } else if (waited > master_.enable_timeout_s) {
        reset_stage_ = 0;
        st_.fault = DriveFault::kNone;
        failf(DriveFault::kResetFailed,
              "fault reset: the fault bit is still set %.1f s after the rising edge (statusword 0x%04X, EMCY 0x%04X %s)", waited,
              st_.statusword, st_.last_emcy, emcy_text(st_.last_emcy));
        st_.phase = LinkPhase::kFault;
      }
      break;
    default: break;
  }
}

void DriveLink::tick_steps(double t, can::Bus& bus, const char* phase) noexcept {
  if (!step_sent_) {
    send_step(t, bus);
  } else if (t - step_t_ > master_.sdo_timeout_s) {
    const Step& s = step();
    if (attempts_ >= master_.sdo_attempts) {
      failf(st_.phase == LinkPhase::kHoming ? DriveFault::kHomingFailed : DriveFault::kSdoTimeout,
            "%s: SDO %s 0x%04X:%02X (%s) timed out (%d attempts of %.0f ms)", phase, s.kind == Step::kWrite ? "write" : "read", s.index,
            s.sub, s.what, attempts_, units::s_to_ms(master_.sdo_timeout_s));
    } else {
      ++attempts_;
      ++st_.sdo_retries;
      send_step(t, bus);
    }
  }
}

void DriveLink::tick_homing(double t, can::Bus& bus) noexcept {
  if (homing_stage_ != 1) return tick_steps(t, bus, "homing");
  // Controlword bit 4 is high (cycle()); the statusword counts from the second TPDO after it, so
  // that a bit left from an earlier homing is not taken for this one.
  const std::uint16_t sw = st_.statusword;
  if (homing_feedbacks_ >= 2 && (sw & sw::kHomingError)) {
    failf(DriveFault::kHomingFailed, "homing: method %d ended in a homing error (statusword 0x%04X)", cfg_.homing_method, sw);
  } else if (homing_feedbacks_ >= 2 && (sw & sw::kHomingAttained) && (sw & sw::kTargetReached)) {
    homing_stage_ = 2;  // homed: back to the cyclic mode (steps 2-3)
    step_sent_ = false;
    attempts_ = 1;
  } else if (t - phase_t_ > cfg_.homing_timeout_s) {
    failf(DriveFault::kHomingFailed, "homing: method %d not attained within %.1f s (drives.homing_timeout_s; statusword 0x%04X)",
          cfg_.homing_method, cfg_.homing_timeout_s, sw);
  }
}

void DriveLink::cycle(double t, can::Bus& bus) noexcept {
  (void)t;
  const LinkPhase p = st_.phase;
  if (p != LinkPhase::kEnable && p != LinkPhase::kHoming && p != LinkPhase::kOperational && p != LinkPhase::kQuickStop &&
      p != LinkPhase::kFaultReset && p != LinkPhase::kFault && p != LinkPhase::kRelease)
    return;
  if (p == LinkPhase::kFault && st_.nmt != NmtState::kOperational) return;
  // Feedback supervision: TPDO1 comes after every SYNC.
  if (p == LinkPhase::kOperational || p == LinkPhase::kHoming || p == LinkPhase::kQuickStop || p == LinkPhase::kRelease) {
    cycles_without_feedback_ = feedback_this_cycle_ ? 0 : cycles_without_feedback_ + 1;
    if (cycles_without_feedback_ > master_.feedback_timeout_cycles)
      failf(DriveFault::kFeedbackLost, "TPDO1 feedback missing for %d SYNC cycles", cycles_without_feedback_);
  }
  feedback_this_cycle_ = false;
  std::uint16_t c = cw::kEnableOperation;
  std::int32_t target = st_.target_inc;
  switch (st_.phase) {
    case LinkPhase::kEnable:
      target = st_.position_inc;  // nothing jumps while enabling
      if (!st_.feedback_valid)
        c = cw::kDisableVoltage;
      else
        switch (st_.state) {
          case DriveState::kFault:
          case DriveState::kFaultReactionActive:
            c = (st_.controlword & cw::kFaultReset) ? cw::kDisableVoltage : cw::kFaultReset;  // rising edges until it clears
            break;
          case DriveState::kSwitchOnDisabled: c = cw::kShutdown; break;
          case DriveState::kReadyToSwitchOn: c = cw::kSwitchOn; break;
          case DriveState::kSwitchedOn:
          case DriveState::kOperationEnabled: c = cw::kEnableOperation; break;
          default: c = cw::kDisableVoltage; break;  // quick stop active and anything unknown: back to the start
        }
      break;
    case LinkPhase::kOperational:
      if (cfg_.mode == Mode::kProfilePosition) {
        // Profile position: new set-point (bit 4) with change immediately (bit 5) until the drive
        // acknowledges (statusword bit 12), then bit 4 low before the next set-point.
        if (ppm_pending_) {
          if (st_.statusword & sw::kSetpointAck) {
            ppm_pending_ = false;
            c = cw::kEnableOperation | cw::kChangeImmediately;
          } else {
            c = cw::kEnableOperation | cw::kNewSetpoint | cw::kChangeImmediately;
          }
          target = ppm_last_target_;
        } else if (target != ppm_last_target_ && !(st_.statusword & sw::kSetpointAck)) {
          ppm_pending_ = true;
          ppm_last_target_ = target;
          c = cw::kEnableOperation | cw::kNewSetpoint | cw::kChangeImmediately;
        } else {
          c = cw::kEnableOperation | cw::kChangeImmediately;
          target = ppm_last_target_;
        }
      }
      break;
    case LinkPhase::kHoming:  // the drive ignores the target in mode 6; it holds the position in the cyclic mode
      target = st_.position_inc;
      c = homing_stage_ == 1 ? cw::kEnableOperation | cw::kHomingStart : cw::kEnableOperation;
      break;
    case LinkPhase::kQuickStop:
    case LinkPhase::kFault:
      c = cw::kQuickStop;
      target = st_.position_inc;
      break;
    case LinkPhase::kRelease:
      c = cw::kDisableVoltage;
      target = st_.position_inc;
      break;
    case LinkPhase::kFaultReset:
      target = st_.position_inc;
      c = reset_stage_ == 1 ? cw::kDisableVoltage : cw::kFaultReset;
      if (reset_stage_ < 3) ++reset_stage_;
      break;
    default: break;
  }
  st_.controlword = c;
  send(rpdo1(node(), c, target), bus);
}

void DriveLink::set_target(double position_m) noexcept {
  if (st_.phase != LinkPhase::kOperational) return;
  st_.target_m = position_m;
  st_.target_inc = cfg_.units.to_increments(position_m);
}

void DriveLink::hold() noexcept {
  if (st_.phase != LinkPhase::kOperational || !st_.feedback_valid) return;
  st_.target_inc = st_.position_inc;
  st_.target_m = st_.position_m;
}

void DriveLink::quick_stop() noexcept {
  quick_stop_ = true;
  if (st_.phase == LinkPhase::kOperational || st_.phase == LinkPhase::kEnable || st_.phase == LinkPhase::kHoming)
    st_.phase = LinkPhase::kQuickStop;
}

bool DriveLink::request_fault_reset(double t) noexcept {
  if (st_.phase != LinkPhase::kFault || (st_.fault != DriveFault::kDriveFault && st_.fault != DriveFault::kResetFailed)) return false;
  quick_stop_ = false;
  reset_stage_ = 1;
  enter(LinkPhase::kFaultReset, t);
  return true;
}

bool DriveLink::request_reenable(double t) noexcept {
  if (st_.phase != LinkPhase::kQuickStop) return false;
  quick_stop_ = false;
  enter(LinkPhase::kEnable, t);  // quick stop active -> switch on disabled -> ... -> operation enabled
  return true;
}

bool DriveLink::request_release(double t) noexcept {
  const bool own_fault = st_.phase == LinkPhase::kFault &&
                         (st_.fault == DriveFault::kDriveFault || st_.fault == DriveFault::kResetFailed) && st_.feedback_valid &&
                         st_.nmt == NmtState::kOperational;
  if (st_.phase != LinkPhase::kOperational && st_.phase != LinkPhase::kQuickStop && st_.phase != LinkPhase::kEnable &&
      st_.phase != LinkPhase::kHoming && !own_fault)
    return false;
  step_sent_ = release_acked_ = false;
  enter(LinkPhase::kRelease, t);
  return true;
}

bool DriveLink::safe() const noexcept {
  if (!st_.feedback_valid)
    return st_.phase == LinkPhase::kWaitBoot || st_.phase == LinkPhase::kConfigure || st_.phase == LinkPhase::kFailed;
  return st_.state != DriveState::kOperationEnabled && st_.state != DriveState::kUnknown && st_.standstill >= kStandstillFeedbacks;
}

}  // namespace pbn::canopen
