// The low-level feedback a bench can compute: eq. (3) with b0 plus a residual the tip set
// reveals later, one object for the simulator, the bench and the replay.
#include "pbn/sensing/curvature_feedback.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "pbn/paper.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

TEST(PotentialCurvatureEstimator, LearnsABiasWhereTheTipSetLaterReadsTheArcEachAdvanceMade) {
  PbnModel model;
  model.configure(paper::table4_ladrc().needle);
  PotentialCurvatureEstimator est;
  est.configure(model, 0.5);
  Offsets o = Offsets::Zero();
  o(0) = 1e-3;
  const ptf::Curvature c_model = model.curvature(o), bias(0.7, -0.4);
  EXPECT_EQ(est.estimate(o), c_model) << "nothing learned yet: the model alone";
  est.measure(0.015, c_model + bias);
  EXPECT_EQ(est.updates(), 0) << "the tip set reads tissue no recorded advance made";
  est.note_advance(0.010, 0.020, c_model);
  for (int k = 0; k < 30; ++k) est.measure(0.015, c_model + bias);
  EXPECT_EQ(est.updates(), 30);
  EXPECT_LT(test::max_abs_diff(est.residual(), bias), 1e-6);
  EXPECT_LT(test::max_abs_diff(est.estimate(Offsets::Zero()), bias), 1e-6) << "model (0 for no offsets) + residual";
  est.reset();
  EXPECT_EQ(est.residual(), ptf::Curvature::Zero());
  EXPECT_THROW_MSG(est.configure(model, 0.0), "sensor.residual_alpha");
}

// The model of Table IV and a pipeline of the default sensor, which every feedback reads.
struct Parts {
  PbnModel model;
  SensingPipeline pipe;
  Parts() {
    model.configure(paper::table4_ladrc().needle);
    const SensorConfig sensor;
    pipe.configure(sensor, ReferenceWavelengths::nominal(sensor), Eigen::Matrix4d::Identity());
  }
};

TEST(SensedCurvatureFeedback, ReadsTheModeItIsGivenAndTellsThePipelineAndTheEstimatorOfEachAdvance) {
  Parts parts;
  const PbnModel& model = parts.model;
  SensingPipeline& pipe = parts.pipe;
  SensedCurvatureFeedback fb;
  fb.configure(CurvatureFeedback::kModelCorrected, model, 0.05, GainBiasEstimatorConfig{}, pipe);
  Offsets o = Offsets::Zero();
  o(1) = 2e-3;
  test::AllocationScope scope;
  EXPECT_EQ(fb.read(o), model.curvature(o));
  fb.note_advance(0.0, 0.005, ptf::Curvature(1.0, 2.0), o);
  EXPECT_EQ(scope.count(), 0u);
  SensedCurvatureFeedback rec;
  rec.configure(CurvatureFeedback::kReconstructed, model, 0.05, GainBiasEstimatorConfig{}, pipe, ReconstructedPrediction::kNone);
  EXPECT_EQ(rec.read(o), pipe.estimate().tip_curvature);
  // The pipeline draws an advance no set has read with what it was steered with. The reading as
  // is is of the arc 12 mm back, so that mode tells it eq. (3) instead.
  ptf::Curvature steered;
  ASSERT_TRUE(pipe.steering().at(0.0025, steered));
  EXPECT_EQ(steered, ptf::Curvature(1.0, 2.0));
  rec.note_advance(0.005, 0.010, ptf::Curvature(1.0, 2.0), o);
  ASSERT_TRUE(pipe.steering().at(0.0075, steered));
  EXPECT_EQ(steered, model.curvature(o));
  EXPECT_STREQ(to_string(ReconstructedPrediction::kNone), "none");
  EXPECT_STREQ(to_string(CurvatureFeedback::kModelCorrected), "model_corrected");
  EXPECT_FALSE(bench_realizable(CurvatureFeedback::kPotential));
}

// The tip set reads, 12 mm behind the tip, the arc an earlier command made; no command of the
// current pause can change that reading. The Smith predictor adds to it what eq. (3) says the
// command changed since that arc, so that the loop sees its own command at once.
TEST(SensedCurvatureFeedback, TheSmithPredictorCarriesTheDelayedReadingToTheCurrentCommand) {
  Parts parts;
  const PbnModel& model = parts.model;
  SensingPipeline& pipe = parts.pipe;
  SensedCurvatureFeedback fb;
  fb.configure(CurvatureFeedback::kReconstructed, model, 0.05, GainBiasEstimatorConfig{}, pipe, ReconstructedPrediction::kSmith);
  Offsets o_then = Offsets::Zero(), o_now = Offsets::Zero();
  o_then(0) = 4e-3;
  o_now(1) = 6e-3;
  EXPECT_EQ(fb.read(o_now), model.curvature(o_now)) << "nothing read yet: eq. (3) alone";
  fb.note_advance(0.010, 0.015, model.curvature(o_then), o_then);
  // The tip set reads that arc with a gain of 1.2 and a bias; the newest reading counts whole.
  ShapeEstimate e;
  for (const double gain : {1.5, 1.2}) {
    e.deepest_measured_m = 0.012;
    e.tip_curvature = gain * model.curvature(o_then) + ptf::Curvature(0.3, -0.2);
    test::AllocationScope scope;
    fb.on_estimate(e);
    const ptf::Curvature c = fb.read(o_now);
    EXPECT_EQ(scope.count(), 0u);
    EXPECT_LT(test::max_abs_diff(c, e.tip_curvature + model.curvature(o_now) - model.curvature(o_then)), 1e-9) << gain;
  }
  EXPECT_STREQ(to_string(ReconstructedPrediction::kSmith), "smith");
}

// The default predictor learns the needle's gain from the same delayed readings and predicts the
// command's change with it: a needle 30 % stiffer than the model is predicted right.
TEST(SensedCurvatureFeedback, TheFittedSmithPredictorUsesTheGainTheTipSetRevealed) {
  Parts parts;
  const PbnModel& model = parts.model;
  SensingPipeline& pipe = parts.pipe;
  SensedCurvatureFeedback fb;
  fb.configure(CurvatureFeedback::kReconstructed, model, 0.05, GainBiasEstimatorConfig{}, pipe);
  EXPECT_EQ(fb.prediction(), ReconstructedPrediction::kSmithFitted) << "the default";
  const double b = 1.3;
  const ptf::Curvature d(0.4, -0.3);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 10e-3);
  std::vector<Offsets> o;
  for (int k = 0; k < 12; ++k) {
    o.push_back(Offsets::Zero());
    o.back()(k % 2) = u(rng);      // one segment of each diagonal pair
    o.back()(2 + k % 2) = u(rng);  // and the other
    fb.note_advance(0.005 * k, 0.005 * (k + 1), model.curvature(o.back()), o.back());
  }
  Offsets o_now = Offsets::Zero();
  o_now(1) = 6e-3;
  ShapeEstimate e;
  test::AllocationScope scope;
  for (double s = 0.0; s < 0.06; s += 0.25e-3) {
    e.deepest_measured_m = s;
    e.tip_curvature = b * model.curvature(o[static_cast<std::size_t>(s / 0.005)]) + d;
    fb.on_estimate(e);
  }
  const ptf::Curvature c = fb.read(o_now);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_NEAR(fb.gain(), b, 2e-3);
  const ptf::Curvature m_last = model.curvature(o[static_cast<std::size_t>(e.deepest_measured_m / 0.005)]);
  EXPECT_LT(test::max_abs_diff(c, e.tip_curvature + fb.gain() * (model.curvature(o_now) - m_last)), 1e-9);
  EXPECT_LT(test::max_abs_diff(c, b * model.curvature(o_now) + d), 0.05) << "what the needle does with o_now";
  EXPECT_STREQ(to_string(ReconstructedPrediction::kSmithFitted), "smith_fitted");
}

}  // namespace
}  // namespace pbn

namespace pbn {
namespace {

struct Fit {
  PbnModel model;
  GainBiasEstimator est;
  explicit Fit(const GainBiasEstimatorConfig& c = {}) {
    model.configure(paper::table4_ladrc().needle);
    est.configure(model, c);
  }
};

TEST(GainBiasEstimator, FitsAnUnknownGainAndBiasFromTheDelayedReadingsOfTheTipSet) {
  Fit f;
  const double b = 1.3;
  const ptf::Curvature d(0.4, -0.3);
  // Advances of 5 mm with changing configurations; the set reads each arc later.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-40.0, 40.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<ptf::Curvature> m;
  for (int k = 0; k < 12; ++k) {
    m.emplace_back(u(rng), u(rng));
    f.est.note_advance(0.005 * k, 0.005 * (k + 1), m.back());
  }
  test::AllocationScope scope;
  for (double s = 0.0; s < 0.06; s += 0.25e-3) {
    const ptf::Curvature z = b * m[static_cast<std::size_t>(s / 0.005)] + d + ptf::Curvature(noise(rng), noise(rng));
    (void)f.est.measure(s, z);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_NEAR(f.est.gain(), b, 2e-3);
  EXPECT_LT(test::max_abs_diff(f.est.bias(), d), 0.05);
  EXPECT_EQ(f.est.updates(), 120) << "one sample per 0.5 mm of new arc, not per reading";
  Offsets o = Offsets::Zero();
  o(0) = 2e-3;
  EXPECT_LT(test::max_abs_diff(f.est.estimate(o), b * f.model.curvature(o) + d), 0.06);
}

TEST(GainBiasEstimator, AStraightRunTeachesTheBiasOnlyAndTheGainStaysWithinItsBounds) {
  GainBiasEstimatorConfig c;
  c.b_max = 2.0;
  Fit f(c);
  f.est.note_advance(0.0, 0.05, ptf::Curvature(0.1, 0.0));  // |m| below the excitation threshold
  for (double s = 0.0; s < 0.05; s += 0.5e-3) (void)f.est.measure(s, ptf::Curvature(0.9, 0.2));
  EXPECT_DOUBLE_EQ(f.est.gain(), 1.0) << "no information on the gain: it keeps its prior";
  EXPECT_EQ(f.est.gain_updates(), 0);
  EXPECT_NEAR(f.est.bias().x(), 0.8, 0.02);
  // A gross outlier cannot take the gain beyond its bound.
  f.est.note_advance(0.05, 0.06, ptf::Curvature(10.0, 0.0));
  for (double s = 0.05; s < 0.06; s += 0.5e-3) (void)f.est.measure(s, ptf::Curvature(500.0, 0.0));
  EXPECT_LE(f.est.gain(), 2.0);
  f.est.reset();
  EXPECT_DOUBLE_EQ(f.est.gain(), 1.0);
  EXPECT_EQ(f.est.updates(), 0);
}

TEST(GainBiasEstimator, TheBendOfEveryAdvanceIsRevaluedWithTheFitAndAnInterruptedOneCountsWhatItMade) {
  Fit f;
  const ptf::Curvature m1(-40.0, -38.0), m2(15.0, 12.0), m3(30.0, 5.0);
  f.est.note_advance(0.000, 0.005, m1);
  f.est.note_advance(0.005, 0.010, m2);
  EXPECT_LT(test::max_abs_diff(f.est.bend_integral(0.0075), m1 * 0.005 + m2 * 0.0025), 1e-12) << "half of the advance under way";
  // The second advance stopped at 8 mm (a hold); the next one starts there.
  f.est.note_advance(0.008, 0.013, m3);
  const Eigen::Vector2d as_steered = m1 * 0.005 + m2 * 0.003 + m3 * 0.005;
  EXPECT_LT(test::max_abs_diff(f.est.bend_integral(std::numeric_limits<double>::infinity()), as_steered), 1e-12);
  // The tip set reads the arcs with a gain of 1.3 and a bias: every arc is revalued, the first
  // ones included (they were steered before the fit knew).
  const ptf::Curvature d(0.5, -0.2);
  for (double s = 0.0; s < 0.013; s += 0.25e-3) {
    const ptf::Curvature& m = s < 0.005 ? m1 : s < 0.008 ? m2 : m3;
    (void)f.est.measure(s, 1.3 * m + d);
  }
  ASSERT_NEAR(f.est.gain(), 1.3, 1e-3);
  EXPECT_LT(test::max_abs_diff(f.est.bend_integral(1.0), 1.3 * as_steered + d * 0.013), 2e-4);
  f.est.reset();
  EXPECT_LT(f.est.bend_integral(1.0).norm(), 1e-15);
}

TEST(SensedCurvatureFeedback, TheDiscrepancyTakesTheRevaluedBendOnlyWhenAskedTo) {
  PbnModel model;
  model.configure(paper::table4_ladrc().needle);
  SensorConfig sc;
  SensingPipeline pipe;
  pipe.configure(sc, ReferenceWavelengths::nominal(sc), Eigen::Matrix4d::Identity());
  for (const bool revalue : {false, true}) {
    GainBiasEstimatorConfig c;
    c.revalue_bend = revalue;
    SensedCurvatureFeedback fb;
    fb.configure(CurvatureFeedback::kAdaptive, model, 0.05, c, pipe);
    Offsets o = Offsets::Zero();
    o(0) = 3e-3;
    fb.note_advance(0.0, 0.005, ptf::Curvature::Zero(), o);
    const Eigen::Vector2d accumulated(0.7, -0.1);
    const Eigen::Vector2d expect = revalue ? Eigen::Vector2d(model.curvature(o) * 0.005) : accumulated;
    EXPECT_LT(test::max_abs_diff(fb.bend_integral(1.0, accumulated), expect), 1e-12) << "revalue_bend = " << revalue;
  }
}

TEST(GainBiasEstimator, AMemoryCellAcrossACurvatureStepIsNotReadAsEitherSide) {
  // The bench's gain-low run (b = 0.8) that faulted at 17.2 mm: the tip set reads the memory's
  // fused cell at its deepest point, and the cell [5.00, 5.25) mm holds readings from both sides
  // of the step the needle truly made at 5.05 mm (the advance began there; the controller
  // believed 5.00). One such mixed reading, taken as the new side's, sent the fit to its bound.
  const double b = 0.8, true_step_m = 5.05e-3;
  const ptf::Curvature m1(-51.3, -49.6), m2(15.5, 13.0);
  auto fit_after_the_step = [&](double cell_m) {
    GainBiasEstimatorConfig c;
    c.step_margin_m = 0.1e-3;  // the sensing's assignment_step_tolerance_mm
    c.cell_m = cell_m;
    Fit f(c);
    f.est.note_advance(0.0, 5e-3, m1);
    f.est.note_advance(5e-3, 10e-3, m2);
    ShapeMemory memory;
    memory.configure(0.25e-3, 0.05, 0.0);
    double worst = 0.0;               // the gain's largest error from the step on
    for (int k = 0; k <= 400; ++k) {  // a reading every 0.02 mm up to 8 mm (50 Hz at 1 mm/s)
      const double s = 0.02e-3 * k;
      memory.update(s, b * (s < true_step_m ? m1 : m2), 1e-4, 0.02 * k);
      if (f.est.measure(s, memory.tip_curvature()) && s >= 5e-3) worst = std::max(worst, std::abs(f.est.gain() - b));
    }
    return worst;
  };
  ASSERT_GT(fit_after_the_step(0.0), 0.3) << "the scenario must take a mixed cell when the cell is ignored";
  EXPECT_LT(fit_after_the_step(0.25e-3), 2e-3);
}

TEST(GainBiasEstimator, SettingsOutOfRangeAreRefusedNamingTheKey) {
  PbnModel model;
  model.configure(paper::table4_ladrc().needle);
  GainBiasEstimator est;
  GainBiasEstimatorConfig c;
  c.memory_m = 0.1e-3;
  EXPECT_THROW_MSG(est.configure(model, c), "sensor.adaptive_memory_mm");
  c = {};
  c.b_min = 1.2;
  EXPECT_THROW_MSG(est.configure(model, c), "sensor.adaptive_gain_min");
  c = {};
  c.cell_m = -0.25e-3;
  EXPECT_THROW_MSG(est.configure(model, c), "sensor.memory_cell_mm = -0.250000 is out of range: allowed [0, 10]");
}

}  // namespace
}  // namespace pbn
