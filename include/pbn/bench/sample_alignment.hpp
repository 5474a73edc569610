#pragma once
// Each interrogator sample paired with the drives' positions at the sample's own time.
//
// The pipeline predicts every grating from the segments' depths. Where a set crosses the tissue
// surface its prediction steps by about 2 nm (docs/sensing.md), so a sample paired with
// positions from another instant is predicted on the wrong side of the step. The drives latch
// their positions at SYNC (CiA 402 synchronous TPDOs), whose send time the master knows; the
// interrogator stamps each sample on its own clock. InterrogatorClock maps the stamps onto the
// controller's clock, PositionHistory interpolates the positions at that time.
// Both are fixed-size and real-time safe: no allocation, no exception.

#include <array>
#include <cstdint>

#include "pbn/canopen/drive_network.hpp"
#include "pbn/needle/pbn_model.hpp"

namespace pbn {

/// The interrogator's time stamps on the controller's clock. The offset between the two clocks
/// is the smallest (arrival - stamp) seen over a sliding window of two blocks of samples: the
/// sample that travelled fastest bounds the offset, and the window follows a slow drift between
/// the clocks. A stamp of 0 (an interrogator without time stamps) gives the arrival time. A
/// jump of the offset by more than kResyncS (the interrogator restarted or its clock was set)
/// starts the estimate afresh. The latest a sample arrived beyond the fastest in the window is kept
/// as max_delay_s(): the delivery's worst delay (the instrument, the network, the thread that
/// hands the samples over), over the object's life.
class InterrogatorClock {
 public:
  static constexpr double kResyncS = 0.5;
  /// block: samples per block (the window holds two).
  explicit InterrogatorClock(int block = 100) noexcept : block_(block > 0 ? block : 1) {}

  void reset() noexcept {
    have_ = false;
    n_ = 0;
  }

  /// The sample's time on the controller's clock [s], from its stamp [ns, the interrogator's
  /// clock] and its arrival [s, the controller's clock]; never later than the arrival.
  [[nodiscard]] double to_local(std::int64_t stamp_ns, double arrival_s) noexcept {
    if (stamp_ns == 0) return arrival_s;
    const double stamp_s = static_cast<double>(stamp_ns) * 1e-9;
    const double d = arrival_s - stamp_s;
    if (have_ && (d < offset() - kResyncS || d > offset() + kResyncS)) reset();
    if (!have_) {
      have_ = true;
      prev_min_ = cur_min_ = d;
      n_ = 0;
    }
    if (d < cur_min_) cur_min_ = d;
    if (++n_ >= block_) {
      prev_min_ = cur_min_;
      cur_min_ = d;
      n_ = 0;
    }
    if (d - offset() > max_delay_s_) max_delay_s_ = d - offset();
    return peek_local(stamp_ns, arrival_s);
  }

  /// to_local() without updating the estimate: another stamp of the same sample (an average's oldest).
  [[nodiscard]] double peek_local(std::int64_t stamp_ns, double arrival_s) const noexcept {
    if (stamp_ns == 0 || !have_) return arrival_s;
    const double t = static_cast<double>(stamp_ns) * 1e-9 + offset();
    return t < arrival_s ? t : arrival_s;
  }
  /// arrival - stamp of the fastest sample in the window [s] (0 before the first stamp).
  double offset() const noexcept {
    if (!have_) return 0.0;
    return prev_min_ < cur_min_ ? prev_min_ : cur_min_;
  }
  /// The largest (arrival - stamp) - offset() seen [s]; 0 before the first stamp. reset() keeps it.
  double max_delay_s() const noexcept { return max_delay_s_; }

 private:
  int block_;
  bool have_ = false;
  int n_ = 0;
  double prev_min_ = 0.0, cur_min_ = 0.0;
  double max_delay_s_ = 0.0;
};

/// The drives' positions as latched at each SYNC, for the last kCapacity CAN cycles.
class PositionHistory {
 public:
  static constexpr int kCapacity = 64;

  void reset() noexcept { n_ = 0; }

  /// The positions [m] latched at time t_s (the SYNC they answer). Times must not decrease; an
  /// entry at the same time replaces the last one.
  void record(double t_s, const Offsets& l_m) noexcept {
    if (n_ > 0 && !(t_s > at_index(n_ - 1).t_s)) {
      at_index(n_ - 1) = {at_index(n_ - 1).t_s, l_m};
      return;
    }
    head_ = (head_ + 1) % kCapacity;
    ring_[static_cast<std::size_t>(head_)] = {t_s, l_m};
    if (n_ < kCapacity) ++n_;
  }

  bool empty() const noexcept { return n_ == 0; }

  /// The positions at time t_s [m]: interpolated between the two SYNCs around it; after the
  /// newest, extrapolated at the last interval's velocity for at most that interval (a sample is
  /// usually newer than the last SYNC answered, by up to a CAN cycle), then held; before the
  /// oldest, the oldest. Empty: zero.
  [[nodiscard]] Offsets at(double t_s) const noexcept {
    if (n_ == 0) return Offsets::Zero();
    const Entry& newest = at_index(n_ - 1);
    if (!(t_s < newest.t_s)) {
      if (n_ < 2) return newest.l_m;
      const Entry& before = at_index(n_ - 2);
      const double span = newest.t_s - before.t_s;
      const double ahead = t_s - newest.t_s < span ? t_s - newest.t_s : span;
      return newest.l_m + (ahead / span) * (newest.l_m - before.l_m);
    }
    for (int i = n_ - 2; i >= 0; --i) {
      const Entry& a = at_index(i);
      if (a.t_s <= t_s) {
        const Entry& b = at_index(i + 1);
        const double w = (t_s - a.t_s) / (b.t_s - a.t_s);
        return a.l_m + w * (b.l_m - a.l_m);
      }
    }
    return at_index(0).l_m;
  }

 private:
  struct Entry {
    double t_s = 0.0;
    Offsets l_m = Offsets::Zero();
  };
  // i = 0 the oldest, n_ - 1 the newest.
  Entry& at_index(int i) noexcept { return ring_[static_cast<std::size_t>((head_ - (n_ - 1) + i + kCapacity) % kCapacity)]; }
  const Entry& at_index(int i) const noexcept { return ring_[static_cast<std::size_t>((head_ - (n_ - 1) + i + kCapacity) % kCapacity)]; }

  std::array<Entry, kCapacity> ring_{};
  int head_ = kCapacity - 1, n_ = 0;
};

/// The bench's pairing: the SYNC times, the positions that answer them, the sample clock.
class SampleAligner {
 public:
  void reset() noexcept {
    clock_.reset();
    history_.reset();
    last_sync_s_ = last_recorded_s_ = -1.0;
  }
  /// The insertion lengths' zero moved (homing): the history is of the old zero.
  void rezero() noexcept { history_.reset(); }
  /// A SYNC was sent at t_s.
  void on_sync(double t_s) noexcept { last_sync_s_ = t_s; }
  /// After the bus was polled, with the insertion lengths l_m [m] the drives now report: they are
  /// recorded at the last SYNC's time once every drive has answered it.
  void on_feedback(const canopen::DriveNetwork& net, const Offsets& l_m) noexcept {
    if (last_sync_s_ < 0.0 || last_sync_s_ == last_recorded_s_) return;
    for (int i = 0; i < canopen::kDrives; ++i)
      if (!(net.link(i).status().last_feedback_s > last_sync_s_)) return;
    history_.record(last_sync_s_, l_m);
    last_recorded_s_ = last_sync_s_;
  }
  /// The insertion lengths [m] at the time of a sample stamped stamp_ns that arrived at
  /// arrival_s; now_m before any SYNC was answered.
  [[nodiscard]] Offsets at_sample(std::int64_t stamp_ns, double arrival_s, const Offsets& now_m) noexcept {
    const double t = clock_.to_local(stamp_ns, arrival_s);
    return history_.empty() ? now_m : history_.at(t);
  }
  /// The insertion lengths [m] at another stamp of the sample at_sample() was last given (its
  /// average's oldest record), without touching the clock's estimate.
  [[nodiscard]] Offsets at_stamp(std::int64_t stamp_ns, double arrival_s, const Offsets& now_m) const noexcept {
    return history_.empty() ? now_m : history_.at(clock_.peek_local(stamp_ns, arrival_s));
  }
  const InterrogatorClock& clock() const { return clock_; }

 private:
  InterrogatorClock clock_;
  PositionHistory history_;
  double last_sync_s_ = -1.0, last_recorded_s_ = -1.0;
};

}  // namespace pbn
