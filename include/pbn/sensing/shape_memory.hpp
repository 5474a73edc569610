#pragma once
// Follow-the-leader shape memory (Section IV.2): the curvature pair along the inserted arc
// length, written by the tip FBG set as the needle advances and fused by a Kalman filter when
// later FBG sets (of any fiber) pass the same arc-length positions. The points are fixed to
// the tissue; the memory therefore reconstructs insertions deeper than the sensorized length
// without extrapolation. The lead-out (tip FBG set to tip) takes the tip set's curvature.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "pbn/geometry/ptf.hpp"

namespace pbn {

/// The curvature the needle was steered with over recent advances, for the lead-out (the part
/// between the deepest FBG measurement and the tip, which no grating has seen yet).
struct LeadOutHistory {
  static constexpr int kCapacity = 32;
  struct Span {
    double from_m, to_m;
    ptf::Curvature c;
  };
  std::array<Span, kCapacity> spans{};
  int count = 0, head = 0;  // a ring: the newest kCapacity spans
  void clear() noexcept { count = head = 0; }
  void add(double from_m, double to_m, const ptf::Curvature& c) noexcept {
    spans[static_cast<std::size_t>(head)] = {from_m, to_m, c};
    head = (head + 1) % kCapacity;
    count = count < kCapacity ? count + 1 : kCapacity;
  }
  const Span& newest() const noexcept { return spans[static_cast<std::size_t>((head - 1 + kCapacity) % kCapacity)]; }
  /// The curvature steered at arc length s, if a span covers it.
  bool at(double s, ptf::Curvature& c) const noexcept;
};

class ShapeMemory {
 public:
  /// Allocates cells of cell_m up to length_m. process_noise [(1/m)^2 per s] grows each cell's
  /// variance between updates, so the memory follows slow changes (tissue motion).
  void configure(double cell_m, double length_m, double process_noise);
  void reset() noexcept;

  /// One measurement z [1/m] with variance R [(1/m)^2] of the curvature at arc length s [m], at
  /// time t [s]: a scalar-gain Kalman update of the cell containing s. Outside [0, length): ignored.
  void update(double s_m, const ptf::Curvature& z, double variance, double t_s) noexcept;

  /// The deepest arc length measured so far [m] (-1 before the first measurement).
  double deepest_m() const { return deepest_m_; }
  /// The stored curvature at s: the cell's estimate, the last observed cell before s for gaps,
  /// zero before the first observed cell.
  ptf::Curvature at(double s_m) const noexcept;
  /// The fused curvature at the deepest measured position (the lead-out's curvature).
  ptf::Curvature tip_curvature() const noexcept { return deepest_m_ < 0.0 ? ptf::Curvature::Zero() : at(deepest_m_); }
  /// The cell's estimate at s when that cell has been measured (true), else false.
  bool measured(double s_m, ptf::Curvature& c) const noexcept {
    if (!(s_m >= 0.0)) return false;
    const int i = cell_of(s_m);
    if (i >= cells() || !seen_[static_cast<std::size_t>(i)]) return false;
    c = x_[static_cast<std::size_t>(i)];
    return true;
  }
  /// Variance of the cell holding s [(1/m)^2] (infinite when unobserved).
  double variance_at(double s_m) const noexcept;

  /// Integrates eq. (1) from the entry pose over the stored cells up to the deepest measurement,
  /// then over the lead-out with tip_curvature() up to tip_s (the needle tip's arc length).
  /// With `steered`, the lead-out follows the recorded spans where they cover it (the tip set's
  /// curvature elsewhere), and so does every cell no set has measured (the arc before the first
  /// accepted reading, a gap): what the needle was steered with there, not a straight line.
  Eigen::Matrix4d integrate(const Eigen::Matrix4d& entry_pose, double tip_s_m, const LeadOutHistory* steered = nullptr) const noexcept;
  /// The same, writing the pose every `every` cells into out (non-real-time: it may allocate).
  void sample_shape(const Eigen::Matrix4d& entry_pose, double tip_s_m, double step_m, std::vector<Eigen::Vector3d>& out) const;

  /// The same into a fixed array: the entry point, then every step_m to the tip (at most max
  /// points). Returns the count. Real-time safe.
  int sample_shape(const Eigen::Matrix4d& entry_pose, double tip_s_m, double step_m, Eigen::Vector3d* out, int max) const noexcept;

  double cell_m() const { return cell_m_; }
  int cells() const { return static_cast<int>(x_.size()); }

 private:
  /// The cell holding s; -1 below zero (or NaN), cells() at or beyond the end (never overflows).
  int cell_of(double s) const noexcept {
    const double c = s / cell_m_;
    if (!(c >= 0.0)) return -1;
    return c >= static_cast<double>(x_.size()) ? static_cast<int>(x_.size()) : static_cast<int>(c);
  }
  // The rigid transform across block b (kBlock cells) in the block's entry frame. Blocks that
  // no update touched since the last integration are reused, and a block is stepped again only
  // from its first changed cell, from the frame kept after the cell before it; the result is
  // the same as stepping every cell (the cache only avoids recomputing unchanged products).
  static constexpr int kBlock = 16;
  void refresh_block(int b) const noexcept;

  double cell_m_ = 0.25e-3;
  mutable std::vector<Eigen::Matrix3d> block_R_;
  mutable std::vector<Eigen::Vector3d> block_p_;
  mutable std::vector<std::uint8_t> block_dirty_from_;  ///< the block's first cell changed since its refresh (kBlock: none)
  mutable std::vector<ptf::Frame> cell_frame_;          ///< the frame after each cell, in its block's entry frame
  // The pose at the start of block j, integrated from prefix_entry_ over the whole blocks before
  // it, for j <= prefix_blocks_: the same values the loop computes (it resumes from them). An
  // update in block b keeps the prefixes up to block b.
  mutable std::vector<Eigen::Matrix3d> prefix_R_;
  mutable std::vector<Eigen::Vector3d> prefix_p_;
  mutable Eigen::Matrix4d prefix_entry_ = Eigen::Matrix4d::Identity();
  mutable int prefix_blocks_ = 0;
  double q_ = 0.0;
  std::vector<ptf::Curvature> x_;
  std::vector<double> P_;
  std::vector<double> t_;
  std::vector<std::uint8_t> seen_;
  std::vector<std::uint8_t> block_seen_;  ///< cells seen in each block (kBlock: the block integrates through its cache)
  double deepest_m_ = -1.0;
};

}  // namespace pbn
