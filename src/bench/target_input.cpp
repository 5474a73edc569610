#include "pbn/bench/target_input.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "pbn/units.hpp"

namespace pbn {

namespace {
constexpr std::size_t kRingReadings = 64;  // at 1 kHz the loop takes each within a cycle
constexpr std::int64_t kRestartUs = 1000000;
}  // namespace

const char* to_string(TargetRefusal r) noexcept {
  switch (r) {
    case TargetRefusal::kNone: return "accepted";
    case TargetRefusal::kNotFinite: return "not finite";
    case TargetRefusal::kOutOfRange: return "out of range";
    case TargetRefusal::kOutOfOrder: return "sequence number not increasing";
    case TargetRefusal::kFull: return "dropped (the loop is behind)";
  }
  return "?";
}

void TargetInputConfig::validate() const {
  auto bad = [](const char* key, const std::string& range, double v) {
    throw std::invalid_argument(std::string("target.") + key + " = " + std::to_string(v) + " is out of range: allowed " + range);
  };
  if (!(freshness_s >= 1e-3 && freshness_s <= 60.0)) bad("freshness_ms", "[1, 60000]", units::s_to_ms(freshness_s));
  if (!(silence_fault_s > freshness_s && silence_fault_s <= 600.0)) bad("silence_fault_s", "(target.freshness_ms, 600] s", silence_fault_s);
  if (!(max_distance_m > 0.0 && max_distance_m <= 2.0)) bad("max_distance_mm", "(0, 2000]", units::m_to_mm(max_distance_m));
  if (!origin_m.allFinite()) throw std::invalid_argument("target: the needle's start is not finite");
}

void TargetInput::configure(const TargetInputConfig& cfg) {
  cfg.validate();
  cfg_ = cfg;
  ring_ = std::make_unique<rt::SpscRing<TargetReading>>(kRingReadings);
  have_sequence_ = have_ = false;
}

TargetRefusal TargetInput::post(const TargetReading& r) noexcept {
  received_.fetch_add(1, std::memory_order_relaxed);
  if (!r.position_m.allFinite()) {
    not_finite_.fetch_add(1, std::memory_order_relaxed);
    return TargetRefusal::kNotFinite;
  }
  if ((r.position_m - cfg_.origin_m).norm() > cfg_.max_distance_m) {
    out_of_range_.fetch_add(1, std::memory_order_relaxed);
    return TargetRefusal::kOutOfRange;
  }
  // A sequence number that does not increase is a duplicate or a reordered datagram, unless the
  // source's own stamp moved on by over kRestartUs: then the source restarted, and it resyncs.
  if (have_sequence_ && r.sequence <= last_sequence_ && !(r.utime > last_utime_ + kRestartUs)) {
    out_of_order_.fetch_add(1, std::memory_order_relaxed);
    return TargetRefusal::kOutOfOrder;
  }
  have_sequence_ = true;
  last_sequence_ = r.sequence;
  last_utime_ = r.utime;
  if (!ring_ || !ring_->push(r)) return TargetRefusal::kFull;  // counted by the ring
  accepted_.fetch_add(1, std::memory_order_relaxed);
  return TargetRefusal::kNone;
}

bool TargetInput::poll(double t) noexcept {
  if (!ring_) return false;
  bool any = false;
  while (ring_->pop(newest_)) any = true;
  if (any) have_ = true, taken_t_s_ = t;
  return any;
}

TargetCounts TargetInput::counts() const noexcept {
  TargetCounts c;
  c.received = received_.load(std::memory_order_relaxed);
  c.accepted = accepted_.load(std::memory_order_relaxed);
  c.not_finite = not_finite_.load(std::memory_order_relaxed);
  c.out_of_range = out_of_range_.load(std::memory_order_relaxed);
  c.out_of_order = out_of_order_.load(std::memory_order_relaxed);
  c.dropped = ring_ ? ring_->dropped() : 0;
  return c;
}

}  // namespace pbn
