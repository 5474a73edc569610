#pragma once
// The closed-loop simulator (Section V): the same controller and sensing objects as the bench,
// driven by a needle-tissue plant in physical time.
//
// Plant: the potential curvature of the tip configuration follows eq. (3), integrated:
//   c = b' eta Pi o + omega(depth),   b' = b (x layer_b beyond the tissue layer),
//   omega = slowly varying bias + tissue-layer step + tendon effect (docs/simulator.md).
// Stop-and-go (Section III.B.3): per cycle, the guidance law (Algorithm 1) from the estimated
// tip pose; then the low-level loop every h seconds, each tick re-planning Algorithm 2 from where
// the segments are and executing it at nu_s for h; then the advance of all segments by m at
// nu_all, the true tip moving with the parallel transport frame. The true shape drives the FBG
// forward model at the interrogator's rate; the sensing pipeline reconstructs the tip.
// Every run checks its own physics (permissibility, offsets within [0, o_max], curvature within
// the reachable set) and reports each violation.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pbn/sensing/pipeline.hpp"
#include "pbn/config/scenario.hpp"

namespace pbn {

class JsonWriter;

/// One row of trajectory.csv (one per interrogator sample).
struct SimSample {
  double t_s = 0.0;
  double depth_m = 0.0;
  Eigen::Vector3d tip_m = Eigen::Vector3d::Zero();    ///< true tip
  Eigen::Vector3d recon_m = Eigen::Vector3d::Zero();  ///< reconstructed tip
  double e_pos_m = 0.0;                               ///< reconstructed tip to the nearest path point (Table III)
  double e_pos_true_m = 0.0;                          ///< true tip to the nearest path point
  ptf::Curvature cd = ptf::Curvature::Zero();         ///< c^d of the current cycle
  ptf::Curvature c_meas = ptf::Curvature::Zero();     ///< what the low-level loop reads
  ptf::Curvature c_true = ptf::Curvature::Zero();     ///< the true potential curvature
  Offsets o = Offsets::Zero();                        ///< distal offsets [m]
  Offsets insertion = Offsets::Zero();                ///< proximal insertion lengths [m]
  Eigen::Vector3d target_m = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  int phase = 0;  ///< 0 programming, 1 advancing
};

struct SimMetrics {
  CurvatureFeedback curvature_feedback = CurvatureFeedback::kPotential;  ///< what the low-level loop read
  /// kReconstructed: how the reading was carried to the command (metrics.json has it for that mode only)
  ReconstructedPrediction reconstructed_prediction = ReconstructedPrediction::kSmithFitted;
  GuidanceLaw guidance_law = GuidanceLaw::kTwist;  ///< the law used ("auto" resolved)
  double sphere_radius_m = 0.0;                    ///< the look-ahead r used [m]
  // Table III, reconstructed tip, depth >= settle, depth-weighted (docs/metrics.md; NaN in target
  // mode). target: e_pos (the nearest-point error) at the final tip; in target mode the distance
  // to the target. time_*: the same window, time-weighted.
  double mean_m = 0, std_m = 0, max_m = 0, target_m = 0;
  double true_mean_m = 0, true_std_m = 0, true_max_m = 0, true_target_m = 0;
  double time_mean_m = 0, time_std_m = 0, time_max_m = 0;
  double true_time_mean_m = 0, true_time_std_m = 0, true_time_max_m = 0;
  double goal_distance_m = 0, true_goal_distance_m = 0;  ///< |tip - path end| (or target) at the stop
  double duration_s = 0, programming_s = 0, advance_s = 0;
  int cycles = 0, llc_ticks = 0, saturated_ticks = 0;
  double depth_m = 0, max_offset_m = 0;
  int permissibility_violations = 0;                                 ///< instants that broke P1-P3, or plans refused
  int offset_violations = 0;                                         ///< offsets outside [0, o_max]
  int reachability_violations = 0;                                   ///< true curvature outside the reachable set
  double settle_depth_m = -1.0;                                      ///< depth after which the true error stays < 0.5 mm (-1: never)
  double settled_mean_m = std::numeric_limits<double>::quiet_NaN();  ///< true error mean from the settle depth on
  double settled_max_m = std::numeric_limits<double>::quiet_NaN();   ///< and its maximum
  double recon_settle_depth_m = -1.0;
  bool stopped_by_rule = false;  ///< the goal reached the tip's normal plane
  SensingCounters sensing;
  bool physics_ok() const { return permissibility_violations + offset_violations + reachability_violations == 0; }
};

struct SimResult {
  SimMetrics metrics;
  std::vector<SimSample> trajectory;
  std::vector<std::string> violations;  ///< the first few, described
  ReferenceWavelengths fbg_reference;   ///< what the pipeline used (tared or loaded)
};

/// Runs one scenario. Throws std::invalid_argument for an invalid scenario (load_scenario has
/// already validated files). keep_trajectory = false skips the per-sample rows (Monte Carlo).
SimResult simulate(const Scenario& scenario, bool keep_trajectory = true);

/// metrics.json text for a result (keys of ../shared/scenarios/README.md, in mm and s).
std::string metrics_json(const SimMetrics& m, bool target_mode);
/// The same object into w (as the value of key inside an object, or at the top).
void write_metrics(JsonWriter& w, const SimMetrics& m, bool target_mode, const char* key = nullptr);
/// trajectory.csv text.
std::string trajectory_csv(const std::vector<SimSample>& rows);
/// trajectory.csv written to file through a 64 kB buffer, the text never held whole (a first
/// touch of a 2 MB string's pages costs this VM about 4 ms). Throws std::runtime_error naming
/// the file when it cannot be written.
void write_trajectory_csv(const std::string& file, const std::vector<SimSample>& rows);

}  // namespace pbn
