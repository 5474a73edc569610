#pragma once
// The drives alone, for commissioning (pbn-controller --drives-only): no interrogator, no needle
// model, no insertion. The four drives are booted, configured and homed as for a run, then held;
// the operator jogs one segment at a time ("jog SEGMENT MM") at drives.jog_speed_mm_s, and
// "stop" ends the session with every drive released (disabled, heartbeat consumer off, NMT
// pre-operational). A jog must keep its segment within the software limits (from home) and the
// segments' relative offsets within the needle's o_max; one that does not is refused (an
// event) and nothing moves. Any drive fault quick-stops every drive. Drive telemetry and events
// go to LCM as in a run. configure() validates and allocates; cycle() is real-time safe (no
// allocation, no lock, no exception, no text formatted).

#include <array>
#include <atomic>
#include <string>

#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/bench_state.hpp"
#include "pbn/bench/safe_state.hpp"
#include "pbn/bench/telemetry_pack.hpp"
#include "pbn/canopen/drive_network.hpp"

namespace pbn {

struct DrivesOnlyCounts {
  int jogs = 0, refused = 0;  ///< jogs completed, jogs refused
};

class DrivesOnly {
 public:
  DrivesOnly() = default;
  DrivesOnly(const DrivesOnly&) = delete;
  DrivesOnly& operator=(const DrivesOnly&) = delete;

  void configure(const BenchConfig& cfg, can::Bus& bus, TelemetryRing& ring);
  /// Starts at physical time t: the drives' boot sequence.
  void begin(double t) noexcept;
  /// One executive cycle at physical time t; false once the session is over (see exit_code()).
  bool cycle(double t) noexcept;
  /// Any thread: jog, stop, abort (anything else is logged and ignored).
  void command(const OperatorCommand& c, CommandSource from = CommandSource::kConsole) noexcept { box_.post(c, from); }

  /// kConnect (booting, homing), kReady (holding), kAdvancing (a jog), kDone, kFault, kAborted.
  BenchState state() const noexcept { return static_cast<BenchState>(state_atomic_.load(std::memory_order_acquire)); }
  int exit_code() const noexcept { return exit_code_.load(std::memory_order_acquire); }
  std::string fault_message() const { return fault_text_.str(); }
  const DrivesOnlyCounts& counts() const { return n_; }
  const canopen::DriveNetwork& network() const { return net_; }
  /// The segments' insertion lengths from home [m] (not for the real-time thread's callers).
  Offsets lengths_m() const noexcept;

 private:
  void enter(BenchState s, double t) noexcept;
  void stop_all(BenchState s, double t) noexcept;
  void start_jog(double t, const OperatorCommand& c) noexcept;
  void send_cycle(double t) noexcept;
  void finish(double t) noexcept;

  BenchConfig cfg_;
  canopen::DriveNetwork net_;
  can::Bus* bus_ = nullptr;
  telemetry::Sink sink_;
  telemetry::Every drives_every_;
  SafeStateMonitor safe_;
  CommandMailbox box_;
  BenchState state_ = BenchState::kConnect;
  std::atomic<std::uint8_t> state_atomic_{0};
  std::atomic<int> exit_code_{exit_code::kError};
  int verdict_code_ = exit_code::kError;
  bool bring_up_failed_ = false;
  std::array<double, kSegments> home_m_{};
  double next_can_t_s_ = 0.0, can_period_s_ = 0.01, t_begin_s_ = 0.0;
  // The jog under way: segment, from, distance, start; settling once the ramp is over.
  int jog_segment_ = -1;
  double jog_from_m_ = 0.0, jog_distance_m_ = 0.0, jog_t0_s_ = 0.0;
  rt::DeferredText fault_text_;
  DrivesOnlyCounts n_;
};

}  // namespace pbn
