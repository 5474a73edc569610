#include "pbn/sensing/curvature_feedback.hpp"

namespace pbn {

const char* to_string(CurvatureFeedback f) noexcept {
  switch (f) {
    case CurvatureFeedback::kPotential: return "potential";
    case CurvatureFeedback::kReconstructed: return "reconstructed";
    case CurvatureFeedback::kModelCorrected: return "model_corrected";
    case CurvatureFeedback::kAdaptive: return "adaptive";
  }
  return "?";
}

const char* to_string(ReconstructedPrediction p) noexcept {
  switch (p) {
    case ReconstructedPrediction::kSmithFitted: return "smith_fitted";
    case ReconstructedPrediction::kSmith: return "smith";
    case ReconstructedPrediction::kNone: return "none";
  }
  return "?";
}

void SensedCurvatureFeedback::configure(CurvatureFeedback mode, const PbnModel& model, double residual_alpha,
                                        const GainBiasEstimatorConfig& adaptive, SensingPipeline& pipeline,
                                        ReconstructedPrediction prediction) {
  // The Smith predictor is the model-corrected estimate with the newest residual: z - b eta Pi o(s)
  // unfiltered, so that z + b eta Pi (o - o(s)) is read (b: the fit's, or 1).
  estimator_.configure(model, mode == CurvatureFeedback::kReconstructed ? 1.0 : residual_alpha);
  GainBiasEstimatorConfig a = adaptive;
  a.step_margin_m = pipeline.config().assignment_step_tolerance_m;  // one registration tolerance for both
  a.cell_m = pipeline.config().memory_cell_m;                       // what one reading averages
  adaptive_.configure(model, a);
  mode_ = mode;
  prediction_ = prediction;
  model_ = &model;
  pipe_ = &pipeline;
}

ptf::Curvature SensedCurvatureFeedback::read(const Offsets& o_current) noexcept {
  if (mode_ == CurvatureFeedback::kAdaptive) return adaptive_.estimate(o_current);
  if (smith_or_corrected()) return estimator_.estimate(o_current);
  return pipe_->estimate().tip_curvature;  // kReconstructed as is (kPotential: a subclass reads the oracle)
}

void SensedCurvatureFeedback::note_advance(double from_m, double to_m, const ptf::Curvature& c_steer, const Offsets& o) noexcept {
  const ptf::Curvature c_model = model_->curvature(o);  // eq. (3) with b0 along the arc
  // The lead-out follows what was steered. The reading as is is the arc 12 mm back, not this one:
  // the model says better what this advance makes.
  const bool as_is = mode_ == CurvatureFeedback::kReconstructed && prediction_ == ReconstructedPrediction::kNone;
  pipe_->note_advance(from_m, to_m, as_is ? c_model : c_steer);
  estimator_.note_advance(from_m, to_m, c_model);
  adaptive_.note_advance(from_m, to_m, c_model);
}

}  // namespace pbn
