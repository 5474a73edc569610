#pragma once
// Configuration of the FBG shape sensor (Section IV, Table VII): four multi-core fibers (MCFs),
// one per PBN segment, each with sets of FBGs inscribed in its off-centre cores, read by a
// multi-channel interrogator where channel k carries core k of every fiber and the fibers are
// told apart by wavelength band. Defaults are the paper's set-up.

#include <array>
#include <string>

#include "pbn/needle/pbn_model.hpp"
#include "pbn/sensing/interrogator_sample.hpp"

namespace pbn {

constexpr int kMaxFibers = kSegments;  ///< one fiber per segment
constexpr int kMaxCores = 6;           ///< off-centre cores of a 7-core MCF
constexpr int kMaxGratings = 16;       ///< FBG sets per fiber

/// Where fiber j sits in segment j, and its wavelength band.
struct FiberConfig {
  /// Angle of core 1 from the needle's N1 axis, in the (N1, N2) plane [rad] (the mounting angle).
  double mount_rad = 0.0;
  /// For a fiber bonded along its length: distance of its centre from the bending axis [m] and
  /// its direction from N1 [rad]. Bending then stretches all its cores alike (eq. 17 puts it in
  /// eps0). 0 for the paper's fibers, which are fixed only at the segment base and slide in
  /// their lumen, so bending adds no axial strain.
  double radial_m = 0.0;
  double radial_angle_rad = 0.0;
  /// Nominal Bragg wavelength of grating 0 [nm]; grating k is at band_start + k * step.
  double band_start_nm = 1513.0;
};

struct SensorConfig {
  int fibers = 4;
  int gratings = 8;                  ///< FBG sets per fiber (Table VII: 8)
  double grating_spacing_m = 14e-3;  ///< centre-to-centre (Table VII: 14 mm)
  double grating_length_m = 5e-3;    ///< (Table VII: 5 mm): sensorized length 7 x 14 + 5 = 103 mm
  double lead_out_m = 12e-3;         ///< tip FBG set to the segment tip (Section VI.A: 12 mm)
  double wavelength_step_nm = 2.4;   ///< between consecutive gratings (Table VII)
  /// true: grating 0 (the lowest wavelength of a band) is the set nearest the fiber tip.
  bool grating0_at_tip = true;
  /// false: a set reads the curvature at its centre (point-wise, as the paper's simulation);
  /// true: the mean over the grating length (a real 5 mm grating's mean strain).
  bool grating_reads_mean = false;
  double core_radius_m = 37e-6;  ///< d of eq. (17) (Table VII: 37 um)
  double gauge_factor = 0.737;   ///< 1 - p_e of eq. (15)-(16) (Table VII)
  int cores = 4;                 ///< cores in use = interrogator channels (4 of the 6 outer ones)
  /// Angle of each core in use around the fiber axis, core 1 at 0 [rad]: theta_12, theta_13, ...
  /// of eq. (17). Default: outer cores 1-4 of a hexagonal 7-core fiber (0, 60, 120, 180 deg).
  std::array<double, kMaxCores> core_angles_rad{{0.0, 1.0471975511965976, 2.0943951023931953, 3.141592653589793, 0.0, 0.0}};
  std::array<FiberConfig, kMaxFibers> fiber{
      {{0.0, 0.0, 0.0, 1513.0}, {0.0, 0.0, 0.0, 1532.2}, {0.0, 0.0, 0.0, 1551.4}, {0.0, 0.0, 0.0, 1570.6}}};
  /// A peak is assigned to a grating when it lies within this distance of the grating's
  /// predicted wavelength (its last assigned value, or the reference) [nm].
  double assignment_window_nm = 1.1;
  /// Where a grating's predicted shift comes from the model (new tissue, the steered curvature)
  /// rather than a measured cell, its window widens by this fraction of that shift: the model is
  /// wrong by the needle's unknown gain. 0: every window is assignment_window_nm.
  double assignment_model_uncertainty = 0.0;
  /// A grating within this arc length [m] of a curvature step in what is known of the shape
  /// (the steered spans, the memory's cells) may read either side: the step was made where the
  /// controller believed the tip was, and a bench's true depth differs by tens of micrometres
  /// before the needle's gain is known. Its window then covers both sides' wavelengths, at every
  /// sample. Without it a cell across a misplaced step keeps only the side the first reading
  /// predicted, a heading error that adds up along the shape (docs/sensing.md). 0: off; the
  /// default 0.1 mm, with memory_first_pass.
  double assignment_step_tolerance_m = 0.1e-3;
  /// Standard deviation of a peak wavelength [pm]: sets the measurement variance of each fit.
  double wavelength_noise_pm = 2.0;
  // Follow-the-leader memory (Section IV.2)
  double memory_cell_m = 0.25e-3;  ///< arc-length resolution of the curvature memory
  double memory_length_m = 0.30;   ///< the deepest insertion it can hold
  /// The lead-out (tip set to tip, unseen by any grating): false = the tip set's curvature (the
  /// paper); true = the curvature the controller steered with over the advances that made it
  /// (SensingPipeline::note_advance), the tip set's curvature where none was recorded.
  bool lead_out_from_steering = false;
  /// Process noise of each stored curvature [(1/m)^2 per s]: lets the memory follow slow tissue
  /// motion. 0 (default): the points are tissue-fixed (Section IV.2) and a cell holds the mean of
  /// everything measured in it. With q > 0 later samples weigh more, and since FBG sets always
  /// move distally a cell across a curvature step leans to its distal side: a bias that adds up
  /// along the shape (0.9 mm at the tip on the paper's scenario with q = 1e-4).
  double memory_process_noise = 0.0;
  /// A set updates the memory again only once it has moved this far along the arc [m]. A set
  /// parked through a programming pause (seconds, hundreds of samples) then counts once: else a
  /// cell holds the value at the parked position, not its mean, and a set parked on a curvature
  /// step (FBG set 2 at every stop on the paper's needle: 40 mm behind the tip, a multiple of the
  /// 5 mm step) drags the cell to the side it happens to read. 0: every sample updates.
  double memory_update_spacing_m = 0.0;
  /// A set updates the memory only where it has not been before: at an arc position deeper than
  /// the deepest it updated (docs/sensing.md). Each pass of a set over a cell is then one monotone
  /// sweep, so the readings of the two sides of a curvature step inside the cell are in
  /// proportion to the step's place; the back-and-forth of the segments during tip programming
  /// (sets sweeping over arcs already read, dwelling on one side) no longer weighs the mean.
  bool memory_first_pass = true;

  /// Throws std::invalid_argument naming the key (sensor.*) and the allowed range.
  void validate() const;
  /// Arc length from the fiber tip back to the centre of set k [m] (set 0 = tip set).
  double set_distance_from_tip_m(int set) const { return lead_out_m + set * grating_spacing_m; }
  /// The set (0 = tip) that grating index g of a band belongs to.
  int set_of_grating(int g) const { return grating0_at_tip ? g : gratings - 1 - g; }
  /// Nominal wavelength of fiber f's grating g [nm].
  double nominal_nm(int f, int g) const { return fiber[static_cast<std::size_t>(f)].band_start_nm + g * wavelength_step_nm; }
};

}  // namespace pbn
