#pragma once
// The controller core in closed loop with an ideal kinematic needle: the curvature pair follows
// eq. (3) with no disturbance (c = b eta Pi o), measured exactly; the pose moves with the
// parallel transport frame (eq. 1-2). This is the plant of `pbn-demo` and of the core's
// end-to-end tests; the full simulator (sensing, disturbances, timing) builds on it.

#include <Eigen/Core>
#include <vector>

#include "pbn/control/controller.hpp"

namespace pbn {

class ReferencePath;

struct KinematicLoopConfig {
  ControllerConfig controller;
  Eigen::Vector3d start_offset_m = Eigen::Vector3d::Zero();  ///< initial tip position - path start (world)
  /// Safety stop depth [m]; 0 means 1.1 x the path length. The run normally ends by the
  /// paper's rule: the goal (path end) lies on the plane through the tip orthogonal to T.
  double insertion_m = 0.0;
  double settle_m = 0.020;   ///< metrics from this depth on (Table III: 20 mm)
  double sample_m = 0.5e-3;  ///< error samples along each advance [m]
  /// The low-level loop runs at h until |c^d - c| (c^d made reachable) falls below this [1/m]...
  double llc_tolerance_per_m = 0.02;
  /// ... or this many iterations have run.
  int max_llc_ticks = 400;
};

struct KinematicSample {
  double t_s = 0.0;
  double depth_m = 0.0;
  Eigen::Vector3d tip_m = Eigen::Vector3d::Zero();
  double e_pos_m = 0.0;  ///< distance to the nearest point of the reference path (eq. 18, Table III)
  ptf::Curvature cd = ptf::Curvature::Zero();
  ptf::Curvature c = ptf::Curvature::Zero();
  Offsets o = Offsets::Zero();
  /// Proximal insertion lengths the drives command (distal positions through OffsetDiscrepancy).
  Offsets insertion_m = Offsets::Zero();
};

struct TrackingMetrics {
  double mean_m = 0.0, std_m = 0.0, max_m = 0.0;  ///< e_pos over depth >= settle (Table III)
  double target_m = 0.0;                          ///< e_pos at the final tip (Table III's "target", as in the simulator and the bench)
  double goal_distance_m = 0.0;                   ///< |final tip - path end|
  double settle_depth_m = -1.0;                   ///< depth after which e_pos stays < 0.5 mm; -1 if never
  int samples = 0;
};

struct KinematicLoopResult {
  std::vector<KinematicSample> samples;
  TrackingMetrics metrics;
  int cycles = 0;
  int llc_ticks = 0;
  double duration_s = 0.0;  ///< simulated time: programming (max of LLC time and Algorithm 2) + advances
  double max_offset_m = 0.0;
  int permissibility_violations = 0;
  int saturated_ticks = 0;
};

/// Table III metrics of e_pos over the samples at depth >= settle_m.
TrackingMetrics tracking_metrics(const std::vector<KinematicSample>& samples, double settle_m, double goal_distance_m);

/// Runs the ideal closed loop along `path` until the path end lies on the tip's normal plane
/// (Section VI's stop rule) or insertion_m is reached.
KinematicLoopResult run_kinematic_loop(const ReferencePath& path, const KinematicLoopConfig& config);

}  // namespace pbn
