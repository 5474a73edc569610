// pbn-bench: speed of the control-cycle pieces (Google Benchmark). Run with
//   scripts/pbn bench        (5 repetitions, medians reported in the README)
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <random>
#include <stdexcept>

#include "pbn/control/controller.hpp"
#include "pbn/geometry/reference_path.hpp"
#include "pbn/geometry/se3.hpp"
#include "pbn/paper.hpp"
#include "pbn/sensing/forward_model.hpp"
#include "pbn/sensing/gain_bias_estimator.hpp"
#include "pbn/sensing/pipeline.hpp"
#include "pbn/sim/kinematic_loop.hpp"
#include "pbn/config/scenario.hpp"
#include "pbn/sim/simulator.hpp"

namespace {

using namespace pbn;

std::vector<Eigen::Matrix4d> random_poses(int n) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Matrix4d> out;
  for (int i = 0; i < n; ++i) {
    se3::Vector6d xi;
    xi << u(rng), u(rng), u(rng), 3.0 * u(rng), 3.0 * u(rng), 3.0 * u(rng);
    if (xi.tail<3>().norm() > 3.1) xi.tail<3>() *= 3.1 / xi.tail<3>().norm();
    out.push_back(se3::exp(xi));
  }
  return out;
}

void BM_Se3Log(benchmark::State& state) {
  const auto poses = random_poses(1024);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(se3::log(poses[i++ & 1023]));
  }
}
BENCHMARK(BM_Se3Log);

void BM_Se3Exp(benchmark::State& state) {
  const auto poses = random_poses(1024);
  std::vector<se3::Vector6d> twists;
  twists.reserve(poses.size());
  for (const auto& X : poses) twists.push_back(se3::log(X));
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(se3::exp(twists[i++ & 1023]));
}
BENCHMARK(BM_Se3Exp);

// Tips near the Table II path (within 2 mm), sphere of 5 mm, path sampled at 50 um.
std::vector<Eigen::Vector3d> tips_near_path(const ReferencePath& path) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> s(0.0, path.length_m()), off(-2e-3, 2e-3);
  std::vector<Eigen::Vector3d> out;
  out.reserve(1024);
  for (int i = 0; i < 1024; ++i) out.push_back(path.at(s(rng)) + Eigen::Vector3d(off(rng), off(rng), off(rng)));
  return out;
}

void BM_SphereIntersection(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  const auto tips = tips_near_path(path);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(path.intersect_sphere(tips[i++ & 1023], 5e-3));
  state.counters["samples"] = static_cast<double>(path.size());
}
BENCHMARK(BM_SphereIntersection);

void BM_ClosestPoint(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  const auto tips = tips_near_path(path);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(path.closest_point(tips[i++ & 1023]));
}
BENCHMARK(BM_ClosestPoint);

// The simulator's and the bench's case: a tip that advances 0.1 mm per call, 0.5 mm off the
// path, searched from the chunk of its last answer.
void BM_ClosestPointWarm(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  std::vector<Eigen::Vector3d> tips;
  for (double s = 0.0; s < path.length_m(); s += 0.1e-3) tips.push_back(path.at(s) + Eigen::Vector3d(0.5e-3, -0.2e-3, 0.0));
  std::size_t i = 0, hint = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(path.closest_point(tips[i], hint));
    if (++i == tips.size()) i = 0;
  }
}
BENCHMARK(BM_ClosestPointWarm);

std::vector<ptf::Curvature> random_demands() {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-150.0, 150.0);
  std::vector<ptf::Curvature> out;
  out.reserve(1024);
  for (int i = 0; i < 1024; ++i) out.emplace_back(u(rng), u(rng));
  return out;
}

void qp_bench(benchmark::State& state, QpMethod method) {
  PbnModel model;
  model.configure(PbnConfig{});
  OffsetQp qp;
  QpConfig cfg;
  cfg.method = method;
  qp.configure(model, cfg);
  const auto demands = random_demands();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(qp.solve(demands[i++ & 1023]));
}
void BM_OffsetQpExact(benchmark::State& state) { qp_bench(state, QpMethod::kExact); }
void BM_OffsetQpNlopt(benchmark::State& state) { qp_bench(state, QpMethod::kNlopt); }
BENCHMARK(BM_OffsetQpExact);
BENCHMARK(BM_OffsetQpNlopt);

// One guidance update (Algorithm 1 on the Table II path from a tip near it) plus one observer,
// control-law and allocation iteration (eq. 7-13). Argument 0: Algorithm 1 exactly; 1: with the
// saturation-aware widening (the default), which may intersect up to 10 spheres with the path.
void BM_ControllerStep(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  Controller ctl;
  ControllerConfig cfg = paper::table4_ladrc();
  if (state.range(0) == 0) cfg.authority_fraction = 0.0;
  ctl.configure(cfg, &path);
  const auto tips = tips_near_path(path);
  std::vector<Eigen::Matrix4d> poses;
  for (std::size_t k = 0; k < tips.size(); ++k) {
    const double s = path.closest_point(tips[k]).s_m;
    const Eigen::Vector3d T = (path.at(s + 1e-3) - path.at(s)).normalized();
    poses.push_back(ptf::make_pose(tips[k], T, Eigen::Vector3d::UnitX()));
  }
  Offsets o = Offsets::Zero();
  std::size_t i = 0;
  for (auto _ : state) {
    ctl.guide(poses[i++ & 1023]);
    o = ctl.llc_tick(ctl.model().curvature(o), o).qp.o;
    benchmark::DoNotOptimize(o);
  }
}
BENCHMARK(BM_ControllerStep)->Arg(0)->Arg(1);

void BM_TipProgramming(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  Controller ctl;
  ctl.configure(paper::table4_ladrc(), &path);
  OffsetQp qp;
  qp.configure(ctl.model(), ctl.config().qp);
  const auto demands = random_demands();
  Offsets s = Offsets::Zero();
  std::size_t i = 0;
  for (auto _ : state) {
    const TipProgram p = ctl.program(s, qp.solve(demands[i++ & 1023]).o);
    s = p.end_m;
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK(BM_TipProgramming);

// The whole ideal closed loop of pbn-demo (120 mm, LADRC), per run.
void BM_KinematicLoop(benchmark::State& state) {
  const ReferencePath path = paper::table2_path();
  KinematicLoopConfig cfg;
  cfg.controller = paper::table4_ladrc();
  cfg.start_offset_m = {1.5e-3, 1.5e-3, 0.0};
  for (auto _ : state) benchmark::DoNotOptimize(run_kinematic_loop(path, cfg));
  state.SetLabel("120 mm insertion");
}
BENCHMARK(BM_KinematicLoop)->Unit(benchmark::kMillisecond);

// One interrogator sample (4 channels x 32 peaks, 2 pm noise) into the shape estimate: peak
// assignment, 32 eq. (17) fits, the follow-the-leader memory and the tip pose, at 120 mm depth.
void BM_SensingUpdate(benchmark::State& state) {
  const SensorConfig cfg;
  const ReferenceWavelengths ref = ReferenceWavelengths::nominal(cfg);
  FbgNoiseConfig noise;
  noise.wavelength_noise_pm = 2.0;
  FbgForwardModel fwd;
  fwd.configure(cfg, ref, noise, 1);
  SensingPipeline pipe;
  pipe.configure(cfg, ref, paper::start_pose());
  const auto shape = [](double s) { return ptf::curvature_pair(s < 0.01 ? 0.0 : 6.67, s < 0.065 ? 0.26 : 1.83); };
  // Insert to 120 mm first so that the memory is full.
  std::vector<InterrogatorSample> samples(256);
  double t = 0.0;
  for (double d = 0.0; d < 0.12; d += 20e-6) {
    fwd.sample(shape, Offsets::Constant(d), samples[0]);
    pipe.update(samples[0], Offsets::Constant(d), t += 0.02);
  }
  for (auto& s : samples) fwd.sample(shape, Offsets::Constant(0.12), s);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(pipe.update(samples[i++ & 255], Offsets::Constant(0.12), t += 0.02));
  }
  state.counters["peaks"] = 128;
}
BENCHMARK(BM_SensingUpdate);

// One update of the adaptive feedback's gain and bias fit (a sample per 0.5 mm of new arc).
void BM_GainBiasUpdate(benchmark::State& state) {
  PbnModel model;
  model.configure(paper::table4_ladrc().needle);
  GainBiasEstimator est;
  est.configure(model, GainBiasEstimatorConfig{});
  for (int k = 0; k < 32; ++k) est.note_advance(0.005 * k, 0.005 * (k + 1), ptf::Curvature(10.0 + k, 20.0 - k));
  double s = 0.0;
  for (auto _ : state) {
    s = s < 0.15 ? s + 0.5e-3 : 0.0;
    if (s == 0.0) est.reset();
    for (int k = 0; s == 0.0 && k < 32; ++k) est.note_advance(0.005 * k, 0.005 * (k + 1), ptf::Curvature(10.0 + k, 20.0 - k));
    benchmark::DoNotOptimize(est.measure(s, ptf::Curvature(13.0, 26.0)));
  }
}
BENCHMARK(BM_GainBiasUpdate);

// One full closed-loop simulation of the paper's LADRC scenario (Table II path, FBG forward
// model and sensing at 50 Hz, Algorithm 2 in physical time), without writing the trajectory.
// The counter is simulated seconds per wall second.
void BM_SimulateInsertion(benchmark::State& state) {
  const Scenario sc = default_scenario();
  double simulated = 0.0;
  for (auto _ : state) {
    const SimResult r = simulate(sc, false);
    simulated += r.metrics.duration_s;
    benchmark::DoNotOptimize(r);
  }
  state.counters["sim_s_per_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SimulateInsertion)->Unit(benchmark::kMillisecond);

// What `pbn-sim run` does for the same scenario: the insertion with its trajectory recorded, then
// metrics.json and trajectory.csv formatted and written (to files in the temporary directory).
void BM_SimulateInsertionWithOutput(benchmark::State& state) {
  const Scenario sc = default_scenario();
  const std::string path = (std::filesystem::temp_directory_path() / "pbn-bench-trajectory.csv").string();
  const std::string metrics_path = (std::filesystem::temp_directory_path() / "pbn-bench-metrics.json").string();
  std::size_t bytes = 0;
  for (auto _ : state) {
    const SimResult r = simulate(sc, true);
    const std::string metrics = metrics_json(r.metrics, sc.target.enabled);
    bool ok = false;
    if (std::FILE* f = std::fopen(metrics_path.c_str(), "w")) {
      ok = std::fwrite(metrics.data(), 1, metrics.size(), f) == metrics.size();
      ok = std::fclose(f) == 0 && ok;
    }
    try {
      write_trajectory_csv(path, r.trajectory);
    } catch (const std::runtime_error&) {
      ok = false;
    }
    if (!ok) {
      state.SkipWithError("cannot write the temporary files");
      break;
    }
    bytes += metrics.size() + std::filesystem::file_size(path);
  }
  std::remove(path.c_str());
  std::remove(metrics_path.c_str());
  state.counters["bytes"] = benchmark::Counter(static_cast<double>(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_SimulateInsertionWithOutput)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
