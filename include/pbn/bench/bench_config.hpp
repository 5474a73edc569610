#pragma once
// The bench configuration (TOML, docs/bench.md): which scenario file holds the mission (controller,
// path, sensor, no-go zones; the virtual bench loads its plant and noise from the same file, the
// controller reads none of them), the executive's rate, the CAN
// bus and the four drives, the interrogator's UDP port and allowed source, LCM, and the
// virtual bench's hardware model. Strict like scenarios: every error names the file, line, key
// and allowed range (ConfigError); values are converted to SI here.

#include <array>
#include <string>

#include "pbn/bench/command_guard.hpp"
#include "pbn/bench/target_input.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/bench/bench_state.hpp"
#include "pbn/interrogator/receiver.hpp"
#include "pbn/interrogator/stream_client.hpp"
#include "pbn/config/scenario.hpp"
#include "pbn/rt/executive.hpp"

namespace pbn {

static_assert(canopen::kDrives == kSegments, "one drive per needle segment");

struct InterrogatorWatchdog {
  double freshness_s = 0.15;     ///< no valid sample for this long: hold (nothing moves)
  double silence_fault_s = 1.0;  ///< ... for this long: fault, safe state
  int tare_samples = 50;         ///< samples of the straight needle averaged by the tare
  double sample_hz = 50.0;       ///< the interrogator's rate (the virtual bench emits at it)
};

struct LcmConfig {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";  ///< ttl 0: this host only
  double shape_hz = 10.0;                               ///< PBN_NEEDLE_SHAPE rate
  double drives_hz = 10.0;                              ///< PBN_DRIVES rate
  double stats_hz = 1.0;                                ///< PBN_LOOP_STATS rate
  /// The commands PBN_COMMAND may give (lcm.accept_commands; the console may give all of them).
  std::uint16_t accept_commands = kDefaultLcmCommands;
};

struct BenchSafety {
  double speed_margin = 1.05;           ///< a setpoint step may move a segment at most margin x nu
  double offset_tolerance_m = 2e-6;     ///< beyond o_max
  double position_tolerance_m = 20e-6;  ///< a planned setpoint the drives must reach before the next phase
  double settle_timeout_s = 2.0;        ///< to reach it
  double safe_state_timeout_s = 1.0;    ///< every drive stopped within this after a fault
  double advance_check_step_m = 1e-3;   ///< capsule length along the predicted advance
  /// The reconstructed tip farther than this from the path during the insertion: fault (quick
  /// stop, safe state); a run that left the path never ends "done" [m].
  double max_tracking_error_m = 3e-3;
};

/// The operator at the console ([operator]; docs/bench.md, "Recovery after a fault" and "Retract").
struct OperatorSession {
  /// after_fault = "wait": once the safe state is confirmed, a fault that pbn can bring the
  /// drives back from keeps them stopped under the master (its heartbeat on) and waits for the
  /// console's "reset" (then "resume" or "retract") or "abort". "exit" (false, the default):
  /// every fault ends the run there.
  bool wait_after_fault = false;
  /// after_done = "wait": after "done" the needle stays in, the drives stopped under the master,
  /// until "retract" (then a new run: tare, ready, "start") or "stop". "exit": the run ends.
  bool wait_after_done = false;
};

struct VirtualBenchConfig {
  std::string interrogator_target = "127.0.0.1:47010";  ///< where the datagrams go
  std::string interrogator_source = "127.0.0.1";        ///< the address it sends from
  double lag_time_constant_s = 0.004;
  double boot_time_s = 0.05;
  bool supports_csp = true;
  double rate_hz = 1000.0;  ///< the hardware model's step rate (physical)
  /// What its interrogator speaks (default: interrogator.protocol); a TCP protocol listens on
  /// interrogator.host:port, as the instrument would.
  interrogator::Protocol interrogator_protocol = interrogator::Protocol::kPbn;
  double interrogator_hz = 0.0;  ///< the instrument's rate (0: the scenario's run.sample_hz) [Hz]
  double target_hz = 20.0;       ///< target mode: the moving target published on PBN_TARGET at this rate [Hz]
};

struct BenchConfig {
  std::string file;
  std::string scenario_file;  ///< the scenario file (absolute, or relative to the working directory)
  Mission mission;            ///< its mission: all that the bench controller reads of it
  /// The feedback the scenario asked for (mission.run.curvature_feedback is what the bench uses).
  CurvatureFeedback requested_feedback = CurvatureFeedback::kModelCorrected;
  double time_scale = 1.0;  ///< physical seconds per wall second (> 1 only with the udp: bus)
  rt::ExecutiveConfig executive;
  std::string bus = "udp:47001:127.0.0.1:47002";
  std::string virtual_bus = "udp:47002:127.0.0.1:47001";  ///< the virtual bench's end
  double can_cycle_hz = 100.0;
  canopen::MasterConfig master;
  std::array<canopen::DriveConfig, kSegments> drives{};
  double jog_speed_mps = 1e-3;  ///< drives.jog_speed_mm_s: a jog's speed (--drives-only) [m/s]
  interrogator::Protocol interrogator_protocol = interrogator::Protocol::kPbn;  ///< interrogator.protocol
  interrogator::ReceiverConfig interrogator;                                    ///< "pbn": the UDP datagram
  interrogator::StreamConfig stream;                                            ///< "hyperion", "illumisense": the instrument's TCP stream
  InterrogatorWatchdog watchdog;
  LcmConfig lcm;
  BenchSafety safety;
  OperatorSession session;  ///< [operator]
  /// [target]: target mode's readings (the scenario's [target] puts the bench in target mode).
  TargetInputConfig target;
  VirtualBenchConfig virtual_bench;
  /// The command guard's limits: o_max, max(nu_s, nu_all) x the speed margin, the drives' limits.
  CommandGuardConfig command_guard() const;
  /// The executive's period in physical time [s].
  double physical_period_s() const { return 1.0 / executive.rate_hz; }
};

/// Loads a bench configuration; throws ConfigError "FILE:LINE:COL: KEY ...".
/// The curvature feedback "potential" (the simulator's oracle) has no bench counterpart; a
/// mission that asks for it runs on the bench with "model_corrected" and bench_feedback_note()
/// says so.
BenchConfig load_bench_config(const std::string& file);
BenchConfig parse_bench_config(const std::string& text, const std::string& name, const std::string& base_dir);
/// "" or the sentence that tells the operator which feedback the bench uses instead of the
/// mission's (for the controller's start-up output).
std::string bench_feedback_note(const BenchConfig& cfg);
/// `pbn-controller --check`: validates what each drive would be sent (DriveLink::configure,
/// without a bus; throws std::invalid_argument naming the key) and describes the derived units,
/// limits, rates and endpoints, for the operator to compare with the hardware before a run.
std::string describe_bench_config(const BenchConfig& cfg);

}  // namespace pbn
