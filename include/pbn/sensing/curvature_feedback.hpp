#pragma once
// The low-level loop's feedback c as the sensing can provide it: one object, selected by
// curvature_feedback, used by the simulator, the bench controller and the replay alike. It is the
// InsertionCycle's feedback hook: read() once per low-level tick, note_advance() before each
// advance (the pipeline's lead-out and the estimator learn what the advance was steered with),
// on_estimate() after each interrogator sample. Real-time safe after configure().

#include "pbn/control/insertion_cycle.hpp"
#include "pbn/sensing/gain_bias_estimator.hpp"
#include "pbn/sensing/pipeline.hpp"
#include "pbn/sensing/potential_estimator.hpp"

namespace pbn {

/// What the low-level controller reads as the curvature pair c (docs/bench.md compares them).
enum class CurvatureFeedback : std::uint8_t {
  kPotential,  ///< the tip configuration's curvature (eq. 3), read through a virtual FBG set at
               ///< the tip with the forward model's noise: the paper's simulation (Section V).
               ///< An oracle: no bench can read it (the simulator supplies it).
  /// the paper's experimental reading: the sensing pipeline's tip curvature (the body at the tip
  /// FBG set, 12 mm behind the tip), brought to the current command as ReconstructedPrediction says
  kReconstructed,
  /// eq. (3) with b0 for the current offsets plus a residual learned where the tip set later
  /// reads the arc each advance made (PotentialCurvatureEstimator)
  kModelCorrected,
  /// eq. (3) with a gain and a bias fitted online (recursive least squares) from the same
  /// delayed readings (GainBiasEstimator): robust to an unknown needle gain
  kAdaptive,
};
/// "potential", "reconstructed", "model_corrected", "adaptive".
const char* to_string(CurvatureFeedback f) noexcept;

/// How kReconstructed closes the loop on a reading of the arc 12 mm behind the tip, which no
/// command of the current programming pause can change (docs/bench.md has both modes' figures).
enum class ReconstructedPrediction : std::uint8_t {
  /// A Smith predictor with the gain fitted from the same readings (GainBiasEstimator): the
  /// reading z of the arc at s plus eq. (3)'s change from the offsets that made that arc to the
  /// current ones, z + b^ eta Pi (o - o(s)); the lead-out is redrawn with the fit as kAdaptive's.
  kSmithFitted,
  /// The same with the model's gain b0: z + eta Pi (o - o(s)). Stable at the model's gain, off
  /// by the gain error whenever the command changes.
  kSmith,
  /// The reading as is: the loop integrates on a reading that cannot respond and limit-cycles
  /// between the curvature bounds (kept to show why).
  kNone,
};
/// "smith_fitted", "smith", "none".
const char* to_string(ReconstructedPrediction p) noexcept;
/// Whether a bench can compute it (every mode but the simulator's oracle).
constexpr bool bench_realizable(CurvatureFeedback f) noexcept { return f != CurvatureFeedback::kPotential; }

class SensedCurvatureFeedback : public CurvatureFeedbackSource {
 public:
  /// mode kPotential is accepted for a subclass that supplies the oracle's read().
  void configure(CurvatureFeedback mode, const PbnModel& model, double residual_alpha, const GainBiasEstimatorConfig& adaptive,
                 SensingPipeline& pipeline, ReconstructedPrediction prediction = ReconstructedPrediction::kSmithFitted);
  /// A new insertion (after a tare): the estimators forget what they learned.
  void reset() noexcept {
    estimator_.reset();
    adaptive_.reset();
  }
  /// Each new estimate of the pipeline: the active mode's estimator learns from what the tip set read.
  void on_estimate(const ShapeEstimate& e) noexcept {
    if (e.deepest_measured_m < 0.0) return;
    // The lead-out follows the newest fit, so that the reconstructed tip is not wrong by the same gain error.
    if (fits_gain() && adaptive_.measure(e.deepest_measured_m, e.tip_curvature)) {
      pipe_->restate_steering(adaptive_.spans(), adaptive_.gain(), adaptive_.bias());
      if (mode_ == CurvatureFeedback::kReconstructed) estimator_.set_gain(adaptive_.gain());
    }
    if (smith_or_corrected()) estimator_.measure(e.deepest_measured_m, e.tip_curvature);
  }
  ptf::Curvature read(const Offsets& o_current) noexcept override;
  void note_advance(double from_m, double to_m, const ptf::Curvature& c_steer, const Offsets& o) noexcept override;
  /// A mode that fits the gain, with sensor.adaptive_revalue_bend: the advances revalued with the
  /// fit (GainBiasEstimator::bend_integral); otherwise the cycle's own.
  Eigen::Vector2d bend_integral(double lead_m, const Eigen::Vector2d& accumulated) const noexcept override {
    return fits_gain() && adaptive_.config().revalue_bend ? adaptive_.bend_integral(lead_m) : accumulated;
  }

  /// A mode that fits the gain: the fitted gain; otherwise the model's (1).
  double gain() const noexcept override { return fits_gain() ? adaptive_.gain() : 1.0; }
  CurvatureFeedback mode() const { return mode_; }
  ReconstructedPrediction prediction() const { return prediction_; }
  const PotentialCurvatureEstimator& estimator() const { return estimator_; }
  const GainBiasEstimator& adaptive() const { return adaptive_; }

 private:
  /// The modes that read estimator_: model_corrected (a filtered residual) and the Smith
  /// predictor (the same with the newest residual, alpha = 1).
  bool smith_or_corrected() const noexcept {
    return mode_ == CurvatureFeedback::kModelCorrected ||
           (mode_ == CurvatureFeedback::kReconstructed && prediction_ != ReconstructedPrediction::kNone);
  }
  /// The modes that fit the gain and bias (adaptive_) and redraw the lead-out with them.
  bool fits_gain() const noexcept {
    return mode_ == CurvatureFeedback::kAdaptive ||
           (mode_ == CurvatureFeedback::kReconstructed && prediction_ == ReconstructedPrediction::kSmithFitted);
  }
  CurvatureFeedback mode_ = CurvatureFeedback::kModelCorrected;
  ReconstructedPrediction prediction_ = ReconstructedPrediction::kSmithFitted;
  const PbnModel* model_ = nullptr;
  SensingPipeline* pipe_ = nullptr;
  PotentialCurvatureEstimator estimator_;
  GainBiasEstimator adaptive_;
};

}  // namespace pbn
