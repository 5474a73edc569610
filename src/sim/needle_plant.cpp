#include "pbn/sim/needle_plant.hpp"

#include <algorithm>
#include <cmath>

#include "pbn/units.hpp"

namespace pbn {

void NeedlePlant::configure(const PlantConfig& plant, const PbnModel& model, const Eigen::Matrix4d& entry_pose, double max_depth_m,
                            Rng& rng) {
  cfg_ = plant;
  model_ = &model;
  // The slowly varying bias: a first-order Gauss-Markov process in depth (two independent
  // components, RMS sigma, correlation length ell), sampled every 1 mm.
  const double dz = 1e-3, sigma = plant.bias_per_m, ell = plant.bias_correlation_m;
  const auto n = static_cast<std::size_t>(max_depth_m / dz) + 3;
  bias_.assign(n, Eigen::Vector2d::Zero());
  if (sigma > 0.0) {
    const double a = std::exp(-dz / ell), k = sigma * std::sqrt(1.0 - a * a);
    auto g = [&rng] {  // two draws in a fixed order (an Eigen comma list's order is unspecified)
      const double x = rng.normal();
      return Eigen::Vector2d(x, rng.normal());
    };
    bias_[0] = sigma * g();
    for (std::size_t i = 1; i < n; ++i) bias_[i] = a * bias_[i - 1] + k * g();
  }
  hist_.clear();
  hist_.reserve(static_cast<std::size_t>(max_depth_m / kHistStep_m) + 8);
  tip_ = ptf::Frame::from_pose(entry_pose);
  depth_ = 0.0;
  bend_.setZero();
  marks_.clear();
  marks_.reserve(hist_.capacity());
  marks_.push_back({0.0, tip_, bend_});
}

Eigen::Vector2d NeedlePlant::bias_at(double depth) const {
  const double x = std::clamp(depth / 1e-3, 0.0, static_cast<double>(bias_.size() - 2));
  const auto i = static_cast<std::size_t>(x);
  return bias_[i] + (x - i) * (bias_[i + 1] - bias_[i]);
}

ptf::Curvature NeedlePlant::potential(const Offsets& s_pos, double depth) const {
  const Offsets o = relative_offsets(s_pos);
  const bool beyond = cfg_.layer_depth_m >= 0.0 && depth > cfg_.layer_depth_m;
  ptf::Curvature c = cfg_.b * (beyond ? cfg_.layer_b : 1.0) * model_->curvature(o);  // eq. (3), the true gain b
  c += bias_at(depth);
  if (beyond) c += cfg_.layer_step_per_m;
  if (cfg_.tendon_per_m_per_mm != 0.0) {
    Eigen::Index lead = 0;
    o.maxCoeff(&lead);
    c += cfg_.tendon_per_m_per_mm * units::m_to_mm(o(lead)) * model_->segment_direction(static_cast<int>(lead));
  }
  return c;
}

void NeedlePlant::advance(const ptf::Curvature& c, double ds) {
  ptf::advance(tip_, c, ds);  // eq. (1), the true tip
  // The bins whose centre this advance passes take its curvature. A bin split by a curvature
  // step keeps the curvature of its larger part; the tip's depth, a sum of steps, may stop a hair
  // short of a step (14.9999999 mm), and overwriting the whole bin from there would make the
  // gratings read, before the step, a curvature the tip never had there.
  const double end = depth_ + ds;
  for (auto idx = static_cast<std::size_t>(std::max(0.0, std::ceil(depth_ / kHistStep_m - 0.5))); (idx + 0.5) * kHistStep_m < end; ++idx) {
    if (idx >= hist_.size()) hist_.resize(idx + 1, c);
    hist_[idx] = c;
  }
  depth_ = end;
  bend_ += c * ds;
  if (std::floor(depth_ / kHistStep_m) > std::floor(marks_.back().depth_m / kHistStep_m)) marks_.push_back({depth_, tip_, bend_});
}

void NeedlePlant::retract_to(double depth) {
  depth = std::max(depth, 0.0);
  if (!(depth < depth_)) return;
  while (marks_.size() > 1 && marks_.back().depth_m > depth) marks_.pop_back();
  const Mark& m = marks_.back();
  const ptf::Curvature c = curvature_at(m.depth_m);
  tip_ = m.tip;
  if (depth > m.depth_m) ptf::advance(tip_, c, depth - m.depth_m);  // within one history bin
  bend_ = m.bend + c * (depth - m.depth_m);
  depth_ = depth;
}

double NeedlePlant::follow(const Offsets& s, double max_step) {
  const double lead = s.maxCoeff();
  if (!(lead > depth_)) return 0.0;
  const double total = lead - depth_;
  const int n = std::max(1, static_cast<int>(std::ceil(total / max_step)));
  const ptf::Curvature c0 = potential(s, depth_);
  for (int k = 0; k < n; ++k) advance(k == 0 ? c0 : potential(s, depth_), total / n);
  return total;
}

ptf::Curvature NeedlePlant::curvature_at(double s) const noexcept {
  if (hist_.empty() || s < 0.0) return ptf::Curvature::Zero();
  return hist_[std::min(static_cast<std::size_t>(s / kHistStep_m), hist_.size() - 1)];
}

FbgForwardModel::ShapeFunction NeedlePlant::shape() const {
  return [this](double s) { return curvature_at(s); };
}

}  // namespace pbn
