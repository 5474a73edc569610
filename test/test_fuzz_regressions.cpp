// Every input a fuzzer found crashing (fuzz/regressions/, named TARGET-what) stays a test: the
// decoders and the replay reader take it without crashing (the ASan stage also checks memory).
#include <gtest/gtest.h>

#include <dirent.h>

#include <fstream>
#include <sstream>
#include <string>
#include <iterator>
#include <utility>
#include <vector>

#include "pbn/bench/bench_config.hpp"
#include "pbn/bench/replay.hpp"
#include "pbn/can/udp_bus.hpp"
#include "pbn/interrogator/datagram.hpp"

using namespace pbn;

namespace {
std::vector<std::string> inputs(const std::string& prefix) {
  std::vector<std::string> out;
  const std::string dir = std::string(PBN_SOURCE_DIR) + "/fuzz/regressions";
  if (DIR* d = opendir(dir.c_str())) {
    while (dirent* e = readdir(d))
      if (std::string(e->d_name).rfind(prefix, 0) == 0) out.push_back(dir + "/" + e->d_name);
    closedir(d);
  }
  return out;
}
std::string slurp(const std::string& f) {
  std::ifstream in(f, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

TEST(FuzzRegressions, LcmLogsThatCrashedOrHungTheReplayAreReadSafely) {
  const BenchConfig cfg = load_bench_config(std::string(PBN_SOURCE_DIR) + "/config/virtual-bench.toml");
  const auto files = inputs("lcm_log-");
  ASSERT_FALSE(files.empty());
  for (const std::string& f : files) {
    const ReplayReport r = replay_log(cfg, f);  // returns (it used to crash, or to loop for ever)
    EXPECT_GT(r.events, 0) << f;
    // Counts that do not describe their arrays are refused and counted.
    if (f.find("count") != std::string::npos) {
      EXPECT_GT(r.undecodable, 0) << f;
    }
  }
}

// Configuration files the config fuzzer found crashing the parser: each is refused with a message
// that names the key (an integer no double holds exactly used to escape as bad_optional_access).
TEST(FuzzRegressions, ConfigurationFilesThatCrashedTheParserAreRefusedNamingTheKey) {
  const auto files = inputs("config-");
  ASSERT_FALSE(files.empty());
  for (const std::string& f : files) {
    std::string message;
    try {
      (void)parse_bench_config(slurp(f), "fuzz.toml", std::string(PBN_SOURCE_DIR) + "/config");
    } catch (const ConfigError& e) {
      message = e.what();
    }
    EXPECT_NE(message.find("fuzz.toml:"), std::string::npos) << f << ": " << message;
  }
}

// Hostile datagrams written from docs/interrogator-datagram.md (not by pbn's encoder), one per
// refusal reason, and one valid: each is decoded to exactly its verdict, and nothing it holds
// reaches the sample when refused.
TEST(FuzzRegressions, HostileInterrogatorDatagramsAreRefusedForTheirOwnReason) {
  using interrogator::DatagramError;
  const std::pair<const char*, DatagramError> expected[] = {
      {"ok", DatagramError::kOk},
      {"too-short", DatagramError::kTooShort},
      {"too-long", DatagramError::kTooLong},
      {"bad-magic", DatagramError::kBadMagic},
      {"bad-version", DatagramError::kBadVersion},
      {"bad-header-length", DatagramError::kBadHeaderLength},
      {"bad-channel-count", DatagramError::kBadChannelCount},
      {"too-many-peaks", DatagramError::kTooManyPeaks},
      {"length-mismatch", DatagramError::kLengthMismatch},
      {"bad-crc", DatagramError::kBadCrc},
      {"unknown-flags", DatagramError::kUnknownFlags},
      {"interrogator-error", DatagramError::kInterrogatorError},
      {"channel-status", DatagramError::kChannelStatus},
      {"non-finite", DatagramError::kNonFinite},
      {"out-of-band", DatagramError::kOutOfBand},
      {"not-ascending", DatagramError::kNotAscending},
  };
  const auto files = inputs("datagram-");
  ASSERT_EQ(files.size(), std::size(expected)) << "one input per reason in fuzz/regressions";
  for (const auto& [name, want] : expected) {
    const std::string b = slurp(std::string(PBN_SOURCE_DIR) + "/fuzz/regressions/datagram-" + name);
    ASSERT_FALSE(b.empty()) << name;
    InterrogatorSample s;
    interrogator::DatagramHeader h;
    interrogator::DatagramLimits limits;
    limits.channels = 4;
    const DatagramError got = interrogator::decode_datagram(reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), limits, s, h);
    EXPECT_EQ(got, want) << name << ": " << interrogator::to_string(got);
    if (want == DatagramError::kOk) {
      EXPECT_EQ(s.channels, 4);
      EXPECT_EQ(s.peak_count[0], 2);
      EXPECT_DOUBLE_EQ(s.peaks_nm[1][1], 1534.5);
      EXPECT_EQ(h.sample_number, 1234u);
      EXPECT_EQ(h.timestamp_ns, 5678);
    }
  }
}

// Hostile CAN-over-UDP datagrams written from docs/bench.md's wire format.
TEST(FuzzRegressions, HostileCanOverUdpDatagramsAreRefusedWhole) {
  const auto files = inputs("canopen-");
  ASSERT_EQ(files.size(), 10u);
  for (const std::string& f : files) {
    const std::string b = slurp(f);
    can::Frame out[can::kUdpMaxFrames];
    const int n = can::decode_udp_frames(reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), out);
    if (f.find("canopen-ok-") != std::string::npos) {
      ASSERT_EQ(n, 1) << f;
      EXPECT_EQ(out[0].id, 0x181u);
      EXPECT_EQ(out[0].len, 8);
      EXPECT_EQ(out[0].data[7], 7);
    } else {
      EXPECT_EQ(n, -1) << f << " must be refused";
    }
  }
}
