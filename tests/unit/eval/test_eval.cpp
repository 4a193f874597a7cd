#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "dvslam/estimation/chi2.hpp"
#include "dvslam/eval/figures.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/plot.hpp"
#include "dvslam/eval/report.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::eval;

TEST(Metrics, RmsMeanStd) {
  EXPECT_DOUBLE_EQ(rms({3.0, 4.0}), std::sqrt(12.5));
  EXPECT_DOUBLE_EQ(rms({3.0, NAN, 4.0}), std::sqrt(12.5));
  EXPECT_TRUE(std::isnan(rms({})));
  EXPECT_DOUBLE_EQ(mean_finite({1, 2, 3, INFINITY}), 2.0);
  EXPECT_DOUBLE_EQ(stddev_finite({1, 2, 3}), 1.0);
}

TEST(Metrics, PoseNeesAndAneesInterval) {
  const Eigen::Matrix3d P = Eigen::Vector3d(4.0, 1.0, 0.25).asDiagonal();
  EXPECT_NEAR(pose_nees(Eigen::Vector3d(2, 1, 0.5), P), 3.0, 1e-12);
  EXPECT_TRUE(std::isnan(pose_nees(Eigen::Vector3d(1, 0, 0), -P)));
  // 50 runs × 3 dof: the 95 % interval of the (sum) ANEES is [χ²(0.025,150), χ²(0.975,150)]/50.
  const Interval b = anees_interval(3, 50);
  EXPECT_NEAR(b.lo, 117.98 / 50, 0.01);
  EXPECT_NEAR(b.hi, 185.80 / 50, 0.01);
}

TEST(Metrics, InterpolationWrapsAndRespectsGaps) {
  std::vector<estimation::StampedPose> t = {{0, core::Pose2(0, 0, 3.0)}, {1'000'000'000, core::Pose2(2, 4, -3.0)},
                                            {5'000'000'000, core::Pose2(0, 0, 0)}};
  const auto p = interpolate_pose(t, 500'000'000, 1.5);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 1.0, 1e-12);
  EXPECT_NEAR(p->y, 2.0, 1e-12);
  EXPECT_NEAR(std::abs(p->theta), M_PI, 0.15);  // through ±π, not through 0
  EXPECT_NEAR(core::wrap_angle(p->theta - (3.0 + (2 * M_PI - 6.0) / 2)), 0.0, 1e-12);
  EXPECT_FALSE(interpolate_pose(t, 2'000'000'000, 1.5));  // inside a 4 s gap
  EXPECT_FALSE(interpolate_pose(t, -1, 0.5));
  EXPECT_TRUE(interpolate_pose(t, 5'000'000'000, 0.5));
}

TEST(Metrics, Se2AlignmentRecoversAKnownTransform) {
  std::mt19937 rng(1);
  std::normal_distribution<double> N(0, 1);
  const core::Pose2 T(1.5, -2.0, 0.7);
  std::vector<Eigen::Vector2d> est, truth;
  for (int i = 0; i < 100; ++i) {
    Eigen::Vector2d e(N(rng) * 3, N(rng) * 3);
    est.push_back(e);
    truth.push_back(T.transform(e) + Eigen::Vector2d(N(rng), N(rng)) * 0.01);
  }
  const Se2Alignment a = align_se2(truth, est);
  EXPECT_NEAR(a.T.x, 1.5, 0.01);
  EXPECT_NEAR(a.T.y, -2.0, 0.01);
  EXPECT_NEAR(a.T.theta, 0.7, 0.005);
  EXPECT_NEAR(a.rmse, 0.01 * std::sqrt(2.0), 0.004);
}

TEST(Report, MonteCarloJsonAndMarkdown) {
  MonteCarlo mc;
  for (int r = 0; r < 4; ++r) {
    ErrorSeries es;
    for (int k = 0; k < 10; ++k) {
      es.t_s.push_back(0.1 * k);
      es.ex.push_back(0.1 * (r + 1));
      es.ey.push_back(0.0);
      es.etheta.push_back(0.0);
      es.epos.push_back(0.1 * (r + 1));
      es.nees.push_back(3.0);
    }
    RunMetrics m;
    m.rmse_position = 0.1 * (r + 1);
    m.rmse_x = m.rmse_position;
    mc.add(m, es);
  }
  const FilterSummary s = mc.summary("paper", "ekf");
  EXPECT_EQ(s.runs, 4);
  EXPECT_NEAR(s.rmse_position, 0.25, 1e-12);
  EXPECT_NEAR(s.anees, 1.0, 1e-12);  // NEES 3 over 3 dof
  EXPECT_DOUBLE_EQ(s.anees_fraction_inside, 1.0);
  const auto ot = mc.over_time();
  ASSERT_EQ(ot.t_s.size(), 10u);
  EXPECT_NEAR(ot.rmse_position[3], std::sqrt((0.01 + 0.04 + 0.09 + 0.16) / 4), 1e-12);
  const auto j = to_json(s);
  for (const char* k : {"scenario", "filter", "runs", "rmse_x", "rmse_y", "rmse_theta", "rmse_position", "rmse_map", "anees",
                        "step_time_us_median"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_TRUE(j["rmse_map"].is_null() || j["rmse_map"].is_number());
  const std::string md = comparison_markdown({s});
  EXPECT_NE(md.find("| paper | ekf | 4 |"), std::string::npos) << md;
  const auto dir = test::scratch_dir("eval-report");
  ASSERT_TRUE(write_json(dir + "/m.json", nlohmann::json::array({j})).ok());
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(dir + "/m.json"))[0]["filter"], "ekf");
  EXPECT_FALSE(write_text("/nonexistent-dir/x/y.md", "x").ok());
}

TEST(Plot, TicksAndRendering) {
  const auto t = nice_ticks(0.0, 1.0, 5);
  ASSERT_GE(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t.front(), 0.0);
  EXPECT_NEAR(t[1] - t[0], 0.2, 1e-12);
  EXPECT_TRUE(nice_ticks(1.0, 1.0).empty());
  Axes ax;
  ax.title = "test";
  Series s;
  s.label = "line";
  s.color = palette(0);
  for (int i = 0; i < 100; ++i) {
    s.x.push_back(i);
    s.y.push_back(i == 50 ? NAN : std::exp(0.05 * i));
  }
  ax.series.push_back(s);
  ax.log_y = true;
  ax.hlines.push_back({10.0, {0, 0, 0}, "ten", true});
  const cv::Mat img = render_axes(ax, {400, 300});
  EXPECT_EQ(img.cols, 400);
  EXPECT_EQ(img.rows, 300);
  // The line's colour is present, so something was drawn.
  int hits = 0;
  const cv::Vec3b c(static_cast<uchar>(s.color[0]), static_cast<uchar>(s.color[1]), static_cast<uchar>(s.color[2]));
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) hits += img.at<cv::Vec3b>(y, x) == c;
  EXPECT_GT(hits, 50);
  const auto dir = test::scratch_dir("eval-plot");
  ASSERT_TRUE(save_png(dir + "/a.png", render_grid({ax, ax, ax}, 2, {300, 200}, "grid")).ok());
  const cv::Mat back = cv::imread(dir + "/a.png");
  EXPECT_EQ(back.cols, 600);
  EXPECT_EQ(back.rows, 2 * 200 + 30);
  EXPECT_FALSE(save_png("/nonexistent-dir/a.png", img).ok());
}
