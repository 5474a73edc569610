#pragma once
// Helpers shared by pbn's tests.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdio>
#include <random>
#include <string>

namespace pbn::test {

/// max |a - b| over all entries.
template <typename A, typename B>
double max_abs_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

inline Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

/// A number in scientific notation, for RecordProperty.
inline std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

/// The message of the exception `expr` throws ("" when it throws none).
#define PBN_THROWN_MESSAGE(expr)        \
  [&]() -> std::string {                \
    try {                               \
      expr;                             \
    } catch (const std::exception& e) { \
      return e.what();                  \
    }                                   \
    return "";                          \
  }()
/// `expr` throws, and its message contains `text`.
#define EXPECT_THROW_MSG(expr, text) EXPECT_NE(PBN_THROWN_MESSAGE(expr).find(text), std::string::npos) << PBN_THROWN_MESSAGE(expr)

}  // namespace pbn::test
