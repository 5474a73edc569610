#pragma once
// Target mode on the bench (Section VI.C): the target's readings, from the LCM channel
// PBN_TARGET, handed to the real-time loop.
//
// The LCM handler (the telemetry thread, the only producer) validates each reading and pushes it
// through a wait-free SPSC ring; the executive takes the newest each cycle. In target mode the
// target is a sensor like the interrogator: the loop holds the needle when the newest reading is
// older than target.freshness_ms and faults when none has come for target.silence_fault_s during
// an insertion (docs/bench.md, "Target mode"). Nothing here allocates after configure().

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>

#include "pbn/rt/spsc_ring.hpp"

namespace pbn {

struct TargetInputConfig {
  double freshness_s = 0.5;                            ///< a reading older than this holds the needle [s]
  double silence_fault_s = 3.0;                        ///< none for this long during an insertion: fault [s]
  double max_distance_m = 0.25;                        ///< a reading farther than this from origin_m is refused [m]
  Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();  ///< the needle's start (the entry point) [m]
  /// Throws std::invalid_argument naming target.<key> and the allowed range.
  void validate() const;
};

/// One reading as the source sent it.
struct TargetReading {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  ///< in the mission's frame [m]
  std::int64_t sequence = 0;                             ///< the source's; must increase
  std::int64_t utime = 0;                                ///< the source's stamp [us]
};

enum class TargetRefusal : std::uint8_t {
  kNone,        ///< accepted
  kNotFinite,   ///< a coordinate is NaN or infinite
  kOutOfRange,  ///< farther than max_distance_m from the needle's start
  kOutOfOrder,  ///< its sequence number does not increase (and the source did not restart: its stamp is within 1 s)
  kFull,        ///< the loop is behind by a whole ring (the reading is dropped)
};
const char* to_string(TargetRefusal r) noexcept;

struct TargetCounts {
  std::uint64_t received = 0, accepted = 0, not_finite = 0, out_of_range = 0, out_of_order = 0, dropped = 0;
};

class TargetInput {
 public:
  /// Validates and allocates the ring.
  void configure(const TargetInputConfig& cfg);
  const TargetInputConfig& config() const { return cfg_; }

  /// The producer (one non-real-time thread): checks the reading and hands it over.
  TargetRefusal post(const TargetReading& r) noexcept;

  /// The real-time thread, once per cycle at time t [s]: takes the newest reading handed over.
  /// true when there was one.
  bool poll(double t) noexcept;

  bool have() const noexcept { return have_; }
  /// The newest reading taken [m] (meaningful once have()).
  const Eigen::Vector3d& position_m() const noexcept { return newest_.position_m; }
  /// A reading taken within freshness_s of t.
  [[nodiscard]] bool fresh(double t) const noexcept { return have_ && t - taken_t_s_ <= cfg_.freshness_s; }
  /// How long since the newest reading was taken at t, or since `since` when none was [s].
  double silent_s(double t, double since) const noexcept { return have_ ? t - taken_t_s_ : t - since; }
  /// The producer's counts (any thread; relaxed).
  TargetCounts counts() const noexcept;

 private:
  TargetInputConfig cfg_;
  std::unique_ptr<rt::SpscRing<TargetReading>> ring_;
  // The producer's own.
  bool have_sequence_ = false;
  std::int64_t last_sequence_ = 0, last_utime_ = 0;
  std::atomic<std::uint64_t> received_{0}, accepted_{0}, not_finite_{0}, out_of_range_{0}, out_of_order_{0};
  // The real-time thread's own.
  TargetReading newest_;
  bool have_ = false;
  double taken_t_s_ = 0.0;
};

}  // namespace pbn
