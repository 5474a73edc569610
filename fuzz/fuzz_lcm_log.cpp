// libFuzzer target: the replay mode's LCM log reader (liblcm's event log parser, then pbn's
// decoding of fbg_reference_t, fbg_peaks_t and controller_state_t and the replay itself).
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "pbn/bench/replay.hpp"

#ifndef PBN_SOURCE_DIR
#define PBN_SOURCE_DIR "."
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const pbn::BenchConfig cfg = pbn::load_bench_config(PBN_SOURCE_DIR "/config/virtual-bench.toml");
  static const std::string file = "/tmp/pbn-fuzz-" + std::to_string(getpid()) + ".lcmlog";
  FILE* f = std::fopen(file.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    (void)pbn::replay_log(cfg, file);
  } catch (const std::runtime_error&) {
  }
  return 0;
}
