#include "pbn/bench/run_record.hpp"

#include <unistd.h>

#include <chrono>
#include <ctime>
#include <fstream>
#include <sstream>

#ifndef PBN_VERSION
#define PBN_VERSION "unknown"
#endif
#ifndef PBN_SOURCE_COMMIT
#define PBN_SOURCE_COMMIT ""
#endif

namespace pbn {

namespace {
std::string file_text(const std::string& path) {
  std::ifstream f(path);
  if (!f) return "";
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

std::string mission_text(const Mission& m) {
  Scenario s;  // the simulated world at its defaults: only the mission differs between two texts
  static_cast<Mission&>(s) = m;
  s.file.clear();
  return to_toml(s);
}

RunRecord make_run_record(const BenchConfig& cfg, const std::string& program) {
  RunRecord r;
  r.program = program + " " + PBN_VERSION;
  r.source = PBN_SOURCE_COMMIT;
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) == 0) r.host = host;
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char when[32];
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &utc);
  r.started_utc = when;
  r.bench_config_file = cfg.file;
  r.bench_config = file_text(cfg.file);
  r.scenario_file = cfg.scenario_file;
  r.scenario = file_text(cfg.scenario_file);
  r.mission = mission_text(cfg.mission);
  r.interrogator_protocol = interrogator::to_string(cfg.interrogator_protocol);
  r.reference_file = cfg.mission.reference_file;
  return r;
}

std::string first_difference(const std::string& logged, const std::string& now) {
  if (logged == now) return "";
  std::istringstream a(logged), b(now);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool ha = static_cast<bool>(std::getline(a, la)), hb = static_cast<bool>(std::getline(b, lb));
    if (!ha && !hb) return "line " + std::to_string(line) + ": the texts differ only in their line ends";
    if (!ha) la = "(end)";
    if (!hb) lb = "(end)";
    if (la != lb) return "line " + std::to_string(line) + ": `" + la + "` in the log, `" + lb + "` in the configuration";
  }
}

}  // namespace pbn
