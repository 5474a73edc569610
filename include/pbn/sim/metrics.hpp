#pragma once
// Table III's error statistics, computed one way for every closed loop.

#include <vector>

namespace pbn {

struct ErrorStats {
  double mean_m = 0.0, std_m = 0.0, max_m = 0.0;  ///< over the samples at depth >= settle
  int samples = 0;
  /// Depth of the first sample after the last one with error >= 0.5 mm (the depth after which
  /// the error stays below 0.5 mm); the first sample's depth if none is; -1 if the last is.
  double settle_depth_m = -1.0;
};

/// Errors against depth, in insertion order.
ErrorStats error_stats(const std::vector<double>& depth_m, const std::vector<double>& error_m, double settle_m);

}  // namespace pbn
