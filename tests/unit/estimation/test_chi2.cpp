#include <gtest/gtest.h>

#include <cmath>

#include "dvslam/estimation/chi2.hpp"

using namespace dvslam::estimation;

TEST(Chi2, QuantilesMatchTables) {
  // Standard table values.
  EXPECT_NEAR(chi2_quantile(0.95, 1), 3.841459, 1e-5);
  EXPECT_NEAR(chi2_quantile(0.95, 2), 5.991465, 1e-5);
  EXPECT_NEAR(chi2_quantile(0.999, 3), 16.266236, 1e-5);
  EXPECT_NEAR(chi2_quantile(0.999, 2), 13.815511, 1e-5);
  EXPECT_NEAR(chi2_quantile(0.025, 150), 117.9845, 1e-3);
  EXPECT_NEAR(chi2_quantile(0.975, 150), 185.8004, 1e-3);
  EXPECT_NEAR(chi2_cdf(chi2_quantile(0.3, 7.5), 7.5), 0.3, 1e-10);
  EXPECT_TRUE(std::isnan(chi2_quantile(1.5, 3)));
}
