// The closed-loop simulator: the paper's scenarios, target hitting, determinism, outputs.
#include "pbn/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "pbn/sim/needle_plant.hpp"
#include "pbn/sim/robustness.hpp"
#include "pbn/sim/study.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

const std::string kDir = std::string(PBN_SOURCE_DIR) + "/scenarios/";
Scenario load_scenario_text_roundtrip(const Scenario& s) { return parse_scenario(to_toml(s), "roundtrip.toml"); }

TEST(Simulator, PaperLadrcSettlesAndTracksWithinTableIII) {
  const SimResult r = simulate(load_scenario(kDir + "paper-ladrc.toml"), false);
  const SimMetrics& m = r.metrics;
  EXPECT_TRUE(m.physics_ok()) << (r.violations.empty() ? "" : r.violations.front());
  EXPECT_LT(m.mean_m, 0.17e-3);
  EXPECT_LT(m.std_m, 0.11e-3);
  EXPECT_LT(m.max_m, 0.55e-3);
  EXPECT_LT(m.target_m, 0.16e-3);
  EXPECT_GT(m.settle_depth_m, 0.0);
  EXPECT_LT(m.settle_depth_m, 0.05);
  EXPECT_EQ(m.sensing.rejected_samples, 0);
  EXPECT_NEAR(m.depth_m, 0.12, 1e-9);  // run.insertion_mm = 120
}

TEST(NeedlePlant, TheHistoryTheGratingsReadIsTheCurvatureTheTipHadEvenWhenItsDepthStopsAHairShortOfAStep) {
  // 150 steps of 0.1 mm end at 14.999999999999996 mm, not 15: a hair short of the curvature
  // step. The bin below the step must keep the curvature the tip had there (a set paused on it
  // reads it hundreds of times), and the history integrated again must give the true tip.
  PbnModel model;
  model.configure(PbnConfig{});
  NeedlePlant plant;
  Rng rng(1);
  plant.configure(PlantConfig{}, model, Eigen::Matrix4d::Identity(), 0.05, rng);
  const ptf::Curvature before(46.0, 42.0), after(20.0, 17.0);
  for (int i = 0; i < 150; ++i) plant.advance(before, 1e-4);
  ASSERT_LT(plant.depth_m(), 0.015);
  for (int i = 0; i < 100; ++i) plant.advance(after, 1e-4);
  EXPECT_EQ(plant.curvature_at(0.01498), before);
  EXPECT_EQ(plant.curvature_at(0.01502), after);
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  for (double a = 0.0; a < plant.depth_m() - 1e-12; a += 1e-5)
    X = ptf::advance(X, plant.curvature_at(a + 0.5e-5), std::min(1e-5, plant.depth_m() - a));
  EXPECT_LT((X.topRightCorner<3, 1>() - plant.tip().p).norm(), 1e-6);  // 1 um over 25 mm
}

TEST(Simulator, PaperNadrcTracks) {
  const SimResult r = simulate(load_scenario(kDir + "paper-nadrc.toml"), false);
  EXPECT_TRUE(r.metrics.physics_ok());
  EXPECT_LT(r.metrics.mean_m, 0.26e-3);
  EXPECT_LT(r.metrics.target_m, 0.32e-3);
}

TEST(Simulator, AMovingTargetIsHitAtItsPredictedInterceptWithinATenthOfAMillimetre) {
  const Scenario sc = load_scenario(kDir + "target-hitting.toml");
  ASSERT_EQ(sc.target.prediction, TargetPrediction::kIntercept);
  const SimResult r = simulate(sc, true);
  EXPECT_TRUE(r.metrics.physics_ok());
  EXPECT_TRUE(r.metrics.stopped_by_rule);  // the target reached the tip's normal plane
  EXPECT_LT(r.metrics.true_target_m, 0.1e-3);
  // Aimed one cycle ahead, the needle trails the target through the approach and misses it by
  // what the target moves in the last cycles.
  Scenario one_cycle = sc;
  one_cycle.target.prediction = TargetPrediction::kOneCycle;
  EXPECT_GT(simulate(one_cycle, false).metrics.true_target_m, 0.3e-3);
  // The target moved by a fifth of the tip's z advance, in the x-y plane.
  const Eigen::Vector3d moved = r.trajectory.back().target_m - sc.target.start_m;
  EXPECT_NEAR(moved.z(), 0.0, 1e-12);
  EXPECT_NEAR(moved.norm(), 0.2 * r.trajectory.back().tip_m.z(), 2e-3);
}

TEST(Simulator, TheRealisticNeedleSettlesByFiftyMillimetresWithTheCrossTrackLaw) {
  // realistic-needle.toml states only its needle (about 10 1/m of authority). The guidance law
  // derived from that authority is the cross-track law, and it settles; the paper's twist law
  // does not converge on this needle.
  const Scenario plain = load_scenario(kDir + "realistic-needle.toml");
  ASSERT_EQ(plain.controller.guidance.law, GuidanceLaw::kAuto);
  const SimMetrics derived = simulate(plain, false).metrics;
  EXPECT_EQ(derived.guidance_law, GuidanceLaw::kCrossTrack);
  EXPECT_NEAR(derived.sphere_radius_m, kAutoLookAheadTurnFraction / (0.8 * 10.0), 0.5e-3);
  ASSERT_GT(derived.settle_depth_m, 0.0);
  EXPECT_LT(derived.settle_depth_m, 0.050);
  EXPECT_LT(derived.true_mean_m, 0.3e-3);
  Scenario twist = plain;
  twist.controller.guidance.law = GuidanceLaw::kTwist;
  const SimMetrics paper = simulate(twist, false).metrics;
  EXPECT_EQ(paper.guidance_law, GuidanceLaw::kTwist);
  EXPECT_GT(paper.true_mean_m, 1.0e-3);
  const SimMetrics tuned = simulate(load_scenario(kDir + "realistic-needle-tuned.toml"), false).metrics;
  EXPECT_TRUE(tuned.physics_ok());
  ASSERT_GT(tuned.settle_depth_m, 0.0);
  EXPECT_LT(tuned.settle_depth_m, 0.050);  // below 0.5 mm for good by 50 mm
  EXPECT_LT(tuned.true_mean_m, 0.3e-3);    // over 20-120 mm
  EXPECT_LT(tuned.true_target_m, 0.5e-3);
  EXPECT_LT(tuned.duration_s, 180.0);
  // The arc law of reference [29] with a 25 mm look-ahead tracks after settling but cuts the
  // corner after the 90 deg plane change.
  Scenario arc = load_scenario(kDir + "realistic-needle-tuned.toml");
  arc.controller.guidance.law = GuidanceLaw::kArc;
  arc.controller.guidance.sphere_radius_m = arc.controller.guidance.sphere_radius_max_m = 25e-3;
  const SimMetrics a = simulate(arc, false).metrics;
  EXPECT_LT(a.settled_mean_m, 0.3e-3);
  EXPECT_LT(a.true_target_m, 0.5e-3);
}

TEST(Simulator, TheSameSeedGivesTheSameRunAndAnotherSeedAnother) {
  Scenario sc = default_scenario();
  const SimMetrics a = simulate(sc, false).metrics, b = simulate(sc, false).metrics;
  EXPECT_EQ(a.mean_m, b.mean_m);
  EXPECT_EQ(a.duration_s, b.duration_s);
  sc.sim.seed = 2;
  EXPECT_NE(simulate(sc, false).metrics.mean_m, a.mean_m);
}

TEST(Simulator, AGainErrorATissueLayerAndABiasAreRejectedByTheObserver) {
  Scenario sc = default_scenario();
  sc.plant.b = 1.3;
  sc.plant.layer_depth_m = 0.05;
  sc.plant.layer_step_per_m = Eigen::Vector2d(3.0, -2.0);
  sc.plant.bias_per_m = 1.0;
  const SimResult r = simulate(sc, false);
  EXPECT_TRUE(r.metrics.physics_ok());
  EXPECT_LT(r.metrics.true_mean_m, 0.4e-3);
}

TEST(Simulator, ATemperatureDriftAfterTheTareLeavesTheTrackingAlone) {
  // 3 K per minute over the three-minute insertion: every grating moves by about 0.3 nm, common
  // to all cores of a set, which eq. (17) puts in eps0.
  Scenario sc = default_scenario();
  const SimMetrics still = simulate(sc, false).metrics;
  sc.sim.temperature_drift_K_per_min = 3.0;
  const SimMetrics warm = simulate(sc, false).metrics;
  EXPECT_TRUE(warm.physics_ok());
  EXPECT_LT(warm.true_mean_m, still.true_mean_m + 0.03e-3);
  EXPECT_EQ(warm.sensing.rejected_samples, 0);
}

TEST(Simulator, ACalibrationFileFromARunReplacesTheTare) {
  // The same seed's tare, saved and loaded, serves as well as taring (the noise draws differ:
  // no tare samples are taken). A calibration from another interrogator (another seed: true
  // references off by up to 0.2 nm, about 4.7 1/m of curvature per core at d = 37 um) is wrong
  // by millimetres: a reference file only serves the fibers it was tared on.
  Scenario sc = default_scenario();
  const SimResult tared = simulate(sc, false);
  const std::string file = ::testing::TempDir() + "/pbn_fbg_reference.csv";
  tared.fbg_reference.save(file, sc.sensor);
  Scenario with_file = sc;
  with_file.reference_file = file;
  const SimResult again = simulate(with_file, false);
  EXPECT_LT(again.metrics.true_mean_m, 0.17e-3);
  EXPECT_EQ(again.metrics.sensing.rejected_samples, 0);
  for (int f = 0; f < 4; ++f) EXPECT_NEAR(again.fbg_reference.nm[f][0][0], tared.fbg_reference.nm[f][0][0], 1e-9);
  with_file.sim.seed = 7;
  const SimResult stale = simulate(with_file, false);
  EXPECT_TRUE(stale.metrics.physics_ok());
  EXPECT_GT(stale.metrics.true_mean_m, 1e-3);
  // A bad file is refused at load, naming the key.
  std::ofstream(::testing::TempDir() + "/bad_ref.toml")
      << "[path]\nsections = [ { length_mm = 50.0 } ]\n[sensor]\nreference_file = \"nope.csv\"\n";
  try {
    load_scenario(::testing::TempDir() + "/bad_ref.toml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sensor.reference_file"), std::string::npos) << e.what();
  }
}

// The paper's experimental reading, the tip set's curvature 12 mm behind the tip: as is, the
// loop integrates on a reading no command of the pause can change and swings between the
// curvature bounds; through the Smith predictor it holds the path, with the model's gain only
// while the needle has it, with the fitted gain (the default) for a needle 30 % stiffer too.
TEST(Simulator, TheTipSetsReadingHoldsThePathThroughASmithPredictorAndLimitCyclesAsIs) {
  Scenario sc = default_scenario();
  sc.run.curvature_feedback = CurvatureFeedback::kReconstructed;
  sc.run.reconstructed_prediction = ReconstructedPrediction::kSmith;
  const SimResult smith = simulate(sc, false);
  sc.run.reconstructed_prediction = ReconstructedPrediction::kNone;
  const SimResult as_is = simulate(sc, false);
  EXPECT_TRUE(smith.metrics.physics_ok());
  EXPECT_LT(smith.metrics.true_mean_m, 0.2e-3);
  EXPECT_LT(smith.metrics.true_max_m, 0.5e-3);
  EXPECT_GT(smith.metrics.settle_depth_m, 0.0) << "it settles";
  EXPECT_GT(as_is.metrics.true_mean_m, 3e-3) << "as is: the limit cycle";
  EXPECT_GT(as_is.metrics.cycles, 10);
  sc.plant.b = 1.3;
  sc.run.reconstructed_prediction = ReconstructedPrediction::kSmith;
  const SimResult smith_b0 = simulate(sc, false);
  sc.run.reconstructed_prediction = ReconstructedPrediction::kSmithFitted;
  const SimResult fitted = simulate(sc, false);
  EXPECT_GT(smith_b0.metrics.true_mean_m, 2e-3) << "b0 for a needle of gain 1.3: the prediction is off";
  EXPECT_TRUE(fitted.metrics.physics_ok());
  EXPECT_LT(fitted.metrics.true_mean_m, 0.2e-3);
  EXPECT_LT(fitted.metrics.true_max_m, 0.8e-3);
  EXPECT_NE(
      metrics_json(smith.metrics, false).find("\"curvature_feedback\": \"reconstructed\",\n  \"reconstructed_prediction\": \"smith\""),
      std::string::npos)
      << metrics_json(smith.metrics, false);
}

// The feedback a bench can compute with the needle's gain 30 % above the model: the fitted gain
// keeps the loop on the path where eq. (3) with b0 plus a residual loses it (docs/bench.md).
TEST(Simulator, TheAdaptiveFeedbackFollowsTheTableIIPathWithAThirtyPercentGainError) {
  Scenario sc = default_scenario();
  sc.plant.b = 1.3;
  sc.run.curvature_feedback = CurvatureFeedback::kAdaptive;
  const SimResult a = simulate(sc, false);
  sc.run.curvature_feedback = CurvatureFeedback::kModelCorrected;
  const SimResult m = simulate(sc, false);
  EXPECT_TRUE(a.metrics.physics_ok());
  EXPECT_LT(a.metrics.true_mean_m, 0.5e-3) << "adaptive";
  EXPECT_LT(a.metrics.true_target_m, 0.5e-3);
  EXPECT_GT(a.metrics.settle_depth_m, 0.0) << "it settles";
  EXPECT_GT(m.metrics.true_mean_m, 2e-3) << "model_corrected (the previous bench feedback) does not hold the path";
  EXPECT_EQ(a.metrics.curvature_feedback, CurvatureFeedback::kAdaptive);
  EXPECT_NE(metrics_json(a.metrics, false).find("\"curvature_feedback\": \"adaptive\""), std::string::npos);
}

TEST(Simulator, AdaptiveFeedbackSettingsAreReadAndCheckedWithTheirKey) {
  const std::string base = "[path]\nsections = [ { length_mm = 50.0 } ]\n[sensor]\ncurvature_feedback = \"adaptive\"\n";
  const Scenario sc = parse_scenario(base + "adaptive_memory_mm = 40\nadaptive_gain_max = 2\n", "a.toml");
  EXPECT_EQ(sc.run.curvature_feedback, CurvatureFeedback::kAdaptive);
  EXPECT_DOUBLE_EQ(sc.run.adaptive.memory_m, 0.04);
  EXPECT_DOUBLE_EQ(sc.run.adaptive.b_max, 2.0);
  EXPECT_EQ(load_scenario_text_roundtrip(sc).run.adaptive.memory_m, 0.04);
  try {
    (void)parse_scenario(base + "adaptive_gain_min = 1.5\n", "a.toml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("a.toml:5:21: sensor.adaptive_gain_min = 1.5 is out of range: allowed (0, 1)"), std::string::npos)
        << e.what();
  }
  try {
    (void)parse_scenario(base + "adaptive_memory_mm = 2\nadaptive_spacing_mm = 3\n", "a.toml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sensor.adaptive_memory_mm"), std::string::npos) << e.what();
  }
}

TEST(Simulator, OutputsCarryTheDocumentedKeysAndColumns) {
  const SimResult r = simulate(default_scenario(), true);
  const std::string json = metrics_json(r.metrics, false);
  for (const char* k : {"mean_mm", "std_mm", "max_mm", "target_mm", "true_mean_mm", "true_max_mm", "true_target_mm", "duration_s", "cycles",
                        "depth_mm", "max_offset_mm", "permissibility_violations", "settle_depth_mm"})
    EXPECT_NE(json.find(std::string("\"") + k + "\""), std::string::npos) << k;
  for (const char* k : {"time_mean_mm", "time_max_mm", "true_time_mean_mm", "true_time_max_mm"})
    EXPECT_NE(json.find(std::string("\"") + k + "\""), std::string::npos) << k;
  const std::string csv = trajectory_csv(r.trajectory);
  const std::string header = csv.substr(0, csv.find('\n'));
  for (const char* c : {"t_s", "depth_mm", "tip_x_mm", "tip_y_mm", "tip_z_mm", "recon_x_mm", "recon_y_mm", "recon_z_mm", "e_pos_mm"})
    EXPECT_NE(header.find(c), std::string::npos) << c;
  // One row per interrogator sample at 50 Hz.
  EXPECT_NEAR(static_cast<double>(r.trajectory.size()), r.metrics.duration_s * 50.0, 3.0);

  // pbn-sim writes the same text through its 64 kB buffer (the 1.9 MB cross it some 30 times).
  const std::string file = ::testing::TempDir() + "pbn-outputs-trajectory.csv";
  write_trajectory_csv(file, r.trajectory);
  std::ifstream in(file, std::ios::binary);
  const std::string written((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_GT(csv.size(), 1'000'000u);
  EXPECT_TRUE(written == csv) << written.size() << " bytes written, " << csv.size() << " formatted";
  std::remove(file.c_str());
  try {
    write_trajectory_csv("/nonexistent-dir/trajectory.csv", r.trajectory);
    ADD_FAILURE() << "wrote into a directory that does not exist";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent-dir/trajectory.csv: cannot write");
  }
}

TEST(Simulator, TheTrajectoryCsvWritesEachNumberAsPrintfsSevenSignificantDigits) {
  // The CSV is formatted by append_general (issue 14); its text must be what "%.7g" (and "%.6g"
  // for the target) gives, for the awkward values too.
  const double values[] = {0.0, -0.0, 1.0 / 3.0, -2.5e-7, 123456789.0, 1e21, 0.1, -66.6, 5e-324, 178.40000000000001};
  for (double v : values) {
    SimSample s;
    s.t_s = v;
    s.cd = ptf::Curvature(v, -v);
    s.target_m = Eigen::Vector3d(v, 2.0 * v, std::numeric_limits<double>::quiet_NaN());
    const std::string csv = trajectory_csv({s});
    const std::string row = csv.substr(csv.find('\n') + 1);
    char t[40], c1[40], c2[40], x[40], y[40];
    std::snprintf(t, sizeof t, "%.7g", v);
    std::snprintf(c1, sizeof c1, "%.7g", v);
    std::snprintf(c2, sizeof c2, "%.7g", -v);
    std::snprintf(x, sizeof x, "%.6g", v * 1e3);
    std::snprintf(y, sizeof y, "%.6g", 2.0 * v * 1e3);
    EXPECT_EQ(row.substr(0, row.find(',')), t) << v;
    EXPECT_NE(row.find(std::string(",") + c1 + "," + c2 + ","), std::string::npos) << row;
    EXPECT_NE(row.find(std::string(",") + x + "," + y + ",,programming\n"), std::string::npos) << row;  // NaN: empty
  }
}

TEST(Simulator, MonteCarloOnTwoThreadsEqualsOneThread) {
  const Scenario sc = load_scenario(kDir + "target-hitting.toml");
  const MonteCarloResult a = run_montecarlo(sc, 4, 1, 1), b = run_montecarlo(sc, 4, 1, 2);
  ASSERT_EQ(a.metrics.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(a.metrics[i].target_m, b.metrics[i].target_m);
  EXPECT_EQ(a.physics_failures, 0);
  EXPECT_EQ(montecarlo_json(a, true), montecarlo_json(b, true));
  EXPECT_NE(montecarlo_json(a, true).find("\"target_mm\": {\n      \"mean\": "), std::string::npos) << montecarlo_json(a, true);
}

TEST(Simulator, TuningImprovesOrKeepsTheCostAndWritesALoadableScenario) {
  Scenario sc = load_scenario(kDir + "target-hitting.toml");
  sc.controller.adrc.kp = 1.0;  // a poorer start than Table IV
  const TuneResult t = tune(sc, 1, 6);
  EXPECT_LE(t.final_cost_mm, t.initial_cost_mm);
  EXPECT_NO_THROW(parse_scenario(to_toml(t.tuned), "tuned"));
  EXPECT_GE(t.tuned.controller.guidance.step_m, 5e-3);  // m >= 5 mm (Section V)
}

TEST(Simulator, TheTunerSearchesTheGuidanceLawsOverTheTrueGainsAndPenalisesSlowInsertions) {
  // The realistic needle (about 10 1/m of authority), a short insertion: the twist law cannot
  // hold Table II with it, so whatever the tuner keeps is not the twist law.
  Scenario sc = load_scenario(kDir + "realistic-needle.toml");
  sc.run.insertion_m = 0.06;
  TuneOptions opt;
  opt.gains = {0.8, 1.2};
  const double d = run_montecarlo(sc, 1, 1).metrics.front().duration_s;
  double expected = 0.0;  // against half the reference every run is slow: 10 mm per unit beyond 1.5
  for (const double g : opt.gains) {
    Scenario s = sc;
    s.plant.b = g;
    const double r = run_montecarlo(s, 1, 1).metrics.front().duration_s / d;
    ASSERT_LT(r, 1.5) << "at the reference itself no run is slow";
    expected += 10.0 * (2.0 * r - 1.5) / static_cast<double>(opt.gains.size());
  }
  const double fair = tuning_cost_mm(sc, 1, opt, d), slow = tuning_cost_mm(sc, 1, opt, d / 2.0);
  EXPECT_NEAR(slow - fair, expected, 1e-9);
  const TuneResult t = tune(sc, 1, 8, {}, opt);
  EXPECT_LE(t.final_cost_mm, t.initial_cost_mm);
  EXPECT_NE(t.tuned.controller.guidance.law, GuidanceLaw::kTwist);
  ASSERT_FALSE(t.parameters.empty());
  EXPECT_EQ(t.parameters.front().rfind("guidance_law = ", 0), 0u) << t.parameters.front();
  opt.gains.clear();
  EXPECT_THROW(tune(sc, 1, 2, {}, opt), std::invalid_argument);
}

TEST(Robustness, EveryFeedbackMeetsEveryPlantCaseAndTheOutputsNameThem) {
  // A short insertion (40 mm), one seed: 4 modes x 10 plant cases. The oracle is unaffected by
  // the gain; the bench's adaptive feedback and the tip set's reading through the fitted Smith
  // predictor stay on the path over the whole sweep, and model_corrected does not at b = 0.7 (the
  // reason adaptive is the default).
  Scenario sc = default_scenario();
  sc.run.insertion_m = 0.04;
  int calls = 0, last_total = 0;
  const std::vector<RobustnessRow> rows = run_robustness(sc, 1, [&](int, int total) { ++calls, last_total = total; });
  ASSERT_EQ(rows.size(), 40u);
  EXPECT_EQ(calls, 40);
  EXPECT_EQ(last_total, 40);
  auto row = [&](CurvatureFeedback m, const std::string& c) {
    for (const RobustnessRow& r : rows)
      if (r.mode == m && r.plant_case.name == c) return r;
    ADD_FAILURE() << c;
    return RobustnessRow{};
  };
  for (const char* c : {"b = 0.7", "b = 1.0", "b = 1.3"}) {
    EXPECT_LT(row(CurvatureFeedback::kAdaptive, c).true_mean_mm, 0.5) << c;
    EXPECT_EQ(row(CurvatureFeedback::kAdaptive, c).physics_failures, 0) << c;
    EXPECT_LT(row(CurvatureFeedback::kReconstructed, c).true_mean_mm, 0.5) << c;
  }
  EXPECT_GT(row(CurvatureFeedback::kModelCorrected, "b = 0.7").true_mean_mm,
            2.0 * row(CurvatureFeedback::kAdaptive, "b = 0.7").true_mean_mm);
  const std::string json = robustness_json(rows, "s.toml"), table = robustness_table(rows), svg = robustness_svg(rows);
  EXPECT_NE(json.find("\"curvature_feedback\": \"adaptive\""), std::string::npos);
  EXPECT_NE(json.find("\"case\": \"tendon 0.5 (1/m)/mm\""), std::string::npos);
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 12);  // header, rule, 10 cases
  std::size_t lines = 0;
  for (std::size_t p = svg.find("<polyline"); p != std::string::npos; p = svg.find("<polyline", p + 1)) ++lines;
  EXPECT_EQ(lines, 8u);  // two panels, a line per mode
}

}  // namespace
}  // namespace pbn
