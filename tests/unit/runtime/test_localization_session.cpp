// The estimator's localize session (runtime/localization_session.hpp) without DDS: started in a map with
// no pose, fed odometry messages and feature frames as the service feeds them.
#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include "dvslam/runtime/estimator_session.hpp"
#include "dvslam/runtime/localization_session.hpp"
#include "dvslam/runtime/map_extension.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "room_scenario.hpp"

using namespace dvslam;
using namespace dvslam::runtime;

namespace {

constexpr core::TimeNs kMs = 1'000'000;

/// A circle around the room's centre at 0.5 m/s; frame k at k·100 ms.
core::Pose2 truth_at(core::TimeNs t) {
  const double a = 0.5 * core::to_seconds(t) / 3.0;
  return {10 + 3 * std::cos(a), 6 + 3 * std::sin(a), a + std::numbers::pi / 2};
}

/// The wheel odometry's messages: dead-reckoned in its own frame (origin elsewhere, 1 % scale error),
/// with the covariance the odometry_bridge publishes (growing).
struct Wheels {
  core::Pose2 pose{-3, 2, 1.0};
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity() * 1e-6;
  core::TimeNs t{0};
  core::Odometry step_to(core::TimeNs t1) {
    auto d = core::Pose2::between(truth_at(t), truth_at(t1));
    d = {d.x * 1.01, d.y * 1.01, d.theta};
    Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
    const double c = std::cos(pose.theta), s = std::sin(pose.theta);
    F(0, 2) = -s * d.x - c * d.y;
    F(1, 2) = c * d.x - s * d.y;
    Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
    G.topLeftCorner<2, 2>() << c, -s, s, c;
    const Eigen::Matrix3d Q = Eigen::Vector3d(1e-5, 1e-5, 1e-6).asDiagonal();
    pose = pose * d;
    P = F * P * F.transpose() + G * Q * G.transpose();
    t = t1;
    core::Odometry o;
    o.header = {t1, "odom"};
    const auto T = core::to_isometry(pose);
    o.position = T.translation();
    o.orientation = Eigen::Quaterniond(T.linear());
    constexpr int idx[3] = {0, 1, 5};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) o.pose_covariance(idx[i], idx[j]) = P(i, j);
    return o;
  }
};

struct LocRun {
  LocRun() : session(options(), room.map, counters, std::make_shared<spdlog::logger>("loc-test", std::make_shared<spdlog::sinks::null_sink_mt>())) {}
  static LocalizationSessionOptions options() {
    LocalizationSessionOptions o;
    o.instance = "loc";
    o.map_every = 10;
    return o;
  }
  /// Odometry up to frame k (every 20 ms), then frame k.
  LocalizationOutput frame(int k, const core::Pose2* view = nullptr, std::uint64_t track_base = 0) {
    const core::TimeNs tf = k * 100 * kMs;
    for (core::TimeNs t = wheels.t + 20 * kMs; t <= tf; t += 20 * kMs) session.add_odometry(wheels.step_to(t));
    auto f = room.frame(view ? *view : truth_at(tf), 20, track_base);
    f.header.stamp_ns = tf;
    f.frame_index = static_cast<std::uint64_t>(k);
    return session.step(f, tf);
  }
  test::Room room;
  Wheels wheels;
  core::ServiceCounters counters;
  LocalizationSession session;
};

}  // namespace

TEST(LocalizationSession, StartsWithoutAPoseRelocalizesThenTracksAndPublishesTheStatus) {
  LocRun run;
  EXPECT_EQ(run.session.state(), localization::TrackingState::kInitializing);
  double worst = 0;
  std::size_t maps = 0;
  for (int k = 1; k <= 60; ++k) {
    const auto out = run.frame(k);
    ASSERT_EQ(out.diagnostics.size(), 1u) << "frame " << k;
    ASSERT_EQ(out.poses.size(), 1u) << "frame " << k;
    const auto& d = out.diagnostics.front();
    EXPECT_EQ(d.tracking_state, k == 1 ? "relocalized" : "tracking") << "frame " << k << ": " << d.tracking_reason;
    EXPECT_FALSE(d.tracking_reason.empty());
    EXPECT_EQ(d.filter, "loc");
    EXPECT_EQ(out.poses.front().header.frame_id, "map");
    const auto p = out.poses.front().pose2();
    const auto t = truth_at(k * 100 * kMs);
    worst = std::max(worst, (p.translation() - t.translation()).norm());
    maps += out.maps.size();
  }
  EXPECT_LT(worst, 0.06) << "in the map's frame, although the odometry's origin is elsewhere";
  EXPECT_EQ(maps, 6u);
  EXPECT_EQ(run.counters.get("tracking.relocalized"), 1u);
  EXPECT_EQ(run.counters.get("tracking.lost"), 0u);
  EXPECT_EQ(run.counters.get("processed"), 60u);
}

TEST(LocalizationSession, AKidnapIsLostThenRelocalizedAndCounted) {
  LocRun run;
  for (int k = 1; k <= 20; ++k) run.frame(k);
  const core::Pose2 elsewhere{4, 3, -0.4};
  bool lost = false, back = false;
  for (int k = 21; k <= 35 && !back; ++k) {
    const auto out = run.frame(k, &elsewhere, 7'000'000);
    lost = lost || out.diagnostics.front().tracking_state == "lost";
    back = lost && out.diagnostics.front().tracking_state == "relocalized";
    if (back) {
      EXPECT_LT((out.poses.front().pose2().translation() - elsewhere.translation()).norm(), 0.05);
    }
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(back);
  EXPECT_EQ(run.counters.get("tracking.lost"), 1u);
  EXPECT_EQ(run.counters.get("tracking.relocalized"), 2u);
}

TEST(LocalizationSession, AFrameWaitsForTheOdometryThenGoesOnWithoutIt) {
  LocRun run;
  run.frame(1);
  run.frame(2);
  // Frame 3 before its odometry: it waits.
  auto f = run.room.frame(truth_at(300 * kMs), 0);
  f.header.stamp_ns = 300 * kMs;
  f.frame_index = 3;
  EXPECT_TRUE(run.session.step(f, 300 * kMs).diagnostics.empty());
  for (core::TimeNs t = run.wheels.t + 20 * kMs; t <= 300 * kMs; t += 20 * kMs) run.session.add_odometry(run.wheels.step_to(t));
  EXPECT_EQ(run.session.step(std::nullopt, 310 * kMs).diagnostics.size(), 1u);
  EXPECT_EQ(run.counters.get("localize.no_odometry"), 0u);
  // Frame 4 and no odometry at all: processed after the wait, without motion, counted.
  f = run.room.frame(truth_at(400 * kMs), 0);
  f.header.stamp_ns = 400 * kMs;
  f.frame_index = 4;
  EXPECT_TRUE(run.session.step(f, 400 * kMs).diagnostics.empty());
  const auto out = run.session.step(std::nullopt, 400 * kMs + 301 * kMs);
  ASSERT_EQ(out.diagnostics.size(), 1u);
  EXPECT_EQ(out.diagnostics.front().tracking_state, "tracking");
  EXPECT_EQ(run.counters.get("localize.no_odometry"), 1u);
  // A frame older than the last one: refused, counted.
  f.header.stamp_ns = 350 * kMs;
  EXPECT_TRUE(run.session.step(f, 800 * kMs).diagnostics.empty());
  EXPECT_EQ(run.counters.get("rejected.out_of_order"), 1u);
}

// map mode extend: a mapping session that starts in the map without a pose, brings the map's landmarks
// back as it sees them, and keeps the whole map.
TEST(ExtendSession, StartsInTheMapWithoutAPoseAndUpdatesItsLandmarks) {
  test::Room room;
  checkpoint::SlamMap map;
  map.source_filter = "ekf";
  for (const auto& p : room.points) {
    estimation::LandmarkEstimate l;
    l.id = p.id;
    l.kind = estimation::LandmarkKind::kPoint3;
    l.mean = p.p_W;
    l.covariance = p.cov_W;
    l.observations = 5;
    map.landmarks.push_back(l);
    map.descriptors.emplace_back(p.id, p.descriptor);
  }
  auto x = MapExtension::create(map);
  ASSERT_TRUE(x) << x.error().detail;
  SessionOptions so;
  so.instance = "ext";
  so.map_every = 0;
  so.extend = *x;
  core::ServiceCounters counters;
  EstimatorSession session(so, [] { return std::make_unique<estimation::SlamPipeline>(estimation::make_filter("ekf", std::make_shared<estimation::StereoPointModel>()), estimation::SlamPipelineOptions{}); }, counters,
                           std::make_shared<spdlog::logger>("ext-test", std::make_shared<spdlog::sinks::null_sink_mt>()), 0);
  session.start("");
  EXPECT_FALSE(session.pipeline().initialized()) << "no pose before the map says where";
  Wheels wheels;
  double worst = 0;
  std::size_t poses = 0;
  std::vector<std::string> states;
  for (int k = 1; k <= 40; ++k) {
    const core::TimeNs tf = k * 100 * kMs;
    for (core::TimeNs t = wheels.t + 20 * kMs; t <= tf; t += 20 * kMs) session.add_odometry(wheels.step_to(t));
    auto f = room.frame(truth_at(tf), 10, 50'000'000);
    f.header.stamp_ns = tf;
    f.frame_index = static_cast<std::uint64_t>(k);
    const auto out = session.step(f, tf);
    for (const auto& d : out.diagnostics) states.push_back(d.tracking_state);
    for (const auto& p : out.poses) {
      worst = std::max(worst, (p.pose2().translation() - truth_at(p.header.stamp_ns).translation()).norm());
      ++poses;
    }
  }
  ASSERT_TRUE(session.pipeline().initialized());
  EXPECT_EQ(counters.get("tracking.relocalized"), 1u);
  EXPECT_GE(poses, 38u);
  ASSERT_FALSE(states.empty());
  EXPECT_EQ(states.front(), "relocalized");
  EXPECT_EQ(std::count(states.begin(), states.end(), "relocalized"), 1);
  EXPECT_LT(worst, 0.06) << "in the map's frame although the odometry starts elsewhere";
  EXPECT_GT(counters.get("extend.associations"), 100u);
  // The map's landmarks are in the session's map (the filter's or the archive), under their new ids,
  // and those in view came back into the filter.
  std::size_t from_map = 0, in_filter = 0;
  for (const auto& l : session.pipeline().map()) {
    if (l.id < MapExtension::kMapIdBase) continue;
    ++from_map;
    in_filter += session.pipeline().filter().has_landmark(l.id);
  }
  EXPECT_EQ(from_map, room.points.size());
  EXPECT_GT(in_filter, 20u);
  // Saved again, the ids stay: the next extend session loads it without collisions.
  const auto again = MapExtension::create(checkpoint::map_of(session.pipeline()));
  ASSERT_TRUE(again);
  EXPECT_GE((*again)->landmarks(), room.points.size());
}
