#pragma once
// Replay: a logged bench run's interrogator samples (PBN_FBG_PEAKS, with the segment depths the
// pipeline was given), its reference wavelengths and the inputs of every controller decision
// (PBN_CONTROLLER: the offsets a command started from, the achieved input of each observer
// update) are fed back through a fresh SensingPipeline and Controller. Every decision (c^d of
// each guidance step, the feedback c and o^d of each command, the ESO state after each update)
// is recomputed and compared with the log.

#include <string>

#include "pbn/bench/bench_config.hpp"

namespace pbn {

struct ReplayReport {
  long events = 0, samples = 0, guides = 0, commands = 0, observes = 0, advances = 0, undecodable = 0;
  long decision_mismatches = 0;  ///< the cycle ended (or went on) where the logged run did not
  double max_cd_diff = 0.0, max_c_diff = 0.0, max_od_diff = 0.0, max_u_diff = 0.0, max_zeta_diff = 0.0;
  double max_aim_diff = 0.0;  ///< target mode: the point steered to, predicted again from the logged reading [m]
  bool reproduced = false;    ///< every decision the same, every value within 1e-9, at least one guidance step
  std::string record;         ///< the run record's program, host and time ("" when the log has none)
  std::string summary;
};

/// Throws std::runtime_error naming the file when it cannot be read, and when its run record
/// (PBN_RUN_RECORD) says it was recorded with another mission (naming the first differing line).
/// A log without a record (recorded before pbn logged one) is replayed, and the summary says so.
ReplayReport replay_log(const BenchConfig& cfg, const std::string& log_file);

}  // namespace pbn
