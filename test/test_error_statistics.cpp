// Table III's error statistics along the insertion (docs/metrics.md).
#include "pbn/error_statistics.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace pbn {
namespace {

TEST(ErrorStatistics, AProgrammingPauseCountsOnceInTheDepthWeightedFiguresAndManyTimesInTheTimeWeighted) {
  // An insertion from 20 to 40 mm at 0.02 mm per sample with a 0.1 mm error, and a pause at 30 mm
  // where 2000 samples read 0.3 mm (the tip stands still while it is programmed).
  InsertionErrorStats s(0.020);
  for (int i = 0; i <= 500; ++i) s.add(0.020 + i * 0.02e-3, 0.1e-3);
  for (int i = 0; i < 2000; ++i) s.add(0.030, 0.3e-3);
  for (int i = 1; i <= 500; ++i) s.add(0.030 + i * 0.02e-3, 0.1e-3);
  const ErrorSummary d = s.depth_weighted(), t = s.time_weighted();
  EXPECT_EQ(d.samples, 201);  // one per 0.1 mm over 20 mm, both ends included
  EXPECT_NEAR(d.mean_m, 0.1e-3, 0.002e-3);
  EXPECT_GT(t.mean_m, 0.2e-3);  // two thirds of the samples are the pause's
  EXPECT_EQ(t.samples, 3001);
  EXPECT_DOUBLE_EQ(d.max_m, 0.3e-3);  // a maximum is over every sample: the pause's error counts
  EXPECT_DOUBLE_EQ(t.max_m, 0.3e-3);
}

TEST(ErrorStatistics, AStopAHairShortOfTheWindowBelongsToIt) {
  InsertionErrorStats s(0.020);
  s.add(0.0199999999999, 0.5e-3);  // 19.9999999999 mm: the stop at 20 mm
  s.add(0.0199, 9.0e-3);           // 19.9 mm: before the window
  EXPECT_EQ(s.depth_weighted().samples, 1);
  EXPECT_DOUBLE_EQ(s.depth_weighted().max_m, 0.5e-3);
}

TEST(ErrorStatistics, NonFiniteSamplesAreIgnoredAndAnEmptyWindowReadsZero) {
  InsertionErrorStats s(0.020);
  s.add(0.030, std::numeric_limits<double>::quiet_NaN());
  s.add(std::numeric_limits<double>::infinity(), 1e-3);
  EXPECT_EQ(s.depth_weighted().samples, 0);
  EXPECT_EQ(s.time_weighted().samples, 0);
  EXPECT_EQ(s.depth_weighted().mean_m, 0.0);
  s.reset(0.0);
  s.add(0.001, 1e-3);
  EXPECT_EQ(s.depth_weighted().samples, 1);
}

}  // namespace
}  // namespace pbn
