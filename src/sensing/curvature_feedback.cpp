#include "pbn/sensing/curvature_feedback.hpp"

namespace pbn {

const char* to_string(CurvatureFeedback f) noexcept {
  switch (f) {
    case CurvatureFeedback::kPotential: return "potential";
    case CurvatureFeedback::kReconstructed: return "reconstructed";
    case CurvatureFeedback::kModelCorrected: return "model_corrected";
  }
  return "?";
}

void SensedCurvatureFeedback::configure(CurvatureFeedback mode, const PbnModel& model, double residual_alpha, SensingPipeline& pipeline) {
  estimator_.configure(model, residual_alpha);
  mode_ = mode;
  model_ = &model;
  pipe_ = &pipeline;
}

ptf::Curvature SensedCurvatureFeedback::read(const Offsets& o_current) noexcept {
  if (mode_ == CurvatureFeedback::kReconstructed) return pipe_->estimate().tip_curvature;
  return estimator_.estimate(o_current);  // kModelCorrected (kPotential: a subclass reads the oracle)
}

void SensedCurvatureFeedback::note_advance(double from_m, double to_m, const ptf::Curvature& c_steer, const Offsets& o) noexcept {
  pipe_->note_advance(from_m, to_m, c_steer);                   // the lead-out follows what was steered
  estimator_.note_advance(from_m, to_m, model_->curvature(o));  // eq. (3) with b0 along the arc
}

}  // namespace pbn
