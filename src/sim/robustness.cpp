#include "pbn/sim/robustness.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "pbn/json_writer.hpp"
#include "pbn/sim/study.hpp"

namespace pbn {

std::vector<RobustnessCase> robustness_cases(const Scenario& base) {
  std::vector<RobustnessCase> cases;
  for (int k = 0; k <= 6; ++k) {
    RobustnessCase c;
    c.b = 0.7 + 0.1 * k;
    char name[32];
    std::snprintf(name, sizeof name, "b = %.1f", c.b);
    c.name = name;
    c.gain_sweep = true;
    c.plant = base.plant;
    c.plant.b = c.b;
    cases.push_back(c);
  }
  RobustnessCase layer{"layer x1.3 beyond 60 mm", false, base.plant.b, base.plant};
  layer.plant.layer_depth_m = 0.060;
  layer.plant.layer_b = 1.3;
  RobustnessCase bias{"bias 1 1/m RMS", false, base.plant.b, base.plant};
  bias.plant.bias_per_m = 1.0;
  RobustnessCase tendon{"tendon 0.5 (1/m)/mm", false, base.plant.b, base.plant};
  tendon.plant.tendon_per_m_per_mm = 0.5;
  cases.push_back(layer);
  cases.push_back(bias);
  cases.push_back(tendon);
  return cases;
}

std::vector<CurvatureFeedback> robustness_modes() {
  return {CurvatureFeedback::kPotential, CurvatureFeedback::kModelCorrected, CurvatureFeedback::kAdaptive,
          CurvatureFeedback::kReconstructed};
}

std::vector<RobustnessRow> run_robustness(const Scenario& base, int seeds, const std::function<void(int, int)>& progress) {
  const std::vector<RobustnessCase> cases = robustness_cases(base);
  const std::vector<CurvatureFeedback> modes = robustness_modes();
  const int total = static_cast<int>(cases.size() * modes.size()) * seeds;
  std::vector<RobustnessRow> rows;
  int done_before = 0;
  for (const CurvatureFeedback mode : modes)
    for (const RobustnessCase& c : cases) {
      Scenario s = base;
      s.run.curvature_feedback = mode;
      s.plant = c.plant;
      const MonteCarloResult mc = run_montecarlo(s, seeds, 1, 0, [&](int d, int) {
        if (progress) progress(done_before + d, total);
      });
      done_before += seeds;
      RobustnessRow r;
      r.mode = mode;
      r.plant_case = c;
      r.seeds = seeds;
      r.physics_failures = mc.physics_failures;
      r.never_settled = mc.never_settled;
      const MetricSummary mean = mc.summary_of("true_mean_mm"), max = mc.summary_of("true_max_mm"), fin = mc.summary_of("true_target_mm");
      r.true_mean_mm = mean.mean, r.true_mean_worst_mm = mean.max;
      r.true_max_mm = max.mean, r.true_max_worst_mm = max.max;
      r.true_final_mm = fin.mean, r.true_final_worst_mm = fin.max;
      rows.push_back(r);
    }
  return rows;
}

std::string robustness_json(const std::vector<RobustnessRow>& rows, const std::string& scenario) {
  JsonWriter w;
  w.begin_object().string("scenario", scenario).string("statistics", "true tip, depth-weighted, docs/metrics.md");
  w.begin_array("rows");
  for (const RobustnessRow& r : rows) {
    w.begin_object().string("curvature_feedback", to_string(r.mode)).string("case", r.plant_case.name);
    w.boolean("gain_sweep", r.plant_case.gain_sweep).number("b", r.plant_case.b).integer("seeds", r.seeds);
    w.number("true_mean_mm", r.true_mean_mm).number("true_mean_worst_mm", r.true_mean_worst_mm);
    w.number("true_max_mm", r.true_max_mm).number("true_max_worst_mm", r.true_max_worst_mm);
    w.number("true_final_mm", r.true_final_mm).number("true_final_worst_mm", r.true_final_worst_mm);
    w.integer("never_settled", r.never_settled).integer("physics_failures", r.physics_failures).end_object();
  }
  w.end_array().end_object();
  return w.str();
}

std::string robustness_table(const std::vector<RobustnessRow>& rows) {
  std::string t = "| case |";
  std::vector<CurvatureFeedback> modes;
  for (const RobustnessRow& r : rows)
    if (std::find(modes.begin(), modes.end(), r.mode) == modes.end()) modes.push_back(r.mode);
  for (const CurvatureFeedback m : modes) t += std::string(" ") + to_string(m) + " mean (worst) / worst max / final |";
  t += "\n|---|";
  for (std::size_t k = 0; k < modes.size(); ++k) t += "---|";
  t += "\n";
  std::vector<std::string> cases;
  for (const RobustnessRow& r : rows)
    if (std::find(cases.begin(), cases.end(), r.plant_case.name) == cases.end()) cases.push_back(r.plant_case.name);
  for (const std::string& c : cases) {
    t += "| " + c + " |";
    for (const CurvatureFeedback m : modes)
      for (const RobustnessRow& r : rows) {
        if (r.mode != m || r.plant_case.name != c) continue;
        char cell[160];
        std::snprintf(cell, sizeof cell, " %.3f (%.3f) / %.3f / %.3f%s |", r.true_mean_mm, r.true_mean_worst_mm, r.true_max_worst_mm,
                      r.true_final_mm, r.never_settled > 0 ? (", " + std::to_string(r.never_settled) + " never settle").c_str() : "");
        t += cell;
      }
    t += "\n";
  }
  return t;
}

std::string robustness_svg(const std::vector<RobustnessRow>& rows) {
  // Two panels (true mean, worst max) against b, log scale in mm, one polyline per mode.
  const double W = 900, H = 380, left = 60, top = 40, pw = 360, ph = 280, gap = 90;
  const double lo = std::log10(0.05), hi = std::log10(50.0);
  auto x_of = [&](int panel, double b) { return left + panel * (pw + gap) + (b - 0.7) / 0.6 * pw; };
  auto y_of = [&](double mm) { return top + ph - (std::log10(std::clamp(mm, 0.05, 50.0)) - lo) / (hi - lo) * ph; };
  const char* colours[] = {"#555555", "#d62728", "#1f77b4", "#2ca02c"};
  std::string s;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" font-family=\"sans-serif\" "
                "font-size=\"12\">\n<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n",
                W, H);
  s += buf;
  const char* titles[] = {"true mean error [mm] (mean over seeds)", "true max error [mm] (worst seed)"};
  for (int p = 0; p < 2; ++p) {
    const double x0 = x_of(p, 0.7);
    std::snprintf(buf, sizeof buf, "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"none\" stroke=\"black\"/>\n", x0, top,
                  pw, ph);
    s += buf;
    std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\">%s</text>\n", x0, top - 12, titles[p]);
    s += buf;
    for (const double mm : {0.1, 0.3, 1.0, 3.0, 10.0}) {
      std::snprintf(buf, sizeof buf,
                    "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#dddddd\"/><text x=\"%.1f\" y=\"%.1f\" "
                    "text-anchor=\"end\">%g</text>\n",
                    x0, y_of(mm), x0 + pw, y_of(mm), x0 - 4, y_of(mm) + 4, mm);
      s += buf;
    }
    for (int k = 0; k <= 6; ++k) {
      const double b = 0.7 + 0.1 * k;
      std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%.1f</text>\n", x_of(p, b), top + ph + 16, b);
      s += buf;
    }
    std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">true gain b (model 1.0)</text>\n", x0 + pw / 2,
                  top + ph + 34);
    s += buf;
    int colour = 0;
    std::vector<CurvatureFeedback> seen;
    for (const RobustnessRow& r0 : rows) {
      if (!r0.plant_case.gain_sweep || std::find(seen.begin(), seen.end(), r0.mode) != seen.end()) continue;
      seen.push_back(r0.mode);
      std::string pts;
      for (const RobustnessRow& r : rows)
        if (r.mode == r0.mode && r.plant_case.gain_sweep) {
          std::snprintf(buf, sizeof buf, "%.1f,%.1f ", x_of(p, r.plant_case.b), y_of(p == 0 ? r.true_mean_mm : r.true_max_worst_mm));
          pts += buf;
        }
      const char* c = colours[colour++ % 4];
      s += "<polyline fill=\"none\" stroke-width=\"2\" stroke=\"" + std::string(c) + "\" points=\"" + pts + "\"/>\n";
      if (p == 0) {  // the legend, top left of the first panel
        std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"%.1f\" fill=\"%s\">%s</text>\n", x0 + 8, top + 4 + 16.0 * colour, c,
                      to_string(r0.mode));
        s += buf;
      }
    }
  }
  s += "</svg>\n";
  return s;
}

}  // namespace pbn
