// Issue #6's offline figure: stereo SLAM through the whole visual pipeline (renderer → front-end →
// SlamPipeline) on the default synthetic world, two laps, no loop closure (no place source): EKF and
// ASVSF position RMSE ≤ 0.15 m, with the offline runner's defaults.
//
// Measured over five perturbations of this run (pipeline max_observations 59-62, measurement_cov_floor
// + 1e-13 m²): EKF 0.060-0.067 m, ASVSF 0.056-0.088 m. With the ASVSF's former clamp of every diagonal
// entry of Ψ to [1e-3, 30] (negative entries made positive) the ASVSF gave 0.111-0.236 m: the bound
// held at one of the five points only.
#include <gtest/gtest.h>

#include <cstdio>

#include "dvslam/offline/offline_run.hpp"

using namespace dvslam;

TEST(OfflineAccuracy, TwoLapsOfTheDefaultWorldEkfAndAsvsfWithinBound) {
  offline::OfflineOptions o;
  o.filters = {"ekf", "asvsf"};
  o.laps = 2;
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 2u);
  EXPECT_GT(res->frontend.size(), 1500u);  // two laps of office_loop at 10 Hz
  EXPECT_EQ(res->place_matches, 0u);
  for (const auto& f : res->filters) {
    const auto& c = f.counters;
    std::printf("[offline] %s: position RMSE %.4f m, ATE %.4f m, final error %.4f m, mean NEES %.1f, %zu frames, "
                "%zu landmarks (archived %llu, reactivated %llu, merged %llu, culled %llu)\n",
                f.filter.c_str(), f.metrics.rmse_position, f.metrics.ate_position_rmse,
                f.errors.epos.empty() ? -1.0 : f.errors.epos.back(), f.metrics.mean_nees, f.frames.size(), f.final_map.size(),
                static_cast<unsigned long long>(c.archived), static_cast<unsigned long long>(c.reactivated),
                static_cast<unsigned long long>(c.merged), static_cast<unsigned long long>(c.culled));
    EXPECT_EQ(f.frames.size(), res->frontend.size()) << f.filter;
    EXPECT_LE(f.metrics.rmse_position, 0.15) << f.filter;
  }
}
