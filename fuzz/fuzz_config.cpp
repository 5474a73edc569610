// libFuzzer target: the scenario parser and the bench configuration parser (strict TOML with
// ranges). Every input either parses to a validated configuration or throws ConfigError /
// std::invalid_argument with a message; nothing else may escape, nothing may crash.
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "pbn/bench/bench_config.hpp"
#include "pbn/config/scenario.hpp"

#ifndef PBN_SOURCE_DIR
#define PBN_SOURCE_DIR "."
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const bool bench = text.find("scenario") != std::string::npos;
  try {
    if (bench) {
      (void)pbn::parse_bench_config(text, "fuzz.toml", PBN_SOURCE_DIR "/config");
    } else {
      (void)pbn::parse_scenario(text, "fuzz.toml", PBN_SOURCE_DIR "/scenarios");
    }
  } catch (const pbn::ConfigError& e) {
    if (std::string(e.what()).empty()) std::abort();
  } catch (const std::invalid_argument& e) {
    if (std::string(e.what()).empty()) std::abort();
  } catch (const std::runtime_error& e) {  // a referenced file that does not exist
    if (std::string(e.what()).empty()) std::abort();
  }
  return 0;
}
