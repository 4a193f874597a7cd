// Issue 20's acceptance on the default world, through the tool a user runs:
//   dvslam-sim --world office_loop --relocalize-trials 10 --out DIR
// session 1 maps two laps and saves the map, session 2 (the next two laps) starts 10 times without an
// initial pose, localizes over both laps in the fixed map, and is kidnapped once.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "dvslam/checkpoint/map_file.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(RelocalizationAccuracy, TenSessionsWithoutAPoseRelocalizeLocalizeAndNoticeAKidnap) {
  const auto out = test::scratch_dir("relocalize");
  const std::string cmd = test::bin("dvslam-sim") + " --world office_loop --filter ekf --relocalize-trials 10 --out " + out +
                          " > " + out + "/log.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const auto j = nlohmann::json::parse(std::ifstream(out + "/metrics.json"));
  const auto& r = j.at("relocalization");
  for (const char* k : {"trials", "succeeded", "median_time_s", "max_error_m", "localize_rmse_m"}) EXPECT_TRUE(r.contains(k)) << k;
  EXPECT_EQ(r["trials"], 10);
  // ≥ 9 of 10 within 2 s of frames and 0.10 m.
  EXPECT_GE(r["within_2s_and_0.10m"].get<int>(), 9);
  EXPECT_GE(r["succeeded"].get<int>(), 9);
  EXPECT_LE(r["median_time_s"].get<double>(), 2.0);
  EXPECT_LE(r["max_error_m"].get<double>(), 0.10);
  // localize: RMSE ≤ 0.05 m, no false `lost` over two normal laps, less CPU per frame than mapping,
  // and a covariance that is not overconfident.
  const auto& loc = r["localize"];
  EXPECT_LE(r["localize_rmse_m"].get<double>(), 0.05);
  EXPECT_EQ(loc["false_lost_frames"].get<int>(), 0);
  EXPECT_EQ(loc["frames_with_pose"], loc["frames"]);
  EXPECT_LT(loc["localize_ms_per_frame_median"].get<double>(), loc["mapping_ms_per_frame_median"].get<double>());
  EXPECT_LT(loc["anees_pose"].get<double>(), 2.0);
  EXPECT_GT(loc["nees_in_95"].get<double>(), 0.9);
  // The kidnap: reported lost within 1 s, relocalized with ≤ 0.10 m error.
  const auto& kid = r["kidnap"];
  EXPECT_GT(kid["carried_m"].get<double>(), 3.0) << "a real jump";
  ASSERT_TRUE(kid["detected"].get<bool>());
  ASSERT_TRUE(kid["recovered"].get<bool>());
  EXPECT_LE(kid["lost_after_s"].get<double>(), 1.0);
  EXPECT_LE(kid["relocalized_error_m"].get<double>(), 0.10);
  EXPECT_EQ(kid["lost_before_the_jump_frames"].get<int>(), 0);
  // The map the sessions used is the file session 1 wrote.
  const auto map = checkpoint::load_map(out + "/map.dvslam");
  ASSERT_TRUE(map) << map.error().detail;
  EXPECT_EQ(map->landmarks.size(), j["mapping"]["map_landmarks"].get<std::size_t>());
  EXPECT_GT(map->landmarks.size(), 1000u);
  EXPECT_TRUE(std::filesystem::exists(out + "/relocalization.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/localize.csv"));
  std::filesystem::remove_all(out);
}

TEST(RelocalizationAccuracy, RefusesWhatItCannotDo) {
  const auto out = test::scratch_dir("relocalize-bad");
  EXPECT_NE(std::system((test::bin("dvslam-sim") + " --world office_loop --mono --relocalize-trials 2 --out " + out + " > /dev/null 2>&1").c_str()), 0);
  EXPECT_NE(std::system((test::bin("dvslam-sim") + " --scenario paper --relocalize-trials 2 --out " + out + " > /dev/null 2>&1").c_str()), 0);
  std::filesystem::remove_all(out);
}

// Real images (KITTI 06, the first 51 frames): a map of frames 0-40, sessions started without a pose at
// frames 41..50. Today only the first frames after the mapped stretch relocalize (the EKF's map of 41
// frames keeps ~240 landmarks, and from frame 43 on fewer than 12 of them are matched and verified in a
// frame): this test holds what works, the note says what does not yet.
TEST(RelocalizationAccuracy, KittiFramesRightAfterTheMappedStretchRelocalize) {
  const auto seq = test::data_path("kitti_odometry_06_first51");
  ASSERT_TRUE(std::filesystem::exists(seq + "/times.txt")) << seq;
  const auto out = test::scratch_dir("relocalize-kitti");
  const std::string cmd = test::bin("dvslam-sim") + " --sequence kitti:" + seq + " --filter ekf --map-frames 41 --relocalize-trials 10 --out " +
                          out + " > " + out + "/log.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const auto j = nlohmann::json::parse(std::ifstream(out + "/metrics.json"));
  const auto& r = j.at("relocalization");
  EXPECT_EQ(r["trials"], 10);
  EXPECT_EQ(j["mapping"]["map_frames"], 41);
  EXPECT_EQ(j["session2_frames"], 10);
  EXPECT_GE(r["succeeded"].get<int>(), 2);
  EXPECT_LE(r["max_error_m"].get<double>(), 0.5) << "within the mapping's own drift (RMSE ~0.18 m)";
  std::filesystem::remove_all(out);
}
