#pragma once
// Offset allocation (Section III.B.2, eq. 12-13): the relative segment offsets o that achieve a
// target curvature pair with the least weighted effort,
//     min 1/2 o^T Q o   s.t.   eta I Pi o = c_target,   0 <= o_i <= o_max.
// The lower bound holds because offsets are relative to the backmost segment.
//
// Saturation rule (when c_target is not reachable): the target is replaced by the nearest
// reachable curvature pair in the Euclidean norm of curvature space, and the least-effort
// offsets for that pair are returned with `saturated = true`. The reachable set is
// eta Pi [0, o_max]^4; for the paper's layout it is a square of half-width eta o_max.
//
// Two methods: kExact, a closed form for antipodal layouts (every diagonal pair bends in
// opposite directions, as eq. (4)) with diagonal Q; it allocates nothing and is the default on
// the control path. kNlopt solves the same two-stage problem with NLopt's SLSQP for any layout
// and any symmetric positive-definite Q; it allocates inside NLopt and is a reference and
// research tool, not for the real-time path.

#include <Eigen/Core>
#include <memory>

#include "pbn/geometry/ptf.hpp"
#include "pbn/needle/pbn_model.hpp"

namespace pbn {

enum class QpMethod { kExact, kNlopt };

/// Whether the solve could be carried out at all.
enum class QpError {
  kNone,
  kInvalidInput,   ///< non-finite target
  kSolverFailure,  ///< NLopt returned an error code
};
/// Whether the solver converged (only kNlopt can stop short).
enum class QpConvergence { kConverged, kIterationLimit };

const char* to_string(QpError e) noexcept;

struct QpResult {
  Offsets o = Offsets::Zero();                       ///< o^d [m]
  ptf::Curvature achieved = ptf::Curvature::Zero();  ///< eta Pi o [1/m]
  bool saturated = false;                            ///< the target was out of reach
  QpError error = QpError::kNone;
  QpConvergence convergence = QpConvergence::kConverged;
  int iterations = 0;  ///< objective evaluations (kNlopt); 0 for kExact
  bool ok() const { return error == QpError::kNone; }
};

struct QpConfig {
  QpMethod method = QpMethod::kExact;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Identity();  ///< Q of eq. (12), symmetric positive definite
  int max_evaluations = 2000;                       ///< kNlopt only
};

class OffsetQp {
 public:
  OffsetQp();
  ~OffsetQp();
  OffsetQp(OffsetQp&&) noexcept;
  OffsetQp& operator=(OffsetQp&&) noexcept;

  /// Validates Q (symmetric positive definite; diagonal for kExact) and the layout (antipodal
  /// for kExact). Throws std::invalid_argument naming the key. kNlopt allocates its solvers here.
  void configure(const PbnModel& model, const QpConfig& config);
  /// Solves eq. (12)-(13) for the target curvature pair [1/m]. Never throws.
  [[nodiscard]] QpResult solve(const ptf::Curvature& target) noexcept;
  /// The nearest reachable curvature pair to `target` (the saturation rule, exact layouts).
  ptf::Curvature nearest_reachable(const ptf::Curvature& target) const noexcept;

  const QpConfig& config() const { return config_; }

  struct NloptState;  ///< implementation detail of kNlopt (opaque)

 private:
  QpResult solve_exact(const ptf::Curvature& target) const noexcept;
  QpResult solve_nlopt(const ptf::Curvature& target) noexcept;

  const PbnModel* model_ = nullptr;
  QpConfig config_;
  // Exact method: pair k = (a_k, c_k) with o_a - o_c = x_k, eta Pi o = U x.
  std::array<int, 2> pair_a_{{0, 1}}, pair_c_{{2, 3}};
  Eigen::Matrix2d U_ = Eigen::Matrix2d::Identity();
  Eigen::Matrix2d U_inv_ = Eigen::Matrix2d::Identity();
  std::unique_ptr<NloptState> nlopt_;
};

}  // namespace pbn
