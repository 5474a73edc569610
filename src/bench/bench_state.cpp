#include "pbn/bench/bench_state.hpp"

#include <cstring>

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
  }
  return "?";
}

BenchCommand parse_command(const char* t) noexcept {
  if (std::strcmp(t, "start") == 0) return BenchCommand::kStart;
  if (std::strcmp(t, "pause") == 0) return BenchCommand::kPause;
  if (std::strcmp(t, "resume") == 0) return BenchCommand::kResume;
  if (std::strcmp(t, "abort") == 0) return BenchCommand::kAbort;
  if (std::strcmp(t, "reset") == 0) return BenchCommand::kReset;
  return BenchCommand::kNone;
}

}  // namespace pbn
