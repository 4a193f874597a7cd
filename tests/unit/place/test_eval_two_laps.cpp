// Issue #7 acceptance on the default world (accuracy label, ~1-2 minutes): the deployments' SURF
// vocabulary, trained at build time on the other built-in world (twin_loops), then `dvslam-place eval --world office_loop` over its two
// laps: no false loop (precision 1.0) at recall ≥ 0.8 of the revisits (within 1 m and 30° of an earlier
// keyframe), and the SLAM pipeline with loop closure ends with a lower position RMSE and pose covariance
// than without, its covariance dropping at the first closure.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace {

std::string run(const std::string& args, int& code) {
  const std::string cmd = dvslam::test::bin("dvslam-place") + " " + args + " 2>/dev/null";
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    code = -1;
    return out;
  }
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = ::pclose(p);
  code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

TEST(PlaceEvalAccuracy, TwoLapsOfTheDefaultWorld) {
  // The deployments' vocabulary (built by the dvslam_vocabulary target: twin_loops, 200 images), the
  // one place_recognition uses: the figures below are those of the shipped configuration.
  const std::string vocab = dvslam::test::binary_dir() + "/share/vocabulary.pb";
  ASSERT_TRUE(std::filesystem::exists(vocab)) << vocab << " missing: build the dvslam_vocabulary target";
  int code = 0;
  const std::string e = run("eval --world office_loop --rate 5 --vocab " + vocab + " --filters ekf", code);  // 5 Hz: half the frames, same route
  ASSERT_EQ(code, 0) << e;
  const auto j = nlohmann::json::parse(e);
  const auto& p = j["place"];
  std::printf("precision %.3f, recall %.3f (%d of %d revisits), %d false\n", p["precision"].get<double>(),
              p["recall"].get<double>(), p["recalled_revisits"].get<int>(), p["revisits"].get<int>(),
              p["false_positives"].get<int>());
  EXPECT_GT(p["revisits"].get<int>(), 300);
  EXPECT_EQ(p["false_positives"], 0);
  EXPECT_EQ(p["precision"].get<double>(), 1.0);
  EXPECT_GE(p["recall"].get<double>(), 0.8);
  const auto& c = j["slam"]["with_vs_without"]["ekf"];
  std::printf("RMSE %.3f m with, %.3f m without; final tr(P) ratio %.3f\n", c["position_rmse_m_with"].get<double>(),
              c["position_rmse_m_without"].get<double>(), c["final_pose_covariance_trace_ratio"].get<double>());
  EXPECT_LT(c["position_rmse_ratio"].get<double>(), 1.0);
  EXPECT_LT(c["final_pose_covariance_trace_ratio"].get<double>(), 1.0);
  const auto& with = j["slam"]["runs"][0];
  ASSERT_TRUE(with["loop_closure"].get<bool>());
  EXPECT_GT(with["loop_observations"].get<int>(), 100);
  EXPECT_GT(with["reactivated_landmarks"].get<int>(), 10);
  ASSERT_TRUE(with.contains("first_closure"));
  EXPECT_LT(with["first_closure"]["ratio"].get<double>(), 0.9);
}

}  // namespace
