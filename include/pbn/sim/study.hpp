#pragma once
// Studies over many simulator runs: Monte Carlo over seeds on all cores, and parameter tuning
// with NLopt.

#include <functional>
#include <string>
#include <vector>

#include "pbn/sim/simulator.hpp"

namespace pbn {

class JsonWriter;

/// Mean, spread and range of one metric over the runs.
struct MetricSummary {
  std::string name;  ///< as in metrics.json (mm or s)
  double mean = 0, std = 0, min = 0, max = 0;
};

struct MonteCarloResult {
  int runs = 0;
  int physics_failures = 0;         ///< runs that broke their own physics checks
  int never_settled = 0;            ///< runs whose true error never stays below 0.5 mm
  std::vector<SimMetrics> metrics;  ///< per seed, in seed order
  std::vector<MetricSummary> summary;
  /// The summary of metric `name` (a metrics.json key); NaN figures if there is none.
  MetricSummary summary_of(const std::string& name) const;
};

/// Seeds first_seed .. first_seed + n - 1 on `threads` threads (0: all cores). progress(done, n)
/// is called from worker threads after each run (may be empty).
MonteCarloResult run_montecarlo(const Scenario& scenario, int n, std::uint64_t first_seed = 1, unsigned threads = 0,
                                const std::function<void(int, int)>& progress = {});
/// summary.json text.
std::string montecarlo_json(const MonteCarloResult& r, bool target_mode);
/// The same object into w (as the value of key inside an object, or at the top).
void write_montecarlo(JsonWriter& w, const MonteCarloResult& r, bool target_mode, const char* key = nullptr);

/// Tuning (`pbn-sim tune`): NLopt's BOBYQA (derivative-free, bounded; the cost is noisy
/// and non-smooth, so the paper's interior-point method has no gradient to use) over
///   LADRC: sphere radius r, kp, omega_o, step m;  NADRC: r, kp, beta1, delta, m;
/// with m >= 5 mm (Section V) and r below 1/kappa_max. The cost over the seeds is
///   mean over seeds of (true mean error + true max error)   [mm]
///   + 10 mm per run that never settles below 0.5 mm, + 100 mm per physics violation,
/// unstable parameter sets (the Appendix test at h) cost 1000 mm.
struct TuneResult {
  Scenario tuned;
  double initial_cost_mm = 0, final_cost_mm = 0;
  int evaluations = 0;
  std::vector<std::string> parameters;  ///< "name = value" lines
};
TuneResult tune(const Scenario& scenario, int seeds, int max_evaluations, const std::function<void(int, double)>& progress = {});
/// The tuning cost of one parameter set over the seeds 1..n (exposed for tests).
double tuning_cost_mm(const Scenario& scenario, int seeds);

}  // namespace pbn
