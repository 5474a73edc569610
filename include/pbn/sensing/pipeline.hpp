#pragma once
// The FBG sensing pipeline (Section IV), one interrogator sample at a time:
//   peak assignment -> strain (eq. 14-16) -> eq. (17) per FBG set -> each fiber's curvature in
//   the needle frame (mounting angle) -> follow-the-leader memory, where the Kalman update
//   weights every fiber's measurement by its fit quality (the paper's averaging of fibers)
//   -> the shape integrated with the PTF from the entry pose -> tip pose and tip curvature.
// configure() validates and allocates; update() never allocates, throws or blocks.

#include <Eigen/Core>

#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/curvature_fit.hpp"
#include "pbn/sensing/peak_assignment.hpp"
#include "pbn/sensing/shape_memory.hpp"

namespace pbn {

struct ShapeEstimate {
  bool valid = false;                                      ///< at least one FBG set inside the tissue has been measured
  Eigen::Matrix4d tip_pose = Eigen::Matrix4d::Identity();  ///< [T N1 N2 p] of the needle tip
  /// The curvature pair at the tip [1/m]: the fused curvature of the tip FBG set's position, the
  /// low-level controller's feedback c.
  ptf::Curvature tip_curvature = ptf::Curvature::Zero();
  double tip_depth_m = 0.0;  ///< arc length of the needle tip (the leading segment)
  double deepest_measured_m = -1.0;
  int valid_sets = 0;      ///< FBG sets with a valid eq. (17) fit in this sample
  int sets_in_tissue = 0;  ///< of those, the ones that updated the memory
  SampleQuality quality;   ///< this sample's peak assignment record
};

/// Counters over the pipeline's life (for telemetry and the bench's health checks).
struct SensingCounters {
  long samples = 0;
  long rejected_samples = 0;
  long invalid_sets = 0;  ///< sets with fewer than three valid cores
  SampleQuality peaks;    ///< accumulated peak-level reasons
};

class SensingPipeline {
 public:
  /// Validates the configuration (throws std::invalid_argument naming sensor.* keys), takes the
  /// reference wavelengths and the pose of the tissue entry point, and allocates the memory.
  void configure(const SensorConfig& cfg, const ReferenceWavelengths& reference, const Eigen::Matrix4d& entry_pose);
  /// Forgets the shape (a new insertion); the references stay.
  void reset() noexcept;

  /// One interrogator sample. segment_tip_depth_m: each segment's distal tip arc length from the
  /// entry point [m] (from the drives' encoders through OffsetDiscrepancy); fiber j rides in
  /// segment j. t_s: the sample's time. Real-time safe.
  const ShapeEstimate& update(const InterrogatorSample& sample, const Offsets& segment_tip_depth_m, double t_s) noexcept;

  /// Records that the needle advanced from arc length from_m to to_m steering with curvature c
  /// (for sensor.lead_out_from_steering). Real-time safe.
  void note_advance(double from_m, double to_m, const ptf::Curvature& c) noexcept { steered_.add(from_m, to_m, c); }
  /// The advances as they were steered (note_advance, restate_steering).
  const LeadOutHistory& steering() const noexcept { return steered_; }
  /// The lead-out's curvatures restated with a newer estimate: gain x each span's model
  /// curvature + bias (model_spans: the same advances, with eta Pi o). Real-time safe.
  void restate_steering(const LeadOutHistory& model_spans, double gain, const ptf::Curvature& bias) noexcept {
    steered_ = model_spans;
    for (int k = 0; k < steered_.count; ++k) {
      auto& sp = steered_.spans[static_cast<std::size_t>((steered_.head - 1 - k + LeadOutHistory::kCapacity) % LeadOutHistory::kCapacity)];
      sp.c = gain * sp.c + bias;
    }
  }

  /// Whether a grating set is on one side of the tissue surface at segment depths a [m] and on
  /// the other at b: its prediction steps by about 2 nm there, so a sample that averages
  /// readings from both sides matches neither (docs/sensing.md).
  [[nodiscard]] bool crosses_surface(const Offsets& a, const Offsets& b) const noexcept {
    for (int f = 0; f < cfg_.fibers; ++f)
      for (int k = 0; k < cfg_.gratings; ++k) {
        const double d = cfg_.set_distance_from_tip_m(k);
        if ((a(f) < d) != (b(f) < d)) return true;
      }
    return false;
  }
  const ShapeEstimate& estimate() const { return estimate_; }
  const SensingCounters& counters() const { return counters_; }
  const ShapeMemory& memory() const { return memory_; }
  const SensorConfig& config() const { return cfg_; }
  const PeakAssigner& assigner() const { return assigner_; }
  /// New reference wavelengths (after a tare); forgets the tracked peaks.
  void set_reference(const ReferenceWavelengths& reference) noexcept;
  const Eigen::Matrix4d& entry_pose() const { return entry_; }
  /// The last fit of fiber f's set k (0 = tip set), for diagnostics.
  const CurvatureFit& fit(int f, int set) const { return fits_[static_cast<std::size_t>(f)][static_cast<std::size_t>(set)]; }

 private:
  /// What is known of the curvature at arc length s [1/m], read as a grating reads it: the
  /// memory where measured, else the steered curvature (new tissue), else the value held from
  /// behind. The part not measured is added to *unmeasured.
  ptf::Curvature predicted_curvature(double s_m, ptf::Curvature* unmeasured) const noexcept;

  SensorConfig cfg_;
  PeakAssigner assigner_;
  CurvatureFitter fitter_;
  ShapeMemory memory_;
  Eigen::Matrix4d entry_ = Eigen::Matrix4d::Identity();
  std::array<Eigen::Matrix2d, kMaxFibers> mount_{};  // fiber frame -> needle frame
  double strain_sigma_ = 0.0;
  WavelengthTable strain_per_nm_{};   // eq. (16): 1 / (lambda_B (1 - p_e)) per grating
  double spread_scale_ = 0.0;         // (max lambda_B G r)^2 (1 + 1e-6) [nm^2 m^2]: bounds a step's spread (update())
  WavelengthTable predicted_nm_{};    // model-predicted wavelengths for the assignment
  WavelengthTable uncertainty_nm_{};  // and how far each may be wrong
  std::array<double, kMaxCores> core_cos_{}, core_sin_{};
  AssignedSample assigned_;
  std::array<std::array<CurvatureFit, kMaxGratings>, kMaxFibers> fits_{};
  std::array<std::array<double, kMaxGratings>, kMaxFibers> updated_at_m_{};      // where each set last updated the memory [m] (< 0: never)
  std::array<std::array<double, kMaxGratings>, kMaxFibers> deepest_update_m_{};  // the deepest it updated [m] (< 0: never)
  ShapeEstimate estimate_;
  SensingCounters counters_;
  LeadOutHistory steered_;
};

}  // namespace pbn
