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
  ReferenceWavelengths ref = ReferenceWavelengths::nominal(cfg);
  FbgForwardModel fwd;
  SensingPipeline pipe;
  InterrogatorSample s;
  Bench() {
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

TEST(SensingPipeline, AnUpdateAllocatesNothing) {
  Bench b;
  const auto shape = [](double s) { return ptf::Curvature(5.0, s * 10.0); };
  std::vector<InterrogatorSample> samples(50);
  for (std::size_t k = 0; k < samples.size(); ++k) b.fwd.sample(shape, Offsets::Constant(0.02 + 1e-3 * k), samples[k]);
  test::AllocationScope scope;
  for (std::size_t k = 0; k < samples.size(); ++k) b.pipe.update(samples[k], Offsets::Constant(0.02 + 1e-3 * k), 0.02 * k);
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace pbn
