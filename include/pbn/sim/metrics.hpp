#pragma once
// Table III's error statistics over a recorded run (InsertionErrorStats, docs/metrics.md), and
// the settle depth.

#include <vector>

#include "pbn/error_statistics.hpp"

namespace pbn {

struct ErrorStats {
  double mean_m = 0.0, std_m = 0.0, max_m = 0.0;                 ///< depth-weighted, over depth >= settle
  double time_mean_m = 0.0, time_std_m = 0.0, time_max_m = 0.0;  ///< time-weighted, the same window
  int samples = 0;                                               ///< depth-weighted samples
  /// Depth of the first sample after the last one with error >= 0.5 mm (the depth after which
  /// the error stays below 0.5 mm); the first sample's depth if none is; -1 if the last is.
  double settle_depth_m = -1.0;
};

/// Errors against depth, in insertion order.
ErrorStats error_stats(const std::vector<double>& depth_m, const std::vector<double>& error_m, double settle_m);

}  // namespace pbn
