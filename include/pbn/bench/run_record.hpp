#pragma once
// A bench run's record: the first message of its LCM log (PBN_RUN_RECORD, run_record_t). It
// holds what ran (program, version, source commit), where (host, time), and with what: both
// configuration files' text and the mission as pbn read it. --replay compares that mission with
// the configuration it is given and refuses a log recorded with another one (docs/bench.md).
// Not for the real-time thread.

#include <string>

#include "pbn/bench/bench_config.hpp"

namespace pbn {

struct RunRecord {
  std::string program, source, host, started_utc;
  std::string bench_config_file, bench_config, scenario_file, scenario;
  std::string mission;  ///< mission_text() of the mission the controller runs
  std::string interrogator_protocol, reference_file;
};

/// The mission as one canonical TOML text (every key, as parsed, feedback mapping included):
/// two missions with the same text make the same decisions.
std::string mission_text(const Mission& m);
/// This run's record: the two files' text as they are on disk now, this host, this build.
RunRecord make_run_record(const BenchConfig& cfg, const std::string& program);
/// "" when the texts are equal; otherwise where they first differ:
/// "line N: `LOGGED` in the log, `NOW` in the configuration".
std::string first_difference(const std::string& logged, const std::string& now);

}  // namespace pbn
