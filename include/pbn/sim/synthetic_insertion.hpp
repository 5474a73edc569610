#pragma once
// Synthetic insertions for the sensing pipeline: a known true shape, the FBG forward model, and
// the pipeline fed at the interrogator's rate while the needle advances. Used by the sensing
// tests, pbn-bench and pbn-sensing-study (the README's error statistics).

#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "pbn/sensing/forward_model.hpp"
#include "pbn/sensing/pipeline.hpp"

namespace pbn {

/// A true needle shape: its curvature pair in the PTF frame along arc length [1/m].
struct TrueShape {
  const char* name = "";
  FbgForwardModel::ShapeFunction curvature;
};

TrueShape constant_arc_shape(double k1_per_m, double k2_per_m);
/// The Table II path's curvature (10 mm straight, 55 mm at 6.67 1/m, 55 mm at 5 1/m turned 90 deg).
TrueShape table2_shape();
/// A helix in the PTF frame: the curvature vector turns at tau [rad/m].
TrueShape helix_shape(double kappa_per_m, double tau_rad_per_m);

/// A simulated interrogator and the pipeline that reads it, prepared as on the bench: the
/// interrogator's true references deviate from the nominal layout by up to +-0.2 nm, and the
/// pipeline learns them from `tare_samples` samples of a straight needle outside the tissue.
/// The forward model is left with `noise` (the tare itself runs without the temperature offset).
/// With `reference` the pipeline takes those wavelengths instead of taring (e.g. a calibration
/// file from another run: the interrogator's true references then differ from it).
void prepare_simulated_sensor(const SensorConfig& sensor, const FbgNoiseConfig& noise, const Eigen::Matrix4d& entry_pose,
                              std::uint64_t seed, int tare_samples, FbgForwardModel& forward, SensingPipeline& pipeline,
                              const ReferenceWavelengths* reference = nullptr);

struct SyntheticInsertionConfig {
  SensorConfig sensor;
  FbgNoiseConfig noise;
  double depth_m = 0.120;                       ///< insertion depth
  double speed_mps = 1e-3;                      ///< nu_all
  double sample_hz = 50.0;                      ///< the interrogator's rate
  Offsets segment_offsets_m = Offsets::Zero();  ///< segment tips behind the leader (>= 0)
  std::uint64_t seed = 1;
};

struct SyntheticInsertionResult {
  double tip_error_m = 0.0;                ///< |reconstructed - true tip| at the final depth
  double max_tip_error_m = 0.0;            ///< over the insertion once the tip set is in the tissue
  double tip_curvature_error_per_m = 0.0;  ///< |tip curvature - true curvature at the tip set| at the end
  ptf::Curvature tip_curvature = ptf::Curvature::Zero();
  SensingCounters counters;
  int samples = 0;
};

/// Runs one insertion from depth 0 (the entry pose: origin, T = +z, N1 = +x).
SyntheticInsertionResult run_synthetic_insertion(const TrueShape& shape, const SyntheticInsertionConfig& config);

}  // namespace pbn
