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

void SensedCurvatureFeedback::configure(CurvatureFeedback mode, const PbnModel& model, double residual_alpha,
                                        const GainBiasEstimatorConfig& adaptive, SensingPipeline& pipeline) {
  estimator_.configure(model, residual_alpha);
  GainBiasEstimatorConfig a = adaptive;
  a.step_margin_m = pipeline.config().assignment_step_tolerance_m;  // one registration tolerance for both
  adaptive_.configure(model, a);
  mode_ = mode;
  model_ = &model;
  pipe_ = &pipeline;
}

ptf::Curvature SensedCurvatureFeedback::read(const Offsets& o_current) noexcept {
  if (mode_ == CurvatureFeedback::kReconstructed) return pipe_->estimate().tip_curvature;
  if (mode_ == CurvatureFeedback::kAdaptive) return adaptive_.estimate(o_current);
  return estimator_.estimate(o_current);  // kModelCorrected (kPotential: a subclass reads the oracle)
}

void SensedCurvatureFeedback::note_advance(double from_m, double to_m, const ptf::Curvature& c_steer, const Offsets& o) noexcept {
  const ptf::Curvature c_model = model_->curvature(o);  // eq. (3) with b0 along the arc
  // The lead-out follows what was steered. The reconstructed reading is the arc 12 mm back, not
  // this one: the model says better what this advance makes.
  pipe_->note_advance(from_m, to_m, mode_ == CurvatureFeedback::kReconstructed ? c_model : c_steer);
  estimator_.note_advance(from_m, to_m, c_model);
  adaptive_.note_advance(from_m, to_m, c_model);
}

}  // namespace pbn
