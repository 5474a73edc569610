#pragma once
// The bench controller: the insertion state machine, driven by the executive at a fixed rate,
// around the same InsertionCycle and SensingPipeline as the simulator, with the CANopen master
// for the four drives and the interrogator receiver:
//   connect -> home (zero + tare) -> ready -> programming <-> advancing -> done
//   programming/advancing -> holding (pause, or stale interrogator data, or in target mode a
//   stale target) -> back where it was
//   any -> fault (quick stop of every drive, safe state confirmed) ; any -> aborted (operator)
//   fault -> (reset) holding -> (resume) programming/advancing, from where the needle is, when
//   operator.after_fault = "wait" and the fault is one a reset clears (bench_recovery.cpp)
//   holding, or done/fault waiting for the operator -> (retract) retracting -> home -> ready
// Its parts live beside it: the SetpointProfile turns plans and advances into setpoints, the
// CommandGuard checks every setpoint, the SafeStateMonitor confirms the stop, the TareMailbox hands
// the tare to the main thread, telemetry_pack fills the records. configure() validates and allocates; cycle() is
// the real-time path: no allocation, no lock, no exception, no text formatted or printed
// (test/test_bench_controller.cpp counts allocations; events and faults are DeferredTexts).
// docs/bench.md describes the states and the safety rules.

#include <atomic>
#include <optional>
#include <string>

#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/bench_state.hpp"
#include "pbn/bench/command_guard.hpp"
#include "pbn/bench/safe_state.hpp"
#include "pbn/bench/sample_alignment.hpp"
#include "pbn/bench/setpoint_profile.hpp"
#include "pbn/bench/target_input.hpp"
#include "pbn/bench/tare_mailbox.hpp"
#include "pbn/bench/telemetry.hpp"
#include "pbn/bench/telemetry_pack.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/control/target_prediction.hpp"
#include "pbn/geometry/reference_path.hpp"
#include "pbn/error_statistics.hpp"
#include "pbn/sensing/curvature_feedback.hpp"
#include "pbn/sensing/pipeline.hpp"

namespace pbn {

/// What the controller saw of its own run (reconstructed tip; the virtual bench reports truth).
struct BenchMetrics {
  int cycles = 0, llc_ticks = 0, saturated_ticks = 0, holds = 0, guard_rejections = 0;
  double depth_m = 0.0, duration_s = 0.0, programming_s = 0.0, advance_s = 0.0, held_s = 0.0;
  InsertionErrorStats errors;  ///< reconstructed e_pos from settle_m on (docs/metrics.md)
  double final_e_m = 0.0, goal_distance_m = 0.0;
  bool stopped_by_rule = false;
  double fault_t_s = -1.0, safe_t_s = -1.0;  ///< fault detected, safe state confirmed (the first fault)
  int recoveries = 0;                        ///< faults cleared by the operator's reset
  int runs = 0, retracts = 0;                ///< insertions started, retracts completed (errors: the last run's)
  double sample_max_delay_s = 0.0;           ///< a sample's worst delivery delay (InterrogatorClock::max_delay_s)
  TargetCounts targets;                      ///< target mode: the readings received on PBN_TARGET
  int straddled_samples = 0;                 ///< averaged samples left out: a set entered the tissue during them
};

class BenchController {
 public:
  BenchController() = default;
  BenchController(const BenchController&) = delete;
  BenchController& operator=(const BenchController&) = delete;

  /// Validates and allocates. reference: tared wavelengths to use instead of taring (or null).
  void configure(const BenchConfig& cfg, can::Bus& bus, interrogator::SampleSource& receiver, TelemetryRing& ring,
                 const ReferenceWavelengths* reference = nullptr);
  /// Starts the run at physical time t (the drives' boot sequence).
  void begin(double t) noexcept;
  /// One executive cycle at physical time t. false when the run is over (see exit_code()).
  bool cycle(double t) noexcept;
  /// Non-real-time housekeeping, called by the main thread every few ms: finishes a tare.
  void service() { tare_.service(); }

  /// A command for the next cycle (any thread). One from LCM that lcm.accept_commands does not
  /// list is refused there, logged as an event, and changes nothing.
  void command(BenchCommand c, CommandSource from = CommandSource::kConsole) noexcept { command(OperatorCommand{c}, from); }
  void command(const OperatorCommand& c, CommandSource from = CommandSource::kConsole) noexcept { box_.post(c, from); }
  void set_auto_start(bool on) { auto_start_ = on; }
  /// Stops the run when the lead segment reaches this depth (< 0: the scenario's stop rule only).
  void set_stop_depth(double depth_m) { seq_.set_stop_depth(depth_m); }

  BenchState state() const noexcept { return static_cast<BenchState>(state_atomic_.load(std::memory_order_acquire)); }
  int exit_code() const noexcept { return exit_code_.load(std::memory_order_acquire); }
  /// The first fault's text, formatted (once state() is kFault; not for the real-time thread).
  std::string fault_message() const { return fault_text_.str(); }
  /// The run's figures; the cycle and guard counts come from their owners (not for the real-time thread).
  BenchMetrics metrics() const {
    BenchMetrics m = metrics_;
    const CycleCounters& c = seq_.counters();
    m.cycles = c.cycles, m.llc_ticks = c.llc_ticks, m.saturated_ticks = c.saturated_ticks, m.programming_s = c.programming_s;
    m.guard_rejections = guard_.rejections();
    m.sample_max_delay_s = aligner_.clock().max_delay_s();
    m.targets = target_.counts();
    return m;
  }
  const canopen::DriveNetwork& network() const { return net_; }
  const SensingPipeline& pipeline() const { return pipe_; }
  const InsertionCycle& insertion_cycle() const { return seq_; }
  /// Target mode (the scenario's [target]): the readings' way in. Its post() is for one
  /// non-real-time thread (the LCM handler of PBN_TARGET).
  TargetInput& target_input() { return target_; }
  bool target_mode() const { return target_mode_; }
  /// The executive's statistics and set-up (SCHED_FIFO, locked memory) to publish; set by the
  /// owner of the executive, from the executive's thread.
  void set_loop_stats(const rt::ExecutiveStats* s, const rt::ExecutiveSetup* setup) {
    loop_stats_ = s;
    loop_setup_ = setup;
  }

 private:
  void enter(BenchState s, double t) noexcept;
  void fault(double t, const char* code, const char* fmt, ...) noexcept __attribute__((format(printf, 4, 5)));
  void fault_with(double t, const char* code, const rt::DeferredText& text) noexcept;
  void on_sample(double t) noexcept;
  void home(double t) noexcept;
  void start_cycle(double t) noexcept;
  void start_tick(double t) noexcept;
  void end_tick(double t) noexcept;
  void start_advance(double t) noexcept;
  void run_phase(double t) noexcept;
  void hold(double t, bool paused) noexcept;
  /// A valid interrogator sample within interrogator.freshness_ms of t.
  bool sample_fresh(double t) const noexcept { return have_sample_ && t - last_sample_t_s_ <= cfg_.watchdog.freshness_s; }
  // Target mode (bench_target.cpp).
  /// The goal of the cycle starting with the tip at `pose` and the lead at lead_m: the path's
  /// end, or the newest target reading (goal_m_), and the point to steer to (aim_m_).
  void choose_goal(const Eigen::Matrix4d& pose, double lead_m) noexcept;
  /// The target's readings during an insertion: none for target.silence_fault_s is a fault.
  void supervise_target(double t) noexcept;
  /// The tip's distance to the path (path mode) or to the target's newest reading [m].
  double tip_error_m(const Eigen::Vector3d& tip_m) const noexcept;
  void finish(double t) noexcept;
  // Recovery after a fault (bench_recovery.cpp).
  [[nodiscard]] bool recoverable_fault() const noexcept;
  [[nodiscard]] bool recover(double t, BenchCommand cmd) noexcept;  ///< true while the fault waits for the operator
  void resume_after_fault(double t) noexcept;
  void begin_retract(double t) noexcept;
  void run_retract(double t) noexcept;
  void send_retract(double t) noexcept;
  void send_cycle(double t) noexcept;
  void publish(double t) noexcept;
  void push_controller(double t, DecisionKind kind) noexcept;
  void push_shape(double t) noexcept;
  Offsets actual_insertion() const noexcept;
  Offsets actual_distal() const noexcept { return seq_.distal_from_insertion(actual_insertion()); }

  BenchConfig cfg_;
  std::optional<ReferencePath> path_;      ///< empty in target mode
  mutable std::size_t closest_chunk_ = 0;  ///< where tip_error_m's last search ended
  bool target_mode_ = false;
  TargetInput target_;
  TargetPredictor predictor_;
  Eigen::Vector3d goal_m_ = Eigen::Vector3d::Zero(), aim_m_ = Eigen::Vector3d::Zero();  ///< this cycle's (choose_goal)
  PbnModel model_;
  SensingPipeline pipe_;
  SensedCurvatureFeedback feedback_;
  InsertionCycle seq_;
  CommandGuard guard_;
  SetpointProfile profile_;
  SafeStateMonitor safe_;
  TareMailbox tare_;
  NoGoZones zones_;
  canopen::DriveNetwork net_;
  can::Bus* bus_ = nullptr;
  interrogator::SampleSource* rx_ = nullptr;
  telemetry::Sink sink_;
  const rt::ExecutiveStats* loop_stats_ = nullptr;
  const rt::ExecutiveSetup* loop_setup_ = nullptr;

  BenchState state_ = BenchState::kConnect, held_from_ = BenchState::kProgramming;
  std::atomic<std::uint8_t> state_atomic_{0};
  CommandMailbox box_;
  std::atomic<int> exit_code_{exit_code::kError};
  int verdict_code_ = exit_code::kError;  ///< the safe-state verdict's code, stored once the drives are released
  bool auto_start_ = false, paused_ = false, have_sample_ = false;
  bool bring_up_failed_ = false;  ///< the fault: a drive that could not be booted, configured or enabled
  // Recovery: the state the fault interrupted, its code, the operator's reset under way, a resume due.
  BenchState fault_from_ = BenchState::kConnect;
  const char* fault_code_ = "";
  bool awaiting_operator_ = false, resetting_ = false, recovered_ = false, gave_up_ = false;
  bool resumable_ = true;                          ///< the fault was not a safety rule's: resume may continue
  BenchState after_reset_ = BenchState::kHolding;  ///< where a reset leads: holding, or retracting
  RetractProfile retract_;
  double reset_t_s_ = 0.0;
  double t_state_s_ = 0.0, t_begin_s_ = 0.0, last_sample_t_s_ = -1.0, hold_t0_s_ = 0.0;
  double next_can_t_s_ = 0.0, can_period_s_ = 0.01;
  telemetry::Every shape_every_, drives_every_, stats_every_;
  InterrogatorSample sample_;
  std::array<double, kSegments> home_m_{};  ///< the drives' absolute positions at insertion 0
  SampleAligner aligner_;                   ///< each sample paired with the insertion lengths at its own time

  bool have_reference_ = false;  ///< references loaded: no tare

  // The stop-and-go state that is the bench's own (time, setpoints); the decisions are seq_'s.
  Offsets s_cmd_m_ = Offsets::Zero(), l_set_m_ = Offsets::Zero();  ///< commanded distal positions, last insertion setpoints
  double depth_m_ = 0.0;                                           ///< the lead's depth when the advance began
  rt::DeferredText fault_text_;
  BenchMetrics metrics_;
  std::array<Eigen::Vector3d, kTelemetryShapePoints> shape_pts_{};
};

}  // namespace pbn
