#include "pbn/bench/bench_state.hpp"

#include <cmath>
#include <cstring>
#include <sstream>

#include "pbn/needle/pbn_model.hpp"
#include "pbn/units.hpp"

namespace pbn {

const char* to_string(BenchState s) noexcept {
  switch (s) {
    case BenchState::kConnect: return "connect";
    case BenchState::kHome: return "home";
    case BenchState::kReady: return "ready";
    case BenchState::kProgramming: return "programming";
    case BenchState::kAdvancing: return "advancing";
    case BenchState::kHolding: return "holding";
    case BenchState::kDone: return "done";
    case BenchState::kFault: return "fault";
    case BenchState::kAborted: return "aborted";
    case BenchState::kRetracting: return "retracting";
  }
  return "?";
}

const char* to_string(BenchCommand c) noexcept {
  switch (c) {
    case BenchCommand::kNone: return "none";
    case BenchCommand::kStart: return "start";
    case BenchCommand::kPause: return "pause";
    case BenchCommand::kResume: return "resume";
    case BenchCommand::kAbort: return "abort";
    case BenchCommand::kReset: return "reset";
    case BenchCommand::kJog: return "jog";
    case BenchCommand::kStop: return "stop";
    case BenchCommand::kRetract: return "retract";
    case BenchCommand::kRetare: return "retare";
  }
  return "?";
}

BenchCommand parse_command(const char* t) noexcept {
  if (std::strcmp(t, "start") == 0) return BenchCommand::kStart;
  if (std::strcmp(t, "pause") == 0) return BenchCommand::kPause;
  if (std::strcmp(t, "resume") == 0) return BenchCommand::kResume;
  if (std::strcmp(t, "abort") == 0) return BenchCommand::kAbort;
  if (std::strcmp(t, "reset") == 0) return BenchCommand::kReset;
  if (std::strcmp(t, "jog") == 0) return BenchCommand::kJog;
  if (std::strcmp(t, "stop") == 0) return BenchCommand::kStop;
  if (std::strcmp(t, "retract") == 0) return BenchCommand::kRetract;
  if (std::strcmp(t, "retare") == 0) return BenchCommand::kRetare;
  return BenchCommand::kNone;
}

OperatorCommand parse_operator_line(const std::string& line, std::string* error) {
  std::istringstream in(line);
  std::string word, extra;
  OperatorCommand c;
  if (!(in >> word)) {
    *error = "an empty command";
    return c;
  }
  const BenchCommand cmd = parse_command(word.c_str());
  if (cmd == BenchCommand::kNone) {
    *error = "unknown command '" + word + "' (start, pause, resume, abort, reset, retract, retare, jog SEGMENT MM, stop)";
    return c;
  }
  if (cmd == BenchCommand::kJog) {
    double segment = 0.0, mm = 0.0;
    if (!(in >> segment >> mm) || (in >> extra) || segment != std::floor(segment) || segment < 1 || segment > kSegments ||
        !std::isfinite(mm) || std::abs(mm) > kMaxJogMm || mm == 0.0) {
      *error = "'" + line + "': jog SEGMENT MM, SEGMENT 1.." + std::to_string(kSegments) + ", MM non-zero within +-" +
               std::to_string(static_cast<int>(kMaxJogMm)) + " (mm along the insertion)";
      return c;
    }
    c.segment = static_cast<int>(segment);
    c.distance_m = units::mm_to_m(mm);
  } else if (in >> extra) {
    *error = "'" + line + "': " + word + " takes no argument";
    return c;
  }
  c.command = cmd;
  return c;
}

}  // namespace pbn
