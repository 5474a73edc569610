#include "pbn/canopen/drive_network.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace pbn::canopen {

void DriveNetwork::configure(const MasterConfig& master, const std::array<DriveConfig, kDrives>& drives, can::Bus& bus) {
  for (int i = 0; i < kDrives; ++i) {
    for (int j = 0; j < i; ++j)
      if (drives[static_cast<std::size_t>(i)].node_id == drives[static_cast<std::size_t>(j)].node_id)
        throw std::invalid_argument("drives.node_ids: node " + std::to_string(drives[static_cast<std::size_t>(i)].node_id) +
                                    " is used by two segments");
    links_[static_cast<std::size_t>(i)].configure(drives[static_cast<std::size_t>(i)], master);
  }
  master_ = master;
  bus_ = &bus;
  std::vector<can::Filter> f;
  for (const DriveConfig& d : drives) {
    const auto id = static_cast<std::uint32_t>(d.node_id);
    for (std::uint32_t base : {kEmcyBase, kTpdo1Base, kSdoTxBase, kHeartbeatBase}) f.push_back({base + id, 0x7FF});
  }
  bus.set_filters(f);
  counters_ = NetworkCounters{};
}

void DriveNetwork::begin(double t) noexcept {
  for (DriveLink& l : links_) l.begin(t);
  next_heartbeat_s_ = t;
  bus_off_reported_ = false;
}

void DriveNetwork::poll(double t, int max_frames) noexcept {
  can::Frame f;
  for (int n = 0; n < max_frames && bus_->receive(f); ++n) {
    ++counters_.frames_in;
    if (f.flags & can::Frame::kError) {
      ++counters_.error_frames;
      continue;
    }
    // Dispatch by node id (the low 7 bits of the default connection set).
    const auto node = static_cast<int>(f.id & 0x7F);
    bool mine = false;
    for (DriveLink& l : links_)
      if (l.config().node_id == node) {
        l.on_frame(f, t);
        mine = true;
      }
    if (!mine) ++counters_.foreign_frames;
  }
  if (bus_->state() == can::BusState::kBusOff && !bus_off_reported_) {
    bus_off_reported_ = true;
    for (DriveLink& l : links_)
      l.fail(DriveFault::kBusOff,
             "CAN bus-off: no frame reaches the drives; they stop on their own when the master's heartbeat is missed (0x1016)");
  }
  if (bus_->state() != can::BusState::kBusOff) bus_off_reported_ = false;
  for (DriveLink& l : links_) l.tick(t, *bus_);
}

void DriveNetwork::cycle(double t) noexcept {
  if (bus_->state() == can::BusState::kBusOff) return;
  for (DriveLink& l : links_) l.cycle(t, *bus_);
  // A SYNC or heartbeat that cannot be queued is counted; the drives' own sends fault on a full
  // queue (DriveLink), and a drive that misses the master's heartbeat stops by itself.
  if (bus_->send(sync_frame()) != can::SendStatus::kOk) ++counters_.send_failures;
  ++counters_.syncs;
  if (t >= next_heartbeat_s_) {
    if (bus_->send(heartbeat(static_cast<std::uint8_t>(master_.master_node_id), NmtState::kOperational)) != can::SendStatus::kOk)
      ++counters_.send_failures;
    next_heartbeat_s_ = t + master_.master_heartbeat_s;
  }
}

void DriveNetwork::quick_stop_all() noexcept {
  for (DriveLink& l : links_) l.quick_stop();
}

int DriveNetwork::fault_reset_all(double t) noexcept {
  int n = 0;
  for (DriveLink& l : links_) n += l.request_fault_reset(t) ? 1 : 0;
  return n;
}

int DriveNetwork::first_unrecoverable() const noexcept {
  for (int i = 0; i < kDrives; ++i)
    if (!links_[static_cast<std::size_t>(i)].recoverable()) return i;
  return -1;
}

int DriveNetwork::recover_all(double t) noexcept {
  int n = 0;
  for (DriveLink& l : links_) n += (l.request_fault_reset(t) || l.request_reenable(t)) ? 1 : 0;
  return n;
}

int DriveNetwork::release_all(double t) noexcept {
  int n = 0;
  for (DriveLink& l : links_) n += l.request_release(t) ? 1 : 0;
  return n;
}

bool DriveNetwork::releasing() const noexcept {
  for (const DriveLink& l : links_)
    if (l.status().phase == LinkPhase::kRelease) return true;
  return false;
}

int DriveNetwork::released_count() const noexcept {
  int n = 0;
  for (const DriveLink& l : links_) n += l.released() ? 1 : 0;
  return n;
}

bool DriveNetwork::all_operational() const noexcept {
  for (const DriveLink& l : links_)
    if (!l.operational()) return false;
  return true;
}

bool DriveNetwork::any_fault() const noexcept { return first_fault() >= 0; }

int DriveNetwork::first_fault() const noexcept {
  for (int i = 0; i < kDrives; ++i) {
    const LinkPhase p = links_[static_cast<std::size_t>(i)].status().phase;
    if (p == LinkPhase::kFault || p == LinkPhase::kFailed) return i;
  }
  return -1;
}

bool DriveNetwork::all_safe() const noexcept {
  for (const DriveLink& l : links_)
    if (!l.safe()) return false;
  return true;
}

}  // namespace pbn::canopen
