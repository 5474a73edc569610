// The simulator's random numbers (pbn::Rng): the generator against its authors' algorithm, the
// normal method against the normal distribution.
#include "pbn/random.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace pbn {
namespace {

// The first outputs of the reference C code (prng.di.unimi.it): splitmix64 from 0, and
// xoshiro256++ from the state {1, 2, 3, 4} and from seed 1 through splitmix64 (computed with an
// independent transcription of both).
TEST(Random, TheGeneratorsReproduceTheirReferenceOutputs) {
  std::uint64_t x = 0;
  EXPECT_EQ(Rng::splitmix64(x), 0xe220a8397b1dcdafULL);
  EXPECT_EQ(Rng::splitmix64(x), 0x6e789e6aa1b965f4ULL);
  Rng r(1);
  EXPECT_EQ(r(), 0xcfc5d07f6f03c29bULL);
  EXPECT_EQ(r(), 0xbf424132963fe08dULL);
  EXPECT_EQ(r(), 0x19a37d5757aaf520ULL);
  Rng a(7), b(7), c(8);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(a(), b()) << "the same seed, the same numbers";
  EXPECT_NE(a(), c());
}

TEST(Random, UniformIsOnTheHalfOpenUnitIntervalWithTheRightMoments) {
  Rng r(3);
  const int n = 1000000;
  double sum = 0.0, sum2 = 0.0, lo = 1.0, hi = 0.0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_TRUE(u >= 0.0 && u < 1.0);
    sum += u, sum2 += u * u, lo = std::min(lo, u), hi = std::max(hi, u);
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.5, 5 * std::sqrt(1.0 / 12.0 / n));
  EXPECT_NEAR(var, 1.0 / 12.0, 5e-4);
  EXPECT_LT(lo, 1e-5);
  EXPECT_GT(hi, 1.0 - 1e-5);
}

double phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Two million normals: the moments to four, the tails (beyond the ziggurat's base at 3.44 too),
// and the Kolmogorov-Smirnov distance to Phi. Each bound is about five standard errors: a
// sampler without its tail, with a wrong wedge test or a correlated layer fails.
TEST(Random, NormalHasTheNormalsMomentsTailsAndDistribution) {
  Rng r(11);
  const int n = 2000000;
  std::vector<double> v(n);
  double m1 = 0.0, m2 = 0.0, m3 = 0.0, m4 = 0.0;
  int beyond3 = 0, beyond_base = 0, beyond4 = 0, neg_tail = 0;
  for (double& x : v) {
    x = r.normal();
    m1 += x, m2 += x * x, m3 += x * x * x, m4 += x * x * x * x;
    beyond3 += std::abs(x) > 3.0;
    beyond_base += std::abs(x) > 3.442619855899;
    beyond4 += std::abs(x) > 4.0;
    neg_tail += x < -3.442619855899;
  }
  m1 /= n, m2 /= n, m3 /= n, m4 /= n;
  EXPECT_NEAR(m1, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(m2, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(m3, 0.0, 5.0 * std::sqrt(15.0 / n));
  EXPECT_NEAR(m4, 3.0, 5.0 * std::sqrt(96.0 / n));
  auto expect_count = [n](int got, double p, const char* what) {
    const double mu = n * p;
    EXPECT_NEAR(got, mu, 5.0 * std::sqrt(mu) + 1.0) << what;
  };
  expect_count(beyond3, 2.0 * phi(-3.0), "|x| > 3");
  expect_count(beyond_base, 2.0 * phi(-3.442619855899), "|x| > R (the tail)");
  expect_count(beyond4, 2.0 * phi(-4.0), "|x| > 4");
  expect_count(neg_tail, phi(-3.442619855899), "x < -R (the tail's sign)");
  std::sort(v.begin(), v.end());
  double d = 0.0;
  for (int i = 0; i < n; i += 7) {  // every 7th order statistic: the KS distance to 1e-6
    const double F = phi(v[static_cast<std::size_t>(i)]);
    d = std::max({d, std::abs(F - static_cast<double>(i) / n), std::abs(F - static_cast<double>(i + 1) / n)});
  }
  EXPECT_LT(d, 1.63 / std::sqrt(n)) << "Kolmogorov-Smirnov at the 1 % level";
  Rng s(11);
  EXPECT_DOUBLE_EQ(s.normal(2.0, 0.5), 2.0 + 0.5 * Rng(11).normal());
}

// <random>'s distributions take the generator (the Poisson count of spurious peaks does).
TEST(Random, StandardDistributionsAcceptTheGenerator) {
  Rng r(5);
  std::poisson_distribution<int> p(3.0);
  double sum = 0.0;
  for (int i = 0; i < 100000; ++i) sum += p(r);
  EXPECT_NEAR(sum / 100000, 3.0, 5.0 * std::sqrt(3.0 / 100000));
}

}  // namespace
}  // namespace pbn
