#pragma once
// The high-level controller: the nonlinear guidance law (NLGL) of Section III.A, Algorithm 1.
// A virtual sphere of radius r around the tip meets the reference path; the pseudo-target p_s
// is chosen by the case of Algorithm 1; the desired frame points T at p_s (lines 13-15); the
// desired curvature pair is read from the SE(3) log twist A = log(X^-1 X^d) / m (lines 18-19).

#include <Eigen/Core>
#include <limits>

#include "pbn/geometry/ptf.hpp"
#include "pbn/geometry/reference_path.hpp"

namespace pbn {

class ReferencePath;

/// How the desired curvature follows from the pseudo-target.
enum class GuidanceLaw {
  kTwist,  ///< Algorithm 1 lines 13-19: the SE(3) log twist to the desired frame over m (the paper)
  kArc,    ///< the curvature of the circular arc tangent to T through p_s, 2 (d . N1, d . N2) / |d|^2
           ///< with d = p_s - p_T: the nonlinear guidance law of the paper's reference [29]
  /// Cross-track law for needles with little authority (pbn): the path's curvature at the closest
  /// point as feedforward, plus a heading correction toward a closing rate that the authority
  /// left over the path ahead can still brake, v_max = sqrt(2 a |e|); path mode only.
  kCrossTrack,
  /// Chosen from the needle's authority by Controller::configure (pbn's scenario default): the
  /// twist law where the usable authority is at least kAutoTwistAuthorityRatio times the path's
  /// largest curvature, else the cross-track law with a look-ahead of at least a fifth of the
  /// tightest usable turn (docs/design.md, "Guidance law"). Nlgl alone reads it as kTwist.
  kAuto,
};
const char* to_string(GuidanceLaw law) noexcept;

/// GuidanceLaw::kAuto: the twist law needs this much more usable authority than the path's own
/// largest curvature (room to correct an offset); below it the cross-track law is used.
constexpr double kAutoTwistAuthorityRatio = 3.0;
/// GuidanceLaw::kAuto with the cross-track law: the look-ahead r is at least this fraction of the
/// tightest usable turn's radius, 1 / (authority_fraction x authority).
constexpr double kAutoLookAheadTurnFraction = 0.2;

struct NlglConfig {
  double sphere_radius_m = 5e-3;  ///< r, the virtual sphere's radius [m] (Table IV: 5 mm)
  double step_m = 5e-3;           ///< m, the navigation length per cycle [m] (Table IV: 5 mm)
  /// Saturation-aware guidance (pbn, not in the paper): when Algorithm 1 asks for more than this
  /// curvature [1/m], the sphere is widened (a longer look-ahead asks for a gentler turn) up to
  /// sphere_radius_max_m, and what remains above the limit is scaled down to it. 0: off (the
  /// paper's Algorithm 1 exactly). Controller::configure sets it from the needle's authority.
  double max_curvature_per_m = 0.0;
  double sphere_radius_max_m = 0.0;  ///< 0: 0.9 / kappa_max of the path, at most 60 mm
  GuidanceLaw law = GuidanceLaw::kTwist;
  /// Step-aware sphere (pbn, not in the paper): the sphere is at least one step m wide, so the
  /// needle never drives a whole step toward a pseudo-target closer than the step. With r < m
  /// (Table IV's NADRC: r = 4 mm, m = 5 mm) each step passes its pseudo-target and the approach
  /// to the path rings (docs/design.md). false: the sphere is r, as Algorithm 1 is written. The
  /// cross-track law has no sphere and keeps its r.
  bool sphere_at_least_step = true;
};

/// Which branch of Algorithm 1 chose the pseudo-target.
enum class GuidanceCase {
  kForwardIntersection,  ///< n >= 2, line 3: the further forward intersection
  kSingleIntersection,   ///< n = 1 near the path start, line 6
  kPathEnd,              ///< n = 1 near the path end, line 8: gamma(L_r)
  kClosestToSphere,      ///< n = 0, line 11
  kTarget,               ///< target mode (Section VI.C): p_s is a given point
};

struct GuidanceResult {
  bool valid = false;  ///< false: the pseudo-target coincides with the tip (no direction)
  GuidanceCase which = GuidanceCase::kClosestToSphere;
  int n = 0;                                   ///< number of sphere-path intersections (line 1)
  bool degenerate_frame = false;               ///< N2 was parallel to T^d at line 14; N1 was used instead
  double sphere_radius_m = 0.0;                ///< the radius used (wider than r when saturation-aware)
  bool limited = false;                        ///< c^d was scaled down to max_curvature_per_m
  ptf::Curvature cd = ptf::Curvature::Zero();  ///< c^d, the desired curvature pair [1/m] (line 19)
  Eigen::Vector3d pseudo_target = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double pseudo_target_s_m = std::numeric_limits<double>::quiet_NaN();  ///< arc length of p_s (path mode)
  Eigen::Matrix4d desired_pose = Eigen::Matrix4d::Identity();           ///< X^d (line 17)
};

class Nlgl {
 public:
  /// Validates the configuration against the path: r > 0, m > 0 and r < 1 / kappa_max
  /// (Section III.A) so that n <= 2. Throws std::invalid_argument naming the key and range.
  void configure(const NlglConfig& config, const ReferencePath* path);
  /// Target mode: no path; p_s is the target given to step_to_target().
  void configure_target_mode(const NlglConfig& config);

  /// Algorithm 1 on the reference path from the tip pose X = [T N1 N2 p_T].
  GuidanceResult step(const Eigen::Matrix4d& tip_pose) const noexcept;
  /// Algorithm 1 lines 13-19 with p_s = target (Section VI.C).
  GuidanceResult step_to_target(const Eigen::Matrix4d& tip_pose, const Eigen::Vector3d& target) const noexcept;

  /// Lines 13-19 alone: desired frame toward p_s and the curvature pair of log(X^-1 X^d) / m.
  /// tip_orthonormal: the caller has found the tip's rotation within kTipOrthonormal of SO(3).
  static void desired_curvature(const Eigen::Matrix4d& tip_pose, const Eigen::Vector3d& pseudo_target, double step_m, GuidanceResult& out,
                                bool tip_orthonormal = false) noexcept;
  /// A tip rotation this close to SO(3) (max |R^T R - I|) makes R^T R^d, with R^d built
  /// orthonormal, pass se3::log_so3's check of 1e-12 by far: |R R^T - I| <= 3 |R^T R - I|, so
  /// the product's error is at most 9e-14 plus rounding (1e-15).
  static constexpr double kTipOrthonormal = 1e-14;

  const NlglConfig& config() const { return config_; }
  /// The curvature limit saturation-aware guidance uses now [1/m]: max_curvature_per_m times
  /// scale (Controller::follow_gain); 0 when the guidance is not saturation-aware.
  double curvature_limit_per_m() const { return kmax_per_m_; }
  /// Real-time safe: the limit becomes max_curvature_per_m x scale (scale > 0).
  void scale_curvature_limit(double scale) noexcept { kmax_per_m_ = config_.max_curvature_per_m * scale; }
  /// The sphere's radius used (the cross-track law's look-ahead): r, or the step where the sphere
  /// is step-aware and wider [m].
  double sphere_radius_m() const { return r_m_; }

 private:
  /// Algorithm 1 with a sphere of radius r_m; with a shell about the tip (ReferencePath::begin_shell)
  /// the path's chunks it cannot cross are not visited (the same result to the bit).
  GuidanceResult step_with_radius(const Eigen::Matrix4d& tip_pose, double r_m, SphereShell* shell = nullptr,
                                  bool tip_orthonormal = false) const noexcept;
  /// Lines 1-11 alone: the case, the intersection count and p_s for a sphere of radius r_m.
  struct Located {
    GuidanceCase which = GuidanceCase::kClosestToSphere;
    int n = 0;
    PathPoint ps;
  };
  Located locate(const Eigen::Vector3d& tip_m, double r_m, SphereShell* shell) const noexcept;
  /// Lines 13-19 (and the arc law) toward a located p_s: step_with_radius's result.
  GuidanceResult finish(const Eigen::Matrix4d& tip_pose, double r_m, const Located& at, bool tip_orthonormal) const noexcept;
  /// Whether the widening's sphere of radius r_m, located at `at`, asks for no more than the
  /// limit: the valid result of lines 13-19 with |c^d| <= kmax. Decided from |c^d| in the tip
  /// frame where that is clear of the limit (tip_Rt: the transposed tip rotation, orthonormal and
  /// right-handed, or null), else from finish() itself; either way the answer finish() gives.
  enum class Fit { kInvalid, kFits, kExceeds };
  Fit fits_limit(const Eigen::Matrix4d& tip_pose, const Eigen::Matrix3d* tip_Rt, bool tip_orthonormal, double r_m,
                 const Located& at) const noexcept;
  static void arc_curvature(const Eigen::Matrix4d& tip_pose, const Eigen::Vector3d& pseudo_target, GuidanceResult& out) noexcept;
  void cross_track_curvature(const Eigen::Matrix4d& tip_pose, GuidanceResult& out) const noexcept;
  Eigen::Vector3d path_curvature_at(double s_m) const noexcept;
  Eigen::Vector3d path_tangent_at(double s_m) const noexcept;
  void limit(GuidanceResult& out) const noexcept;

  NlglConfig config_;
  const ReferencePath* path_ = nullptr;
  double r_m_ = 0.0;                       ///< the sphere's radius: r, or m where the sphere is step-aware and m > r [m]
  double r_max_m_ = 0.0;                   ///< the widest sphere saturation-aware guidance may use [m]
  double kmax_per_m_ = 0.0;                ///< the curvature limit in use [1/m] (0: none)
  mutable std::size_t closest_chunk_ = 0;  ///< the path chunk of the last closest point (the next search starts there)
  mutable SphereShell shell_;  ///< the widening's search: the chunks spheres of r..r_max about the tip can cross (sized in configure)
};

}  // namespace pbn
