#include <gtest/gtest.h>

#include "dvslam/core/log.hpp"
#include "dvslam/core/stats.hpp"

using namespace dvslam::core;

TEST(Stats, Percentiles) {
  std::vector<double> v{5, 1, 4, 2, 3};
  EXPECT_DOUBLE_EQ(median(v), 3.0);
  EXPECT_DOUBLE_EQ(percentile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(percentile(v, 1.0), 5.0);
  EXPECT_DOUBLE_EQ(percentile(v, 0.25), 2.0);
  EXPECT_TRUE(std::isnan(median({})));
}

TEST(Stats, RateMeter) {
  RateMeter m(1'000'000'000);
  for (int i = 0; i <= 10; ++i) m.tick(i * 100'000'000LL);  // 10 Hz for 1 s
  EXPECT_NEAR(m.rate_hz(1'000'000'000LL), 10.0, 1e-6);
  EXPECT_NEAR(m.rate_hz(5'000'000'000LL), 0.0, 1e-12);  // window emptied
}

TEST(Log, RateLimiterSuppressesWithinPeriod) {
  RateLimitedLog r(1.0);
  unsigned long long sup = 99;
  EXPECT_TRUE(r.should_log("nan", 0, sup));
  EXPECT_EQ(sup, 0u);
  EXPECT_FALSE(r.should_log("nan", 100, sup));
  EXPECT_FALSE(r.should_log("nan", 200, sup));
  EXPECT_TRUE(r.should_log("size", 300, sup));  // another kind is independent
  EXPECT_TRUE(r.should_log("nan", 1'000'000'001, sup));
  EXPECT_EQ(sup, 2u);
  EXPECT_THROW(set_log_level("loud"), std::invalid_argument);
  EXPECT_NO_THROW(set_log_level("warn"));
}
