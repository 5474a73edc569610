#include "pbn/error_statistics.hpp"

#include <algorithm>
#include <cmath>

namespace pbn {

void InsertionErrorStats::Sums::add(double e) noexcept {
  sum += e;
  sum2 += e * e;
  max = std::max(max, e);
  ++n;
}

ErrorSummary InsertionErrorStats::Sums::summary() const noexcept {
  ErrorSummary s;
  s.samples = n;
  if (n == 0) return s;
  s.mean_m = sum / static_cast<double>(n);
  s.std_m = std::sqrt(std::max(0.0, sum2 / static_cast<double>(n) - s.mean_m * s.mean_m));
  s.max_m = max;
  return s;
}

void InsertionErrorStats::reset(double window_from_m) noexcept {
  from_m_ = window_from_m;
  next_depth_m_ = window_from_m;
  depth_ = Sums{};
  time_ = Sums{};
}

void InsertionErrorStats::add(double depth_m, double error_m) noexcept {
  if (!std::isfinite(depth_m) || !std::isfinite(error_m)) return;
  const double d = depth_m + kDepthTolerance_m;
  if (d < from_m_) return;
  time_.add(error_m);
  if (d < next_depth_m_) return;  // no new depth since the last depth-weighted sample
  depth_.add(error_m);
  // The next sample is due at the next multiple of the step after this depth, counted from the
  // window's start.
  next_depth_m_ = from_m_ + (std::floor((d - from_m_) / kDepthStep_m) + 1.0) * kDepthStep_m;
}

}  // namespace pbn
