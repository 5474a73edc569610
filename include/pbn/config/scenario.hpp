#pragma once
// Scenario files in TOML (the keys of ../shared/scenarios/README.md, plus pbn's own, each with a
// documented default; docs/scenarios.md lists them all). One file holds two things:
//   Mission    what an insertion needs wherever it runs: the path or target, the start, the
//              controller, the sensor, the low-level loop's rules, the no-go zones. The bench
//              controller reads only this.
//   Scenario   a Mission plus what only a simulation has: the plant (true gain, disturbances),
//              the FBG noise, the seed. The simulator and the virtual bench read it.
// Loading is strict: an unknown key, a wrong type or a value out of range is a ConfigError
// naming the file, the line, the key and the allowed range. Values are converted to SI here and
// nowhere else.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pbn/config/config_error.hpp"
#include "pbn/control/controller.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/control/target_prediction.hpp"
#include "pbn/geometry/reference_path.hpp"
#include "pbn/safety/no_go.hpp"
#include "pbn/sensing/curvature_feedback.hpp"
#include "pbn/sensing/forward_model.hpp"
#include "pbn/sensing/sensor_config.hpp"

namespace pbn {

/// Where the guidance law's tip pose comes from.
enum class PoseFeedback { kReconstructed, kTrue };

/// The needle-tissue plant: eq. (3) with a true gain and a disturbance omega made of parts.
struct PlantConfig {
  double b = 1.0;                                              ///< true control gain b of eq. (3) (the controller uses b0)
  double bias_per_m = 0.0;                                     ///< slowly varying bias: RMS magnitude [1/m]
  double bias_correlation_m = 0.03;                            ///< its correlation length along the insertion [m]
  double layer_depth_m = -1.0;                                 ///< tissue-layer transition depth [m] (< 0: none)
  Eigen::Vector2d layer_step_per_m = Eigen::Vector2d::Zero();  ///< curvature step at the layer [1/m]
  double layer_b = 1.0;                                        ///< plant gain factor beyond the layer
  double tendon_per_m_per_mm = 0.0;                            ///< tendon effect: curvature per mm of leading offset, toward
                                                               ///< the leading segment's fiber side [1/m per mm]
};

/// What only a simulation has besides the plant and the noise.
struct SimulationConfig {
  std::uint64_t seed = 1;
  double temperature_drift_K_per_min = 0.0;  ///< the gratings' temperature drifts at this rate after the tare
  PoseFeedback pose_feedback = PoseFeedback::kReconstructed;
};

/// The insertion's rules ([run] and the feedback keys of [sensor]).
struct RunConfig {
  double settle_m = 0.020;            ///< metrics from this depth on (Table III: 20 mm)
  double insertion_m = 0.0;           ///< stop depth; 0: 1.1 x the path length (or 130 mm for targets)
  double sample_hz = 50.0;            ///< the interrogator's rate
  double max_programming_s = 20.0;    ///< longest low-level loop per cycle
  double llc_tolerance_per_m = 0.05;  ///< the low-level loop ends when |c^d - c| is below this...
  double llc_min_s = 0.0;             ///< ...and at least this long has passed
  /// What the low-level loop reads: the bench-realizable gain-and-bias fit by default; the
  /// paper's Section V reproduction sets "potential" (the oracle) explicitly.
  CurvatureFeedback curvature_feedback = CurvatureFeedback::kAdaptive;
  double residual_alpha = 0.05;  ///< kModelCorrected: the residual filter's weight per sample
  /// kReconstructed: the reading carried to the current command by a Smith predictor, or as is
  ReconstructedPrediction reconstructed_prediction = ReconstructedPrediction::kSmithFitted;
  GainBiasEstimatorConfig adaptive;  ///< kAdaptive: the gain and bias fit (sensor.adaptive_*)
};

struct TargetConfig {
  bool enabled = false;
  Eigen::Vector3d start_m = Eigen::Vector3d::Zero();
  double direction_rad = 0.0;  ///< of the motion in the x-y plane, from +x
  double ratio = 0.2;          ///< target moves ratio x the tip's z advance per step (Section VI.C)
  /// The point steered to (docs/design.md, "Target mode"): the predicted intercept (pbn), the
  /// one-cycle extrapolation, or the target as read (the paper).
  TargetPrediction prediction = TargetPrediction::kIntercept;
};

/// No-go zones (docs/bench.md, "Safety"): the simulator refuses a path through them; the bench checks
/// the reconstructed needle and each planned advance against them.
struct SafetyConfig {
  double needle_radius_m = 1.25e-3;  ///< the PBN's outer radius (2.5 mm diameter)
  double margin_m = 0.5e-3;          ///< added to the radius
  std::vector<NoGoZone> zones;
};

/// What an insertion needs wherever it runs (the bench controller reads nothing else).
struct Mission {
  std::string file;  ///< where it was loaded from ("" when built in code)
  // path
  std::vector<PathSection> sections;
  std::string csv;  ///< absolute path of path.csv, when used instead of sections
  double sample_m = ReferencePath::kDefaultSampleM;
  Eigen::Vector3d start_offset_m = Eigen::Vector3d::Zero();
  bool has_heading = false;
  Eigen::Vector2d heading_rad = Eigen::Vector2d::Zero();  ///< rotation about N1, then about N2
  TargetConfig target;
  ControllerConfig controller;
  SensorConfig sensor;
  /// Reference wavelengths to load (absolute path) instead of taring; "" = tare.
  std::string reference_file;
  RunConfig run;
  SafetyConfig safety;

  /// The reference path (sections or CSV); target mode has none.
  ReferencePath build_path() const;
  /// The initial tip pose (world): the path's start frame (or the paper's start pose), rotated by
  /// the heading, moved by the offset.
  Eigen::Matrix4d start_pose() const;
  /// The no-go zones, validated (throws std::invalid_argument naming safety.*).
  NoGoZones no_go_zones() const;
  /// The depth the lead segment never passes [m]: run.insertion_mm, or 1.1 x the path's length,
  /// or (target mode, path == nullptr) 1.3 x the target's distance + 20 mm.
  double max_depth_m(const ReferencePath* path) const;
  /// The low-level loop's end (run.*) and max_depth_m(path).
  CycleRules cycle_rules(const ReferencePath* path) const;
};

/// A Mission and the simulated world it runs in.
struct Scenario : Mission {
  FbgNoiseConfig noise;
  PlantConfig plant;
  SimulationConfig sim;
  /// The mission alone (what a bench controller is given).
  const Mission& mission() const { return *this; }
};

/// The paper's Section V scenario with Table IV LADRC parameters (all defaults).
Scenario default_scenario();
/// Loads and validates a scenario file. Throws ConfigError "FILE:LINE:COL: KEY ...".
Scenario load_scenario(const std::string& file);
/// The mission of a scenario file (every key is still validated).
Mission load_mission(const std::string& file);
/// The same from TOML text (`name` is used in messages).
Scenario parse_scenario(const std::string& toml_text, const std::string& name, const std::string& base_dir = ".");
/// Writes a scenario as TOML that load_scenario() reads back to the same values.
std::string to_toml(const Scenario& s);
/// Dry-run validation of every component (controller, sensor, path, no-go zones); throws
/// std::invalid_argument naming the key.
void validate(const Mission& m);
/// The mission's checks and the plant's (the true gain, the sampled loop's stability).
void validate(const Scenario& s);

}  // namespace pbn
