// Issue #25's figures on real camera sequences, visual-only (no wheel odometry), with dvslam-sim's
// defaults for a real road (OfflineOptions::road_pipeline_options): the EKF must stay ahead of the
// published peer libviso2 scored on these exact folders with these metric definitions —
//   kitti_odometry_06_first51: RPE 1.07 %, ATE unaligned 0.42 m;
//   kitti_raw_0005_stereo:     RPE 6.28 %, ATE unaligned 0.98 m
// (0005's ground truth comes from non-RTK GPS positions and is ~4 % shorter than the GPS/INS's own
// velocity integral; the INS dead-reckoned at the camera scores 6.3-6.6 % RPE against it).
#include <gtest/gtest.h>

#include <cstdio>

#include "dvslam/offline/offline_run.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {
offline::OfflineResult run_kitti(const std::string& folder) {
  offline::OfflineOptions o;
  o.kitti = test::data_path(folder);
  o.filters = {"odometry", "ekf"};
  o.pipeline = offline::OfflineOptions::road_pipeline_options();
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  EXPECT_TRUE(res.ok()) << res.error().detail;
  return res.ok() ? *res : offline::OfflineResult{};
}

void report(const std::string& name, const offline::OfflineResult& res) {
  for (const auto& f : res.filters) {
    if (!f.trajectory) continue;
    const auto& t = *f.trajectory;
    std::printf("[kitti] %s %s: ATE %.3f m (SE(3) %.3f), RPE %.2f %% / %.4f deg/m, final %.2f %%, ANEES %.1f\n",
                name.c_str(), f.filter.c_str(), t.ate_rmse_m, t.ate_se3_rmse_m, t.rpe_trans_pct, t.rpe_rot_deg_m,
                t.final_err_pct, f.metrics.mean_nees);
  }
}
}  // namespace

TEST(KittiAccuracy, VisualOnlyEkfBeatsLibviso2OnKitti06) {
  const auto res = run_kitti("kitti_odometry_06_first51");
  ASSERT_EQ(res.filters.size(), 2u);
  report("06", res);
  EXPECT_EQ(res.frames_skipped, 0u);
  const auto& ekf = res.filters[1];
  ASSERT_TRUE(ekf.trajectory);
  EXPECT_LT(ekf.trajectory->rpe_trans_pct, 1.07);  // measured 0.85 (0.80 before FEJ and the landmark drift)
  EXPECT_LT(ekf.trajectory->ate_rmse_m, 0.42);     // measured 0.216 (0.250 before)
  // Every frame after the first was predicted by the visual motion (none fell back).
  EXPECT_EQ(ekf.counters.visual_motion, ekf.frames.size() - 1);
}

TEST(KittiAccuracy, VisualOnlyEkfBeatsLibviso2OnKittiRaw0005) {
  const auto res = run_kitti("kitti_raw_0005_stereo");
  ASSERT_EQ(res.filters.size(), 2u);
  report("0005", res);
  const auto& ekf = res.filters[1];
  ASSERT_TRUE(ekf.trajectory);
  EXPECT_LT(ekf.trajectory->rpe_trans_pct, 6.28);  // measured 5.93 (5.83 before FEJ and the landmark drift)
  EXPECT_LT(ekf.trajectory->ate_rmse_m, 0.98);     // measured 0.784 (0.806 before)
  // The SLAM filter improves on its own visual dead reckoning (6.51 %, 0.98 m).
  const auto& vo = res.filters[0];
  ASSERT_TRUE(vo.trajectory);
  EXPECT_LT(ekf.trajectory->rpe_trans_pct, vo.trajectory->rpe_trans_pct);
}
