// pbn-sensing-study: error statistics of the FBG sensing pipeline over many noise seeds.
// Each run inserts a needle of known shape to 120 mm at 1 mm/s, sampling at 50 Hz; the forward
// model adds wavelength noise; the pipeline (tared on a straight needle first) reconstructs the
// tip. Prints, per shape, the final tip position error and tip curvature error over the seeds.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "pbn/sim/synthetic_insertion.hpp"
#include "pbn/units.hpp"

namespace {

struct Stats {
  double mean = 0, std = 0, p95 = 0, max = 0;
};

Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  for (double x : v) s.mean += x / v.size();
  for (double x : v) s.std += (x - s.mean) * (x - s.mean) / v.size();
  s.std = std::sqrt(s.std);
  s.p95 = v[static_cast<std::size_t>(std::ceil(0.95 * v.size())) - 1];
  s.max = v.back();
  return s;
}

int usage(const char* msg) {
  if (msg) std::fprintf(stderr, "pbn-sensing-study: %s\n", msg);
  std::fprintf(msg ? stderr : stdout,
               "usage: pbn-sensing-study [--seeds N] [--noise-pm X]\n"
               "  N seeds (default 100, 1..100000) of each shape (arc, Table II, helix) at X pm of\n"
               "  wavelength noise (default 2, 0..100); prints the tip error statistics.\n");
  return msg ? 2 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace pbn;
  int seeds = 100;
  double noise_pm = 2.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") return usage(nullptr);
    if (i + 1 >= argc) return usage(("missing value after " + a).c_str());
    char* end = nullptr;
    if (a == "--seeds") {
      seeds = static_cast<int>(std::strtol(argv[++i], &end, 10));
      if (*end || seeds < 1 || seeds > 100000) return usage("--seeds must be an integer in [1, 100000]");
    } else if (a == "--noise-pm") {
      noise_pm = std::strtod(argv[++i], &end);
      if (*end || !(noise_pm >= 0.0 && noise_pm <= 100.0)) return usage("--noise-pm must be in [0, 100]");
    } else {
      return usage(("unknown argument " + a).c_str());
    }
  }
  const std::vector<TrueShape> shapes = {constant_arc_shape(6.0, -3.0), table2_shape(), helix_shape(5.0, 10.0)};
  std::printf("FBG sensing, %d seeds, %.1f pm wavelength noise, 120 mm at 1 mm/s, 50 Hz\n", seeds, noise_pm);
  std::printf("%-8s %28s   %28s\n", "shape", "tip position error [mm]", "tip curvature error [1/m]");
  std::printf("%-8s %6s %6s %6s %6s   %6s %6s %6s %6s\n", "", "mean", "std", "p95", "max", "mean", "std", "p95", "max");
  const unsigned workers = std::max(1u, std::thread::hardware_concurrency());
  for (const TrueShape& shape : shapes) {
    std::vector<double> pos(static_cast<std::size_t>(seeds)), curv(static_cast<std::size_t>(seeds));
    std::atomic<int> next{0};
    std::vector<std::thread> pool;
    for (unsigned w = 0; w < workers; ++w)
      pool.emplace_back([&] {
        for (int k; (k = next++) < seeds;) {
          SyntheticInsertionConfig cfg;
          cfg.noise.wavelength_noise_pm = noise_pm;
          cfg.sensor.wavelength_noise_pm = std::max(noise_pm, 0.1);
          cfg.seed = static_cast<std::uint64_t>(k) + 1;
          const SyntheticInsertionResult r = run_synthetic_insertion(shape, cfg);
          pos[static_cast<std::size_t>(k)] = units::m_to_mm(r.tip_error_m);
          curv[static_cast<std::size_t>(k)] = r.tip_curvature_error_per_m;
        }
      });
    for (auto& t : pool) t.join();
    const Stats p = stats(pos), c = stats(curv);
    std::printf("%-8s %6.3f %6.3f %6.3f %6.3f   %6.3f %6.3f %6.3f %6.3f\n", shape.name, p.mean, p.std, p.p95, p.max, c.mean, c.std, c.p95,
                c.max);
  }
  return 0;
}
