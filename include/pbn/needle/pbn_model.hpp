#pragma once
// The programmable bevel-tip needle (PBN) model of Section II: the offset-to-curvature map
// Pi (eq. 4) and the forward model (eq. 3), for a 4-segment PBN.

#include <Eigen/Core>
#include <array>

#include "pbn/geometry/ptf.hpp"

namespace pbn {

constexpr int kSegments = 4;
/// Relative distal offsets o_i of the segments with respect to the backmost one [m] (eq. 3).
using Offsets = Eigen::Matrix<double, kSegments, 1>;

/// The offsets o of eq. (3) from distal tip positions s: relative to the backmost segment.
inline Offsets relative_offsets(const Offsets& s) { return s - Offsets::Constant(s.minCoeff()); }
/// Pi of eq. (4): column i is the unit bending direction of segment i in the tip frame (N1, N2).
using PiMatrix = Eigen::Matrix<double, 2, kSegments>;

struct PbnConfig {
  /// theta_i of eq. (4) [rad]: the bending direction that segment i produces when it leads.
  /// The paper: pi/4 + pi, 3pi/4 + pi, 5pi/4 + pi, 7pi/4 + pi (the +pi and -pi readings are the
  /// same set; the choice only relabels segments).
  std::array<double, kSegments> bending_rad{
      {5.0 * 0.78539816339744830962, 7.0 * 0.78539816339744830962, 1.0 * 0.78539816339744830962, 3.0 * 0.78539816339744830962}};
  /// Angular position of each segment's centroid in the cross-section, from N1 [rad]. Decides
  /// which segments are neighbours and which diagonal, and the distal/proximal discrepancy.
  std::array<double, kSegments> position_rad{
      {1.0 * 0.78539816339744830962, 3.0 * 0.78539816339744830962, 5.0 * 0.78539816339744830962, 7.0 * 0.78539816339744830962}};
  double eta_per_m2 = 3000.0;  ///< eta of eq. (3): curvature per offset [1/m per m] (3 (1/m)/mm)
  double o_max_m = 30e-3;      ///< o_max, the largest relative offset [m] (Table IV: 30 mm)
  /// Distance of a segment's centroid from the needle axis [m]: for four quadrant segments of a
  /// 2.5 mm needle, 4 sqrt(2) R / (3 pi) = 0.75 mm.
  double centroid_radius_m = 0.75e-3;
};

class PbnModel {
 public:
  /// Validates (eta > 0, b > 0, o_max > 0, finite angles, a diagonal partner for every segment
  /// from position_rad). Throws std::invalid_argument naming the key and the range.
  void configure(const PbnConfig& config);

  const PbnConfig& config() const { return config_; }
  const PiMatrix& pi() const { return pi_; }
  /// eta * I * Pi: the curvature per offset in eq. (3) and (13) [1/m per m].
  const PiMatrix& eta_pi() const { return eta_pi_; }
  /// The segment diagonally opposite segment i in the cross-section (D of Algorithm 2).
  int diagonal(int i) const { return diagonal_[static_cast<std::size_t>(i)]; }
  /// True when every diagonal pair has opposite bending directions (the paper's layout): the
  /// offset QP then has the closed-form solution of QpMethod::kExact.
  bool antipodal() const { return antipodal_; }

  /// eq. (3) integrated without disturbance, with the model's unit gain: c = eta Pi o. The gain b
  /// of eq. (3) is the plant's (PlantConfig::b, key needle.b); the controller's model of it is
  /// the ESO's b0 (AdrcConfig::b0, controller.b0).
  ptf::Curvature curvature(const Offsets& o) const { return eta_pi_ * o; }
  /// eq. (3) discretised: the curvature change eta Pi (o_next - o) plus the disturbance change.
  ptf::Curvature curvature_change(const Offsets& o, const Offsets& o_next, const ptf::Curvature& d_omega = ptf::Curvature::Zero()) const {
    return eta_pi_ * (o_next - o) + d_omega;
  }
  /// Unit vector of segment i's centroid in the cross-section (N1, N2 components).
  Eigen::Vector2d segment_direction(int i) const { return seg_dir_.col(i); }
  /// The first (lower-indexed) segment of diagonal pair k (k = 0, 1); its partner is diagonal().
  int pair_first(int k) const { return pair_first_[static_cast<std::size_t>(k)]; }
  /// Column k: eta Pi of pair k's first segment [1/m per m]. For antipodal layouts
  /// eta Pi o = pair_axes() x with x_k = o_first - o_diagonal.
  const Eigen::Matrix2d& pair_axes() const { return pair_axes_; }

 private:
  PbnConfig config_;
  PiMatrix pi_ = PiMatrix::Zero();
  PiMatrix eta_pi_ = PiMatrix::Zero();
  PiMatrix seg_dir_ = PiMatrix::Zero();
  std::array<int, kSegments> diagonal_{{2, 3, 0, 1}};
  std::array<int, 2> pair_first_{{0, 1}};
  Eigen::Matrix2d pair_axes_ = Eigen::Matrix2d::Identity();
  bool antipodal_ = true;
};

}  // namespace pbn
