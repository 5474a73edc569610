#include "pbn/sensing/potential_estimator.hpp"

#include <stdexcept>

namespace pbn {

void PotentialCurvatureEstimator::configure(const PbnModel& model, double alpha) {
  if (!(alpha > 0.0 && alpha <= 1.0)) throw std::invalid_argument("sensor.residual_alpha must be in (0, 1]");
  model_ = &model;
  alpha_ = alpha;
  reset();
}

void PotentialCurvatureEstimator::reset() noexcept {
  spans_.clear();
  residual_.setZero();
  gain_ = 1.0;
  updates_ = 0;
}

void PotentialCurvatureEstimator::measure(double s, const ptf::Curvature& z) noexcept {
  ptf::Curvature c_model;
  if (!spans_.at(s, c_model)) return;  // the set reads tissue no recorded advance made
  residual_ += alpha_ * ((z - gain_ * c_model) - residual_);
  ++updates_;
}

}  // namespace pbn
