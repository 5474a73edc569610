#pragma once
// The robustness study (`pbn-sim robustness`): one scenario with the needle's true gain swept and
// with three disturbances, under each low-level feedback, over seeds (Monte Carlo on all cores).
// Every figure is the true tip's, depth-weighted (docs/metrics.md).

#include <functional>
#include <string>
#include <vector>

#include "pbn/config/scenario.hpp"

namespace pbn {

/// One plant variation of the study.
struct RobustnessCase {
  std::string name;  ///< "b = 0.7", "layer x1.3 beyond 60 mm", ...
  bool gain_sweep = false;
  double b = 1.0;  ///< the plant's true gain (the controller keeps b0)
  PlantConfig plant;
};
/// b in 0.7..1.3 by 0.1, then a tissue layer beyond 60 mm with the gain x1.3, a 1 1/m RMS bias,
/// and a tendon effect of 0.5 (1/m)/mm, each with the base scenario's other settings.
std::vector<RobustnessCase> robustness_cases(const Scenario& base);
/// The feedback modes compared: the oracle and the three a bench can compute.
std::vector<CurvatureFeedback> robustness_modes();

struct RobustnessRow {
  CurvatureFeedback mode = CurvatureFeedback::kAdaptive;
  RobustnessCase plant_case;
  int seeds = 0;
  double true_mean_mm = 0, true_mean_worst_mm = 0;  ///< mean over the seeds, worst seed
  double true_max_mm = 0, true_max_worst_mm = 0;
  double true_final_mm = 0, true_final_worst_mm = 0;
  int never_settled = 0, physics_failures = 0;
};

/// Every (mode, case) over seeds 1..seeds. progress(done, total) counts runs, from worker threads.
std::vector<RobustnessRow> run_robustness(const Scenario& base, int seeds, const std::function<void(int, int)>& progress = {});
/// DIR/robustness.json, the table (Markdown) and the plot (SVG: true mean and worst max against
/// b, one line per feedback mode).
std::string robustness_json(const std::vector<RobustnessRow>& rows, const std::string& scenario);
std::string robustness_table(const std::vector<RobustnessRow>& rows);
std::string robustness_svg(const std::vector<RobustnessRow>& rows);

}  // namespace pbn
