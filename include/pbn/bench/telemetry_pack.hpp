#pragma once
// Filling the telemetry records on the real-time path: numbers and enums only (no text, no
// allocation), each from the object that owns the values. The publisher thread turns them into
// LCM messages (telemetry.cpp).

#include <array>
#include <Eigen/Core>

#include "pbn/bench/telemetry.hpp"
#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/interrogator/receiver.hpp"
#include "pbn/rt/executive.hpp"
#include "pbn/sensing/pipeline.hpp"

namespace pbn::telemetry {

/// The real-time side of the telemetry ring: records stamped with the run's time and the
/// insertion state, and events (a code literal and a DeferredText, formatted by the publisher).
/// Calls at most once per period: due(t, hz) is true when t reached the next time, which then moves
/// one period on (hz <= 0: never).
struct Every {
  double next_s = 0.0;
  [[nodiscard]] bool due(double t_s, double hz) noexcept {
    if (hz <= 0.0 || t_s < next_s) return false;
    next_s = t_s + 1.0 / hz;
    return true;
  }
};

class Sink {
 public:
  void attach(TelemetryRing& ring) noexcept { ring_ = &ring; }
  /// Times are reported from t0 on.
  void set_epoch(double t0_s) noexcept { t0_s_ = t0_s; }
  /// A record to fill and commit(); null when the ring is full (the ring counts the drop).
  [[nodiscard]] TelemetryRecord* claim(TelemetryRecord::Kind k, double t_s, BenchState s) noexcept {
    TelemetryRecord* r = ring_->claim();
    if (r == nullptr) return nullptr;
    r->kind = k, r->t_s = t_s - t0_s_, r->state = s;
    return r;
  }
  void commit() noexcept { ring_->commit(); }
  /// claim(), fill(record), commit(); nothing when the ring is full.
  template <typename Fill>
  void put(TelemetryRecord::Kind k, double t_s, BenchState s, const Fill& fill) noexcept {
    if (TelemetryRecord* r = claim(k, t_s, s)) {
      fill(*r);
      commit();
    }
  }
  void event(double t_s, BenchState s, Severity severity, const char* code, const rt::DeferredText& text) noexcept;
  void event(double t_s, BenchState s, Severity severity, const char* code, const char* fmt, ...) noexcept
      __attribute__((format(printf, 6, 7)));
  std::uint64_t dropped() const noexcept { return ring_->dropped(); }

 private:
  TelemetryRing* ring_ = nullptr;
  double t0_s_ = 0.0;
};

/// An interrogator sample as the pipeline was given it, with the segments' depths [m].
void pack_peaks(PeaksRecord& r, const InterrogatorSample& s, const Offsets& depths_m) noexcept;
/// The tared reference wavelengths.
void pack_reference(ReferenceRecord& r, const SensorConfig& sensor, const ReferenceWavelengths& ref) noexcept;

/// What one decision of the cycle started from and produced (replay's input, docs/bench.md).
struct DecisionContext {
  const Offsets* s_distal_m;      ///< the commanded distal positions
  const Offsets* l_setpoint_m;    ///< the last insertion setpoints sent
  const Eigen::Vector3d* goal_m;  ///< the cycle's goal: the path's end, or the target reading
  const Eigen::Vector3d* aim_m;   ///< the point steered to (target mode: the prediction)
  double e_pos_m, advance_from_m, advance_to_m;
};
void pack_controller(ControllerRecord& r, DecisionKind kind, const InsertionCycle& seq, const DecisionContext& ctx) noexcept;

/// The four drives and the bus; positions relative to home [m].
void pack_drives(DrivesRecord& r, const canopen::DriveNetwork& net, const can::Bus& bus, const std::array<double, kSegments>& home_m,
                 double t_s) noexcept;
/// The reconstructed needle: tip pose and curvature, n points along it.
void pack_shape(ShapeRecord& r, const ShapeEstimate& e, const Eigen::Vector3d* pts, int n, double e_pos_m) noexcept;
/// The executive's latency and overruns, its set-up, the receiver's and the ring's counters.
void pack_stats(StatsRecord& r, const rt::ExecutiveStats& x, const rt::ExecutiveSetup* setup, double rate_hz,
                const interrogator::ReceiverCounters& rc, std::uint64_t dropped) noexcept;

}  // namespace pbn::telemetry
