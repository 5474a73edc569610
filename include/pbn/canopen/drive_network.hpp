#pragma once
// The CANopen master for four drives on one bus: receives and dispatches every
// frame, supervises the bus state, and sends each CAN cycle's RPDOs, then SYNC, and the master's
// heartbeat. Real-time safe after configure().

#include <array>

#include "pbn/canopen/drive.hpp"

namespace pbn::canopen {

/// The drives on the bus (one per needle segment; the bench checks the two agree).
constexpr int kDrives = 4;

struct NetworkCounters {
  std::uint64_t syncs = 0, frames_in = 0, foreign_frames = 0, error_frames = 0;
  std::uint64_t send_failures = 0;  ///< SYNC or heartbeat frames the bus did not take
};

class DriveNetwork {
 public:
  /// Validates every drive (distinct node ids) and installs the bus's receive filters.
  void configure(const MasterConfig& master, const std::array<DriveConfig, kDrives>& drives, can::Bus& bus);
  /// Starts every drive's boot sequence.
  void begin(double t) noexcept;
  /// Drains the receive queue (at most max_frames), dispatches, runs each link's timeouts.
  void poll(double t, int max_frames = 4096) noexcept;
  /// One CAN cycle: each drive's RPDO, then SYNC; the master heartbeat when due.
  void cycle(double t) noexcept;
  /// Every drive to quick stop (the safe state on any fault).
  void quick_stop_all() noexcept;
  /// Fault reset of every faulted drive; the number of drives a reset was started on.
  int fault_reset_all(double t) noexcept;
  /// The first drive that neither a fault reset nor a new enable can bring back (-1: none).
  int first_unrecoverable() const noexcept;
  /// After a fault: every faulted drive reset, every quick-stopped one enabled again, each at its
  /// position; the number started. Call only when first_unrecoverable() is -1.
  int recover_all(double t) noexcept;

  /// The end of a run, once every drive is confirmed stopped: DriveLink::request_release on each
  /// drive that can be released (not failed, not lost; a drive in its own fault keeps it); the
  /// number started.
  int release_all(double t) noexcept;
  /// A release is still under way on some drive (each ends released or kReleaseFailed).
  bool releasing() const noexcept;
  int released_count() const noexcept;

  bool all_operational() const noexcept;
  bool any_fault() const noexcept;  ///< a link in kFault or kFailed
  bool all_safe() const noexcept;
  /// The first faulted link (-1: none).
  int first_fault() const noexcept;
  DriveLink& link(int i) { return links_[static_cast<std::size_t>(i)]; }
  const DriveLink& link(int i) const { return links_[static_cast<std::size_t>(i)]; }
  can::Bus& bus() { return *bus_; }
  const NetworkCounters& counters() const { return counters_; }
  const MasterConfig& config() const { return master_; }

 private:
  MasterConfig master_;
  std::array<DriveLink, kDrives> links_{};
  can::Bus* bus_ = nullptr;
  double next_heartbeat_s_ = 0.0;
  NetworkCounters counters_;
  bool bus_off_reported_ = false;
};

}  // namespace pbn::canopen
