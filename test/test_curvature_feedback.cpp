// The low-level feedback a bench can compute: eq. (3) with b0 plus a residual the tip set
// reveals later, one object for the simulator, the bench and the replay.
#include "pbn/sensing/curvature_feedback.hpp"

#include <gtest/gtest.h>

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

TEST(SensedCurvatureFeedback, ReadsTheModeItIsGivenAndTellsThePipelineAndTheEstimatorOfEachAdvance) {
  PbnModel model;
  model.configure(paper::table4_ladrc().needle);
  const SensorConfig sensor;
  SensingPipeline pipe;
  pipe.configure(sensor, ReferenceWavelengths::nominal(sensor), Eigen::Matrix4d::Identity());
  SensedCurvatureFeedback fb;
  fb.configure(CurvatureFeedback::kModelCorrected, model, 0.05, pipe);
  Offsets o = Offsets::Zero();
  o(1) = 2e-3;
  test::AllocationScope scope;
  EXPECT_EQ(fb.read(o), model.curvature(o));
  fb.note_advance(0.0, 0.005, ptf::Curvature(1.0, 2.0), o);
  EXPECT_EQ(scope.count(), 0u);
  SensedCurvatureFeedback rec;
  rec.configure(CurvatureFeedback::kReconstructed, model, 0.05, pipe);
  EXPECT_EQ(rec.read(o), pipe.estimate().tip_curvature);
  EXPECT_STREQ(to_string(CurvatureFeedback::kModelCorrected), "model_corrected");
  EXPECT_FALSE(bench_realizable(CurvatureFeedback::kPotential));
}

}  // namespace
}  // namespace pbn
