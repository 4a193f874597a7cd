// Issue #6's offline figure: stereo SLAM through the whole visual pipeline (renderer → front-end →
// SlamPipeline) on the default synthetic world, two laps, no loop closure (no place source): EKF and
// ASVSF (and, since issue 18, SEIF) position RMSE ≤ 0.15 m, with the offline runner's defaults.
//
// Measured over five perturbations of this run (pipeline max_observations 59-62, measurement_cov_floor
// + 1e-13 m²): EKF 0.060-0.067 m, ASVSF 0.056-0.088 m. With the ASVSF's former clamp of every diagonal
// entry of Ψ to [1e-3, 30] (negative entries made positive) the ASVSF gave 0.111-0.236 m: the bound
// held at one of the five points only.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "dvslam/eval/metrics.hpp"
#include "dvslam/offline/offline_run.hpp"

using namespace dvslam;

TEST(OfflineAccuracy, TwoLapsOfTheDefaultWorldEkfAsvsfAndSeifWithinBound) {
  offline::OfflineOptions o;
  o.filters = {"ekf", "asvsf", "seif"};
  o.laps = 2;
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 3u);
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

  // Issue #18's figure: the same two laps with honest covariances. Before: EKF pose NEES 693 (3 dof),
  // ASVSF 425, position RMSE 0.065 / 0.080 m. The three fixes measured one at a time (EKF): an archived
  // landmark seen again by its own track restarts instead of coming back uncorrelated (693 → 269),
  // first-estimate Jacobians (→ 98), the landmark drift of a track's wandering point (→ 2.1); RMSE
  // 0.062 / 0.063 / 0.048 m. The SEIF with its defaults (PR's sparsification at A = 30, archiving, the
  // landmark drift in information form): pose NEES 8.95, RMSE 0.049 m; with the ESEIF 42, 0.36 m.
  const eval::Interval in95 = eval::anees_interval(3, 1);
  for (const auto& f : res->filters) {
    std::size_t inside = 0, n = 0;
    for (double e : f.errors.nees) {
      if (!std::isfinite(e)) continue;
      ++n;
      inside += e >= in95.lo && e <= in95.hi;
    }
    ASSERT_GT(n, 1500u);
    std::printf("[offline] %s: pose NEES %.2f (3 dof), %.0f %% inside the 95 %% interval, RMSE %.4f m, restarted %llu, "
                "reactivated %llu\n",
                f.filter.c_str(), f.metrics.mean_nees, 100.0 * static_cast<double>(inside) / static_cast<double>(n),
                f.metrics.rmse_position, static_cast<unsigned long long>(f.counters.restarted),
                static_cast<unsigned long long>(f.counters.reactivated));
    EXPECT_EQ(f.counters.reactivated, 0u) << f.filter;  // no place source: every return is a restart
    EXPECT_GT(f.counters.restarted, 0u) << f.filter;
    EXPECT_LE(f.metrics.rmse_position, 0.065) << f.filter;  // no worse than before (EKF 0.065 m)
    EXPECT_GT(f.metrics.mean_nees, 3.0 / 6.0) << f.filter;  // not grossly pessimistic either
    if (f.filter == "ekf") {
      EXPECT_LE(f.metrics.mean_nees, 6.0);
      EXPECT_GT(static_cast<double>(inside) / static_cast<double>(n), 0.75);
    } else {
      EXPECT_LE(f.metrics.mean_nees, 10.0) << f.filter;
    }
  }
}
