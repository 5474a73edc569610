#include "pbn/sensing/shape_memory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace pbn {

void ShapeMemory::configure(double cell_m, double length_m, double process_noise) {
  if (!(cell_m > 0.0) || !(length_m > cell_m) || !(process_noise >= 0.0))
    throw std::invalid_argument("sensor.memory_cell_mm / memory_length_mm / memory_process_noise out of range");
  cell_m_ = cell_m;
  q_ = process_noise;
  const auto n = static_cast<std::size_t>(std::ceil(length_m / cell_m));
  x_.assign(n, ptf::Curvature::Zero());
  P_.assign(n, 0.0);
  t_.assign(n, 0.0);
  seen_.assign(n, 0);
  const std::size_t nb = (n + kBlock - 1) / kBlock;
  block_R_.assign(nb, Eigen::Matrix3d::Identity());
  block_p_.assign(nb, Eigen::Vector3d::Zero());
  block_dirty_from_.assign(nb, 0);
  cell_frame_.resize(nb * kBlock);
  block_seen_.assign(nb, 0);
  prefix_R_.assign(nb + 1, Eigen::Matrix3d::Identity());
  prefix_p_.assign(nb + 1, Eigen::Vector3d::Zero());
  reset();
}

void ShapeMemory::reset() noexcept {
  std::fill(x_.begin(), x_.end(), ptf::Curvature::Zero());
  std::fill(P_.begin(), P_.end(), 0.0);
  std::fill(seen_.begin(), seen_.end(), 0);
  std::fill(block_dirty_from_.begin(), block_dirty_from_.end(), 0);
  std::fill(block_seen_.begin(), block_seen_.end(), 0);
  prefix_blocks_ = 0;
  deepest_m_ = -1.0;
}

void ShapeMemory::update(double s, const ptf::Curvature& z, double R, double t) noexcept {
  if (!(s >= 0.0) || !z.allFinite() || !(R > 0.0) || !std::isfinite(R)) return;
  const int i = cell_of(s);
  if (i >= cells()) return;
  const auto k = static_cast<std::size_t>(i);
  if (!seen_[k]) {
    x_[k] = z;
    P_[k] = R;
    seen_[k] = 1;
    ++block_seen_[k / kBlock];
  } else {
    const double P = P_[k] + q_ * std::max(0.0, t - t_[k]);  // predict: random walk
    const double K = P / (P + R);                            // update
    x_[k] += K * (z - x_[k]);
    P_[k] = (1.0 - K) * P;
  }
  t_[k] = t;
  std::uint8_t& from = block_dirty_from_[k / kBlock];
  from = std::min(from, static_cast<std::uint8_t>(k % kBlock));
  prefix_blocks_ = std::min(prefix_blocks_, static_cast<int>(k / kBlock));
  deepest_m_ = std::max(deepest_m_, s);
}

ptf::Curvature ShapeMemory::at(double s) const noexcept {
  if (!(s >= 0.0) || x_.empty()) return ptf::Curvature::Zero();
  for (int i = std::min(cell_of(s), cells() - 1); i >= 0; --i)
    if (seen_[static_cast<std::size_t>(i)]) return x_[static_cast<std::size_t>(i)];
  return ptf::Curvature::Zero();
}

double ShapeMemory::variance_at(double s) const noexcept {
  const int i = cell_of(s);
  if (!(s >= 0.0) || i >= cells() || !seen_[static_cast<std::size_t>(i)]) return std::numeric_limits<double>::infinity();
  return P_[static_cast<std::size_t>(i)];
}

void ShapeMemory::refresh_block(int b) const noexcept {
  const auto k = static_cast<std::size_t>(b);
  const int from = block_dirty_from_[k];
  ptf::Frame F = from == 0
                     ? ptf::Frame{Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero()}
                     : cell_frame_[static_cast<std::size_t>(b * kBlock + from - 1)];
  for (int i = b * kBlock + from; i < (b + 1) * kBlock; ++i) {
    ptf::advance(F, x_[static_cast<std::size_t>(i)], cell_m_);
    cell_frame_[static_cast<std::size_t>(i)] = F;
  }
  block_R_[k].col(0) = F.T;
  block_R_[k].col(1) = F.N1;
  block_R_[k].col(2) = F.N2;
  block_p_[k] = F.p;
  block_dirty_from_[k] = kBlock;
}

bool LeadOutHistory::at(double s, ptf::Curvature& c) const noexcept {
  for (int k = 0; k < count; ++k) {  // newest first: a later pass over the same arc wins
    const Span& sp = spans[static_cast<std::size_t>((head - 1 - k + kCapacity) % kCapacity)];
    if (s >= sp.from_m && s < sp.to_m) {
      c = sp.c;
      return true;
    }
  }
  return false;
}

Eigen::Matrix4d ShapeMemory::integrate(const Eigen::Matrix4d& entry, double tip_s, const LeadOutHistory* steered) const noexcept {
  if (!(tip_s > 0.0)) return entry;
  tip_s = std::min(tip_s, static_cast<double>(cells() + 1) * cell_m_);  // bounded work, whatever the caller passes
  const double stored_end = std::min(std::max(deepest_m_, 0.0), tip_s);
  const int n_full = std::min(cell_of(stored_end), cells());
  // Whole blocks whose every cell is observed go through the cache; a block with a gap (the
  // gap holds the last value before it) is stepped cell by cell.
  Eigen::Matrix3d R = entry.topLeftCorner<3, 3>();
  Eigen::Vector3d p = entry.topRightCorner<3, 1>();
  ptf::Curvature c = ptf::Curvature::Zero();
  int i = 0;
  // Resume after the leading whole blocks integrated before from the same entry pose.
  if (!(entry == prefix_entry_)) prefix_entry_ = entry, prefix_blocks_ = 0;
  const int resume = std::min(prefix_blocks_, n_full / kBlock);
  if (resume > 0) {
    R = prefix_R_[static_cast<std::size_t>(resume)];
    p = prefix_p_[static_cast<std::size_t>(resume)];
    c = x_[static_cast<std::size_t>(resume * kBlock - 1)];
    i = resume * kBlock;
  }
  while (i < n_full) {
    const int b = i / kBlock;
    const bool whole = i % kBlock == 0 && i + kBlock <= n_full && block_seen_[static_cast<std::size_t>(b)] == kBlock;
    if (whole) {
      if (block_dirty_from_[static_cast<std::size_t>(b)] < kBlock) refresh_block(b);
      p += R * block_p_[static_cast<std::size_t>(b)];
      R = R * block_R_[static_cast<std::size_t>(b)];
      c = x_[static_cast<std::size_t>(i + kBlock - 1)];
      i += kBlock;
      if (b == prefix_blocks_) {  // still whole from the entry on: keep the pose after it
        const auto next = static_cast<std::size_t>(b) + 1;
        prefix_R_[next] = R;
        prefix_p_[next] = p;
        prefix_blocks_ = b + 1;
      }
      continue;
    }
    ptf::Frame F{R.col(0), R.col(1), R.col(2), p};
    ptf::Curvature ci = c;  // gaps hold the last value, or take what was steered there
    if (seen_[static_cast<std::size_t>(i)])
      c = ci = x_[static_cast<std::size_t>(i)];
    else if (steered != nullptr)
      steered->at((i + 0.5) * cell_m_, ci);
    ptf::advance(F, ci, cell_m_);  // eq. (1), exact for the cell's constant curvature
    R << F.T, F.N1, F.N2;
    p = F.p;
    ++i;
  }
  ptf::Frame F{R.col(0), R.col(1), R.col(2), p};
  const double rest = stored_end - n_full * cell_m_;
  if (rest > 0.0 && n_full < cells()) {
    if (seen_[static_cast<std::size_t>(n_full)])
      c = x_[static_cast<std::size_t>(n_full)];
    else if (steered != nullptr)
      steered->at(n_full * cell_m_ + 0.5 * rest, c);
    ptf::advance(F, c, rest);
  }
  if (tip_s > stored_end) {  // the lead-out
    if (steered == nullptr) {
      ptf::advance(F, tip_curvature(), tip_s - stored_end);  // the paper: the tip set's curvature
    } else {
      // Steps of at most one cell, each with the curvature steered there (or the tip set's).
      const ptf::Curvature tip_c = tip_curvature();
      for (double a = stored_end; a < tip_s - 1e-12;) {
        const double b = std::min(tip_s, a + cell_m_);
        ptf::Curvature cs = tip_c;
        steered->at(0.5 * (a + b), cs);
        ptf::advance(F, cs, b - a);
        a = b;
      }
    }
  }
  return F.pose();
}

void ShapeMemory::sample_shape(const Eigen::Matrix4d& entry, double tip_s, double step, std::vector<Eigen::Vector3d>& out) const {
  out.clear();
  out.push_back(entry.block<3, 1>(0, 3));
  for (double s = step; s < tip_s + 0.5 * step; s += step) out.push_back(integrate(entry, std::min(s, tip_s)).block<3, 1>(0, 3));
}

int ShapeMemory::sample_shape(const Eigen::Matrix4d& entry, double tip_s, double step, Eigen::Vector3d* out, int max) const noexcept {
  if (max <= 0 || !(step > 0.0)) return 0;
  int n = 0;
  out[n++] = entry.block<3, 1>(0, 3);
  for (double s = step; s < tip_s + 0.5 * step && n < max; s += step) out[n++] = integrate(entry, std::min(s, tip_s)).block<3, 1>(0, 3);
  return n;
}

}  // namespace pbn
