// append_general writes what printf's "%.<precision>g" writes, character for character: the
// trajectory CSV's text did not change when it stopped calling std::to_chars (issue 14).
#include "pbn/number_format.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

using pbn::append_general;

namespace {

std::string printf_g(double v, int precision) {
  char b[512];
  std::snprintf(b, sizeof b, "%.*g", precision, v);
  return b;
}

std::string ours(double v, int precision) {
  std::string s = "x";  // appended to, not replaced
  append_general(s, v, precision);
  return s.substr(1);
}

// Counts the values where append_general and printf disagree (and reports the first few).
int mismatches(double v, int precision) {
  const std::string want = printf_g(v, precision), got = ours(v, precision);
  if (want == got) return 0;
  ADD_FAILURE() << "%." << precision << "g of " << printf_g(v, 17) << ": printf '" << want << "', append_general '" << got << "'";
  return 1;
}

}  // namespace

TEST(NumberFormat, TheCsvsNumbersAreWrittenAsPrintfWritesThem) {
  for (const double v : {0.0, -0.0, 1.0, -1.0, 0.5, 123.4567, 1234567.0, 12345678.0, 9.9999995, 9.99999949, 0.0001, 0.00001234, 1e-5,
                         99999.99, 1e100, 1e-100, 0.1 + 0.2, 178.00000000000003, -0.000123456789})
    for (int precision = 0; precision <= 17; ++precision) EXPECT_EQ(mismatches(v, precision), 0);
  EXPECT_EQ(ours(INFINITY, 7), "inf");
  EXPECT_EQ(ours(-INFINITY, 7), "-inf");
  EXPECT_EQ(ours(std::nan(""), 7), "nan");
  EXPECT_EQ(ours(0.1234567890, 7), "0.1234568");
  EXPECT_EQ(ours(-2.5e-7, 6), "-2.5e-07");
  EXPECT_EQ(ours(9.9999996, 7), "10");
  EXPECT_EQ(ours(999999.96, 7), "1000000");
  EXPECT_EQ(ours(9999999.6, 7), "1e+07");
  EXPECT_EQ(ours(1.5e123, 3), "1.5e+123");
}

// Two million values across 60 decades, both signs, precisions 1 to 10.
TEST(NumberFormat, RandomValuesOfEveryMagnitudeMatchPrintf) {
  std::mt19937_64 gen(14);
  std::uniform_real_distribution<double> decade(-30.0, 30.0), unit(0.0, 1.0);
  int bad = 0;
  for (int i = 0; i < 2000000 && bad < 10; ++i) {
    const double v = (gen() & 1 ? -1.0 : 1.0) * std::pow(10.0, decade(gen));
    bad += mismatches(v, 1 + static_cast<int>(gen() % 10));
  }
  // And the CSV's own range: millimetres and curvatures to 7 and 6 digits.
  for (int i = 0; i < 1000000 && bad < 10; ++i) {
    const double v = (unit(gen) - 0.5) * 400.0;
    bad += mismatches(v, 7) + mismatches(v, 6);
  }
  EXPECT_EQ(bad, 0);
}

// The values where a rounding is decided by a last bit: decimals with one digit more than the
// precision that end in 5 (the halves), the doubles beside them, and the powers of ten and their
// neighbours, where the exponent and the notation change.
TEST(NumberFormat, HalvesAndPowersOfTenAndTheDoublesBesideThemMatchPrintf) {
  std::mt19937_64 gen(15);
  int bad = 0;
  for (int precision = 1; precision <= 9 && bad < 10; ++precision) {
    for (int i = 0; i < 40000 && bad < 10; ++i) {
      // A (precision + 1)-digit decimal ending in 5, at a random decade.
      const long long lo = static_cast<long long>(std::pow(10.0, precision)), digits = lo + static_cast<long long>(gen() % (9 * lo));
      const int exponent = static_cast<int>(gen() % 40) - 20;
      char text[64];
      std::snprintf(text, sizeof text, "%lld5e%d", digits / 10, exponent);
      const double half = std::strtod(text, nullptr);
      for (const double v :
           {half, std::nextafter(half, 0.0), std::nextafter(half, INFINITY), std::nextafter(std::nextafter(half, 0.0), 0.0)})
        bad += mismatches(v, precision) + mismatches(-v, precision);
    }
    for (int e = -40; e <= 40; ++e) {
      const double p = std::pow(10.0, e);
      for (const double v : {p, std::nextafter(p, 0.0), std::nextafter(p, INFINITY), p * (1 - 4e-10), p * (1 + 4e-10), p * (1 - 5e-8)})
        bad += mismatches(v, precision);
    }
  }
  EXPECT_EQ(bad, 0);
}
