#include "pbn/bench/sense_monitor.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "pbn/units.hpp"

namespace pbn {

void SenseMonitor::configure(const BenchConfig& cfg, interrogator::SampleSource& source, TelemetryRing& ring, double depth_m) {
  cfg_ = cfg;
  const Mission& sc = cfg_.mission;
  if (!(depth_m >= 0.0 && depth_m <= sc.sensor.memory_length_m))
    throw std::invalid_argument("--depth-mm = " + std::to_string(units::m_to_mm(depth_m)) + " is out of range: allowed [0, " +
                                std::to_string(units::m_to_mm(sc.sensor.memory_length_m)) + "] (sensor.memory_length_mm)");
  ReferenceWavelengths ref = ReferenceWavelengths::nominal(sc.sensor);
  have_reference_ = !sc.reference_file.empty();
  if (have_reference_) ref = ReferenceWavelengths::load(sc.reference_file, sc.sensor);
  pipe_.configure(sc.sensor, ref, sc.start_pose());
  tare_.configure(sc.sensor, cfg_.watchdog.tare_samples);
  src_ = &source;
  sink_.attach(ring);
  depths_ = Offsets::Constant(depth_m);
}

void SenseMonitor::begin(double t) noexcept {
  t0_s_ = t;
  sink_.set_epoch(t);
  shape_every_.next_s = t;
  n_ = SenseMonitorCounts{};
  state_ = BenchState::kHome;
  last_sample_t_s_ = -1.0;
  silent_ = false;
  pipe_.reset();
  tare_.begin(!have_reference_);
  sink_.event(t, state_, Severity::kInfo, "sense-only", "sensing only, no drive: the needle held at %.1f mm; %s",
              units::m_to_mm(depths_(0)), have_reference_ ? "references loaded" : "taring: keep it straight");
}

void SenseMonitor::on_sample(double t) noexcept {
  ++n_.samples;
  if (state_ == BenchState::kHome) {
    tare_.add(sample_);
    return;
  }
  const ShapeEstimate& e = pipe_.update(sample_, depths_, t - t0_s_);
  sink_.put(TelemetryRecord::kPeaks, t, state_, [&](TelemetryRecord& r) { telemetry::pack_peaks(r.peaks, sample_, depths_); });
  if (!e.valid) return;
  ++n_.estimates;
  if (!shape_every_.due(t, cfg_.lcm.shape_hz)) return;
  const int n = pipe_.memory().sample_shape(pipe_.entry_pose(), e.tip_depth_m, 5e-3, pts_.data(), kTelemetryShapePoints);
  sink_.put(TelemetryRecord::kShape, t, state_, [&](TelemetryRecord& r) { telemetry::pack_shape(r.shape, e, pts_.data(), n, 0.0); });
}

bool SenseMonitor::cycle(double t) noexcept {
  if (stop_.load(std::memory_order_acquire)) {
    sink_.event(t, state_, Severity::kInfo, "sense-only", "stopped: %ld samples, %ld shapes", n_.samples, n_.estimates);
    sink_.put(TelemetryRecord::kEnd, t, state_, [](TelemetryRecord&) {});
    return false;
  }
  if (src_->poll(sample_)) {
    if (silent_) sink_.event(t, state_, Severity::kInfo, "interrogator-back", "samples again after %.2f s", t - last_sample_t_s_);
    silent_ = false;
    last_sample_t_s_ = t;
    on_sample(t);
  }
  const double since = last_sample_t_s_ < 0.0 ? t - t0_s_ : t - last_sample_t_s_;
  if (!silent_ && since > cfg_.watchdog.silence_fault_s) {  // reported once per silence; nothing to stop
    silent_ = true;
    ++n_.silences;
    sink_.event(t, state_, Severity::kWarning, "interrogator-silent", "no valid interrogator sample for %.2f s (%llu invalid)", since,
                static_cast<unsigned long long>(src_->counters().invalid));
  }
  if (state_ == BenchState::kHome) {
    const TareState ts = tare_.state();
    if (ts == TareState::kDone || ts == TareState::kIdle) {
      if (ts == TareState::kDone) pipe_.set_reference(tare_.result());
      pipe_.reset();
      sink_.put(TelemetryRecord::kReference, t, state_,
                [&](TelemetryRecord& r) { telemetry::pack_reference(r.reference, cfg_.mission.sensor, pipe_.assigner().reference()); });
      n_.tared = true;
      state_ = BenchState::kReady;
      sink_.event(t, state_, Severity::kInfo, "tared", "%s; streaming the shape", ts == TareState::kDone ? "tared" : "references loaded");
    } else if (ts == TareState::kFailed) {
      tare_.begin(true);  // nothing moves: try again with the next samples
      sink_.event(t, state_, Severity::kWarning, "tare-failed", "the tare found no usable sample; taring again");
    }
  }
  return true;
}

}  // namespace pbn
