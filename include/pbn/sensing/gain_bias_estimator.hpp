#pragma once
// The tip's potential curvature (eq. 3's c) for a needle whose gain is not known: c = b eta Pi o
// + d, with the gain b and a slowly varying bias d fitted online from the readings a bench has.
//
// The tip FBG set sits behind the tip, so it reads at arc length s what the configuration
// programmed when the tip passed s made: each advance records the model curvature eta Pi o it was
// steered with along its arc (note_advance); when the tip set later reads z at s, the pair
// (m(s), z) is one sample of z = b m + d. Recursive least squares with exponential forgetting
// fits theta = (b, d_x, d_y), one sample per `spacing_m` of new arc (a programming pause, when
// the set reads the same arc over and over, counts once). Safeguards: b stays in [b_min, b_max];
// a sample whose |m| is below `min_excitation_per_m` carries no information on b, so it updates
// the bias alone and nothing is forgotten (no covariance wind-up on a straight run); the
// covariance is bounded. The estimate is then eq. (3) with the fitted values, for the current
// offsets: no delay in the prediction, only in the fit.
// docs/bench.md ("The low-level feedback") compares it with the other modes. Real-time safe
// after configure().

#include <Eigen/Core>

#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/shape_memory.hpp"

namespace pbn {

struct GainBiasEstimatorConfig {
  double memory_m = 0.03;                 ///< forgetting horizon along the insertion [m]: lambda = 1 - spacing / memory
  double spacing_m = 0.5e-3;              ///< one sample per this much new arc [m]
  double b_min = 0.3, b_max = 3.0;        ///< the fitted gain's bounds (relative to the model's eta Pi o)
  double min_excitation_per_m = 0.5;      ///< |m| below this: the sample updates the bias only [1/m]
  double initial_b_sigma = 0.5;           ///< prior standard deviation of b
  double initial_bias_sigma_per_m = 1.0;  ///< prior standard deviation of each bias component [1/m]
  double measurement_sigma_per_m = 0.1;   ///< the tip set's curvature noise [1/m]
  /// The offset discrepancy's bend integral from bend_integral() (every advance revalued with
  /// the fit) instead of the curvature read at each advance (docs/bench.md: off by default).
  bool revalue_bend = false;
  /// A reading within this arc length [m] of an advance's boundary (a curvature step, the tissue
  /// entry) is skipped: which side the set read is uncertain by as much. SensedCurvatureFeedback
  /// sets it to the sensing's assignment_step_tolerance_m. 0: every reading.
  double step_margin_m = 0.0;
  /// The follow-the-leader memory's cell [m]: the reading at s is its cell's mean of everything
  /// measured from the cell's start to s, so that whole stretch must lie clear of a step (a cell
  /// across a step reads a mix of both sides' curvatures). SensedCurvatureFeedback sets it to
  /// the sensing's memory_cell_m. 0: the reading is taken as the curvature at s alone.
  double cell_m = 0.0;
};

class GainBiasEstimator {
 public:
  /// Validates (std::invalid_argument naming sensor.adaptive_* and the range) and keeps the model.
  void configure(const PbnModel& model, const GainBiasEstimatorConfig& cfg);
  /// A new insertion: b = 1, d = 0, the prior covariance, no recorded advances.
  void reset() noexcept;
  /// The tip advanced from..to [m] with offsets whose model curvature is c_model [1/m].
  void note_advance(double from_m, double to_m, const ptf::Curvature& c_model) noexcept;
  /// The tip set read the tissue curvature z [1/m] at arc length s [m].
  /// true when the sample updated the fit.
  bool measure(double s_m, const ptf::Curvature& z) noexcept;
  /// eq. (3) with the fitted gain and bias: b eta Pi o + d [1/m].
  ptf::Curvature estimate(const Offsets& o) const noexcept { return b_ * model_->curvature(o) + d_; }
  /// The bend integral [rad] of every recorded advance up to lead_m [m], each arc valued with the
  /// fitted gain and bias: b (sum of m ds) + d (sum of ds). The arcs steered before the fit knew
  /// the gain (the first 12 mm, before the tip set reaches tissue) count with what it knows now.
  Eigen::Vector2d bend_integral(double lead_m) const noexcept;

  const GainBiasEstimatorConfig& config() const { return cfg_; }
  double gain() const { return b_; }
  /// The recorded advances with their model curvature eta Pi o.
  const LeadOutHistory& spans() const { return spans_; }
  const ptf::Curvature& bias() const { return d_; }
  int updates() const { return updates_; }
  int gain_updates() const { return gain_updates_; }

 private:
  const PbnModel* model_ = nullptr;
  GainBiasEstimatorConfig cfg_;
  double lambda_ = 1.0;
  Eigen::Vector3d p_prior_ = Eigen::Vector3d::Ones();  // prior variances of (b, d_x, d_y), in units of the measurement noise
  LeadOutHistory spans_;
  Eigen::Vector2d model_bend_ = Eigen::Vector2d::Zero();  // sum of m ds over the advances before the newest [rad]
  double model_length_m_ = 0.0;                           // their arc length [m]
  double b_ = 1.0;
  ptf::Curvature d_ = ptf::Curvature::Zero();
  Eigen::Matrix3d P_ = Eigen::Matrix3d::Identity();
  double last_s_m_ = -1.0;
  int updates_ = 0, gain_updates_ = 0;
};

}  // namespace pbn
