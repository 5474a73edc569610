#pragma once
// The tare between the real-time cycle and the non-real-time side: the cycle adds samples of
// the straight needle (no allocation), the main thread's service() computes the references
// (PeakAssigner::finish_tare allocates and may throw), the cycle then takes them. One atomic
// state hands the work over; neither side waits for the other.

#include <atomic>

#include "pbn/bench/bench_state.hpp"
#include "pbn/sensing/peak_assignment.hpp"

namespace pbn {

class TareMailbox {
 public:
  /// samples: how many samples the tare averages (>= 1).
  void configure(const SensorConfig& sensor, int samples) {
    assigner_.configure(sensor);
    samples_ = samples;
  }
  /// Real-time side: a tare begins (needed = false: references were loaded, none is taken).
  void begin(bool needed) noexcept {
    count_ = 0;
    if (needed) assigner_.begin_tare();
    state_.store(needed ? TareState::kCollecting : TareState::kIdle, std::memory_order_release);
  }
  /// Real-time side: one sample of the straight needle.
  void add(const InterrogatorSample& s) noexcept {
    if (state_.load(std::memory_order_acquire) != TareState::kCollecting) return;
    assigner_.add_tare_sample(s);
    if (++count_ >= samples_) state_.store(TareState::kFull, std::memory_order_release);
  }
  /// Non-real-time side: computes the references once the samples are in.
  void service() {
    if (state_.load(std::memory_order_acquire) != TareState::kFull) return;
    try {
      result_ = assigner_.finish_tare().reference;
      state_.store(TareState::kDone, std::memory_order_release);
    } catch (const std::exception&) {
      state_.store(TareState::kFailed, std::memory_order_release);
    }
  }
  TareState state() const noexcept { return state_.load(std::memory_order_acquire); }
  /// The references (state() == kDone).
  const ReferenceWavelengths& result() const { return result_; }
  int samples_taken() const { return count_; }

 private:
  PeakAssigner assigner_;
  std::atomic<TareState> state_{TareState::kIdle};
  int samples_ = 1, count_ = 0;
  ReferenceWavelengths result_;
};

}  // namespace pbn
