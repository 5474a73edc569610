#pragma once
// The bench controller's vocabulary: its states, the operator's commands, the events' severity,
// the tare's hand-over and pbn-controller's exit codes (docs/bench.md).

#include <atomic>
#include <cstdint>
#include <string>

namespace pbn {

/// kRetracting: the needle pulled out to home (RetractProfile), then home again (the tare) and ready.
enum class BenchState : std::uint8_t { kConnect, kHome, kReady, kProgramming, kAdvancing, kHolding, kDone, kFault, kAborted, kRetracting };
const char* to_string(BenchState s) noexcept;
constexpr bool terminal(BenchState s) noexcept { return s == BenchState::kDone || s == BenchState::kFault || s == BenchState::kAborted; }

/// kReset: after a fault whose safe state is confirmed (operator.after_fault = "wait"), clear the
/// drives' faults and enable them again where they stopped, then hold; kResume then continues
/// the insertion from where the needle is (docs/bench.md, "Recovery after a fault").
/// kJog (pbn-controller --drives-only): one segment by a signed distance; kStop ends a
/// commissioning session, or a bench session waiting after "done" (the drives released).
/// kRetract: the needle out to home, the offsets kept while it is in tissue (docs/bench.md).
/// kRetare: in ready, the straight needle's references taken again.
enum class BenchCommand : std::uint8_t { kNone, kStart, kPause, kResume, kAbort, kReset, kJog, kStop, kRetract, kRetare };
/// "start", "pause", "resume", "abort", "reset", "jog", "stop", "retract", "retare" -> the command
/// (kNone for anything else).
BenchCommand parse_command(const char* text) noexcept;
const char* to_string(BenchCommand c) noexcept;

/// A command with its arguments (jog's segment and distance).
struct OperatorCommand {
  BenchCommand command = BenchCommand::kNone;
  int segment = 0;          ///< kJog: 1..4
  double distance_m = 0.0;  ///< kJog: along the insertion, signed [m]
};
/// The largest jog one command may ask for [mm] (the software limits still apply).
constexpr double kMaxJogMm = 200.0;
/// One line from the console or PBN_COMMAND: "start", ..., "jog SEGMENT MM" (MM signed, in mm).
/// A malformed line gives kNone and *error says what is wrong and what is allowed (not for the
/// real-time thread).
OperatorCommand parse_operator_line(const std::string& line, std::string* error);
/// Where a command came from: the console (stdin, signals) is the operator at the bench; LCM is
/// any process that can publish on the multicast group.
enum class CommandSource : std::uint8_t { kConsole, kLcm };
/// A set of commands as bits (lcm.accept_commands).
constexpr std::uint16_t command_bit(BenchCommand c) noexcept { return static_cast<std::uint16_t>(1u << static_cast<unsigned>(c)); }
/// By default LCM may only stop the needle: pause and abort.
constexpr std::uint16_t kDefaultLcmCommands = command_bit(BenchCommand::kPause) | command_bit(BenchCommand::kAbort);
/// A command as the cycle takes it from its mailbox: the command (its source in kFromLcm).
constexpr unsigned kFromLcm = 0x80;
constexpr std::uint8_t pack_command(BenchCommand c, CommandSource from) noexcept {
  return static_cast<std::uint8_t>(static_cast<unsigned>(c) | (from == CommandSource::kLcm ? kFromLcm : 0u));
}
struct TakenCommand {
  BenchCommand command = BenchCommand::kNone;  ///< what the cycle acts on
  BenchCommand refused = BenchCommand::kNone;  ///< one from LCM that lcm_allowed does not list
};
constexpr TakenCommand take_command(unsigned packed, std::uint16_t lcm_allowed) noexcept {
  const auto c = static_cast<BenchCommand>(packed & ~kFromLcm);
  if ((packed & kFromLcm) && c != BenchCommand::kNone && !(lcm_allowed & command_bit(c))) return {BenchCommand::kNone, c};
  return {c, BenchCommand::kNone};
}

/// The command mailbox between any thread and the cycle: the last command posted wins, with its
/// source and arguments in one atomic word (lock-free, for the real-time side).
class CommandMailbox {
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the real-time side takes no lock");

 public:
  void post(const OperatorCommand& c, CommandSource from) noexcept {
    const auto nm = static_cast<std::int64_t>(c.distance_m * 1e9);  // |jog| <= kMaxJogMm: fits 32 bits
    const std::uint64_t word = pack_command(c.command, from) | (static_cast<std::uint64_t>(c.segment & 0xFF) << 8) |
                               (static_cast<std::uint64_t>(static_cast<std::uint32_t>(static_cast<std::int32_t>(nm))) << 32);
    v_.store(word, std::memory_order_release);
  }
  /// The cycle takes what was posted (command kNone when nothing was); packed: pack_command().
  OperatorCommand take(unsigned* packed) noexcept {
    const std::uint64_t w = v_.exchange(0, std::memory_order_acq_rel);
    *packed = static_cast<unsigned>(w & 0xFF);
    OperatorCommand c;
    c.command = static_cast<BenchCommand>(w & 0xFF & ~kFromLcm);
    c.segment = static_cast<int>((w >> 8) & 0xFF);
    c.distance_m = static_cast<double>(static_cast<std::int32_t>(static_cast<std::uint32_t>(w >> 32))) * 1e-9;
    return c;
  }

 private:
  std::atomic<std::uint64_t> v_{0};
};

/// A fault code of a safety rule (the tip off its path, a no-go zone, the command guard, a plan
/// Algorithm 2 refused), not of the hardware: after it the needle may be retracted, not resumed.
bool safety_rule(const char* fault_code) noexcept;

/// An event's severity (event_t.severity on LCM: 0, 1, 2).
enum class Severity : std::int8_t { kInfo = 0, kWarning = 1, kFault = 2 };

/// The tare's mailbox between the real-time cycle and service() (the non-real-time side).
enum class TareState : std::uint8_t {
  kIdle,        ///< no tare (references loaded from a file)
  kCollecting,  ///< the cycle adds samples of the straight needle
  kFull,        ///< enough samples: service() computes the references
  kDone,        ///< the references are ready for the cycle
  kFailed,      ///< no usable sample
};

/// Exit codes of pbn-controller (docs/bench.md).
namespace exit_code {
constexpr int kDone = 0, kError = 1, kConfig = 2, kFaultSafe = 3, kFaultUnconfirmed = 4, kAborted = 5;
/// A terminal state's code once the safe state is confirmed: a fault while a drive was being
/// brought up (boot, configure, start, enable; nothing moved) is a configuration failure.
constexpr int safe_end(BenchState s, bool bring_up_failed) noexcept {
  return s == BenchState::kDone ? kDone : s == BenchState::kAborted ? kAborted : bring_up_failed ? kConfig : kFaultSafe;
}
}  // namespace exit_code

}  // namespace pbn
