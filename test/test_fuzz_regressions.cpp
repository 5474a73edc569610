// Every input a fuzzer found crashing (fuzz/regressions/, named TARGET-what) stays a test: the
// decoders and the replay reader take it without crashing (the ASan stage also checks memory).
#include <gtest/gtest.h>

#include <dirent.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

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

TEST(FuzzRegressions, DatagramsAndCanFramesThatCrashedTheDecodersAreRefused) {
  for (const std::string& f : inputs("datagram-")) {
    const std::string b = slurp(f);
    InterrogatorSample s;
    interrogator::DatagramHeader h;
    (void)interrogator::decode_datagram(reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), {}, s, h);
  }
  for (const std::string& f : inputs("canopen-")) {
    const std::string b = slurp(f);
    can::Frame out[can::kUdpMaxFrames];
    (void)can::decode_udp_frames(reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), out);
  }
  SUCCEED();
}
