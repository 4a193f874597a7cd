// Issue #6's offline figure: stereo SLAM through the whole visual pipeline (renderer → front-end →
// SlamPipeline) on the default synthetic world, two laps, no loop closure (no place source): EKF and
// ASVSF position RMSE ≤ 0.15 m, with the offline runner's defaults.
#include <gtest/gtest.h>

#include <cstdio>

#include "dvslam/offline/offline_run.hpp"

using namespace dvslam;

TEST(OfflineAccuracy, TwoLapsOfTheDefaultWorldEkfAndAsvsfWithinBound) {
  offline::OfflineOptions o;
  o.filters = {"ekf", "asvsf"};
  o.laps = 2;
  // The offline defaults keep every archived landmark (see default_pipeline_options): with the
  // deployments' map-point culling the ASVSF measured 0.369 m here.
  EXPECT_EQ(o.pipeline.archive_min_observations, 0u);
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 2u);
  EXPECT_GT(res->frontend.size(), 1500u);  // two laps of office_loop at 10 Hz
  EXPECT_EQ(res->place_matches, 0u);
  for (const auto& f : res->filters) {
    std::printf("[offline] %s: position RMSE %.4f m, ATE %.4f m, %zu frames, %llu culled\n", f.filter.c_str(),
                f.metrics.rmse_position, f.metrics.ate_position_rmse, f.frames.size(),
                static_cast<unsigned long long>(f.counters.culled));
    EXPECT_EQ(f.counters.culled, 0u) << f.filter;
    EXPECT_EQ(f.frames.size(), res->frontend.size()) << f.filter;
    EXPECT_LE(f.metrics.rmse_position, 0.15) << f.filter;
  }
}
