#pragma once
// The configuration layer's one error: "FILE:LINE:COL: KEY ... allowed [lo, hi]". Scenario files,
// bench configurations and the command lines that point at them all throw it.

#include <stdexcept>

namespace pbn {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace pbn
