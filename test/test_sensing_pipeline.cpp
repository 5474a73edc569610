// The sensing pipeline end to end: true shapes through the forward model and back.
#include "pbn/sensing/pipeline.hpp"

#include <cmath>

#include "alloc_counter.hpp"
#include "pbn/paper.hpp"
#include "pbn/sim/synthetic_insertion.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

SyntheticInsertionConfig noise_free() { return SyntheticInsertionConfig{}; }

TEST(SensingPipeline, NoiseFreeShapesAreReconstructedWithin50UmOver120Mm) {
  for (const TrueShape& shape : {constant_arc_shape(6.0, -3.0), table2_shape(), helix_shape(5.0, 10.0)}) {
    const SyntheticInsertionResult r = run_synthetic_insertion(shape, noise_free());
    EXPECT_LT(r.tip_error_m, 0.05e-3) << shape.name;
    EXPECT_EQ(r.counters.invalid_sets, 0) << shape.name;
    EXPECT_EQ(r.counters.rejected_samples, 0) << shape.name;
  }
}

TEST(SensingPipeline, ASetEnteringTheTissueBetweenTwoDepthsIsSeen) {
  SensorConfig cfg;  // the paper's: the tip set 12 mm behind each segment's tip
  SensingPipeline p;
  p.configure(cfg, ReferenceWavelengths::nominal(cfg), Eigen::Matrix4d::Identity());
  const double tip_set = cfg.set_distance_from_tip_m(0), next = cfg.set_distance_from_tip_m(1);
  EXPECT_TRUE(p.crosses_surface(Offsets::Constant(tip_set - 5e-6), Offsets::Constant(tip_set + 5e-6)));
  EXPECT_TRUE(p.crosses_surface(Offsets::Constant(next + 1e-6), Offsets::Constant(next - 1e-6))) << "either way";
  EXPECT_FALSE(p.crosses_surface(Offsets::Constant(tip_set + 1e-4), Offsets::Constant(tip_set + 2e-4)));
  Offsets a = Offsets::Constant(0.5 * (tip_set + next)), b = a;
  b(2) = tip_set - 1e-4;  // one segment's tip set only
  EXPECT_TRUE(p.crosses_surface(a, b));
}

TEST(SensingPipeline, DeeperThanTheSensorizedLengthWithoutExtrapolation) {
  // 120 mm > 103 mm: the first 17 mm are known only from the memory written by the tip set.
  SyntheticInsertionConfig cfg = noise_free();
  cfg.depth_m = 0.150;
  const SyntheticInsertionResult r = run_synthetic_insertion(constant_arc_shape(4.0, 4.0), cfg);
  EXPECT_LT(r.tip_error_m, 0.05e-3);
}

TEST(SensingPipeline, SegmentsAtDifferentDepthsAndRotatedFibersStillReconstruct) {
  SyntheticInsertionConfig cfg = noise_free();
  cfg.segment_offsets_m = Offsets(0.0, 0.012, 0.025, 0.004);
  cfg.sensor.fiber[1].mount_rad = 0.5;
  cfg.sensor.fiber[2].mount_rad = -2.0;
  cfg.sensor.fiber[3].mount_rad = 3.0;
  const SyntheticInsertionResult r = run_synthetic_insertion(table2_shape(), cfg);
  EXPECT_LT(r.tip_error_m, 0.05e-3);
}

TEST(SensingPipeline, ABondedOffAxisFiberOnlyShiftsTheBias) {
  SyntheticInsertionConfig cfg = noise_free();
  for (auto& f : cfg.sensor.fiber) f.radial_m = 0.1e-3, f.radial_angle_rad = 1.0;
  const SyntheticInsertionResult r = run_synthetic_insertion(table2_shape(), cfg);
  EXPECT_LT(r.tip_error_m, 0.05e-3);
}

TEST(SensingPipeline, AUniformTemperatureStepLeavesTheCurvatureAlone) {
  SyntheticInsertionConfig cold = noise_free(), warm = noise_free();
  warm.noise.temperature_offset_K = 10.0;  // after the tare: every grating +0.1 nm
  const TrueShape shape = constant_arc_shape(6.0, 2.0);
  const SyntheticInsertionResult a = run_synthetic_insertion(shape, cold), b = run_synthetic_insertion(shape, warm);
  EXPECT_LT((a.tip_curvature - b.tip_curvature).norm(), 0.01);
  EXPECT_LT(b.tip_error_m, 0.05e-3);
}

TEST(SensingPipeline, OneDeadCorePerFiberStillWorks) {
  SyntheticInsertionConfig cfg = noise_free();
  cfg.noise.dead_core = {0, 1, 2, 3};
  const SyntheticInsertionResult r = run_synthetic_insertion(table2_shape(), cfg);
  EXPECT_LT(r.tip_error_m, 0.05e-3);
  EXPECT_EQ(r.counters.invalid_sets, 0);  // three cores remain: every set still fits
}

TEST(SensingPipeline, TwoPicometreNoiseOver20Seeds) {
  // The README's statistics over 100 seeds come from `pbn-sensing-study`; this checks 20.
  double sum = 0.0, worst = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    SyntheticInsertionConfig cfg;
    cfg.noise.wavelength_noise_pm = 2.0;
    cfg.sensor.wavelength_noise_pm = 2.0;
    cfg.seed = seed;
    const SyntheticInsertionResult r = run_synthetic_insertion(table2_shape(), cfg);
    sum += r.tip_error_m;
    worst = std::max(worst, r.tip_error_m);
  }
  EXPECT_LT(sum / 20, 0.3e-3);
  EXPECT_LT(worst, 1.0e-3);
  RecordProperty("mean_tip_error_m", test::sci(sum / 20));
}

TEST(SensingPipeline, DroppedAndSpuriousPeaksAreCountedAndTheShapeSurvives) {
  SyntheticInsertionConfig cfg;
  cfg.noise.wavelength_noise_pm = 2.0;
  cfg.noise.drop_probability = 0.05;
  cfg.noise.spurious_per_channel = 1.0;
  const SyntheticInsertionResult r = run_synthetic_insertion(table2_shape(), cfg);
  EXPECT_GT(r.counters.peaks.missing, 0);
  EXPECT_GT(r.counters.peaks.unassigned, 0);
  EXPECT_LT(r.tip_error_m, 1.0e-3);
}

struct Bench {
  SensorConfig cfg;
  ReferenceWavelengths ref;
  FbgForwardModel fwd;
  SensingPipeline pipe;
  InterrogatorSample s;
  explicit Bench(const SensorConfig& c = {}) : cfg(c), ref(ReferenceWavelengths::nominal(c)) {
    fwd.configure(cfg, ref, {}, 1);
    pipe.configure(cfg, ref, paper::start_pose());
  }
};

TEST(SensingPipeline, BadSamplesAreRejectedOrRepairedNeverACrash) {
  Bench b;
  const auto shape = [](double) { return ptf::Curvature(3.0, 1.0); };
  b.fwd.sample(shape, Offsets::Constant(0.05), b.s);
  const ShapeEstimate good = b.pipe.update(b.s, Offsets::Constant(0.05), 0.0);
  ASSERT_TRUE(good.valid);
  InterrogatorSample bad = b.s;
  bad.channels = 5;
  const ShapeEstimate& e = b.pipe.update(bad, Offsets::Constant(0.05), 0.02);
  EXPECT_TRUE(e.quality.rejected);
  EXPECT_EQ(b.pipe.counters().rejected_samples, 1);
  EXPECT_LT(test::max_abs_diff(e.tip_pose, good.tip_pose), 1e-15);  // the last estimate stands
  // Every peak garbage: no set fits, the memory keeps what it had.
  bad = b.s;
  for (int c = 0; c < 4; ++c)
    for (int i = 0; i < bad.peak_count[static_cast<std::size_t>(c)]; ++i) bad.peaks_nm[c][i] = i % 2 ? std::nan("") : -1.0;
  const ShapeEstimate& g = b.pipe.update(bad, Offsets::Constant(0.05), 0.04);
  EXPECT_EQ(g.valid_sets, 0);
  EXPECT_GT(b.pipe.counters().peaks.non_finite, 0);
  EXPECT_LT(test::max_abs_diff(g.tip_pose, good.tip_pose), 1e-12);
  // Non-finite depths: rejected.
  b.pipe.update(b.s, Offsets::Constant(std::nan("")), 0.06);
  EXPECT_EQ(b.pipe.counters().rejected_samples, 2);
}

// The needle was steered with a step at 5.000 mm (where the controller believed the tip), but
// the true step lies 50 um deeper (a bench's depth before the gain is known). Integrated over
// the memory, the heading across the step must match the true one.
double heading_error_across_a_misplaced_step(double tolerance_m) {
  SensorConfig cfg;
  cfg.lead_out_from_steering = true;
  cfg.assignment_step_tolerance_m = tolerance_m;
  Bench b(cfg);
  FbgForwardModel& fwd = b.fwd;
  SensingPipeline& pipe = b.pipe;
  const ptf::Curvature before(-40.0, 5.0), after(12.0, -3.0);
  const auto truth = [&](double s) { return s < 5.05e-3 ? before : after; };
  pipe.note_advance(0.0, 5e-3, before);
  pipe.note_advance(5e-3, 40e-3, after);
  InterrogatorSample sample;
  for (double d = 0.0; d <= 40e-3; d += 20e-6) {  // 1 mm/s at 50 Hz
    fwd.sample(truth, Offsets::Constant(d), sample);
    (void)pipe.update(sample, Offsets::Constant(d), d);
  }
  Eigen::Vector2d error = Eigen::Vector2d::Zero();
  for (double s = 4.0e-3; s < 6.0e-3; s += 1e-6) error += (pipe.memory().at(s) - truth(s)) * 1e-6;
  return error.norm();
}

TEST(SensingPipeline, AStepMadeWhereTheTipWasNotBelievedToBeIsStillIntegratedRight) {
  const double strict = heading_error_across_a_misplaced_step(0.0);
  const double tolerant = heading_error_across_a_misplaced_step(0.1e-3);
  EXPECT_GT(strict, 1.5e-3) << "the readings of the step's true side are refused: 50 um x 53 1/m";
  EXPECT_LT(tolerant, 0.5e-3);
}

TEST(SensingPipeline, ASetParkedThroughAPauseCountsOnceWhenTheSpacingSaysSo) {
  // The tip set sweeps 0.5 mm of arc at 6 1/m, then stays parked for 200 samples where the
  // tissue reads 9 1/m (a pause on the far side of a step). Every sample counts by default and
  // the parked position takes over its cell; with memory_update_spacing the pause counts once.
  for (const double spacing : {0.0, 5e-6}) {
    SensorConfig cfg;
    cfg.memory_update_spacing_m = spacing;
    cfg.memory_first_pass = false;  // the default first-pass rule would hide the pause as well
    Bench b(cfg);
    FbgForwardModel& fwd = b.fwd;
    SensingPipeline& pipe = b.pipe;
    const double d0 = cfg.set_distance_from_tip_m(0) + 1.0e-3;  // the tip set 1 mm into the tissue
    InterrogatorSample sample;
    double t = 0.0;
    for (double d = d0; d < d0 + 0.25e-3 - 1e-9; d += 20e-6, t += 0.02) {  // one cell, [1.00, 1.25) mm
      fwd.sample([](double) { return ptf::Curvature(6.0, 0.0); }, Offsets::Constant(d), sample);
      (void)pipe.update(sample, Offsets::Constant(d), t);
    }
    const double parked = d0 + 0.125e-3;
    for (int k = 0; k < 200; ++k, t += 0.02) {
      fwd.sample([](double) { return ptf::Curvature(9.0, 0.0); }, Offsets::Constant(parked), sample);
      (void)pipe.update(sample, Offsets::Constant(parked), t);
    }
    const double cell = pipe.memory().at(1.1e-3).x();
    if (spacing == 0.0) {
      EXPECT_GT(cell, 8.5) << "200 samples of one position outweigh the sweep's 13";
    } else {
      EXPECT_LT(cell, 6.5) << "the pause counted once";
    }
  }
}

TEST(SensingPipeline, ASetSweepingBackAndForthOverReadGroundCountsOnlyItsFirstPassWhenAskedTo) {
  // The tip set passes once through a cell at 6 1/m, then (tip programming) sweeps back and forth
  // over it ten times while it reads 9 1/m (the other side of a step it was believed past). By
  // default the sweeps outweigh the pass; with memory_first_pass the set adds nothing where it
  // has already been, and a new arc beyond still updates.
  for (const bool first_pass : {false, true}) {
    SensorConfig cfg;
    cfg.memory_first_pass = first_pass;
    Bench b(cfg);
    const double d0 = cfg.set_distance_from_tip_m(0) + 1.0e-3;  // the tip set 1 mm into the tissue
    InterrogatorSample sample;
    double t = 0.0;
    auto read = [&](double d, double kappa) {
      b.fwd.sample([kappa](double) { return ptf::Curvature(kappa, 0.0); }, Offsets::Constant(d), sample);
      (void)b.pipe.update(sample, Offsets::Constant(d), t);
      t += 0.02;
    };
    for (double d = d0; d < d0 + 0.25e-3 - 1e-9; d += 20e-6) read(d, 6.0);  // one cell, [1.00, 1.25) mm
    for (int sweep = 0; sweep < 10; ++sweep)
      for (int k = 0; k < 12; ++k) read(d0 + 20e-6 * (sweep % 2 == 0 ? 11 - k : k), 9.0);
    const double cell = b.pipe.memory().at(1.1e-3).x();
    if (first_pass) {
      EXPECT_NEAR(cell, 6.0, 0.3) << "the sweeps over read ground added nothing";
    } else {
      EXPECT_GT(cell, 8.0) << "120 sweeping samples outweigh the pass's 13";
    }
    for (double d = d0 + 0.25e-3; d < d0 + 0.5e-3 - 1e-9; d += 20e-6) read(d, 9.0);  // new ground: the next cell
    EXPECT_NEAR(b.pipe.memory().at(1.35e-3).x(), 9.0, 0.3);
  }
}

TEST(SensingPipeline, AnUpdateAllocatesNothing) {
  SensorConfig tolerant;  // and with the opt-in step tolerance and memory spacing
  tolerant.assignment_step_tolerance_m = 0.1e-3;
  tolerant.memory_update_spacing_m = 5e-6;
  SensorConfig first_pass = tolerant;
  first_pass.memory_first_pass = true;
  for (const SensorConfig& cfg : {SensorConfig{}, tolerant, first_pass}) {
    Bench b(cfg);
    const auto shape = [](double s) { return ptf::Curvature(5.0, s * 10.0); };
    std::vector<InterrogatorSample> samples(50);
    for (std::size_t k = 0; k < samples.size(); ++k) b.fwd.sample(shape, Offsets::Constant(0.02 + 1e-3 * k), samples[k]);
    test::AllocationScope scope;
    for (std::size_t k = 0; k < samples.size(); ++k) b.pipe.update(samples[k], Offsets::Constant(0.02 + 1e-3 * k), 0.02 * k);
    EXPECT_EQ(scope.count(), 0u);
  }
}

}  // namespace
}  // namespace pbn
