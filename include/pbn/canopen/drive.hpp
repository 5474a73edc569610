#pragma once
// The master's side of one Maxon EPOS4 (or EPOS2) on CANopen: boot (boot-up or heartbeat, NMT,
// SDO configuration with read-back), the CiA 402 power state machine to operation enabled,
// cyclic synchronous position (mode 8: RPDO target + SYNC, TPDO feedback) or profile position
// (mode 1: the set-point handshake, the EPOS2 fallback), heartbeat and feedback supervision,
// EMCY decoding, fault reset as a verified rising edge, and quick stop.
//
// Two-phase: configure() validates and builds the SDO list; on_frame(), tick() and cycle() are
// real-time safe (no allocation, no lock, no exception; messages go to fixed buffers).
// Time is the executive's physical time in seconds. docs/canopen.md describes the sequence.

#include <array>
#include <cstdint>

#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/codec.hpp"
#include "pbn/rt/deferred_text.hpp"

namespace pbn::canopen {

/// Where the position encoder sits: on the motor shaft (before the gear) or on the lead screw.
enum class EncoderLocation : std::uint8_t { kMotor, kLeadScrew };

/// Converts between the lead-screw actuator's travel [m] and the drive's position increments
/// (quadcounts): increments per metre = 4 x encoder counts per turn x (gear ratio for a motor
/// encoder, 1 for one on the lead screw) / lead, with the drive's polarity as the sign.
struct ActuatorUnits {
  double counts_per_turn = 512.0;  ///< encoder counts per turn of its shaft (CPT; 4x for quadcounts)
  double gear_ratio = 19.0;        ///< GP 22 A nominal 19:1 (use the datasheet's exact reduction)
  double lead_m = 0.5e-3;          ///< lead-screw travel per output turn [m]
  EncoderLocation encoder = EncoderLocation::kMotor;
  int polarity = 1;  ///< +1: increasing increments advance the segment; -1: a drive mounted the other way
  /// Increments per metre of travel (positive; the polarity is applied by the conversions).
  double increments_per_m() const noexcept {
    return 4.0 * counts_per_turn * (encoder == EncoderLocation::kMotor ? gear_ratio : 1.0) / lead_m;
  }
  std::int32_t to_increments(double m) const noexcept;
  double to_m(std::int32_t inc) const noexcept { return polarity * static_cast<double>(inc) / increments_per_m(); }
  /// Motor speed [rpm] for an actuator speed [m/s] (EPOS velocity unit: the motor shaft's rpm).
  double to_rpm(double mps) const noexcept { return mps / lead_m * gear_ratio * 60.0; }
};

struct DriveConfig {
  int node_id = 1;
  Mode mode = Mode::kCyclicSynchronousPosition;
  ActuatorUnits units;
  double min_position_m = -0.035;  ///< software limits of the insertion length
  double max_position_m = 0.150;
  double max_speed_mps = 5e-3;  ///< profile velocity, and the guard's speed limit
  double acceleration_mps2 = 0.05;
  double quick_stop_deceleration_mps2 = 0.2;
  double following_window_m = 0.5e-3;  ///< 0x6065: the drive faults beyond this following error
  /// 0x1018:01/02 the drive must report (0: read and reported, not checked).
  std::uint32_t vendor_id = 0, product_code = 0;
  /// CiA 402 homing (mode 6) once a run, after the first enable and before the cyclic mode: the
  /// drive's position counter then reads 0 at home (0x607C home offset = 0), so the software
  /// limits (0x607D, in the same counter) are relative to home. homing::kNone: no homing (the
  /// counter as the drive has it).
  std::int8_t homing_method = homing::kCurrentPosition;  ///< 0x6098
  double homing_speed_mps = 1e-3;                        ///< 0x6099:01, the switch search
  double homing_zero_speed_mps = 0.2e-3;                 ///< 0x6099:02, off the switch
  double homing_acceleration_mps2 = 0.01;                ///< 0x609A
  double homing_timeout_s = 30.0;                        ///< from the start to homing attained
};

struct MasterConfig {
  int master_node_id = 100;            ///< the master's own heartbeat id (drives consume it)
  double master_heartbeat_s = 0.05;    ///< the master's heartbeat period
  double drive_heartbeat_s = 0.05;     ///< 0x1017 producer time written to every drive
  double heartbeat_loss_factor = 3.0;  ///< a heartbeat is lost after this x its period
  double consumer_timeout_s = 0.25;    ///< 0x1016: a drive faults when the master's heartbeat is this late
  double boot_timeout_s = 2.0;         ///< waiting for boot-up or heartbeat, per attempt
  int boot_attempts = 3;               ///< NMT reset node between attempts
  double sdo_timeout_s = 0.1;
  int sdo_attempts = 3;
  double enable_timeout_s = 1.0;    ///< the CiA 402 sequence, and a fault reset's verification
  int feedback_timeout_cycles = 5;  ///< TPDOs missing for this many SYNCs in operation: fault
  double sync_period_s = 0.01;      ///< the CAN cycle (0x60C2 interpolation period)
};

/// kRelease/kReleased: the end of a run (DriveLink::request_release), the drive disabled and left
/// pre-operational with its consumer of the master's heartbeat off.
enum class LinkPhase : std::uint8_t {
  kWaitBoot,
  kConfigure,
  kStart,
  kEnable,
  kHoming,  ///< CiA 402 homing (mode 6), then back to the cyclic mode
  kOperational,
  kQuickStop,
  kFaultReset,
  kFault,
  kFailed,
  kRelease,
  kReleased
};
const char* to_string(LinkPhase p) noexcept;

enum class DriveFault : std::uint8_t {
  kNone,
  kBootTimeout,
  kSdoAbort,
  kSdoTimeout,
  kReadBack,
  kModeUnsupported,
  kEnableTimeout,
  kDriveFault,
  kHeartbeatLost,
  kFeedbackLost,
  kResetFailed,
  kBusOff,
  kTxQueueFull,
  kReleaseFailed,
  kHomingFailed
};
const char* to_string(DriveFault f) noexcept;

/// What a drive's link knows, for the executive and telemetry.
struct DriveStatus {
  LinkPhase phase = LinkPhase::kWaitBoot;
  DriveFault fault = DriveFault::kNone;
  DriveState state = DriveState::kUnknown;
  NmtState nmt = NmtState::kUnknown;
  std::uint16_t statusword = 0, controlword = 0;
  std::int32_t position_inc = 0, target_inc = 0;
  std::uint32_t vendor_id = 0, product_code = 0;  ///< 0x1018:01/02 as the drive reported them in configure
  double position_m = 0.0, target_m = 0.0;
  bool feedback_valid = false;  ///< a TPDO arrived since operation started
  double last_heartbeat_s = -1.0, last_feedback_s = -1.0;
  std::uint16_t last_emcy = 0;
  std::uint32_t emcy_count = 0, sdo_retries = 0;
  int standstill = 0;        ///< consecutive TPDOs with an unchanged position
  rt::DeferredText message;  ///< the first fault, naming the node and the step (recorded, not formatted)
  /// The first fault's text (formats: not for the real-time path).
  std::string describe() const { return message.str(); }
};

class DriveLink {
 public:
  static constexpr int kMaxSteps = 40;
  static constexpr int kStandstillFeedbacks = 3;

  /// Validates (throws std::invalid_argument naming drive.* keys) and builds the SDO sequence.
  void configure(const DriveConfig& drive, const MasterConfig& master);
  const DriveConfig& config() const { return cfg_; }
  std::uint8_t node() const { return static_cast<std::uint8_t>(cfg_.node_id); }

  /// Starts (or restarts) the boot sequence at time t.
  void begin(double t) noexcept;
  /// A received frame (already filtered to this node or broadcast).
  void on_frame(const can::Frame& f, double t) noexcept;
  /// Timeouts, SDO and NMT traffic, the enable sequence. Sends through `bus`.
  void tick(double t, can::Bus& bus) noexcept;
  /// The cyclic RPDO (controlword + target) for this SYNC period; called before SYNC goes out.
  void cycle(double t, can::Bus& bus) noexcept;

  /// Target insertion [m] for the next cycles (operational only; ignored otherwise).
  void set_target(double position_m) noexcept;
  /// Holds the current position (target = last feedback).
  void hold() noexcept;
  /// Quick stop (controlword 0x0002): the drive decelerates at 0x6085 and holds.
  void quick_stop() noexcept;
  /// Fault reset: a rising edge of controlword bit 7, then a check that the fault cleared, then
  /// the enable sequence again. Only from kFault with a drive-side fault (or a reset that failed).
  bool request_fault_reset(double t) noexcept;
  /// Out of a quick stop that was not this drive's own fault: the enable sequence again, at the
  /// position where it stopped (no second homing: the counter keeps home). Only from kQuickStop.
  bool request_reenable(double t) noexcept;
  /// request_fault_reset() or request_reenable() can bring this drive back to operation (or it is
  /// operational): its fault is the drive's own, not the link's (heartbeat, feedback, bus).
  bool recoverable() const noexcept {
    return st_.phase == LinkPhase::kOperational || st_.phase == LinkPhase::kQuickStop ||
           (st_.phase == LinkPhase::kFault && (st_.fault == DriveFault::kDriveFault || st_.fault == DriveFault::kResetFailed));
  }
  /// The run is over and the drive stopped: disable it (controlword 0x0000, "switch on
  /// disabled"), switch its consumer of the master's heartbeat off (0x1016:01 = 0, verified by the
  /// SDO response) and put it in NMT pre-operational, so that the master's heartbeat can end
  /// without faulting the drive. From kOperational, kQuickStop, kEnable or kHoming, and from
  /// kFault when the fault is the drive's own and it still answers (it keeps its fault, and a
  /// heartbeat error is not added to it when the master stops); within enable_timeout_s, else
  /// kReleaseFailed.
  bool request_release(double t) noexcept;
  bool released() const noexcept { return st_.phase == LinkPhase::kReleased; }
  /// pbn never began the CiA 402 enable sequence on this drive (it failed in boot or configure):
  /// the master never gave it a controlword that could enable it.
  bool never_enabled() const noexcept { return !enable_begun_; }
  /// Marks the link faulted from outside (bus-off, TX queue full), with a message.
  void fail(DriveFault f, const char* what) noexcept;

  const DriveStatus& status() const { return st_; }
  bool operational() const { return st_.phase == LinkPhase::kOperational; }
  /// Stopped and not driving: quick stop active or any non-enabled CiA 402 state, and the same
  /// position in the last kStandstillFeedbacks TPDOs (a silent drive is not known safe).
  bool safe() const noexcept;

 private:
  struct Step {
    enum Kind : std::uint8_t { kWrite, kRead } kind = kWrite;
    std::uint16_t index = 0;
    std::uint8_t sub = 0, size = 0;
    std::uint32_t value = 0;
    std::uint32_t mask = 0xFFFFFFFFu;  ///< kRead: the bits that must equal value
    const char* what = "";             ///< the object, for every message about this step
    const char* mismatch = "";         ///< kRead: what a value other than expected means, and what to do
  };
  void add(Step::Kind k, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size, const char* what,
           std::uint32_t mask = 0xFFFFFFFFu, const char* mismatch = "");
  void send_step(double t, can::Bus& bus) noexcept;
  /// The SDO step the link is on: the configure sequence, or the homing one.
  const Step& step() const noexcept {
    return st_.phase == LinkPhase::kHoming ? homing_steps_[static_cast<std::size_t>(step_)] : steps_[static_cast<std::size_t>(step_)];
  }
  /// The SDO steps' timeouts and retries (configure and homing); a name for the messages.
  void tick_steps(double t, can::Bus& bus, const char* phase) noexcept;
  void tick_homing(double t, can::Bus& bus) noexcept;
  void enter(LinkPhase p, double t) noexcept;
  void failf(DriveFault f, const char* fmt, ...) noexcept;
  void send(const can::Frame& f, can::Bus& bus) noexcept;

  DriveConfig cfg_;
  MasterConfig master_;
  std::array<Step, kMaxSteps> steps_{};
  /// Homing: 0x6060 = 6 and its read-back; then, once homed, 0x6060 = the cyclic mode and its read-back.
  std::array<Step, 4> homing_steps_{};
  int n_steps_ = 0, step_ = 0, attempts_ = 0;
  int homing_stage_ = 0;      ///< 0: into mode 6 (steps 0-1), 1: homing (controlword bit 4), 2: back (steps 2-3)
  int homing_feedbacks_ = 0;  ///< TPDOs since controlword bit 4 went out
  bool homed_ = false;        ///< homed since begin(): a fault reset's enable goes straight to the cyclic mode
  bool step_sent_ = false;
  bool release_acked_ = false;  ///< kRelease: the drive answered the 0x1016:01 write
  bool enable_begun_ = false;   ///< kEnable was entered since begin()
  double step_t_ = 0.0, phase_t_ = 0.0;
  DriveStatus st_;
  bool boot_seen_ = false, start_sent_ = false, reset_sent_ = false, ppm_pending_ = false, quick_stop_ = false;
  int reset_stage_ = 0;
  int cycles_without_feedback_ = 0;
  bool feedback_this_cycle_ = false;
  std::int32_t ppm_last_target_ = 0;
};

}  // namespace pbn::canopen
