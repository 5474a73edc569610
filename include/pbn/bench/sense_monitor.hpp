#pragma once
// Sensing alone, for commissioning the interrogator and the fibres (pbn-controller --sense-only):
// no CAN bus, no drive, nothing moves. The needle is held still at a known inserted length
// (--depth-mm; straight for the tare). The monitor tares it from interrogator.tare_samples
// samples (or loads sensor.reference_file), then runs every sample through the same
// SensingPipeline as an insertion and streams the reconstructed shape and tip pose to LCM
// (PBN_NEEDLE_SHAPE, PBN_FBG_PEAKS, PBN_FBG_REFERENCE, PBN_EVENT) and, through the publisher,
// to DIR/controller_shape.csv. A silent interrogator is reported (an event), not a fault: there
// is nothing to stop. configure() validates and allocates; cycle() is real-time safe (no
// allocation, no lock, no exception, no text formatted).

#include <array>

#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/tare_mailbox.hpp"
#include "pbn/bench/telemetry_pack.hpp"
#include "pbn/interrogator/sample_source.hpp"
#include "pbn/sensing/pipeline.hpp"

namespace pbn {

struct SenseMonitorCounts {
  long samples = 0, estimates = 0, silences = 0;  ///< samples received, shapes estimated, silences reported
  bool tared = false;
};

class SenseMonitor {
 public:
  /// depth_m: the inserted length of every segment (the needle held still). Throws
  /// std::invalid_argument naming --depth-mm and its range, or what loading the references throws.
  void configure(const BenchConfig& cfg, interrogator::SampleSource& source, TelemetryRing& ring, double depth_m);
  /// Starts at physical time t: the tare begins.
  void begin(double t) noexcept;
  /// One executive cycle at physical time t; false once stop() was asked (the end record sent).
  bool cycle(double t) noexcept;
  /// Non-real-time housekeeping (the main thread): finishes the tare.
  void service() { tare_.service(); }
  /// Any thread: the monitor ends at its next cycle.
  void stop() noexcept { stop_.store(true, std::memory_order_release); }
  const SenseMonitorCounts& counts() const { return n_; }
  const SensingPipeline& pipeline() const { return pipe_; }

 private:
  void on_sample(double t) noexcept;
  BenchConfig cfg_;
  SensingPipeline pipe_;
  TareMailbox tare_;
  interrogator::SampleSource* src_ = nullptr;
  telemetry::Sink sink_;
  telemetry::Every shape_every_;
  InterrogatorSample sample_;
  Offsets depths_ = Offsets::Zero();
  std::array<Eigen::Vector3d, kTelemetryShapePoints> pts_{};
  BenchState state_ = BenchState::kHome;  ///< kHome while taring, kReady after
  bool have_reference_ = false, silent_ = false;
  double t0_s_ = 0.0, last_sample_t_s_ = -1.0;
  std::atomic<bool> stop_{false};
  SenseMonitorCounts n_;
};

}  // namespace pbn
