#pragma once
// The needle-tissue plant that the simulator and pbn-virtual-bench share: the potential
// curvature of a segment configuration (eq. 3 with the true gain, a slowly varying bias, a
// tissue-layer step and the tendon effect; docs/simulator.md), and the true tip, which follows
// the leading segment with the parallel transport frame (eq. 1) and leaves a tissue-fixed
// curvature history behind it (the shape the FBG forward model reads).

#include <Eigen/Core>
#include <vector>

#include "pbn/random.hpp"
#include "pbn/geometry/ptf.hpp"
#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/forward_model.hpp"
#include "pbn/config/scenario.hpp"

namespace pbn {

class NeedlePlant {
 public:
  static constexpr double kHistStep_m = 50e-6;  ///< resolution of the curvature history

  /// max_depth_m bounds the history; the bias process draws from rng here (and only here).
  void configure(const PlantConfig& plant, const PbnModel& model, const Eigen::Matrix4d& entry_pose, double max_depth_m, Rng& rng);
  /// The potential curvature of distal positions s at insertion depth [1/m].
  ptf::Curvature potential(const Offsets& s_m, double depth_m) const;
  /// The needle tip follows the leading segment: when max(s) is deeper than the tip, the tip
  /// advances by the difference with the potential curvature of s (in substeps of at most
  /// max_step_m). Returns the distance advanced.
  double follow(const Offsets& s_m, double max_step_m = 0.25e-3);
  /// Advances the tip by exactly ds_m with curvature c (the simulator's substeps).
  void advance(const ptf::Curvature& c, double ds_m);
  /// The needle pulled back to depth_m (< depth_m(), >= 0): the tip goes back along the path it
  /// cut (the frame where it was, from a mark kept every history bin); the tissue keeps the
  /// curvature history, which a new advance overwrites from there.
  void retract_to(double depth_m);
  /// The bend integral I = integral of the tip's curvature over the inserted length [rad].
  const Eigen::Vector2d& bend_integral() const { return bend_; }

  const ptf::Frame& tip() const { return tip_; }
  double depth_m() const { return depth_; }
  /// The true curvature at arc length s from the entry (zero outside the tissue).
  ptf::Curvature curvature_at(double s_m) const noexcept;
  /// The shape for FbgForwardModel::sample (refers to this plant).
  FbgForwardModel::ShapeFunction shape() const;

 private:
  PlantConfig cfg_;
  const PbnModel* model_ = nullptr;
  std::vector<Eigen::Vector2d> bias_;  // every 1 mm
  std::vector<ptf::Curvature> hist_;
  ptf::Frame tip_;
  double depth_ = 0.0;
  Eigen::Vector2d bend_ = Eigen::Vector2d::Zero();
  struct Mark {
    double depth_m;
    ptf::Frame tip;
    Eigen::Vector2d bend;
  };
  std::vector<Mark> marks_;  ///< where the tip was, at the first advance's end in each history bin (for retract_to)
  Eigen::Vector2d bias_at(double depth_m) const;
};

}  // namespace pbn
