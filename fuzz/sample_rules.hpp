#pragma once
// What any interrogator decoder accepted must satisfy (the fuzz targets abort otherwise): a
// channel count in range, peak counts in range, every peak finite, in the band and strictly
// ascending within its channel.
#include <cmath>
#include <cstdlib>

#include "pbn/interrogator/datagram.hpp"

inline void check_accepted_sample(const pbn::InterrogatorSample& out, const pbn::interrogator::DatagramLimits& lim) {
  if (out.channels < 1 || out.channels > pbn::kMaxChannels) std::abort();
  for (int c = 0; c < out.channels; ++c) {
    const int n = out.peak_count[static_cast<std::size_t>(c)];
    if (n < 0 || n > pbn::kMaxPeaksPerChannel) std::abort();
    for (int k = 0; k < n; ++k) {
      const double v = out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)];
      if (!std::isfinite(v) || v < lim.min_nm || v > lim.max_nm) std::abort();
      if (k > 0 && !(v > out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k - 1)])) std::abort();
    }
  }
}
