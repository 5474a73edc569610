#pragma once
// Telemetry from the real-time cycle to LCM: the cycle fills fixed-size records and pushes them
// through a wait-free SPSC ring; a non-real-time thread turns them into pbn LCM messages
// (lcmtypes/), publishes them on the LCM URL and, optionally, into the controller's own LCM log
// file, and prints events for the operator. Records carry numbers, enums and plain arrays only
// (no Eigen, no formatted text: an event's text is a DeferredText, formatted by the publisher),
// so a push is a memcpy and the real-time side formats nothing.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "pbn/bench/bench_state.hpp"
#include "pbn/rt/deferred_text.hpp"
#include "pbn/rt/spsc_ring.hpp"

namespace pbn {

constexpr int kTelemetryPeaks = 256;
constexpr int kTelemetryShapePoints = 32;

struct PeaksRecord {
  std::int64_t sample_number;
  int channels;
  std::int16_t counts[8];
  int n;
  bool truncated;
  double nm[kTelemetryPeaks];
  double depths_m[4];
};
struct ReferenceRecord {
  int fibers, gratings, cores;
  double nm[4 * 16 * 6];  // [fiber][grating][core]
};
struct ShapeRecord {
  bool valid;
  double tip_p[3], tip_R[9], tip_c[2], depth_m, e_pos_m;
  int n;
  double pts[kTelemetryShapePoints][3];
};
/// Which decision a ControllerRecord logs (controller_state_t.KIND_*).
enum class DecisionKind : std::int8_t { kStart = 0, kGuide = 1, kCommand = 2, kObserve = 3, kAdvance = 4 };

struct ControllerRecord {
  std::int8_t kind;
  int cycle, tick;
  double cd[2], c_meas[2], zeta1[2], zeta2[2], u[2], u_ach[2], od[4], o[4], s[4], l_set[4], pseudo[3], goal[3], aim[3], e_pos, adv_from,
      adv_to;
  bool saturated;
};
struct DrivesRecord {
  std::int16_t node[4], statusword[4], controlword[4], emcy[4];
  std::uint8_t phase[4], cia[4];
  double pos_m[4], target_m[4], hb_age_s[4];
  std::uint8_t bus_state;
  std::int64_t tx, rx, tx_full, err_frames;
};
struct EventRecord {
  Severity severity;
  const char* code;       ///< a literal: "state", "fault", "command-guard", ...
  rt::DeferredText text;  ///< formatted by the publisher
};
struct StatsRecord {
  double rate_hz;
  std::int64_t cycles, overruns, p50, p99, p999, max, max_cycle;
  std::int64_t bins[201];
  std::int64_t dropped, accepted, invalid, lost, stale;
  bool fifo, locked;
};

struct TelemetryRecord {
  enum Kind : std::uint8_t { kPeaks, kReference, kShape, kController, kDrives, kEvent, kStats, kEnd };
  Kind kind = kEvent;
  double t_s = 0.0;
  BenchState state = BenchState::kConnect;  ///< the insertion state when the record was made
  union {
    PeaksRecord peaks;
    ReferenceRecord reference;
    ShapeRecord shape;
    ControllerRecord controller;
    DrivesRecord drives;
    EventRecord event;
    StatsRecord stats;
  };
  TelemetryRecord() : peaks{} {}
};

/// Channel names (UPPER_SNAKE, docs/bench.md).
namespace channel {
constexpr const char* kPeaks = "PBN_FBG_PEAKS";
constexpr const char* kReference = "PBN_FBG_REFERENCE";
constexpr const char* kShape = "PBN_NEEDLE_SHAPE";
constexpr const char* kController = "PBN_CONTROLLER";
constexpr const char* kDrives = "PBN_DRIVES";
constexpr const char* kEvent = "PBN_EVENT";
constexpr const char* kStats = "PBN_LOOP_STATS";
constexpr const char* kCommand = "PBN_COMMAND";
constexpr const char* kRunRecord = "PBN_RUN_RECORD";
constexpr const char* kTarget = "PBN_TARGET";
}  // namespace channel

using TelemetryRing = rt::SpscRing<TelemetryRecord>;
struct RunRecord;
class TargetInput;

/// The non-real-time side: pops records and publishes them. Owns its LCM instances.
class TelemetryPublisher {
 public:
  /// url: the LCM URL ("" = none); log_file: an LCM log to write ("" = none); echo_events: print
  /// events on stderr. Throws std::runtime_error naming the URL or file that failed.
  TelemetryPublisher(TelemetryRing& ring, const std::string& url, const std::string& log_file, bool echo_events);
  ~TelemetryPublisher();
  /// Also write DIR/controller_shape.csv (reconstructed tip) and DIR/controller_decisions.csv
  /// (every PBN_CONTROLLER record) for plots. Before start().
  void write_csv(const std::string& dir);
  /// The run's record (run_record.hpp), published and logged at once: call it before start(), so
  /// that it is the log's first message.
  void record_run(const RunRecord& r);
  void start();
  /// Drains what is left (until a kEnd record) and stops.
  void stop();
  std::uint64_t published() const { return published_.load(); }
  /// Commands received on PBN_COMMAND (the latest), consumed by take_command().
  std::string take_command();
  /// Target mode: each reading received on PBN_TARGET is logged and posted to `in` (from the
  /// publisher's thread, its only producer). Before start().
  void feed_targets(TargetInput& in);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  TelemetryRing& ring_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> published_{0};
};

/// A target source's end of PBN_TARGET (target_t): the virtual bench's moving target, or a bridge
/// from an imaging system. Not for a real-time thread (it formats and sends a datagram).
class TargetSender {
 public:
  /// Throws std::runtime_error naming the URL when LCM cannot open it.
  explicit TargetSender(const std::string& url);
  ~TargetSender();
  /// One reading [m, the mission's frame]; the sequence numbers it sends increase by one.
  void send(double x_m, double y_m, double z_m);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pbn
