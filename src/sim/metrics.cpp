#include "pbn/sim/metrics.hpp"

#include <algorithm>

namespace pbn {

ErrorStats error_stats(const std::vector<double>& depth, const std::vector<double>& err, double settle_m) {
  ErrorStats m;
  const std::size_t n = std::min(depth.size(), err.size());
  InsertionErrorStats acc(settle_m);
  std::size_t last_bad = n;
  for (std::size_t i = 0; i < n; ++i) {
    if (err[i] >= 0.5e-3) last_bad = i;
    acc.add(depth[i], err[i]);
  }
  const ErrorSummary d = acc.depth_weighted(), t = acc.time_weighted();
  m.mean_m = d.mean_m, m.std_m = d.std_m, m.max_m = d.max_m, m.samples = static_cast<int>(d.samples);
  m.time_mean_m = t.mean_m, m.time_std_m = t.std_m, m.time_max_m = t.max_m;
  if (n == 0)
    m.settle_depth_m = -1.0;
  else if (last_bad == n)
    m.settle_depth_m = depth.front();
  else
    m.settle_depth_m = last_bad + 1 < n ? depth[last_bad + 1] : -1.0;
  return m;
}

}  // namespace pbn
