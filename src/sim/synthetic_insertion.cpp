#include "pbn/sim/synthetic_insertion.hpp"

#include <algorithm>
#include <cmath>

#include "pbn/paper.hpp"

namespace pbn {

TrueShape constant_arc_shape(double k1, double k2) {
  return {"arc", [k1, k2](double) { return ptf::Curvature(k1, k2); }};
}

TrueShape table2_shape() {
  const auto secs = paper::table2_sections();
  return {"table2", [secs](double s) {
            double s0 = 0.0;
            for (const PathSection& sec : secs) {
              if (s < s0 + sec.length_m) return ptf::curvature_pair(sec.curvature_per_m, sec.plane_rad);
              s0 += sec.length_m;
            }
            return ptf::curvature_pair(secs.back().curvature_per_m, secs.back().plane_rad);
          }};
}

TrueShape helix_shape(double kappa, double tau) {
  return {"helix", [kappa, tau](double s) { return ptf::curvature_pair(kappa, tau * s); }};
}

void prepare_simulated_sensor(const SensorConfig& sensor, const FbgNoiseConfig& noise, const Eigen::Matrix4d& entry, std::uint64_t seed,
                              int tare_samples, FbgForwardModel& fwd, SensingPipeline& pipe, const ReferenceWavelengths* reference) {
  ReferenceWavelengths truth = ReferenceWavelengths::nominal(sensor);
  Rng rng(seed ^ 0x9e3779b97f4a7c15ULL);
  for (int f = 0; f < sensor.fibers; ++f)
    for (int c = 0; c < sensor.cores; ++c)
      for (int g = 0; g < sensor.gratings; ++g) truth.nm[f][c][g] += -0.2 + 0.4 * rng.uniform();  // off nominal by up to 0.2 nm
  FbgNoiseConfig tare_noise = noise;
  tare_noise.temperature_offset_K = 0.0;
  fwd.configure(sensor, truth, tare_noise, seed);
  pipe.configure(sensor, ReferenceWavelengths::nominal(sensor), entry);
  if (reference != nullptr) {
    pipe.set_reference(*reference);
    fwd.set_noise(noise);
    return;
  }
  PeakAssigner tare;
  tare.configure(sensor);
  tare.begin_tare();
  InterrogatorSample sample;
  for (int k = 0; k < tare_samples; ++k) {
    fwd.sample([](double) { return ptf::Curvature::Zero(); }, Offsets::Constant(-1.0), sample);
    tare.add_tare_sample(sample);
  }
  pipe.set_reference(tare.finish_tare().reference);
  fwd.set_noise(noise);
}

SyntheticInsertionResult run_synthetic_insertion(const TrueShape& shape, const SyntheticInsertionConfig& cfg) {
  const Eigen::Matrix4d entry = paper::start_pose();
  FbgForwardModel fwd;
  SensingPipeline pipe;
  prepare_simulated_sensor(cfg.sensor, cfg.noise, entry, cfg.seed, 100, fwd, pipe);
  InterrogatorSample sample;

  SyntheticInsertionResult r;
  const double step = cfg.speed_mps / cfg.sample_hz;
  const int n = static_cast<int>(std::round(cfg.depth_m / step));
  ptf::Frame truth_tip = ptf::Frame::from_pose(entry);
  const double lead_out = cfg.sensor.lead_out_m;
  for (int k = 0; k <= n; ++k) {
    const double d = k * step;
    if (k > 0) ptf::advance(truth_tip, shape.curvature(d - 0.5 * step), step);
    const Offsets depth = Offsets::Constant(d) - cfg.segment_offsets_m;
    fwd.sample(shape.curvature, depth, sample);
    const ShapeEstimate& e = pipe.update(sample, depth, k / cfg.sample_hz);
    const double err = (e.tip_pose.block<3, 1>(0, 3) - truth_tip.p).norm();
    if (d > lead_out) r.max_tip_error_m = std::max(r.max_tip_error_m, err);
    r.tip_error_m = err;
    r.tip_curvature = e.tip_curvature;
    ++r.samples;
  }
  r.tip_curvature_error_per_m = (r.tip_curvature - shape.curvature(cfg.depth_m - lead_out)).norm();
  r.counters = pipe.counters();
  return r;
}

}  // namespace pbn
