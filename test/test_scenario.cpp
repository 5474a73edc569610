// Scenario files: strict TOML loading, errors that name file, line, key and range.
#include "pbn/config/scenario.hpp"

#include <fstream>

#include "pbn/config/toml_reader.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

const std::string kDir = std::string(PBN_SOURCE_DIR) + "/scenarios/";

std::string error_of(const std::string& text) {
  try {
    parse_scenario(text, "s.toml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

const char* const kMinimal = R"([path]
sections = [ { length_mm = 50.0, curvature_per_m = 5.0, plane_deg = 10.0 } ]
)";

TEST(Scenario, TheFourReferenceScenariosLoad) {
  for (const char* f : {"paper-ladrc.toml", "paper-nadrc.toml", "realistic-needle.toml", "target-hitting.toml"})
    EXPECT_NO_THROW(load_scenario(kDir + f)) << f;
}

TEST(Scenario, PaperLadrcIsTheBuiltInSectionVSetUp) {
  const Scenario a = load_scenario(kDir + "paper-ladrc.toml"), b = default_scenario();
  ASSERT_EQ(a.sections.size(), b.sections.size());
  for (std::size_t i = 0; i < a.sections.size(); ++i) {
    EXPECT_DOUBLE_EQ(a.sections[i].length_m, b.sections[i].length_m);
    EXPECT_DOUBLE_EQ(a.sections[i].curvature_per_m, b.sections[i].curvature_per_m);
    EXPECT_NEAR(a.sections[i].plane_rad, b.sections[i].plane_rad, 1e-15);
  }
  EXPECT_EQ(a.start_offset_m, b.start_offset_m);
  EXPECT_DOUBLE_EQ(a.controller.adrc.kp, 2.48);
  EXPECT_DOUBLE_EQ(a.controller.adrc.h_s, 0.076);
  EXPECT_DOUBLE_EQ(a.controller.guidance.sphere_radius_m, 5e-3);
  EXPECT_DOUBLE_EQ(a.controller.needle.eta_per_m2, 3000.0);
  EXPECT_DOUBLE_EQ(a.run.insertion_m, 0.12);
  const Scenario n = load_scenario(kDir + "paper-nadrc.toml");
  EXPECT_EQ(n.controller.adrc.kind, EsoKind::kNonlinear);
  EXPECT_DOUBLE_EQ(n.controller.adrc.beta1_n, 1.74);
  const Scenario t = load_scenario(kDir + "target-hitting.toml");
  EXPECT_TRUE(t.target.enabled);
  EXPECT_NEAR(t.target.start_m.z(), 0.110, 1e-15);
}

TEST(Scenario, AnUnknownKeyIsNamedWithItsLineAndTheAllowedKeys) {
  const std::string e = error_of(std::string(kMinimal) + "[controller]\nkpp = 2.0\n");
  EXPECT_NE(e.find("s.toml:4:7: unknown key 'controller.kpp'"), std::string::npos) << e;
  EXPECT_NE(e.find("kp"), std::string::npos);
  EXPECT_NE(error_of("[pathh]\n").find("unknown key '.pathh'"), std::string::npos);
}

TEST(Scenario, AWrongTypeIsNamed) {
  const std::string e = error_of(std::string(kMinimal) + "[controller]\nkp = \"fast\"\n");
  EXPECT_NE(e.find("controller.kp must be a number (got a string)"), std::string::npos) << e;
  EXPECT_NE(error_of(std::string(kMinimal) + "[start]\noffset_mm = [1, 2]\n").find("start.offset_mm must be an array of 3 numbers"),
            std::string::npos);
}

TEST(Scenario, AnOutOfRangeValueGivesTheRange) {
  const std::string e = error_of("[path]\nsections = [ { length_mm = -5.0 } ]\n");
  EXPECT_NE(e.find("path.sections[0].length_mm = -5 is out of range: allowed (0, 10000]"), std::string::npos) << e;
  EXPECT_NE(error_of(std::string(kMinimal) + "[controller]\nkind = \"pid\"\n").find("is not one of \"ladrc\", \"nadrc\""),
            std::string::npos);
  const std::string p = error_of(std::string(kMinimal) + "[sensor]\nreconstructed_prediction = \"kalman\"\n");
  EXPECT_NE(p.find("sensor.reconstructed_prediction"), std::string::npos) << p;
  EXPECT_NE(p.find("\"smith_fitted\", \"smith\", \"none\""), std::string::npos) << p;
  const std::string as_is = std::string(kMinimal) + "[sensor]\nreconstructed_prediction = \"none\"\n";
  EXPECT_EQ(parse_scenario(as_is, "s.toml").run.reconstructed_prediction, ReconstructedPrediction::kNone);
  EXPECT_EQ(parse_scenario(to_toml(parse_scenario(as_is, "s.toml")), "rt").run.reconstructed_prediction, ReconstructedPrediction::kNone);
}

TEST(Scenario, TheComponentsOwnChecksAreLocatedAtTheirKey) {
  // r >= 1/kappa_max: 1 / 50 1/m = 20 mm.
  std::string e = error_of("[path]\nsections = [ { length_mm = 50.0, curvature_per_m = 50.0 } ]\n[controller]\nsphere_radius_mm = 25.0\n");
  EXPECT_NE(e.find("s.toml:4:20: controller.sphere_radius_mm = 25"), std::string::npos) << e;
  EXPECT_NE(e.find("1/kappa_max"), std::string::npos);
  // Observer too fast for h: the Appendix test at the sampling period.
  e = error_of(std::string(kMinimal) + "[controller]\nomega_o = 30.0\n");
  EXPECT_NE(e.find("unstable"), std::string::npos) << e;
  // A true gain the observer cannot cope with.
  e = error_of(std::string(kMinimal) + "[needle]\nb = 40.0\n");
  EXPECT_NE(e.find("needle.b"), std::string::npos) << e;
}

TEST(Scenario, PathAndTargetAreExclusiveAndOneIsRequired) {
  EXPECT_NE(error_of("[run]\nseed = 1\n").find("needs a [path]"), std::string::npos);
  EXPECT_NE(error_of(std::string(kMinimal) + "[target]\nstart_mm = [0, 0, 100]\n").find("exclusive"), std::string::npos);
  EXPECT_NE(error_of("[target]\ndirection_deg = 3\n").find("target.start_mm is required"), std::string::npos);
}

TEST(Scenario, ASyntaxErrorGivesItsPosition) {
  const std::string e = error_of("[path\n");
  EXPECT_EQ(e.rfind("s.toml:1:", 0), 0u) << e;
}

TEST(Scenario, WrittenTomlReadsBackToTheSameScenario) {
  for (const char* f : {"paper-nadrc.toml", "target-hitting.toml"}) {
    const Scenario a = load_scenario(kDir + f);
    const Scenario b = parse_scenario(to_toml(a), "round-trip");
    EXPECT_EQ(b.controller.adrc.kind, a.controller.adrc.kind);
    EXPECT_NEAR(b.controller.adrc.kp, a.controller.adrc.kp, 1e-12);
    EXPECT_NEAR(b.controller.adrc.delta_per_m, a.controller.adrc.delta_per_m, 1e-12);
    EXPECT_NEAR(b.controller.guidance.sphere_radius_m, a.controller.guidance.sphere_radius_m, 1e-15);
    EXPECT_NEAR(b.controller.needle.eta_per_m2, a.controller.needle.eta_per_m2, 1e-9);
    EXPECT_EQ(b.target.enabled, a.target.enabled);
    EXPECT_LT((b.start_offset_m - a.start_offset_m).norm(), 1e-15);
    EXPECT_EQ(b.sections.size(), a.sections.size());
    EXPECT_EQ(b.sim.seed, a.sim.seed);
    EXPECT_DOUBLE_EQ(b.controller.authority_fraction, a.controller.authority_fraction);
    EXPECT_EQ(b.controller.guidance.sphere_at_least_step, a.controller.guidance.sphere_at_least_step);
  }
}

TEST(Scenario, TheTargetIsAimedAtItsInterceptByDefaultAndOlderFilesKeepTheirMeaning) {
  const std::string tgt = "[target]\nstart_mm = [0.0, 0.0, 110.0]\n";
  EXPECT_EQ(parse_scenario(tgt, "s.toml").target.prediction, TargetPrediction::kIntercept);
  EXPECT_EQ(parse_scenario(tgt + "predict = true\n", "s.toml").target.prediction, TargetPrediction::kOneCycle);
  EXPECT_EQ(parse_scenario(tgt + "predict = false\n", "s.toml").target.prediction, TargetPrediction::kNone);
  const Scenario cycle = parse_scenario(tgt + "predict = \"one_cycle\"\n", "s.toml");
  EXPECT_EQ(cycle.target.prediction, TargetPrediction::kOneCycle);
  EXPECT_EQ(parse_scenario(to_toml(cycle), "round-trip").target.prediction, TargetPrediction::kOneCycle);
  const std::string e = error_of(tgt + "predict = \"ahead\"\n");
  EXPECT_NE(e.find("target.predict"), std::string::npos) << e;
  EXPECT_NE(e.find("intercept"), std::string::npos) << e;
}

// A boolean key: its default, the file's other value, the round trip through to_toml, and a
// value that is not a boolean refused naming the key.
void expect_boolean_key(const std::string& section, const std::string& key, bool by_default, bool (*get)(const Scenario&)) {
  EXPECT_EQ(get(parse_scenario(kMinimal, "s.toml")), by_default) << key;
  const std::string head = std::string(kMinimal) + "[" + section + "]\n" + key + " = ";
  const Scenario other = parse_scenario(head + (by_default ? "false" : "true") + "\n", "s.toml");
  EXPECT_EQ(get(other), !by_default) << key;
  EXPECT_EQ(get(parse_scenario(to_toml(other), "round-trip")), !by_default) << key;
  EXPECT_NE(error_of(head + "1\n").find(section + "." + key), std::string::npos) << key;
}

TEST(Scenario, TheStepAwareSphereIsOnByDefaultAndAFileCanAskForAlgorithm1Literally) {
  expect_boolean_key("controller", "sphere_at_least_step", true,
                     [](const Scenario& s) { return s.controller.guidance.sphere_at_least_step; });
}

TEST(Scenario, TheGuidanceLimitFollowsTheFittedGainUnlessAFileSaysNot) {
  expect_boolean_key("controller", "authority_follows_gain", true, [](const Scenario& s) { return s.controller.authority_follows_gain; });
}

TEST(Scenario, TheRevaluedBendIsOptInAndRoundTrips) {
  expect_boolean_key("sensor", "adaptive_revalue_bend", false, [](const Scenario& s) { return s.run.adaptive.revalue_bend; });
}

TEST(Scenario, TheStepToleranceAndTheFirstPassRuleAreOnByDefaultTheSpacingOptInAllReadInMillimetres) {
  const Scenario d = parse_scenario(kMinimal, "s.toml");
  EXPECT_NEAR(d.sensor.assignment_step_tolerance_m, 0.1e-3, 1e-15);
  EXPECT_TRUE(d.sensor.memory_first_pass);
  EXPECT_EQ(d.sensor.memory_update_spacing_m, 0.0);
  const Scenario other = parse_scenario(
      std::string(kMinimal) + "[sensor]\nassignment_step_tolerance_mm = 0.2\nmemory_update_spacing_mm = 0.005\nmemory_first_pass = false\n",
      "s.toml");
  EXPECT_NEAR(other.sensor.assignment_step_tolerance_m, 0.2e-3, 1e-15);
  EXPECT_NEAR(other.sensor.memory_update_spacing_m, 5e-6, 1e-15);
  EXPECT_FALSE(other.sensor.memory_first_pass);
  const Scenario back = parse_scenario(to_toml(other), "round-trip");
  EXPECT_NEAR(back.sensor.assignment_step_tolerance_m, 0.2e-3, 1e-15);
  EXPECT_NEAR(back.sensor.memory_update_spacing_m, 5e-6, 1e-15);
  EXPECT_FALSE(back.sensor.memory_first_pass);
  EXPECT_TRUE(parse_scenario(to_toml(d), "round-trip").sensor.memory_first_pass);
  const std::string e = error_of(std::string(kMinimal) + "[sensor]\nassignment_step_tolerance_mm = 2\n");
  EXPECT_NE(e.find("sensor.assignment_step_tolerance_mm"), std::string::npos) << e;
  SensorConfig c;
  c.memory_update_spacing_m = 1e-3;  // more than a cell
  EXPECT_THROW_MSG(c.validate(), "memory_update_spacing_mm");
}

TEST(Scenario, ACsvPathIsReadRelativeToTheScenarioFile) {
  const std::string dir = ::testing::TempDir();
  {
    std::ofstream(dir + "/p.csv") << "x_mm,y_mm,z_mm\n0,0,0\n0,0,60\n";
    std::ofstream(dir + "/csv.toml") << "[path]\ncsv = \"p.csv\"\n";
  }
  const Scenario s = load_scenario(dir + "/csv.toml");
  EXPECT_NEAR(s.build_path().length_m(), 0.06, 1e-12);
  EXPECT_THROW(load_scenario(dir + "/missing.toml"), ConfigError);
}

// What the config fuzzer can reach: a sample so fine that building the path runs for tens of seconds,
// and a file name that is not a file. Each is refused at once, naming the key or the file.
TEST(Scenario, ASampleTooFineAndAFileThatIsNotAFileAreRefusedNamingThem) {
  const std::string e = error_of("[path]\nsample_mm = 0.00001\nsections = [ { length_mm = 120.0 } ]\n");
  EXPECT_NE(e.find("s.toml:2:13: path.sample_mm = 1e-05 mm would sample the 120 mm path 12000001 times; at most 200000"), std::string::npos)
      << e;
  auto message = [](const std::string& file) {
    try {
      (void)load_scenario(file);
    } catch (const ConfigError& err) {
      return std::string(err.what());
    }
    return std::string();
  };
  EXPECT_EQ(message("/dev/zero"), "/dev/zero: the scenario file is not a regular file");
  EXPECT_EQ(message(kDir), kDir + ": the scenario file is not a regular file");
  const std::string big = ::testing::TempDir() + "/big.toml";
  {
    std::ofstream out(big);
    out << std::string(config::kMaxConfigFileBytes + 1, '#');
  }
  EXPECT_EQ(message(big), big + ": the scenario file is larger than 4 MiB");
}

}  // namespace
}  // namespace pbn
