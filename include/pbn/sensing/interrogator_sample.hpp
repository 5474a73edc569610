#pragma once
// One sample of the FBG interrogator: for each channel, the peak wavelengths it found [nm].
// Fixed capacity, so that a sample can be filled and read on the real-time path.

#include <array>
#include <cstdint>

namespace pbn {

constexpr int kMaxChannels = 8;           ///< interrogator channels (one per fiber core)
constexpr int kMaxPeaksPerChannel = 128;  ///< peaks one channel can report in a sample

struct InterrogatorSample {
  std::uint64_t sequence = 0;     ///< source sample number
  std::int64_t timestamp_ns = 0;  ///< source time stamp
  std::int64_t host_ns = 0;       ///< arrival on the host's monotonic clock, where the source stamps it (0: not stamped)
  /// A mean of several records (StreamClient, interrogator.average): the oldest record's stamp;
  /// timestamp_ns is then the records' mean stamp. 0: a single record.
  std::int64_t first_stamp_ns = 0;
  int channels = 0;
  std::array<int, kMaxChannels> peak_count{};
  std::array<std::array<double, kMaxPeaksPerChannel>, kMaxChannels> peaks_nm{};

  void clear() noexcept {
    channels = 0;
    peak_count.fill(0);
  }
  /// Appends a peak to channel c; returns false (and drops it) when the channel is full.
  bool add_peak(int c, double nm) noexcept {
    int& n = peak_count[static_cast<std::size_t>(c)];
    if (n >= kMaxPeaksPerChannel) return false;
    peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(n++)] = nm;
    return true;
  }
};

}  // namespace pbn
