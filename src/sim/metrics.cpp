#include "pbn/sim/metrics.hpp"

#include <algorithm>
#include <cmath>

namespace pbn {

ErrorStats error_stats(const std::vector<double>& depth, const std::vector<double>& err, double settle_m) {
  ErrorStats m;
  const std::size_t n = std::min(depth.size(), err.size());
  double sum = 0.0, sum2 = 0.0;
  std::size_t last_bad = n;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = depth[i], e = err[i];
    if (e >= 0.5e-3) last_bad = i;
    if (d < settle_m) continue;
    sum += e;
    sum2 += e * e;
    m.max_m = std::max(m.max_m, e);
    ++m.samples;
  }
  if (m.samples > 0) {
    m.mean_m = sum / m.samples;
    m.std_m = std::sqrt(std::max(0.0, sum2 / m.samples - m.mean_m * m.mean_m));
  }
  if (n == 0)
    m.settle_depth_m = -1.0;
  else if (last_bad == n)
    m.settle_depth_m = depth.front();
  else
    m.settle_depth_m = last_bad + 1 < n ? depth[last_bad + 1] : -1.0;
  return m;
}

}  // namespace pbn
