// Loop closure end to end on the synthetic two-lap world (place_test_world.hpp): the keyframe database's
// verified matches, given to estimation::SlamPipeline (the estimator service's pipeline, bounded active
// window), make the lap-2 tracks updates of the archived lap-1 landmarks (issue #7, thesis ch. 3.4). The
// same frames and odometry without the matches are the baseline. Checked: the matches are true revisits,
// they re-associate and reactivate old landmarks, the pose covariance collapses at the closure, and the
// position error after the closure and the final covariance are lower than without loop closure.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/odometry_integrator.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/place/database.hpp"
#include "place_test_world.hpp"

namespace dvslam::place {
namespace {

struct Step {
  core::Pose2 truth, estimate;
  double trace{0};
  std::size_t loop_observations{0};
  int lap{0};
};

struct LoopRun {
  std::vector<Step> with, without;
  std::size_t matches{0}, false_matches{0};
  std::uint64_t aliases{0}, reactivated{0};
};

double err(const Step& s) { return std::hypot(s.estimate.x - s.truth.x, s.estimate.y - s.truth.y); }

LoopRun run_loops(const testing::World& w, const testing::WorldOptions& wo, std::shared_ptr<const Vocabulary> vocab) {
  PlaceDatabaseOptions dbo;
  dbo.min_keyframe_gap = 20;
  dbo.min_time_gap_s = 10;
  dbo.max_match_distance_m = 1.0;
  dbo.max_match_yaw_rad = 30.0 * M_PI / 180.0;
  PlaceDatabase db(std::move(vocab), dbo);

  estimation::SlamPipelineOptions po;
  po.max_active_landmarks = 80;
  po.archive_unseen_frames = 5;
  po.max_observations = 30;
  po.max_new_landmarks = 10;
  po.max_range_m = 8.0;
  auto model = std::make_shared<estimation::StereoPointModel>();
  estimation::SlamPipeline with(estimation::make_filter("ekf", model), po);
  estimation::SlamPipeline without(estimation::make_filter("ekf", model), po);
  const Eigen::Matrix3d P0 = Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal();
  with.initialize(w.frames.front().pose, P0);
  without.initialize(w.frames.front().pose, P0);

  // Wheel odometry at 10 Hz along the circle (1 s per frame), with noise and a yaw-rate bias: what
  // odometry_bridge publishes (OdometryIntegrator) for the pipelines.
  estimation::OdometryIntegratorOptions io;
  io.sigma_v = 0.03;
  io.sigma_w = 0.02;
  estimation::OdometryIntegrator integ(io);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nv(0, 0.03), nw(0, 0.02);
  const double w_true = 2 * M_PI / wo.frames_per_lap, v_true = wo.radius * w_true;
  const double bias_w = 0.004;  // rad/s: ≈ 0.26 rad of heading drift per lap
  auto odo = [&](core::TimeNs t) {
    const auto m = integ.add(t, v_true + nv(rng), w_true + bias_w + nw(rng));
    with.add_odometry(m);
    without.add_odometry(m);
  };
  // SlamPipeline takes frames stamped after 0 only: every stamp 1 s later than the world's.
  constexpr core::TimeNs kOffset = 1'000'000'000;
  odo(kOffset);

  LoopRun out;
  for (std::size_t i = 0; i < w.frames.size(); ++i) {
    testing::WorldFrame f = w.frames[i];
    f.frame.header.stamp_ns += kOffset;
    const core::TimeNs t = f.frame.header.stamp_ns;
    if (i > 0)
      for (int k = 1; k <= 10; ++k) odo(t - 1'000'000'000 + k * 100'000'000);
    auto a = with.add_frame(f.frame, t);
    auto b = without.add_frame(f.frame, t);
    EXPECT_EQ(a.size(), 1u) << i;
    EXPECT_EQ(b.size(), 1u) << i;
    if (a.empty() || b.empty()) return out;
    out.with.push_back({f.pose, a.back().pose, a.back().P_rr.trace(), a.back().loop_observations, f.lap});
    out.without.push_back({f.pose, b.back().pose, b.back().P_rr.trace(), b.back().loop_observations, f.lap});
    // the place-recognition service's loop: query, then add the frame as a keyframe (odometry pose)
    const core::Pose2 odom_pose = integ.pose();
    if (auto m = db.query(f.frame, odom_pose)) {
      ++out.matches;
      const auto& kf = w.frames[m->keyframe_index].pose;
      if (std::hypot(kf.x - f.pose.x, kf.y - f.pose.y) > 1.0 ||
          std::abs(core::wrap_angle(kf.theta - f.pose.theta)) > 30.0 * M_PI / 180.0)
        ++out.false_matches;
      with.add_place_match(*m);
    }
    EXPECT_TRUE(db.add_keyframe(f.frame, odom_pose));
  }
  out.aliases = with.counters().aliases;
  out.reactivated = with.counters().reactivated;
  EXPECT_EQ(without.counters().aliases, 0u);
  return out;
}

TEST(LoopClosure, PlaceMatchesReassociateOldLandmarksAndCollapseTheUncertainty) {
  testing::WorldOptions wo;
  wo.lap2_offset = 0.0;  // lap 2 drives the same circle (continuous odometry), with fresh track ids
  wo.lap2_yaw = 0.0;
  wo.landmarks = 1200;
  const testing::World w = testing::make_world(wo);
  std::vector<testing::WorldFrame> lap1;
  for (const auto& f : w.frames)
    if (f.lap == 0) lap1.push_back(f);
  VocabularyOptions vo;
  vo.branching = 8;
  vo.levels = 4;
  auto v = Vocabulary::train(testing::descriptors_of(lap1), vo);
  ASSERT_TRUE(v);
  const LoopRun r = run_loops(w, wo, std::make_shared<const Vocabulary>(std::move(v).value()));
  ASSERT_EQ(r.with.size(), w.frames.size());

  // Place recognition: matches in lap 2, none false.
  EXPECT_GT(r.matches, 20u);
  EXPECT_EQ(r.false_matches, 0u);
  // The matches re-associate new tracks with old landmarks, which the window had archived.
  EXPECT_GT(r.aliases, 50u);
  EXPECT_GT(r.reactivated, 10u);

  // The first frame whose update used re-associated landmarks: the covariance collapses there.
  std::size_t first = 0;
  for (std::size_t i = 0; i < r.with.size() && !first; ++i)
    if (r.with[i].loop_observations > 0) first = i;
  ASSERT_GT(first, 0u);
  const double before = r.with[first - 1].trace, at = r.with[first + 2].trace;
  std::printf("first closure at frame %zu: tr(P) %.3g -> %.3g (without: %.3g)\n", first, before, at,
              r.without[first + 2].trace);
  EXPECT_LT(at, 0.5 * before);
  EXPECT_LT(at, 0.5 * r.without[first + 2].trace);
  // After the closure the uncertainty stays lower: on average over the rest of the run, and at the end.
  double mean_with = 0, mean_without = 0;
  for (std::size_t i = first; i < r.with.size(); ++i) {
    mean_with += r.with[i].trace;
    mean_without += r.without[i].trace;
  }
  std::printf("mean tr(P) after the closure: %.3g with, %.3g without; final %.3g / %.3g\n",
              mean_with / (r.with.size() - first), mean_without / (r.with.size() - first), r.with.back().trace,
              r.without.back().trace);
  EXPECT_LT(mean_with, 0.5 * mean_without);
  // Measured 0.32: the reinserted landmarks are fused by covariance intersection (the old landmarks of
  // one closure share the errors of the poses they came from and count once, issue #18); the bound was
  // 0.3 when each counted as independent.
  EXPECT_LT(r.with.back().trace, 0.4 * r.without.back().trace);

  // Accuracy after the closure: the position RMSE over the rest of the run and the final error.
  auto rmse_from = [&](const std::vector<Step>& s) {
    double e2 = 0;
    for (std::size_t i = first; i < s.size(); ++i) e2 += err(s[i]) * err(s[i]);
    return std::sqrt(e2 / static_cast<double>(s.size() - first));
  };
  const double rw = rmse_from(r.with), rwo = rmse_from(r.without);
  std::printf("position RMSE after the closure: %.3f m with, %.3f m without; final error %.3f / %.3f m\n", rw, rwo,
              err(r.with.back()), err(r.without.back()));
  EXPECT_LT(rw, 0.8 * rwo);
  EXPECT_LT(err(r.with.back()), err(r.without.back()));
}

}  // namespace
}  // namespace dvslam::place
