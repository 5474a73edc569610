#include "pbn/needle/pbn_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "pbn/units.hpp"

namespace pbn {

void PbnModel::configure(const PbnConfig& c) {
  if (!(c.eta_per_m2 > 0.0) || !std::isfinite(c.eta_per_m2))
    throw std::invalid_argument("needle.eta_per_m_per_mm must be > 0 (got " + std::to_string(units::per_m2_to_per_m_per_mm(c.eta_per_m2)) +
                                ")");
  if (!(c.o_max_m > 0.0) || !std::isfinite(c.o_max_m))
    throw std::invalid_argument("needle.o_max_mm must be > 0 (got " + std::to_string(units::m_to_mm(c.o_max_m)) + ")");
  if (!(c.centroid_radius_m >= 0.0) || !std::isfinite(c.centroid_radius_m))
    throw std::invalid_argument("needle.centroid_radius_mm must be >= 0");
  for (int i = 0; i < kSegments; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!std::isfinite(c.bending_rad[k]) || !std::isfinite(c.position_rad[k]))
      throw std::invalid_argument("needle.bending_deg / position_deg of segment " + std::to_string(i + 1) + " must be finite");
    pi_.col(i) << std::cos(c.bending_rad[k]), std::sin(c.bending_rad[k]);  // eq. (4)
    seg_dir_.col(i) << std::cos(c.position_rad[k]), std::sin(c.position_rad[k]);
  }
  // Diagonal partner: the segment whose centroid is most nearly opposite; it must be mutual.
  for (int i = 0; i < kSegments; ++i) {
    int best = -1;
    double best_dot = 2.0;
    for (int j = 0; j < kSegments; ++j) {
      if (j == i) continue;
      const double d = seg_dir_.col(i).dot(seg_dir_.col(j));
      if (d < best_dot) best_dot = d, best = j;
    }
    diagonal_[static_cast<std::size_t>(i)] = best;
  }
  for (int i = 0; i < kSegments; ++i)
    if (diagonal_[static_cast<std::size_t>(diagonal_[static_cast<std::size_t>(i)])] != i)
      throw std::invalid_argument("needle.position_deg: segments must form two diagonal pairs (segment " + std::to_string(i + 1) +
                                  " has no mutual diagonal)");
  antipodal_ = true;
  for (int i = 0; i < kSegments; ++i)
    if ((pi_.col(i) + pi_.col(diagonal(i))).norm() > 1e-9) antipodal_ = false;
  config_ = c;
  eta_pi_ = c.eta_per_m2 * pi_;  // eta I Pi
  int k = 0;
  for (int i = 0; i < kSegments && k < 2; ++i)
    if (diagonal(i) > i) {
      pair_first_[static_cast<std::size_t>(k)] = i;
      pair_axes_.col(k++) = eta_pi_.col(i);
    }
}

}  // namespace pbn
