#pragma once
// A simulated Maxon EPOS4 node for pbn-virtual-bench and the tests: NMT with boot-up and
// heartbeat, expedited SDO on the object dictionary pbn configures (with aborts for unknown
// objects, read-only writes, wrong lengths, mapping outside pre-operational), the CiA 402 power
// state machine, cyclic synchronous position (targets latched at SYNC), profile position
// (set-point handshake) and homing (mode 6: method 37, the current position, and the limit-switch
// methods 17/18 when a switch is placed) with a following lag, speed limit and software limits, encoder
// quantisation, following-error and heartbeat-consumer supervision with EMCY, and injectable
// faults. Time is physical seconds.

#include <array>
#include <cstdint>
#include <limits>

#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/codec.hpp"

namespace pbn::canopen {

struct SimulatedDriveConfig {
  int node_id = 1;
  bool supports_csp = true;            ///< false: an EPOS2 (profile position only)
  double boot_time_s = 0.05;           ///< from power-on or NMT reset to the boot-up message
  double lag_time_constant_s = 0.004;  ///< position loop: first-order lag toward the demand
  double max_speed_inc_per_s = 4e6;    ///< hardware speed limit
  double initial_position_inc = 0.0;
  std::uint32_t vendor_id = 0x000000FBu;  ///< 0x1018:01 (Maxon's CiA vendor-ID)
  std::uint32_t product_code = 0;         ///< 0x1018:02 (the simulator's; not a Maxon product code)
  /// Where the limit switches are, in the motor's physical increments (NaN: none; homing on a
  /// missing switch runs into the homing timeout of the master).
  double negative_switch_inc = std::numeric_limits<double>::quiet_NaN();
  double positive_switch_inc = std::numeric_limits<double>::quiet_NaN();
};

class SimulatedDrive {
 public:
  explicit SimulatedDrive(const SimulatedDriveConfig& cfg = {});

  void power_on(double t) noexcept;
  /// A frame from the bus; replies go out through `bus`.
  void on_frame(const can::Frame& f, double t, can::Bus& bus) noexcept;
  /// Advances the motor and the timers by dt; heartbeats and supervision.
  void step(double t, double dt, can::Bus& bus) noexcept;

  // Fault injection.
  /// A drive fault with an EMCY code (e.g. 0x2310 overcurrent). persistent: the condition stays
  /// until clear_fault_condition(), so a fault reset fails.
  void inject_fault(std::uint16_t emcy_code, bool persistent, double t, can::Bus& bus) noexcept;
  void clear_fault_condition() noexcept { persistent_fault_ = false; }
  /// Silent: the node neither sends nor receives (a cut cable; its heartbeat stops).
  void set_silent(bool s) noexcept { silent_ = s; }

  /// True (continuous) position of the motor since power-on, in increments: the physical one,
  /// which homing does not move (homing moves the counter the drive reports).
  double position_inc() const { return pos_ + shift_; }
  /// The position the drive reports, relative to its home (continuous).
  double counter_inc() const { return pos_; }
  bool homed() const { return homed_; }
  std::int32_t encoder_inc() const;  ///< what the encoder reports
  double velocity_inc_per_s() const { return vel_; }
  DriveState state() const { return state_; }
  NmtState nmt_state() const { return nmt_; }
  std::uint16_t statusword() const;
  int node() const { return cfg_.node_id; }
  std::int8_t mode() const { return mode_; }
  std::uint32_t following_error_faults() const { return following_faults_; }
  std::uint16_t fault_code() const { return fault_code_; }                             ///< the EMCY code of the present fault
  std::uint32_t consumer_heartbeat() const { return get(od::kConsumerHeartbeat, 1); }  ///< 0x1016:01

 private:
  struct Entry {
    std::uint16_t index;
    std::uint8_t sub, size;
    bool writable, mappable_only_preop;
    std::uint32_t value, reset_value;
  };
  Entry* find(std::uint16_t index, std::uint8_t sub) noexcept;
  std::uint32_t get(std::uint16_t index, std::uint8_t sub) const noexcept;
  void reset_communication(double t) noexcept;
  void apply_controlword(std::uint16_t c, double t, can::Bus& bus) noexcept;
  void fault(std::uint16_t code, double t, can::Bus& bus) noexcept;
  void send(const can::Frame& f, can::Bus& bus) noexcept;
  bool rpdo_enabled() const noexcept;
  bool tpdo_enabled() const noexcept;

  SimulatedDriveConfig cfg_;
  void home_step(double dt) noexcept;
  std::array<Entry, 48> od_{};
  int n_od_ = 0;
  NmtState nmt_ = NmtState::kUnknown;
  DriveState state_ = DriveState::kNotReadyToSwitchOn;
  double boot_at_s_ = -1.0, next_heartbeat_s_ = 0.0, last_master_hb_s_ = -1.0;
  double pos_ = 0.0, vel_ = 0.0, demand_ = 0.0;
  std::int32_t rx_target_ = 0, target_ = 0;
  std::uint16_t rx_controlword_ = 0, controlword_ = 0;
  bool rx_pending_ = false, setpoint_ack_ = false, target_reached_ = true, following_error_ = false, limit_active_ = false;
  std::int8_t mode_ = 0;
  double shift_ = 0.0;  ///< physical - counter position [increments]: what homing set
  bool homing_ = false, homed_ = false, homing_error_ = false;
  bool silent_ = false, persistent_fault_ = false;
  std::uint16_t fault_code_ = 0;
  std::uint32_t following_faults_ = 0;
};

}  // namespace pbn::canopen
