#pragma once
// The bench controller's cycle: the same Controller and SensingPipeline as the simulator,
// driven by the executive at a fixed rate, with the CANopen master for the four drives, the
// interrogator receiver, the command guard, the no-go zones and the insertion state machine
//   connect -> home (zero + tare) -> ready -> programming <-> advancing -> done
//   programming/advancing -> holding (pause, or stale interrogator data) -> back where it was
//   any -> fault (quick stop of every drive, safe state confirmed) ; any -> aborted (operator)
// configure() validates and allocates; cycle() is the real-time path: no allocation, no lock,
// no exception, no printing (test/test_bench_controller.cpp counts allocations). Telemetry
// leaves through the SPSC ring. docs/bench.md describes the states and the safety rules.

#include <atomic>
#include <optional>

#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/telemetry.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/control/controller.hpp"
#include "pbn/geometry/reference_path.hpp"
#include "pbn/sensing/pipeline.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/sensing/curvature_feedback.hpp"

namespace pbn {

enum class BenchState : std::uint8_t { kConnect, kHome, kReady, kProgramming, kAdvancing, kHolding, kDone, kFault, kAborted };
const char* to_string(BenchState s) noexcept;

enum class BenchCommand : std::uint8_t { kNone, kStart, kPause, kResume, kAbort };
/// "start", "pause", "resume", "abort" -> the command (kNone for anything else).
BenchCommand parse_command(const char* text) noexcept;

/// Exit codes of pbn-controller (docs/bench.md).
namespace exit_code {
constexpr int kDone = 0, kError = 1, kConfig = 2, kFaultSafe = 3, kFaultUnconfirmed = 4, kAborted = 5;
}

/// What the controller saw of its own run (reconstructed tip; the virtual bench reports truth).
struct BenchMetrics {
  int cycles = 0, llc_ticks = 0, saturated_ticks = 0, holds = 0, guard_rejections = 0;
  double depth_m = 0.0, duration_s = 0.0, programming_s = 0.0, advance_s = 0.0, held_s = 0.0;
  double sum_e = 0.0, sum_e2 = 0.0, max_e = 0.0;  ///< reconstructed e_pos from settle_m on
  long e_samples = 0;
  double final_e_m = 0.0, goal_distance_m = 0.0;
  bool stopped_by_rule = false;
  double fault_t_s = -1.0, safe_t_s = -1.0;  ///< fault detected, safe state confirmed
};

class BenchController {
 public:
  BenchController() = default;
  BenchController(const BenchController&) = delete;
  BenchController& operator=(const BenchController&) = delete;

  /// Validates and allocates. reference: tared wavelengths to use instead of taring (or null).
  void configure(const BenchConfig& cfg, can::Bus& bus, interrogator::Receiver& receiver, TelemetryRing& ring,
                 const ReferenceWavelengths* reference = nullptr);
  /// Starts the run at physical time t (the drives' boot sequence).
  void begin(double t) noexcept;
  /// One executive cycle at physical time t. false when the run is over (see exit_code()).
  bool cycle(double t) noexcept;
  /// Non-real-time housekeeping, called by the main thread every few ms: finishes a tare.
  void service();

  /// From any thread.
  void command(BenchCommand c) noexcept { pending_.store(static_cast<std::uint8_t>(c), std::memory_order_release); }
  void set_auto_start(bool on) { auto_start_ = on; }
  /// Stops the run when the lead segment reaches this depth (< 0: the scenario's stop rule only).
  void set_stop_depth(double depth_m) { seq_.set_stop_depth(depth_m); }

  BenchState state() const noexcept { return static_cast<BenchState>(state_atomic_.load(std::memory_order_acquire)); }
  int exit_code() const noexcept { return exit_code_.load(std::memory_order_acquire); }
  /// The first fault's text (valid once state() is kFault).
  const char* fault_message() const { return fault_text_; }
  const BenchMetrics& metrics() const { return metrics_; }
  const canopen::DriveNetwork& network() const { return net_; }
  const SensingPipeline& pipeline() const { return pipe_; }
  const Controller& controller() const { return seq_.controller(); }
  /// The executive statistics to publish (set by the owner of the executive, same thread).
  void set_loop_stats(const rt::ExecutiveStats* s) { loop_stats_ = s; }

 private:
  void enter(BenchState s, double t) noexcept;
  void fault(double t, const char* code, const char* fmt, ...) noexcept;
  void event(double t, int severity, const char* code, const char* fmt, ...) noexcept;
  void on_sample(double t) noexcept;
  void start_cycle(double t) noexcept;
  void start_tick(double t) noexcept;
  void end_tick(double t) noexcept;
  void start_advance(double t) noexcept;
  bool setpoints(double t, Offsets& distal, Offsets& velocity) noexcept;
  bool guard(double t, const Offsets& distal, const Offsets& velocity, const Offsets& insertion) noexcept;
  void send_cycle(double t) noexcept;
  Offsets actual_insertion() const noexcept;
  Offsets actual_distal() const noexcept { return seq_.distal_from_insertion(actual_insertion()); }
  bool settled(const Offsets& distal_target) const noexcept;
  void push_controller(double t, std::int8_t kind) noexcept;
  void push_drives(double t) noexcept;
  void push_shape(double t) noexcept;
  void push_stats(double t) noexcept;
  TelemetryRecord* claim(TelemetryRecord::Kind k, double t) noexcept;

  BenchConfig cfg_;
  std::optional<ReferencePath> path_;
  PbnModel model_;
  SensingPipeline pipe_;
  SensedCurvatureFeedback feedback_;
  InsertionCycle seq_;
  PeakAssigner tare_;
  NoGoZones zones_;
  canopen::DriveNetwork net_;
  can::Bus* bus_ = nullptr;
  interrogator::Receiver* rx_ = nullptr;
  TelemetryRing* ring_ = nullptr;
  const rt::ExecutiveStats* loop_stats_ = nullptr;

  BenchState state_ = BenchState::kConnect, held_from_ = BenchState::kProgramming;
  std::atomic<std::uint8_t> state_atomic_{0};
  std::atomic<std::uint8_t> pending_{0};
  std::atomic<int> exit_code_{exit_code::kError};
  bool auto_start_ = false, paused_ = false, stale_ = false, have_sample_ = false;
  double t_state_ = 0.0, t_begin_ = 0.0, last_sample_t_ = -1.0, hold_t0_ = 0.0;
  double next_can_t_ = 0.0, can_period_ = 0.01, next_shape_t_ = 0.0, next_drives_t_ = 0.0, next_stats_t_ = 0.0;
  InterrogatorSample sample_;
  std::array<double, kSegments> home_m_{};

  // Tare mailbox: 1 collecting (RT), 2 full (RT -> service), 3 done (service -> RT), 4 failed.
  std::atomic<int> tare_state_{0};
  int tare_count_ = 0;
  ReferenceWavelengths tare_result_;
  bool have_reference_ = false;

  // Stop-and-go state
  ptf::Curvature cd_ = ptf::Curvature::Zero(), cd_reach_ = ptf::Curvature::Zero(), c_meas_ = ptf::Curvature::Zero();
  Offsets s_cmd_ = Offsets::Zero(), s_sent_ = Offsets::Zero(), o_before_ = Offsets::Zero(), adv_start_ = Offsets::Zero();
  Offsets l_set_ = Offsets::Zero();
  ptf::Curvature u_ach_ = ptf::Curvature::Zero();
  double tick_t0_ = 0.0, adv_t0_ = 0.0, adv_len_ = 0.0, depth_ = 0.0;
  bool tick_active_ = false, moving_ = false, settling_ = false;
  double settle_t0_ = 0.0, sent_t_ = 0.0;
  char fault_text_[256] = {};
  char guard_text_[160] = {};
  const char* guard_why_ = "";
  BenchMetrics metrics_;
  std::array<Eigen::Vector3d, kTelemetryShapePoints> shape_pts_{};
};

}  // namespace pbn
