#include "pbn/sensing/gain_bias_estimator.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "pbn/units.hpp"

namespace pbn {

void GainBiasEstimator::configure(const PbnModel& model, const GainBiasEstimatorConfig& c) {
  auto need = [](bool ok, const std::string& key, const std::string& range, double v) {
    if (!ok) throw std::invalid_argument("sensor." + key + " = " + std::to_string(v) + " is out of range: allowed " + range);
  };
  need(c.spacing_m > 0.0 && c.spacing_m <= 0.01, "adaptive_spacing_mm", "(0, 10]", units::m_to_mm(c.spacing_m));
  need(c.memory_m > c.spacing_m && c.memory_m <= 10.0, "adaptive_memory_mm", "(adaptive_spacing_mm, 10000]", units::m_to_mm(c.memory_m));
  need(c.b_min > 0.0 && c.b_min < 1.0, "adaptive_gain_min", "(0, 1)", c.b_min);
  need(c.b_max > 1.0 && c.b_max <= 100.0, "adaptive_gain_max", "(1, 100]", c.b_max);
  need(c.min_excitation_per_m >= 0.0 && c.min_excitation_per_m <= 100.0, "adaptive_min_excitation_per_m", "[0, 100]",
       c.min_excitation_per_m);
  need(c.initial_b_sigma > 0.0 && c.initial_b_sigma <= 10.0, "adaptive_initial_gain_sigma", "(0, 10]", c.initial_b_sigma);
  need(c.initial_bias_sigma_per_m > 0.0 && c.initial_bias_sigma_per_m <= 1000.0, "adaptive_initial_bias_sigma_per_m", "(0, 1000]",
       c.initial_bias_sigma_per_m);
  need(c.measurement_sigma_per_m > 0.0 && c.measurement_sigma_per_m <= 100.0, "adaptive_measurement_sigma_per_m", "(0, 100]",
       c.measurement_sigma_per_m);
  need(c.step_margin_m >= 0.0 && c.step_margin_m <= 1e-3, "assignment_step_tolerance_mm", "[0, 1]", units::m_to_mm(c.step_margin_m));
  need(c.cell_m >= 0.0 && c.cell_m <= 0.01, "memory_cell_mm", "[0, 10]", units::m_to_mm(c.cell_m));
  model_ = &model;
  cfg_ = c;
  lambda_ = 1.0 - c.spacing_m / c.memory_m;
  // In units of the measurement noise, so that the gain K is the usual RLS gain.
  const double r2 = c.measurement_sigma_per_m * c.measurement_sigma_per_m;
  const double pd = c.initial_bias_sigma_per_m * c.initial_bias_sigma_per_m / r2;
  p_prior_ = Eigen::Vector3d(c.initial_b_sigma * c.initial_b_sigma / r2, pd, pd);
  reset();
}

void GainBiasEstimator::reset() noexcept {
  spans_.clear();
  model_bend_.setZero();
  model_length_m_ = 0.0;
  b_ = 1.0;
  d_.setZero();
  P_ = p_prior_.asDiagonal();
  last_s_m_ = -1.0;
  updates_ = gain_updates_ = 0;
}

void GainBiasEstimator::note_advance(double from_m, double to_m, const ptf::Curvature& c_model) noexcept {
  if (spans_.count > 0) {  // the newest advance is over: it made its arc up to where this one starts
    const LeadOutHistory::Span& n = spans_.newest();
    const double ds = std::clamp(from_m - n.from_m, 0.0, n.to_m - n.from_m);
    model_bend_ += n.c * ds;
    model_length_m_ += ds;
  }
  spans_.add(from_m, to_m, c_model);
}

Eigen::Vector2d GainBiasEstimator::bend_integral(double lead_m) const noexcept {
  Eigen::Vector2d m_ds = model_bend_;
  double ds = model_length_m_;
  if (spans_.count > 0) {
    const LeadOutHistory::Span& n = spans_.newest();
    const double part = std::clamp(lead_m - n.from_m, 0.0, n.to_m - n.from_m);  // lead_m = inf: all of it
    m_ds += n.c * part;
    ds += part;
  }
  return b_ * m_ds + d_ * ds;
}

bool GainBiasEstimator::measure(double s, const ptf::Curvature& z) noexcept {
  if (!std::isfinite(s) || !z.allFinite()) return false;
  if (last_s_m_ >= 0.0 && s < last_s_m_ + cfg_.spacing_m) return false;  // one sample per spacing of new arc
  ptf::Curvature m;
  if (!spans_.at(s, m)) return false;                   // the set reads tissue no recorded advance made
  if (cfg_.step_margin_m > 0.0 || cfg_.cell_m > 0.0) {  // near a step: the next reading beyond it will do
    // The reading is its memory cell's mean from the cell's start to s; the memory holds nothing
    // before the entry (s = 0), so the first cell's reading is s's alone.
    const double first = cfg_.cell_m > 0.0 ? std::floor(s / cfg_.cell_m) * cfg_.cell_m : s;
    const double lo = (first > 0.0 ? first : s) - cfg_.step_margin_m;
    ptf::Curvature before, after;
    const bool hb = spans_.at(lo, before), ha = spans_.at(s + cfg_.step_margin_m, after);
    if (!hb || !ha || before != m || after != m) return false;
  }
  last_s_m_ = s;
  // z = Phi theta + noise, Phi = [m_x 1 0; m_y 0 1], theta = (b, d_x, d_y).
  const bool excited = m.norm() >= cfg_.min_excitation_per_m;
  Eigen::Matrix<double, 2, 3> Phi;
  Phi << m.x(), 1.0, 0.0, m.y(), 0.0, 1.0;
  if (!excited) Phi.col(0).setZero();  // no information on b: the bias alone
  const double lambda = excited ? lambda_ : 1.0;
  const Eigen::Vector3d theta(b_, d_.x(), d_.y());
  const Eigen::Matrix2d S = lambda * Eigen::Matrix2d::Identity() + Phi * P_ * Phi.transpose();
  const Eigen::Matrix<double, 3, 2> K = P_ * Phi.transpose() * S.inverse();
  const ptf::Curvature innovation = z - b_ * m - d_;
  Eigen::Vector3d next = theta + K * innovation;
  P_ = (P_ - K * Phi * P_) / lambda;
  P_ = 0.5 * (P_ + P_.transpose());
  // Bounded covariance: no entry beyond its prior (a long excited run cannot wind it up).
  for (int i = 0; i < 3; ++i)
    if (const double p = p_prior_(i); P_(i, i) > p) {
      const double k = std::sqrt(p / P_(i, i));
      P_.row(i) *= k, P_.col(i) *= k;
    }
  next(0) = std::clamp(next(0), cfg_.b_min, cfg_.b_max);
  b_ = next(0);
  d_ = ptf::Curvature(next(1), next(2));
  ++updates_;
  if (excited) ++gain_updates_;
  return true;
}

}  // namespace pbn
