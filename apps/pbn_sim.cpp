// pbn-sim: the closed-loop simulator's command line.
//   pbn-sim run SCENARIO --out DIR [--seed N]
//   pbn-sim paper [--seeds N] [--out DIR]
//   pbn-sim montecarlo SCENARIO --seeds N --out DIR
//   pbn-sim tune SCENARIO --out FILE [--seeds N] [--evaluations N]
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "pbn/sim/simulator.hpp"
#include "pbn/units.hpp"

namespace {

using namespace pbn;

struct Args {
  std::string cmd, scenario, out;
  long seed = -1;
  int seeds = 20;
  int evaluations = 60;
  std::string paper_dir;
};

[[noreturn]] void usage(const std::string& err) {
  std::FILE* f = err.empty() ? stdout : stderr;
  if (!err.empty()) std::fprintf(stderr, "pbn-sim: %s\n", err.c_str());
  std::fprintf(f,
               "usage:\n"
               "  pbn-sim run SCENARIO --out DIR [--seed N]   one run: DIR/metrics.json, DIR/trajectory.csv\n"
               "  pbn-sim paper [--seeds N] [--out DIR] [--scenarios DIR]\n"
               "                                              Section V: LADRC and NADRC beside Table III\n"
               "  pbn-sim montecarlo SCENARIO --seeds N --out DIR\n"
               "                                              seeds 1..N on all cores: DIR/summary.json\n"
               "  pbn-sim tune SCENARIO --out FILE [--seeds N] [--evaluations N]\n"
               "                                              NLopt over r, kp, w0 (or the NADRC gains), m >= 5 mm\n");
  std::exit(err.empty() ? 0 : 2);
}

long parse_int(const std::string& what, const char* v, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*v == '\0' || *end != '\0' || x < lo || x > hi)
    usage(what + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got '" + v + "')");
  return x;
}

Args parse(int argc, char** argv) {
  Args a;
  if (argc < 2) usage("no command");
  a.cmd = argv[1];
  if (a.cmd == "-h" || a.cmd == "--help" || a.cmd == "help") usage("");
  int i = 2;
  if ((a.cmd == "run" || a.cmd == "montecarlo" || a.cmd == "tune")) {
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
    if (k == "--out") a.out = v;
    else if (k == "--seed") a.seed = parse_int("--seed", v, 0, 1L << 40);
    else if (k == "--seeds") a.seeds = static_cast<int>(parse_int("--seeds", v, 1, 100000));
    else if (k == "--evaluations") a.evaluations = static_cast<int>(parse_int("--evaluations", v, 1, 100000));
    else if (k == "--scenarios") a.paper_dir = v;
    else usage("unknown option " + k);
  }
  if ((a.cmd == "run" || a.cmd == "montecarlo" || a.cmd == "tune") && a.out.empty()) usage(a.cmd + " needs --out");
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
                mm(m.true_target_m), m.cycles, m.duration_s,
                m.permissibility_violations + m.offset_violations + m.reachability_violations);
  else
    std::printf("%-10s mean %.3f std %.3f max %.3f target %.3f mm | true mean %.3f max %.3f target %.3f | settle %s | "
                "%d cycles %.1f s | violations %d\n",
                label, mm(m.mean_m), mm(m.std_m), mm(m.max_m), mm(m.target_m), mm(m.true_mean_m), mm(m.true_max_m),
                mm(m.true_target_m), m.settle_depth_m < 0 ? "never" : (std::to_string(mm(m.settle_depth_m)).substr(0, 5) + " mm").c_str(),
                m.cycles, m.duration_s, m.permissibility_violations + m.offset_violations + m.reachability_violations);
}

int cmd_run(const Args& a) {
  Scenario sc = load_scenario(a.scenario);
  if (a.seed >= 0) sc.run.seed = static_cast<std::uint64_t>(a.seed);
  const SimResult r = simulate(sc, true);
  make_dir(a.out);
  write_file(a.out + "/metrics.json", metrics_json(r.metrics, sc.target.enabled));
  write_file(a.out + "/trajectory.csv", trajectory_csv(r.trajectory));
  print_run("run", r.metrics, sc.target.enabled);
  std::printf("wrote %s/metrics.json and %s/trajectory.csv (%zu rows)\n", a.out.c_str(), a.out.c_str(), r.trajectory.size());
  for (const std::string& v : r.violations) std::fprintf(stderr, "pbn-sim: PHYSICS VIOLATION: %s\n", v.c_str());
  if (!r.metrics.physics_ok()) {
    std::fprintf(stderr, "pbn-sim: the run broke its own physics checks (see above)\n");
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  try {
    if (a.cmd == "run") return cmd_run(a);
    usage("command '" + a.cmd + "' is not built yet");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-sim: %s\n", e.what());
    return 1;
  }
}
