#include "pbn/control/offset_qp.hpp"

#include <nlopt.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pbn {

const char* to_string(QpError e) noexcept {
  switch (e) {
    case QpError::kNone: return "none";
    case QpError::kInvalidInput: return "invalid input (non-finite target)";
    case QpError::kSolverFailure: return "NLopt failure";
  }
  return "unknown";
}

// ---------------------------------------------------------------------------------------------
// NLopt (SLSQP). Variables are offsets in millimetres, which keeps the problem well scaled.
struct OffsetQp::NloptState {
  nlopt_opt stage1 = nullptr;        // min |eta Pi o - t|^2, bounds
  nlopt_opt stage2 = nullptr;        // min 1/2 o^T Q o, eta Pi o = t*, bounds
  Eigen::Matrix<double, 2, 4> A_mm;  // eta Pi per millimetre [1/m per mm]
  Eigen::Matrix4d Q;
  Eigen::Vector2d t;
  int evaluations = 0;
  ~NloptState() {
    if (stage1) nlopt_destroy(stage1);
    if (stage2) nlopt_destroy(stage2);
  }
};

namespace {

double stage1_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* s = static_cast<OffsetQp::NloptState*>(data);
  ++s->evaluations;
  const Eigen::Map<const Eigen::Vector4d> o(x, n);
  const Eigen::Vector2d r = s->A_mm * o - s->t;
  if (grad) Eigen::Map<Eigen::Vector4d>(grad, n) = 2.0 * s->A_mm.transpose() * r;
  return r.squaredNorm();
}

double stage2_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* s = static_cast<OffsetQp::NloptState*>(data);
  ++s->evaluations;
  const Eigen::Map<const Eigen::Vector4d> o(x, n);
  if (grad) Eigen::Map<Eigen::Vector4d>(grad, n) = s->Q * o;
  return 0.5 * o.dot(s->Q * o);
}

void stage2_equality(unsigned m, double* result, unsigned n, const double* x, double* grad, void* data) {
  auto* s = static_cast<OffsetQp::NloptState*>(data);
  const Eigen::Map<const Eigen::Vector4d> o(x, n);
  const Eigen::Vector2d r = s->A_mm * o - s->t;
  for (unsigned i = 0; i < m; ++i) {
    result[i] = r(i);
    if (grad)
      for (unsigned j = 0; j < n; ++j) grad[i * n + j] = s->A_mm(i, j);
  }
}

// Solution polishing (as OSQP does): fix the bounds that SLSQP left active and solve the
// reduced problem exactly. SLSQP alone resolves a saturated vertex only to about sqrt(eps) in
// the directions the residual is orthogonal to. Returns false (and leaves o) when the polished
// point leaves the box.
using DynMat = Eigen::MatrixXd;
using DynVec = Eigen::VectorXd;

void split_active(const Eigen::Vector4d& o, double ub, std::array<int, 4>& free_idx, int& n_free) {
  const double tol = 1e-7 * ub;
  n_free = 0;
  for (int i = 0; i < 4; ++i)
    if (o(i) > tol && o(i) < ub - tol) free_idx[static_cast<std::size_t>(n_free++)] = i;
}

Eigen::Vector4d snapped(const Eigen::Vector4d& o, double ub, const std::array<int, 4>& free_idx, int n_free) {
  Eigen::Vector4d b = o;
  for (int i = 0; i < 4; ++i) {
    bool is_free = false;
    for (int k = 0; k < n_free; ++k) is_free |= free_idx[static_cast<std::size_t>(k)] == i;
    if (!is_free) b(i) = o(i) < 0.5 * ub ? 0.0 : ub;
  }
  return b;
}

bool in_box(const Eigen::Vector4d& o, double ub) { return o.minCoeff() >= -1e-12 * ub && o.maxCoeff() <= ub * (1 + 1e-12); }

// Stage 1: the nearest reachable curvature t* = A o*. With the active bounds fixed, t* is the
// fixed part plus the projection of the rest of t onto the range of the free columns; it does
// not depend on which least-squares o achieves it. Accepted only as a small correction.
bool polish_stage1(const Eigen::Matrix<double, 2, 4>& A, const Eigen::Vector2d& t, double ub, const Eigen::Vector4d& o,
                   Eigen::Vector2d& t_star) {
  std::array<int, 4> F{};
  int nf = 0;
  split_active(o, ub, F, nf);
  const Eigen::Vector4d p = snapped(o, ub, F, nf);
  Eigen::Vector4d fixed = p;
  for (int k = 0; k < nf; ++k) fixed(F[static_cast<std::size_t>(k)]) = 0.0;
  Eigen::Vector2d proj = A * fixed;
  if (nf > 0) {
    DynMat AF(2, nf);
    for (int k = 0; k < nf; ++k) AF.col(k) = A.col(F[static_cast<std::size_t>(k)]);
    const DynVec x = AF.completeOrthogonalDecomposition().solve(DynVec(t - proj));
    proj += AF * x;
  }
  const Eigen::Vector2d approx = A * o;
  if ((proj - approx).norm() > 1e-6 * std::max(1.0, approx.norm()) || (proj - t).norm() > (approx - t).norm() + 1e-12) return false;
  t_star = proj;
  return true;
}

// Stage 2: min 1/2 o^T Q o s.t. A o = t over the free variables (KKT system).
bool polish_stage2(const Eigen::Matrix<double, 2, 4>& A, const Eigen::Matrix4d& Q, const Eigen::Vector2d& t, double ub,
                   Eigen::Vector4d& o) {
  std::array<int, 4> F{};
  int nf = 0;
  split_active(o, ub, F, nf);
  Eigen::Vector4d p = snapped(o, ub, F, nf);
  if (nf > 0) {
    DynMat K = DynMat::Zero(nf + 2, nf + 2);
    DynVec rhs = DynVec::Zero(nf + 2);
    Eigen::Vector4d fixed = p;
    for (int k = 0; k < nf; ++k) fixed(F[static_cast<std::size_t>(k)]) = 0.0;
    const Eigen::Vector4d Qfixed = Q * fixed;
    for (int a = 0; a < nf; ++a) {
      const int ia = F[static_cast<std::size_t>(a)];
      for (int b = 0; b < nf; ++b) K(a, b) = Q(ia, F[static_cast<std::size_t>(b)]);
      K(a, nf) = A(0, ia);
      K(a, nf + 1) = A(1, ia);
      K(nf, a) = A(0, ia);
      K(nf + 1, a) = A(1, ia);
      rhs(a) = -Qfixed(ia);
    }
    rhs.tail<2>() = t - A * fixed;
    const DynVec x = K.completeOrthogonalDecomposition().solve(rhs);
    for (int k = 0; k < nf; ++k) p(F[static_cast<std::size_t>(k)]) = x(k);
  }
  if (!in_box(p, ub) || (A * p - t).norm() > 1e-9 * std::max(1.0, t.norm())) return false;
  o = p.cwiseMax(0.0).cwiseMin(ub);
  return true;
}

}  // namespace

OffsetQp::OffsetQp() = default;
OffsetQp::~OffsetQp() = default;
OffsetQp::OffsetQp(OffsetQp&&) noexcept = default;
OffsetQp& OffsetQp::operator=(OffsetQp&&) noexcept = default;

void OffsetQp::configure(const PbnModel& model, const QpConfig& config) {
  const Eigen::Matrix4d& Q = config.Q;
  if (!Q.allFinite() || (Q - Q.transpose()).cwiseAbs().maxCoeff() > 1e-12 * Q.cwiseAbs().maxCoeff())
    throw std::invalid_argument("controller.Q must be finite and symmetric");
  if (Q.llt().info() != Eigen::Success) throw std::invalid_argument("controller.Q must be positive definite");
  if (config.method == QpMethod::kExact) {
    const Eigen::Matrix4d off = Q - Eigen::Matrix4d(Q.diagonal().asDiagonal());
    if (off.cwiseAbs().maxCoeff() > 0.0)
      throw std::invalid_argument("controller.Q must be diagonal for qp_method = \"exact\" (use \"nlopt\" for a full Q)");
    if (!model.antipodal())
      throw std::invalid_argument(
          "needle.bending_deg: qp_method = \"exact\" needs diagonal segments with opposite bending directions "
          "(use \"nlopt\" for other layouts)");
    for (int k = 0; k < 2; ++k) {
      pair_a_[static_cast<std::size_t>(k)] = model.pair_first(k);
      pair_c_[static_cast<std::size_t>(k)] = model.diagonal(model.pair_first(k));
    }
    U_ = model.pair_axes();
    if (std::abs(U_.determinant()) < 1e-9 * U_.squaredNorm())
      throw std::invalid_argument("needle.bending_deg: the two diagonal pairs bend along the same axis (Pi has rank 1)");
    U_inv_ = U_.inverse();
    nlopt_.reset();
  } else {
    if (config.max_evaluations < 10) throw std::invalid_argument("controller.qp_max_evaluations must be >= 10");
    auto st = std::make_unique<NloptState>();
    st->A_mm = model.eta_pi() * 1e-3;
    st->Q = Q;
    const double omax_mm = model.config().o_max_m * 1e3;
    const double lb[4] = {0, 0, 0, 0}, ub[4] = {omax_mm, omax_mm, omax_mm, omax_mm};
    st->stage1 = nlopt_create(NLOPT_LD_SLSQP, 4);
    st->stage2 = nlopt_create(NLOPT_LD_SLSQP, 4);
    if (!st->stage1 || !st->stage2) throw std::runtime_error("NLopt: cannot create the SLSQP solvers");
    for (nlopt_opt o : {st->stage1, st->stage2}) {
      nlopt_set_lower_bounds(o, lb);
      nlopt_set_upper_bounds(o, ub);
      nlopt_set_xtol_abs1(o, 1e-13);
      nlopt_set_ftol_abs(o, 1e-30);
      nlopt_set_maxeval(o, config.max_evaluations);
    }
    nlopt_set_min_objective(st->stage1, stage1_objective, st.get());
    nlopt_set_min_objective(st->stage2, stage2_objective, st.get());
    const double tol[2] = {1e-12, 1e-12};
    nlopt_add_equality_mconstraint(st->stage2, 2, stage2_equality, st.get(), tol);
    nlopt_ = std::move(st);
  }
  model_ = &model;
  config_ = config;
}

ptf::Curvature OffsetQp::nearest_reachable(const ptf::Curvature& t) const noexcept {
  // Reachable set U [-o_max, o_max]^2 (a parallelogram in curvature space). Inside: t itself.
  // Outside: the nearest point lies on one of the four edges.
  const double om = model_->config().o_max_m;
  const Eigen::Vector2d x = U_inv_ * t;
  if (std::abs(x(0)) <= om && std::abs(x(1)) <= om) return t;
  ptf::Curvature best = t;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int fixed = 0; fixed < 2; ++fixed) {
    const int free = 1 - fixed;
    for (const double sgn : {-1.0, 1.0}) {
      Eigen::Vector2d xe;
      xe(fixed) = sgn * om;
      const Eigen::Vector2d base = U_.col(fixed) * xe(fixed);
      xe(free) = std::clamp(U_.col(free).dot(t - base) / U_.col(free).squaredNorm(), -om, om);
      const ptf::Curvature p = U_ * xe;
      const double d2 = (p - t).squaredNorm();
      if (d2 < best_d2) best_d2 = d2, best = p;
    }
  }
  return best;
}

QpResult OffsetQp::solve_exact(const ptf::Curvature& target) const noexcept {
  QpResult r;
  const ptf::Curvature t = nearest_reachable(target);
  r.saturated = (t - target).norm() > 1e-12 * std::max(1.0, target.norm());
  const Eigen::Vector2d x = U_inv_ * t;
  const double om = model_->config().o_max_m;
  for (int k = 0; k < 2; ++k) {
    // Least effort for a pair with o_a - o_c = x_k, o >= 0 and any positive weights: the one
    // segment in the direction of x_k moves, the other stays at 0.
    const double xk = std::clamp(x(k), -om, om);
    r.o(pair_a_[static_cast<std::size_t>(k)]) = std::max(xk, 0.0);
    r.o(pair_c_[static_cast<std::size_t>(k)]) = std::max(-xk, 0.0);
  }
  r.achieved = model_->eta_pi() * r.o;
  return r;
}

QpResult OffsetQp::solve_nlopt(const ptf::Curvature& target) noexcept {
  QpResult r;
  NloptState& s = *nlopt_;
  s.evaluations = 0;
  s.t = target;
  const double om_mm = model_->config().o_max_m * 1e3;
  // Stage 1: the nearest reachable curvature (least squares over the box).
  double x[4] = {0.25 * om_mm, 0.25 * om_mm, 0.25 * om_mm, 0.25 * om_mm};
  double f = 0.0;
  nlopt_result rc = nlopt_optimize(s.stage1, x, &f);
  if (rc < 0 && rc != NLOPT_ROUNDOFF_LIMITED) {
    r.error = QpError::kSolverFailure;
    return r;
  }
  Eigen::Map<Eigen::Vector4d> o(x);
  Eigen::Vector2d t_star = s.A_mm * o;
  polish_stage1(s.A_mm, target, om_mm, o, t_star);
  f = (t_star - target).squaredNorm();
  r.saturated = std::sqrt(f) > 1e-9 * std::max(1.0, target.norm());
  // Stage 2: least effort for exactly that curvature. It starts again from the box centre:
  // started from stage 1's (generally not least-effort) point, SLSQP can stall there.
  s.t = r.saturated ? t_star : target;
  for (double& xi : x) xi = 0.5 * om_mm;
  rc = nlopt_optimize(s.stage2, x, &f);
  if (rc < 0 && rc != NLOPT_ROUNDOFF_LIMITED) {
    r.error = QpError::kSolverFailure;
    return r;
  }
  if (rc == NLOPT_MAXEVAL_REACHED) r.convergence = QpConvergence::kIterationLimit;
  Eigen::Vector4d o2 = o;
  if (polish_stage2(s.A_mm, s.Q, s.t, om_mm, o2)) o = o2;
  r.o = (o * 1e-3).cwiseMax(0.0).cwiseMin(model_->config().o_max_m);
  r.achieved = model_->eta_pi() * r.o;
  r.iterations = s.evaluations;
  return r;
}

QpResult OffsetQp::solve(const ptf::Curvature& target) noexcept {
  if (!target.allFinite() || model_ == nullptr) {
    QpResult r;
    r.error = QpError::kInvalidInput;
    return r;
  }
  return config_.method == QpMethod::kExact ? solve_exact(target) : solve_nlopt(target);
}

}  // namespace pbn
