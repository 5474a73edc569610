// pbn-sim: the closed-loop simulator's command line.
//   pbn-sim run SCENARIO --out DIR [--seed N]
//   pbn-sim paper [--seeds N] [--out DIR]
//   pbn-sim montecarlo SCENARIO --seeds N --out DIR
//   pbn-sim tune SCENARIO --out FILE [--seeds N] [--evaluations N]
//   pbn-sim robustness SCENARIO --out DIR [--seeds N]
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include "pbn/json_writer.hpp"
#include "pbn/paper.hpp"
#include "pbn/sim/robustness.hpp"
#include "pbn/sim/simulator.hpp"
#include "pbn/sim/study.hpp"
#include "pbn/units.hpp"

namespace {

using namespace pbn;

struct Args {
  std::string cmd, scenario, out;
  long seed = -1;
  int seeds = 20;
  int evaluations = 60;
  std::vector<double> gains;  ///< tune --gains (empty: TuneOptions' default)
};

[[noreturn]] void usage(const std::string& err) {
  std::FILE* f = err.empty() ? stdout : stderr;
  if (!err.empty()) std::fprintf(stderr, "pbn-sim: %s\n", err.c_str());
  std::fprintf(f,
               "usage:\n"
               "  pbn-sim run SCENARIO --out DIR [--seed N]   one run: DIR/metrics.json, trajectory.csv,\n"
               "                                              reference.csv, fbg_reference.csv (the tare)\n"
               "  pbn-sim paper [--seeds N] [--out DIR]\n"
               "                                              Section V: LADRC and NADRC beside Table III\n"
               "  pbn-sim montecarlo SCENARIO --seeds N --out DIR\n"
               "                                              seeds 1..N on all cores: DIR/summary.json\n"
               "  pbn-sim tune SCENARIO --out FILE [--seeds N] [--evaluations N] [--gains B,B,..]\n"
               "                                              NLopt over r, kp, w0 (or the NADRC gains), m >= 5 mm,\n"
               "                                              per guidance law, robust to the true gains (0.8,1,1.2)\n"
               "  pbn-sim robustness SCENARIO --out DIR [--seeds N]\n"
               "                                              true gain 0.7..1.3, a tissue layer, a bias, the tendon\n"
               "                                              effect, per feedback mode: DIR/robustness.json, .md, .svg\n");
  std::exit(err.empty() ? 0 : 2);
}

long parse_int(const std::string& what, const char* v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*v == '\0' || *end != '\0' || x < lo || x > hi)
    usage(what + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got '" + v + "')");
  return x;
}

// "0.8,1,1.2": each in (0, 10].
std::vector<double> parse_gains(const char* v) {
  std::vector<double> g;
  std::string item;
  std::istringstream in(v);
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !(x > 0.0 && x <= 10.0))
      usage("--gains must be a comma-separated list of true gains in (0, 10] (got '" + std::string(v) + "')");
    g.push_back(x);
  }
  if (g.empty()) usage("--gains needs at least one gain");
  return g;
}

Args parse(int argc, char** argv) {
  Args a;
  if (argc < 2) usage("no command");
  a.cmd = argv[1];
  if (a.cmd == "-h" || a.cmd == "--help" || a.cmd == "help") usage("");
  int i = 2;
  if ((a.cmd == "run" || a.cmd == "montecarlo" || a.cmd == "tune" || a.cmd == "robustness")) {
    if (i >= argc || argv[i][0] == '-') usage(a.cmd + " needs a SCENARIO file");
    a.scenario = argv[i++];
  } else if (a.cmd != "paper") {
    usage("unknown command '" + a.cmd + "'");
  }
  for (; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "-h" || k == "--help") usage("");
    if (i + 1 >= argc) usage("missing value after " + k);
    const char* v = argv[++i];
    if (k == "--out")
      a.out = v;
    else if (k == "--seed")
      a.seed = parse_int("--seed", v, 0, 1L << 40);
    else if (k == "--seeds")
      a.seeds = static_cast<int>(parse_int("--seeds", v, 1, 100000));
    else if (k == "--evaluations")
      a.evaluations = static_cast<int>(parse_int("--evaluations", v, 1, 100000));
    else if (k == "--gains")
      a.gains = parse_gains(v);
    else
      usage("unknown option " + k);
  }
  if ((a.cmd == "run" || a.cmd == "montecarlo" || a.cmd == "tune" || a.cmd == "robustness") && a.out.empty()) usage(a.cmd + " needs --out");
  return a;
}

void make_dir(const std::string& d) {
  std::string cur;
  for (std::size_t p = 0; p <= d.size(); ++p) {
    if (p == d.size() || d[p] == '/') {
      if (!cur.empty() && ::mkdir(cur.c_str(), 0755) != 0 && errno != EEXIST)
        throw std::runtime_error(cur + ": cannot create the output directory");
    }
    if (p < d.size()) cur += d[p];
  }
}

void write_file(const std::string& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
  if (!out) throw std::runtime_error(file + ": cannot write");
}

double mm(double v) { return units::m_to_mm(v); }

void print_run(const char* label, const SimMetrics& m, bool target) {
  if (target)
    std::printf("%-10s target %.3f mm (true %.3f)  %d cycles  %.1f s simulated  violations %d\n", label, mm(m.target_m),
                mm(m.true_target_m), m.cycles, m.duration_s, m.permissibility_violations + m.offset_violations + m.reachability_violations);
  else
    std::printf(
        "%-10s mean %.3f std %.3f max %.3f target %.3f mm | true mean %.3f max %.3f target %.3f | settle %s | "
        "%d cycles %.1f s | violations %d\n",
        label, mm(m.mean_m), mm(m.std_m), mm(m.max_m), mm(m.target_m), mm(m.true_mean_m), mm(m.true_max_m), mm(m.true_target_m),
        m.settle_depth_m < 0 ? "never" : (std::to_string(mm(m.settle_depth_m)).substr(0, 5) + " mm").c_str(), m.cycles, m.duration_s,
        m.permissibility_violations + m.offset_violations + m.reachability_violations);
}

int cmd_run(const Args& a) {
  Scenario sc = load_scenario(a.scenario);
  if (a.seed >= 0) sc.sim.seed = static_cast<std::uint64_t>(a.seed);
  const SimResult r = simulate(sc, true);
  make_dir(a.out);
  write_file(a.out + "/metrics.json", metrics_json(r.metrics, sc.target.enabled));
  write_trajectory_csv(a.out + "/trajectory.csv", r.trajectory);
  r.fbg_reference.save(a.out + "/fbg_reference.csv", sc.sensor);  // the tare, for sensor.reference_file
  if (!sc.target.enabled) {
    const ReferencePath path = sc.build_path();
    std::string ref = "x_mm,y_mm,z_mm\n";
    char buf[96];
    for (std::size_t i = 0; i < path.size(); i += 10) {
      const Eigen::Vector3d& p = path.point(i);
      std::snprintf(buf, sizeof buf, "%.5f,%.5f,%.5f\n", mm(p.x()), mm(p.y()), mm(p.z()));
      ref += buf;
    }
    write_file(a.out + "/reference.csv", ref);
  }
  print_run("run", r.metrics, sc.target.enabled);
  std::printf("wrote %s/metrics.json and %s/trajectory.csv (%zu rows)\n", a.out.c_str(), a.out.c_str(), r.trajectory.size());
  for (const std::string& v : r.violations) std::fprintf(stderr, "pbn-sim: PHYSICS VIOLATION: %s\n", v.c_str());
  if (!r.metrics.physics_ok()) {
    std::fprintf(stderr, "pbn-sim: the run broke its own physics checks (see above)\n");
    return 3;
  }
  return 0;
}

// A progress bar on a terminal; nothing when stderr is redirected.
struct Progress {
  std::mutex m;
  bool tty = ::isatty(2) != 0;
  void operator()(int done, int total) {
    if (!tty) return;
    const std::lock_guard<std::mutex> lock(m);
    const int w = 40, fill = total > 0 ? done * w / total : w;
    std::fprintf(stderr, "\r[%.*s%*s] %d/%d", fill, "########################################", w - fill, "", done, total);
    if (done == total) std::fprintf(stderr, "\n");
  }
};

double summary_mean(const MonteCarloResult& r, const std::string& name) { return r.summary_of(name).mean; }

Scenario paper_scenario(bool nadrc) {
  Scenario s = default_scenario();
  s.run.curvature_feedback = CurvatureFeedback::kPotential;  // Section V: virtual FBG sets at the tip
  if (nadrc) {
    const PbnConfig needle = s.controller.needle;
    s.controller = paper::table4_nadrc();
    s.controller.needle = needle;
  }
  return s;
}

int cmd_paper(const Args& a) {
  const std::string out = a.out.empty() ? "pbn-paper" : a.out;
  struct Row {
    const char* name;
    double paper[4];
  } rows[] = {{"NLGL-LADRC", {0.17, 0.11, 0.42, 0.16}}, {"NLGL-NADRC", {0.26, 0.13, 0.54, 0.32}}};
  std::printf("Section V: Table II path, 1.5 mm / 1.5 mm start, Table IV parameters, %d seeds, 2 pm FBG noise\n", a.seeds);
  std::printf("(pbn: reconstructed tip, as Table III; the true tip in brackets)\n\n");
  std::printf("%-11s %-6s %16s %16s %16s %16s %10s %9s\n", "", "", "mean [mm]", "std [mm]", "max [mm]", "target [mm]", "settle",
              "time [s]");
  JsonWriter json;
  json.begin_object().integer("seeds", a.seeds).begin_object("controllers");
  make_dir(out);
  for (int k = 0; k < 2; ++k) {
    const Scenario sc = paper_scenario(k == 1);
    Progress prog;
    const MonteCarloResult mc = run_montecarlo(sc, a.seeds, 1, 0, std::ref(prog));
    const double pm[4] = {summary_mean(mc, "mean_mm"), summary_mean(mc, "std_mm"), summary_mean(mc, "max_mm"),
                          summary_mean(mc, "target_mm")};
    const double tm[4] = {summary_mean(mc, "true_mean_mm"), std::nan(""), summary_mean(mc, "true_max_mm"),
                          summary_mean(mc, "true_target_mm")};
    std::printf("%-11s %-6s", rows[k].name, "paper");
    for (double v : rows[k].paper) std::printf(" %16.2f", v);
    std::printf("\n%-11s %-6s", "", "pbn");
    for (int i = 0; i < 4; ++i) {
      char buf[32];
      if (std::isfinite(tm[i]))
        std::snprintf(buf, sizeof buf, "%.3f (%.3f)", pm[i], tm[i]);
      else
        std::snprintf(buf, sizeof buf, "%.3f", pm[i]);
      std::printf(" %16s", buf);
    }
    std::printf(" %7.1f mm %9.1f\n", summary_mean(mc, "settle_depth_mm"), summary_mean(mc, "duration_s"));
    if (mc.physics_failures > 0) std::printf("            %d runs broke their physics checks\n", mc.physics_failures);
    json.begin_object(rows[k].name).begin_object("paper");
    json.number("mean_mm", rows[k].paper[0]).number("std_mm", rows[k].paper[1]).number("max_mm", rows[k].paper[2]);
    json.number("target_mm", rows[k].paper[3]).end_object();
    write_montecarlo(json, mc, false, "pbn");
    json.end_object();
  }
  json.end_object().end_object();
  write_file(out + "/paper.json", json.str());
  std::printf("\nwrote %s/paper.json\n", out.c_str());
  return 0;
}

int cmd_montecarlo(const Args& a) {
  const Scenario sc = load_scenario(a.scenario);
  Progress prog;
  const MonteCarloResult mc = run_montecarlo(sc, a.seeds, 1, 0, std::ref(prog));
  make_dir(a.out);
  write_file(a.out + "/summary.json", montecarlo_json(mc, sc.target.enabled));
  std::printf("%s: %d seeds\n", a.scenario.c_str(), a.seeds);
  for (const MetricSummary& s : mc.summary)
    if (std::isfinite(s.mean))
      std::printf("  %-18s mean %8.3f  std %8.3f  min %8.3f  max %8.3f\n", s.name.c_str(), s.mean, s.std, s.min, s.max);
  std::printf("wrote %s/summary.json\n", a.out.c_str());
  if (mc.physics_failures > 0) {
    std::fprintf(stderr, "pbn-sim: %d runs broke their physics checks\n", mc.physics_failures);
    return 3;
  }
  return 0;
}

int cmd_tune(const Args& a) {
  const Scenario sc = load_scenario(a.scenario);
  const int seeds = std::min(a.seeds, 8);
  TuneOptions opt;
  if (!a.gains.empty()) opt.gains = a.gains;
  std::ostringstream gl;
  for (std::size_t k = 0; k < opt.gains.size(); ++k) gl << (k ? ", " : "") << opt.gains[k];
  const std::string gains = gl.str();
  std::printf(
      "tuning %s over %d seeds x true gains {%s}, at most %d evaluations (cost per run: true mean + max error [mm], "
      "penalties for settling after %.0f mm or taking %.1fx the starting time; docs/simulator.md)\n",
      a.scenario.c_str(), seeds, gains.c_str(), a.evaluations, opt.settle_by_mm, opt.slow_factor);
  const bool tty = ::isatty(2) != 0;
  const TuneResult r = tune(
      sc, seeds, a.evaluations,
      [&](int k, double c) {
        if (tty) std::fprintf(stderr, "\r  evaluation %3d  cost %8.3f mm", k, c);
      },
      opt);
  if (tty) std::fprintf(stderr, "\n");
  std::printf("cost %.3f mm -> %.3f mm after %d evaluations\n", r.initial_cost_mm, r.final_cost_mm, r.evaluations);
  for (const std::string& p : r.parameters) std::printf("  %s\n", p.c_str());
  std::string text = "# Tuned by pbn-sim tune from " + a.scenario + " (cost " + std::to_string(r.final_cost_mm) + " mm over " +
                     std::to_string(seeds) + " seeds)\n" + to_toml(r.tuned);
  write_file(a.out, text);
  std::printf("wrote %s\n", a.out.c_str());
  return 0;
}

int cmd_robustness(const Args& a) {
  const Scenario sc = load_scenario(a.scenario);
  if (sc.target.enabled) throw std::runtime_error(a.scenario + ": robustness follows a [path]; target mode is not supported");
  Progress prog;
  const std::vector<RobustnessRow> rows = run_robustness(sc, a.seeds, std::ref(prog));
  make_dir(a.out);
  write_file(a.out + "/robustness.json", robustness_json(rows, a.scenario));
  const std::string table = robustness_table(rows);
  write_file(a.out + "/robustness.md", table);
  write_file(a.out + "/robustness.svg", robustness_svg(rows));
  std::printf(
      "%s: seeds 1-%d, true tip, depth-weighted (docs/metrics.md); mean over the seeds (worst seed) / worst max / mean final [mm]\n\n%s\n",
      a.scenario.c_str(), a.seeds, table.c_str());
  std::printf("wrote %s/robustness.json, robustness.md, robustness.svg\n", a.out.c_str());
  int failures = 0;
  for (const RobustnessRow& r : rows) failures += r.physics_failures;
  if (failures > 0) {
    std::fprintf(stderr, "pbn-sim: %d runs broke their physics checks\n", failures);
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  try {
    if (a.cmd == "run") return cmd_run(a);
    if (a.cmd == "paper") return cmd_paper(a);
    if (a.cmd == "montecarlo") return cmd_montecarlo(a);
    if (a.cmd == "robustness") return cmd_robustness(a);
    return cmd_tune(a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-sim: %s\n", e.what());
    return 1;
  }
}
