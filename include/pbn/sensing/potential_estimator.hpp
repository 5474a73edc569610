#pragma once
// The tip's potential curvature (eq. 3's c, what the low-level loop tracks) as the bench can
// estimate it. While the tip is programmed it stands still, so no grating sees the new
// configuration's curvature: the body at the tip FBG set, 12 mm behind the tip, is all that is
// measured. The estimate is therefore the model, eta Pi o (eq. 3 with b0), plus a residual learned
// where measurement and model meet: each advance records the model curvature it was steered
// with along its arc; when the tip set later reads the tissue curvature at that arc, the
// difference (bias, tissue) updates the residual through a first-order filter. A gain error
// b != b0 is corrected only with the lead-out's delay (docs/bench.md has the figures;
// GainBiasEstimator fits the gain as well). It is curvature_feedback = "model_corrected", and with
// alpha = 1 (the newest residual whole) the Smith predictor of "reconstructed": the tip set's
// reading z plus eta Pi (o - o(s)). Real-time safe after configure().

#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/shape_memory.hpp"

namespace pbn {

class PotentialCurvatureEstimator {
 public:
  /// alpha in (0, 1]: the filter's weight of each new residual sample.
  void configure(const PbnModel& model, double alpha);
  void reset() noexcept;
  /// The tip advanced from..to [m] with offsets whose model curvature is c_model.
  void note_advance(double from_m, double to_m, const ptf::Curvature& c_model) noexcept { spans_.add(from_m, to_m, c_model); }
  /// The tissue curvature z measured at arc length s (the tip set's fused curvature).
  void measure(double s_m, const ptf::Curvature& z) noexcept;
  /// The needle's gain relative to the model (1 unless a fit supplies it): the residual is then
  /// learned as z - gain eta Pi o(s) and the estimate is gain eta Pi o + residual.
  void set_gain(double gain) noexcept { gain_ = gain; }
  /// The potential curvature of offsets o: gain eta Pi o + residual.
  ptf::Curvature estimate(const Offsets& o) const noexcept { return gain_ * model_->curvature(o) + residual_; }
  const ptf::Curvature& residual() const { return residual_; }
  int updates() const { return updates_; }

 private:
  const PbnModel* model_ = nullptr;
  double alpha_ = 0.05;
  double gain_ = 1.0;
  LeadOutHistory spans_;
  ptf::Curvature residual_ = ptf::Curvature::Zero();
  int updates_ = 0;
};

}  // namespace pbn
