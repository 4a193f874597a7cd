// The SLAM pipeline's bookkeeping, with a recording filter: odometry differences become controls
// that integrate to the dead-reckoned motion (also across lost samples and split at frame stamps),
// frames wait for odometry, features become observations under the per-frame limits, and place
// matches alias new tracks to old landmarks.
#include <gtest/gtest.h>

#include <set>

#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

/// Known ids ungated (the library gates them): these tests move landmarks and poses on purpose.
FilterOptions ungated() {
  FilterOptions o;
  o.gate_known_ids = false;
  return o;
}

/// Integrates the controls exactly as the odometry bridge does; records updates.
class RecordingFilter final : public SlamFilter {
 public:
  std::string kind() const override { return "recording"; }
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d&) override { pose_ = r0; }
  void predict(const Control& u) override {
    pose_ = {pose_.x + u.dt * u.v * std::cos(pose_.theta), pose_.y + u.dt * u.v * std::sin(pose_.theta), pose_.theta + u.dt * u.w};
    controls.push_back(u);
  }
  UpdateReport update(const std::vector<Observation>& obs) override {
    UpdateReport r;
    for (const auto& o : obs) {
      if (ids.insert(o.landmark_id).second) ++r.new_landmarks;
      else ++r.updates;
      r.associated_ids.push_back(o.landmark_id);
    }
    updates.push_back(obs);
    return r;
  }
  core::Pose2 pose() const override { return pose_; }
  Eigen::Matrix3d pose_covariance() const override { return Eigen::Matrix3d::Identity(); }
  std::size_t num_landmarks() const override { return ids.size(); }
  bool has_landmark(std::uint64_t id) const override { return ids.count(id) > 0; }
  std::vector<std::uint64_t> landmark_ids() const override { return {ids.begin(), ids.end()}; }
  std::optional<LandmarkEstimate> landmark(std::uint64_t) const override { return std::nullopt; }
  std::vector<LandmarkEstimate> landmarks() const override { return {}; }
  std::optional<Innovation> innovation(const Observation&, std::uint64_t) const override { return std::nullopt; }
  FilterSnapshot snapshot() const override { return {}; }
  void restore(const FilterSnapshot&) override {}
  const MeasurementModel& model() const override { return model_; }

  core::Pose2 pose_;
  std::vector<Control> controls;
  bool add_landmark_noise(std::uint64_t id, const MatX6& Q) override {
    noise.emplace_back(id, Q);
    return ids.count(id) > 0;
  }

  std::vector<std::vector<Observation>> updates;
  std::set<std::uint64_t> ids;
  std::vector<std::pair<std::uint64_t, MatX6>> noise;  ///< add_landmark_noise calls
  StereoPointModel model_;
};

/// Dead-reckoned odometry of a robot driving v = 0.5 m/s, ω = 0.2 rad/s, sampled every 10 ms.
core::Odometry odom_at(core::TimeNs t) {
  const double s = core::to_seconds(t);
  // Euler integration with 10 ms steps from 0: exact for the sample times used here.
  core::Pose2 p;
  const int n = static_cast<int>(std::llround(s / 0.01));
  for (int i = 0; i < n; ++i) p = {p.x + 0.01 * 0.5 * std::cos(p.theta), p.y + 0.01 * 0.5 * std::sin(p.theta), p.theta + 0.01 * 0.2};
  core::Odometry o;
  o.header.stamp_ns = t;
  o.position = {p.x, p.y, 0};
  o.orientation = core::yaw_quaternion(p.theta);
  o.linear.x() = 0.5;
  o.angular.z() = 0.2;
  o.twist_covariance(0, 0) = 0.02 * 0.02;
  o.twist_covariance(5, 5) = 0.02 * 0.02;
  return o;
}

core::FeatureFrame frame_at(core::TimeNs t, std::uint64_t index, std::vector<std::pair<std::uint64_t, std::uint32_t>> tracks) {
  core::FeatureFrame f;
  f.header.stamp_ns = t;
  f.frame_index = index;
  for (auto [id, len] : tracks) {
    core::Feature feat;
    feat.has_point = true;
    feat.point_B = Eigen::Vector3d(2.0, 0.1 * static_cast<double>(id % 10), 0.5);
    feat.cov_B = Eigen::Matrix3d::Identity() * 1e-4;
    feat.track_id = id;
    feat.track_length = len;
    f.features.push_back(feat);
  }
  return f;
}

constexpr core::TimeNs kMs = 1'000'000;

}  // namespace

TEST(SlamPipeline, ControlsIntegrateToTheDeadReckonedMotionAcrossGapsAndSplits) {
  auto filt = std::make_unique<RecordingFilter>();
  auto* f = filt.get();
  SlamPipeline p(std::move(filt));
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) {
    if (t > 500 * kMs && t < 900 * kMs) continue;  // 0.4 s of lost samples
    p.add_odometry(odom_at(t));
  }
  // A frame between samples (1234.5 ms) is predicted exactly to its stamp.
  auto res = p.add_frame(frame_at(1234 * kMs + 500'000, 1, {}), 0);
  ASSERT_EQ(res.size(), 1u);
  core::Pose2 truth;
  {
    const auto a = odom_at(1230 * kMs).pose2();
    truth = {a.x + 0.0045 * 0.5 * std::cos(a.theta), a.y + 0.0045 * 0.5 * std::sin(a.theta), a.theta + 0.0045 * 0.2};
  }
  EXPECT_NEAR(res[0].pose.x, truth.x, 1e-6);
  EXPECT_NEAR(res[0].pose.y, truth.y, 1e-6);
  EXPECT_NEAR(res[0].pose.theta, truth.theta, 1e-9);
  EXPECT_EQ(p.counters().odometry_gaps, 1u);
  // The 0.4 s interval was sub-stepped at the nominal 10 ms period (Q then grows with T, not T²).
  double max_T = 0;
  for (const auto& u : f->controls) max_T = std::max(max_T, u.dt);
  EXPECT_LT(max_T, 0.0101);
  // 0-500, 900-1230, the split, and the gap in ~40 steps (three parts, each rounded up).
  EXPECT_GE(f->controls.size(), 50u + 33u + 40u + 1u);
  EXPECT_LE(f->controls.size(), 50u + 33u + 43u + 1u);
  // The rest of the stream continues from the split point without losing motion.
  auto res2 = p.add_frame(frame_at(2000 * kMs, 2, {}), 0);
  ASSERT_EQ(res2.size(), 1u);
  const auto end = odom_at(2000 * kMs).pose2();
  // Splitting the 10 ms step at the frame stamp adds a lateral term v·T·ω·T' ≈ 2.5 µm.
  EXPECT_NEAR(res2[0].pose.x, end.x, 1e-5);
  EXPECT_NEAR(res2[0].pose.y, end.y, 1e-5);
  EXPECT_NEAR(res2[0].pose.theta, end.theta, 1e-9);
}

TEST(SlamPipeline, AGapThroughACornerLosesNoMotion) {
  // Straight 2 s at 0.5 m/s, a 90° turn in 2 s, straight 2 s; the samples from 1.5 s to 4.8 s are
  // lost (a backend restart). The pose after the gap must be the dead-reckoned one: a single
  // constant-curvature arc over the gap would miss it by tens of centimetres.
  auto dr = [](core::TimeNs t) {
    core::Pose2 p;
    const int n = static_cast<int>(t / (10 * kMs));
    for (int i = 0; i < n; ++i) {
      const double s = 0.01 * i;
      const double w = (s >= 2.0 && s < 4.0) ? M_PI / 4.0 : 0.0;
      p = {p.x + 0.01 * 0.5 * std::cos(p.theta), p.y + 0.01 * 0.5 * std::sin(p.theta), p.theta + 0.01 * w};
    }
    core::Odometry o;
    o.header.stamp_ns = t;
    o.position = {p.x, p.y, 0};
    o.orientation = core::yaw_quaternion(p.theta);
    return o;
  };
  auto filt = std::make_unique<RecordingFilter>();
  SlamPipeline p(std::move(filt));
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 6000 * kMs; t += 10 * kMs)
    if (t <= 1500 * kMs || t >= 4800 * kMs) p.add_odometry(dr(t));
  auto res = p.add_frame(frame_at(6000 * kMs, 1, {}), 0);
  ASSERT_EQ(res.size(), 1u);
  const auto end = dr(6000 * kMs).pose2();
  EXPECT_NEAR(res[0].pose.x, end.x, 1e-6);
  EXPECT_NEAR(res[0].pose.y, end.y, 1e-6);
  EXPECT_NEAR(core::wrap_angle(res[0].pose.theta - end.theta), 0.0, 1e-9);
  EXPECT_EQ(p.counters().odometry_gaps, 1u);
}

TEST(SlamPipeline, AFrameFarBeyondTheOdometryWaitsInsteadOfExtrapolating) {
  // A restarted estimator (or a dropped odometry link): frames 2 s past the last odometry sample must
  // not be extrapolated with the last velocity (turning, that puts the robot metres off); they wait
  // for the odometry and are then predicted from it exactly; past max_frame_wait_ns they are dropped.
  auto filt = std::make_unique<RecordingFilter>();
  SlamPipelineOptions opt;
  opt.max_odometry_wait_ns = 100 * kMs;
  opt.max_extrapolation_ns = 500 * kMs;
  opt.max_frame_wait_ns = 3000 * kMs;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity());
  for (core::TimeNs t = 0; t <= 1000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  EXPECT_TRUE(p.add_frame(frame_at(3000 * kMs, 1, {}), 0).empty());
  EXPECT_TRUE(p.poll(2000 * kMs).empty());  // waited 2 s > max_odometry_wait: still waiting
  for (core::TimeNs t = 2900 * kMs; t <= 3100 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  auto r = p.poll(2100 * kMs);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_FALSE(r[0].extrapolated);
  const auto truth = odom_at(3000 * kMs).pose2();
  EXPECT_NEAR(r[0].pose.x, truth.x, 1e-6);
  EXPECT_NEAR(r[0].pose.y, truth.y, 1e-6);
  EXPECT_NEAR(r[0].pose.theta, truth.theta, 1e-9);
  // No odometry ever reaches this one: dropped after max_frame_wait_ns, counted; a close one extrapolates.
  EXPECT_TRUE(p.add_frame(frame_at(5000 * kMs, 2, {}), 3000 * kMs).empty());
  EXPECT_TRUE(p.poll(5900 * kMs).empty());
  EXPECT_TRUE(p.poll(6100 * kMs).empty());
  EXPECT_EQ(p.counters().frames_dropped_no_odometry, 1u);
  EXPECT_EQ(p.queued_frames(), 0u);
  auto r3 = p.add_frame(frame_at(3300 * kMs, 3, {}), 7000 * kMs);
  EXPECT_TRUE(r3.empty());
  r3 = p.poll(7200 * kMs);
  ASSERT_EQ(r3.size(), 1u);
  EXPECT_TRUE(r3[0].extrapolated);
}

TEST(SlamPipeline, FramesWaitForOdometryThenExtrapolate) {
  auto filt = std::make_unique<RecordingFilter>();
  SlamPipeline::State st;
  SlamPipelineOptions opt;
  opt.max_odometry_wait_ns = 100 * kMs;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity());
  for (core::TimeNs t = 0; t <= 100 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  EXPECT_TRUE(p.add_frame(frame_at(150 * kMs, 1, {}), /*now*/ 0).empty());  // odometry not there yet
  EXPECT_EQ(p.queued_frames(), 1u);
  p.add_odometry(odom_at(110 * kMs));
  EXPECT_TRUE(p.poll(50 * kMs).empty());  // still waiting
  auto r = p.poll(120 * kMs);             // waited long enough: extrapolated
  ASSERT_EQ(r.size(), 1u);
  EXPECT_TRUE(r[0].extrapolated);
  EXPECT_NEAR(r[0].pose.x, odom_at(150 * kMs).pose2().x, 1e-3);  // constant velocity: close
  // Late odometry then corrects the extrapolation through the difference of dead-reckoned poses.
  for (core::TimeNs t = 120 * kMs; t <= 300 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  auto r2 = p.add_frame(frame_at(300 * kMs, 2, {}), 200 * kMs);
  ASSERT_EQ(r2.size(), 1u);
  EXPECT_FALSE(r2[0].extrapolated);
  // A unicycle cannot step sideways, so the extrapolation's tiny lateral error (µm) is not undone.
  EXPECT_NEAR(r2[0].pose.x, odom_at(300 * kMs).pose2().x, 1e-5);
  EXPECT_NEAR(r2[0].pose.theta, odom_at(300 * kMs).pose2().theta, 1e-9);
  // An older frame is dropped and counted.
  p.add_frame(frame_at(250 * kMs, 3, {}), 300 * kMs);
  EXPECT_EQ(p.counters().frames_out_of_order, 1u);
  EXPECT_EQ(p.counters().extrapolated, 1u);
}

TEST(SlamPipeline, TrackLengthLimitsAndPlaceMatchAliases) {
  auto filt = std::make_unique<RecordingFilter>();
  auto* f = filt.get();
  SlamPipelineOptions opt;
  opt.min_track_length = 2;
  opt.max_new_landmarks = 3;
  opt.max_observations = 5;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity());
  for (core::TimeNs t = 0; t <= 1000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  // Frame 1: five new tracks seen once → none is a landmark yet.
  auto r1 = p.add_frame(frame_at(100 * kMs, 1, {{1, 1}, {2, 1}, {3, 1}, {4, 1}, {5, 1}}), 0);
  ASSERT_EQ(r1.size(), 1u);
  EXPECT_TRUE(f->updates.back().empty());
  EXPECT_EQ(r1[0].candidates, 0u);
  // Frame 2: seen twice → at most 3 new landmarks this frame (longest tracks first).
  auto r2 = p.add_frame(frame_at(200 * kMs, 2, {{1, 2}, {2, 2}, {3, 2}, {4, 5}, {5, 2}}), 0);
  ASSERT_EQ(f->updates.back().size(), 3u);
  EXPECT_EQ(f->updates.back()[0].landmark_id, 4u);  // the longest track
  // Frame 3: the 3 landmarks are updated first, then new ones up to the total of 5.
  p.add_frame(frame_at(300 * kMs, 3, {{1, 3}, {2, 3}, {3, 3}, {4, 6}, {5, 3}, {6, 9}}), 0);
  EXPECT_EQ(f->updates.back().size(), 5u);
  // A place match: new track 100 re-observes old landmark 4 → its observations update landmark 4.
  core::PlaceMatch m;
  core::Correspondence c;
  c.track_id = 100;
  c.landmark_id = 4;
  m.correspondences.push_back(c);
  c.track_id = 101;
  c.landmark_id = 999;  // unknown landmark: ignored
  m.correspondences.push_back(c);
  EXPECT_EQ(p.add_place_match(m), 1u);
  EXPECT_EQ(p.landmark_of(100), 4u);
  auto r4 = p.add_frame(frame_at(400 * kMs, 4, {{100, 1}}), 0);
  ASSERT_EQ(r4.size(), 1u);
  ASSERT_EQ(f->updates.back().size(), 1u);
  EXPECT_EQ(f->updates.back()[0].landmark_id, 4u);
  EXPECT_EQ(r4[0].loop_observations, 1u);
  // Dynamic features and far points are skipped.
  auto fr = frame_at(500 * kMs, 5, {{4, 7}, {7, 1}});
  fr.features[0].dynamic = true;
  fr.features[1].point_B = Eigen::Vector3d(40, 0, 0);
  p.add_frame(fr, 0);
  EXPECT_TRUE(f->updates.back().empty());
  // The pipeline state round-trips (checkpoints).
  const auto st = p.state();
  auto filt2 = std::make_unique<RecordingFilter>();
  SlamPipeline q(std::move(filt2), opt);
  q.restore(st);
  EXPECT_EQ(q.landmark_of(100), 4u);
  EXPECT_EQ(q.last_odometry_stamp(), p.last_odometry_stamp());
}

TEST(SlamPipeline, ActiveWindowArchivesUnseenLandmarksExactlyAndReactivatesThem) {
  auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
  const SlamFilter* f = filt.get();
  SlamPipelineOptions opt;
  opt.same_track_return = SlamPipelineOptions::SameTrackReturn::kReinsert;  // the reinsertion path (loop closures use it)
  opt.min_track_length = 1;
  opt.max_active_landmarks = 10;
  opt.archive_unseen_frames = 2;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  std::vector<std::pair<std::uint64_t, std::uint32_t>> first, second;
  for (std::uint64_t id = 1; id <= 8; ++id) first.push_back({id, 5});
  for (std::uint64_t id = 11; id <= 18; ++id) second.push_back({id, 5});
  std::uint64_t k = 0;
  for (int i = 0; i < 3; ++i, ++k) p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, first), 0);
  ASSERT_EQ(f->num_landmarks(), 8u);
  const auto before = f->landmark(3);
  ASSERT_TRUE(before);
  // 16 landmarks > 10: the 8 unseen ones leave the filter (down to 80 % of the bound at most), the map keeps all.
  p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, second), 0);
  ++k;
  const auto b = p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, second), 0);
  ++k;
  ASSERT_EQ(b.size(), 1u);
  // The first set becomes eligible once unseen for archive_unseen_frames frames.
  p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, second), 0);
  ++k;
  EXPECT_LE(f->num_landmarks(), 10u);
  EXPECT_GE(p.archived_landmarks(), 6u);
  EXPECT_EQ(p.map().size(), 16u);
  std::set<std::uint64_t> ids;
  for (const auto& l : p.map()) ids.insert(l.id);
  EXPECT_EQ(ids.size(), 16u);  // nothing lost, nothing duplicated
  EXPECT_FALSE(f->has_landmark(1));
  EXPECT_GT(p.counters().archived, 0u);
  // Re-observing an archived landmark brings it back with the archived estimate as its prior.
  const auto archived = [&] {
    for (const auto& l : p.map())
      if (l.id == 1) return l;
    return LandmarkEstimate{};
  }();
  ASSERT_EQ(archived.id, 1u);
  p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, {{1, 6}}), 0);
  EXPECT_TRUE(f->has_landmark(1));
  EXPECT_EQ(p.counters().reactivated, 1u);
  EXPECT_EQ(p.map().size(), 16u);
  const auto back = f->landmark(1);
  ASSERT_TRUE(back);
  // The archived estimate is the prior: the new observation alone (this frame's point in the world
  // frame) would put the landmark elsewhere (the test's features do not move with the robot); the
  // fused estimate lies strictly between, and its covariance is no larger than the archived marginal.
  const auto r = f->pose();
  const Eigen::Vector3d alone(r.x + 2.0 * std::cos(r.theta) - 0.1 * std::sin(r.theta), r.y + 2.0 * std::sin(r.theta) + 0.1 * std::cos(r.theta),
                              0.5);
  EXPECT_GT((alone - archived.mean.head<3>()).norm(), 0.1);
  EXPECT_LT((back->mean.head<3>() - archived.mean.head<3>()).norm(), (alone - archived.mean.head<3>()).norm());
  EXPECT_LT((back->mean.head<3>() - alone).norm(), (alone - archived.mean.head<3>()).norm());
  EXPECT_LE(back->covariance.trace(), archived.covariance.trace() + 1e-12);
  EXPECT_EQ(back->observations, archived.observations + 1);
}

TEST(SlamPipeline, TheActiveWindowStaysBoundedWhenAFrameSeesManyArchivedLandmarks) {
  // A loop closure: a frame re-observes far more archived landmarks than it can use. Only the ones it
  // uses come back (before, every one seen was reactivated and then counted as seen, and the demo's
  // EKF held 4x its window on the second lap); and a window overflowing 1.5x the bound is trimmed
  // even of landmarks seen a few frames ago.
  auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
  const SlamFilter* f = filt.get();
  SlamPipelineOptions opt;
  opt.min_track_length = 1;
  opt.max_active_landmarks = 10;
  opt.archive_unseen_frames = 100;  // the soft rule alone would never archive in this test
  opt.max_observations = 8;
  opt.max_new_landmarks = 8;
  opt.archive_min_observations = 0;  // keep the once-seen landmarks and do not fuse the test's
  opt.merge_radius_m = 0;            // coincident points: this test counts them
  opt.same_track_return = SlamPipelineOptions::SameTrackReturn::kReinsert;  // returns as at a loop closure
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 3000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  std::uint64_t k = 0;
  auto next_frame = [&](std::vector<std::pair<std::uint64_t, std::uint32_t>> tracks) {
    p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, std::move(tracks)), 0);
    ++k;
  };
  // Five frames of 8 new landmarks each: 40 landmarks, the window holds at most 1.5 x 10.
  for (std::uint64_t set = 0; set < 5; ++set) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> tracks;
    for (std::uint64_t id = 1; id <= 8; ++id) tracks.push_back({set * 10 + id, 3});
    next_frame(tracks);
    EXPECT_LE(f->num_landmarks(), 15u) << "frame " << k;
    for (const auto& [id, len] : tracks) EXPECT_TRUE(f->has_landmark(id)) << "this frame's landmark " << id << " was archived";
  }
  EXPECT_EQ(p.map().size(), 40u);  // nothing lost
  ASSERT_GE(p.archived_landmarks(), 25u);
  // A frame seeing all 32 archived ones (and no active one) brings back only the 8 it observes.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> all;
  for (std::uint64_t set = 0; set < 4; ++set)
    for (std::uint64_t id = 1; id <= 8; ++id) all.push_back({set * 10 + id, 9});
  const auto reactivated_before = p.counters().reactivated;
  next_frame(all);
  EXPECT_EQ(p.counters().reactivated - reactivated_before, 8u);
  EXPECT_LE(f->num_landmarks(), 15u);
  EXPECT_EQ(p.map().size(), 40u);
}

TEST(SlamPipeline, ArchivingIsExactMarginalizationOfTheCovarianceState) {
  // Removing landmarks from a covariance filter keeps the rest of the joint covariance unchanged.
  auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
  filt->initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-4);
  std::vector<Observation> obs;
  for (std::uint64_t id = 1; id <= 4; ++id) {
    Observation o;
    o.landmark_id = id;
    o.z = Eigen::Vector3d(2.0 + 0.3 * static_cast<double>(id), 0.2 * static_cast<double>(id) - 0.5, 0.4);
    o.R = Eigen::Matrix3d::Identity() * 1e-3;
    obs.push_back(o);
  }
  filt->update(obs);
  filt->predict({0.1, 0.5, 0.1, Eigen::Matrix2d::Identity() * 1e-3});
  filt->update(obs);
  ASSERT_TRUE(filt->supports_archiving());
  const auto P_rr = filt->pose_covariance();
  const auto l4 = *filt->landmark(4);
  const auto pose = filt->pose();
  EXPECT_EQ(filt->remove_landmarks({2, 3}), 2u);
  EXPECT_EQ(filt->num_landmarks(), 2u);
  EXPECT_TRUE(filt->pose_covariance().isApprox(P_rr, 1e-14));
  EXPECT_NEAR(filt->pose().x, pose.x, 1e-15);
  const auto l4b = *filt->landmark(4);
  EXPECT_TRUE(l4b.mean.isApprox(l4.mean, 1e-14));
  EXPECT_TRUE(l4b.covariance.isApprox(l4.covariance, 1e-14));
  EXPECT_EQ(filt->landmark_ids(), (std::vector<std::uint64_t>{1, 4}));
  EXPECT_FALSE(filt->insert_landmark(l4));  // already present
}

TEST(SlamPipeline, PendingTracksAreForgottenWhenTheFrontEndDropsThem) {
  // Tracks that never become landmarks (here: every frame brings 5 fresh one-frame tracks and the
  // landmark limit is 0) must not accumulate in the pipeline state (memory, checkpoint size).
  SlamPipelineOptions opt;
  opt.max_new_landmarks = 0;
  SlamPipeline p(std::make_unique<RecordingFilter>(), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity());
  for (int k = 1; k <= 200; ++k) {
    const core::TimeNs t = k * 100 * kMs;
    for (core::TimeNs s = t - 90 * kMs; s <= t; s += 10 * kMs) p.add_odometry(odom_at(s));
    std::vector<std::pair<std::uint64_t, std::uint32_t>> tracks;
    for (std::uint64_t j = 0; j < 5; ++j) tracks.push_back({static_cast<std::uint64_t>(k) * 10 + j, 1});
    tracks.push_back({7, static_cast<std::uint32_t>(k)});  // one long-lived track
    ASSERT_EQ(p.add_frame(frame_at(t, static_cast<std::uint64_t>(k), tracks), 0).size(), 1u);
  }
  const auto st = p.state();
  EXPECT_LE(st.pending_tracks.size(), 6u);
  bool long_track = false;
  for (const auto& [id, n] : st.pending_tracks) long_track = long_track || (id == 7 && n == 200);
  EXPECT_TRUE(long_track);
}

TEST(SlamPipeline, AFrameInsideAnOdometryGapIsDroppedNotGuessed) {
  // Odometry 0-1 s, then nothing until 3 s (a restart): a frame at 2 s cannot be placed; it is dropped
  // and counted, and the frame at 3.05 s gets the exact dead-reckoned motion over the gap.
  SlamPipeline p(std::make_unique<RecordingFilter>());
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 1000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  for (core::TimeNs t = 3000 * kMs; t <= 3100 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  EXPECT_TRUE(p.add_frame(frame_at(2000 * kMs, 1, {}), 0).empty());
  EXPECT_EQ(p.counters().frames_dropped_no_odometry, 1u);
  auto r = p.add_frame(frame_at(3050 * kMs, 2, {}), 0);
  ASSERT_EQ(r.size(), 1u);
  const auto truth = odom_at(3050 * kMs).pose2();
  EXPECT_NEAR(r[0].pose.x, truth.x, 1e-6);
  EXPECT_NEAR(r[0].pose.y, truth.y, 1e-6);
  EXPECT_NEAR(r[0].pose.theta, truth.theta, 1e-9);
}

namespace {
/// A frame observing fixed world points (W, m) from the true pose of odom_at(t): tracks[i] sees W[i].
core::FeatureFrame world_frame(core::TimeNs t, std::uint64_t index, const std::vector<std::uint64_t>& tracks,
                               const std::vector<Eigen::Vector3d>& W) {
  const core::Odometry o = odom_at(t);
  const core::Pose2 r = o.pose2();
  core::FeatureFrame f = frame_at(t, index, {});
  for (std::size_t i = 0; i < tracks.size(); ++i) {
    const Eigen::Vector2d d = W[i].head<2>() - Eigen::Vector2d(r.x, r.y);
    core::Feature feat;
    feat.has_point = true;
    feat.point_B = Eigen::Vector3d(std::cos(r.theta) * d.x() + std::sin(r.theta) * d.y(),
                                   -std::sin(r.theta) * d.x() + std::cos(r.theta) * d.y(), W[i].z());
    feat.cov_B = Eigen::Matrix3d::Identity() * 1e-4;
    feat.track_id = tracks[i];
    feat.track_length = 5;
    f.features.push_back(feat);
  }
  return f;
}
}  // namespace

TEST(SlamPipeline, ADuplicateOfAnArchivedLandmarkIsFusedIntoItWhenItLeavesTheWindow) {
  // A revisit: new tracks (21-24) of points the map already holds as archived landmarks (1-4). When
  // they leave the window they are fused into the older ids, so the map does not grow with the laps;
  // aliases to them follow. Distinct points (11-18, 31-38) are never fused.
  auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
  SlamPipelineOptions opt;
  opt.min_track_length = 1;
  opt.max_active_landmarks = 6;
  opt.archive_unseen_frames = 2;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  std::vector<Eigen::Vector3d> same, others_a, others_b;
  for (int i = 0; i < 4; ++i) same.emplace_back(4.0 + 0.7 * i, -1.0 + 0.6 * i, 0.5);
  for (int i = 0; i < 8; ++i) others_a.emplace_back(5.0 + 0.6 * i, 2.0 + 0.3 * i, 1.0);
  for (int i = 0; i < 8; ++i) others_b.emplace_back(3.0 + 0.6 * i, -3.0 - 0.3 * i, 1.5);
  std::uint64_t k = 0;
  auto feed = [&](const std::vector<std::uint64_t>& tracks, const std::vector<Eigen::Vector3d>& W) {
    for (int i = 0; i < 3; ++i, ++k)
      ASSERT_EQ(p.add_frame(world_frame(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, tracks, W), 0).size(), 1u);
  };
  feed({1, 2, 3, 4}, same);
  feed({11, 12, 13, 14, 15, 16, 17, 18}, others_a);
  feed({21, 22, 23, 24}, same);
  // a place match aliased track 50 (not seen again yet) to landmark 22, which is fused into 2
  core::PlaceMatch m;
  core::Correspondence c;
  c.track_id = 50;
  c.landmark_id = 22;
  m.correspondences.push_back(c);
  ASSERT_EQ(p.add_place_match(m), 1u);
  feed({31, 32, 33, 34, 35, 36, 37, 38}, others_b);
  EXPECT_EQ(p.counters().merged, 4u);
  std::set<std::uint64_t> ids;
  for (const auto& l : p.map()) ids.insert(l.id);
  for (std::uint64_t id : {1, 2, 3, 4, 11, 18, 31, 38}) EXPECT_TRUE(ids.count(id)) << id;
  for (std::uint64_t id : {21, 22, 23, 24}) EXPECT_FALSE(ids.count(id)) << id;
  EXPECT_EQ(ids.size(), 20u);  // 4 + 8 + 8 instead of 24
  EXPECT_EQ(p.landmark_of(50), 2u);
  for (const auto& l : p.map()) {
    if (l.id >= 1 && l.id <= 4) {
      EXPECT_EQ(l.observations, 6u) << l.id;  // 3 + 3
      EXPECT_LT((l.mean.head<3>() - same[l.id - 1]).norm(), 0.05) << l.id;
    }
  }
}

TEST(SlamPipeline, AliasesAreForgottenOnceTheirTrackIsGone) {
  SlamPipelineOptions opt;
  opt.min_track_length = 1;
  opt.alias_unseen_frames = 5;
  SlamPipeline p(std::make_unique<RecordingFilter>(), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity());
  for (core::TimeNs t = 0; t <= 3000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  p.add_frame(frame_at(100 * kMs, 1, {{4, 1}, {5, 1}}), 0);
  core::PlaceMatch m;
  core::Correspondence c;
  c.track_id = 100;  // stays in view
  c.landmark_id = 4;
  m.correspondences.push_back(c);
  c.track_id = 101;  // never seen again
  c.landmark_id = 5;
  m.correspondences.push_back(c);
  ASSERT_EQ(p.add_place_match(m), 2u);
  for (int k = 2; k <= 20; ++k) p.add_frame(frame_at(k * 100 * kMs, static_cast<std::uint64_t>(k), {{100, 2}}), 0);
  EXPECT_EQ(p.landmark_of(100), 4u);
  EXPECT_EQ(p.landmark_of(101), 101u);
  EXPECT_EQ(p.state().aliases.size(), 1u);
  EXPECT_EQ(p.counters().aliases_expired, 1u);
  // restored aliases get a fresh grace period, then expire too once unseen
  SlamPipeline q(std::make_unique<RecordingFilter>(), opt);
  q.restore(p.state());
  EXPECT_EQ(q.landmark_of(100), 4u);
}

TEST(SlamPipeline, AnArchivedLandmarkSeenAgainByItsOwnTrackRestartsInsteadOfCountingTwice) {
  // A landmark leaves the window while its track goes on (unused), then the track is used again. Its
  // archived estimate shares information with the pose (every earlier observation updated both);
  // putting it back uncorrelated (reinsert) counts that twice and shrinks the pose covariance below
  // what the data support. `restart` initializes it again from the new observation: the pose
  // covariance after the return is then that of one new landmark, larger than with the reinsertion.
  auto run = [](SlamPipelineOptions::SameTrackReturn mode, PipelineCounters& counters, Eigen::Matrix3d& P_after,
                std::optional<LandmarkEstimate>& back, LandmarkEstimate& archived) {
    auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
    const SlamFilter* f = filt.get();
    SlamPipelineOptions opt;
    opt.same_track_return = mode;
    opt.min_track_length = 1;
    opt.max_active_landmarks = 10;
    opt.archive_unseen_frames = 2;
    SlamPipeline p(std::move(filt), opt);
    p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
    for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
    std::vector<std::pair<std::uint64_t, std::uint32_t>> first, second;
    for (std::uint64_t id = 1; id <= 8; ++id) first.push_back({id, 5});
    for (std::uint64_t id = 11; id <= 18; ++id) second.push_back({id, 5});
    std::uint64_t k = 0;
    auto frame = [&](const std::vector<std::pair<std::uint64_t, std::uint32_t>>& tr) {
      p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, tr), 0);
      ++k;
    };
    for (int i = 0; i < 3; ++i) frame(first);
    for (int i = 0; i < 3; ++i) frame(second);
    ASSERT_FALSE(f->has_landmark(1));
    for (const auto& l : p.map())
      if (l.id == 1) archived = l;
    ASSERT_EQ(archived.id, 1u);
    frame({{1, 9}});  // the same track, long: its landmark's own track seen again
    counters = p.counters();
    P_after = f->pose_covariance();
    back = f->landmark(1);
    EXPECT_EQ(p.map().size(), 16u);  // the map keeps the id either way
  };
  PipelineCounters c_restart, c_reinsert;
  Eigen::Matrix3d P_restart, P_reinsert;
  std::optional<LandmarkEstimate> l_restart, l_reinsert;
  LandmarkEstimate a_restart, a_reinsert;
  run(SlamPipelineOptions::SameTrackReturn::kRestart, c_restart, P_restart, l_restart, a_restart);
  run(SlamPipelineOptions::SameTrackReturn::kReinsert, c_reinsert, P_reinsert, l_reinsert, a_reinsert);
  EXPECT_EQ(c_restart.restarted, 1u);
  EXPECT_EQ(c_restart.reactivated, 0u);
  EXPECT_EQ(c_reinsert.reactivated, 1u);
  EXPECT_EQ(c_reinsert.restarted, 0u);
  ASSERT_TRUE(l_restart && l_reinsert);
  // Restarted: a new initialization (one observation), not the archived marginal.
  EXPECT_EQ(l_restart->observations, 1u);
  EXPECT_GT(l_restart->covariance.trace(), a_restart.covariance.trace());
  // Reinserted: the archived marginal as an independent prior pulls the pose covariance down.
  EXPECT_LT(P_reinsert.trace(), P_restart.trace() * 0.999);
}

TEST(SlamPipeline, LandmarkDriftAddsARandomWalkPerFrameSinceTheLastUpdate) {
  // landmark_drift: before an update, each observed landmark gets q × (frames since its last update)
  // × R of the observation, rotated into W.
  auto filt = std::make_unique<RecordingFilter>();
  RecordingFilter* f = filt.get();
  SlamPipelineOptions opt;
  opt.min_track_length = 1;
  opt.landmark_drift = 0.5;
  SlamPipeline p(std::move(filt), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
  p.add_frame(frame_at(100 * kMs, 0, {{1, 3}, {2, 3}}), 0);  // both new: no drift yet
  EXPECT_TRUE(f->noise.empty());
  p.add_frame(frame_at(200 * kMs, 1, {{1, 4}}), 0);
  p.add_frame(frame_at(300 * kMs, 2, {{1, 5}}), 0);
  p.add_frame(frame_at(400 * kMs, 3, {{1, 6}, {2, 4}}), 0);  // landmark 2: three frames since its update
  ASSERT_EQ(f->noise.size(), 4u);
  const auto [id, Q] = f->noise.back();
  EXPECT_EQ(id, 2u);
  const double th = f->pose().theta;
  Eigen::Matrix3d Rz;
  Rz << std::cos(th), -std::sin(th), 0, std::sin(th), std::cos(th), 0, 0, 0, 1;
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * (1e-4 + opt.measurement_cov_floor);
  EXPECT_LT((Q - 0.5 * 3.0 * Rz * R * Rz.transpose()).norm(), 1e-15);
  EXPECT_EQ(f->noise[2].first, 1u);  // landmark 1 at frame 3: one frame
  EXPECT_LT((f->noise[2].second - 0.5 * Rz * R * Rz.transpose()).norm(), 1e-15);
}

TEST(SlamPipelineOptions, LoadKeepsTheWaitsToTheNanosecond) {
  // The waits are configured in seconds and kept in ns: a config that does not name them leaves
  // them exactly as they were (truncation made the default 0.3 s 299999999 ns, and dvslam-sim --world
  // gave other results with any config file than without), and 0.3 s reads as 300000000 ns.
  const SlamPipelineOptions defaults;
  auto other = core::ConfigNode::from_string("max_observations: 60\n", "pipeline.yaml");
  SlamPipelineOptions a;
  a.load(other);
  EXPECT_EQ(a.max_odometry_wait_ns, defaults.max_odometry_wait_ns);
  EXPECT_EQ(a.max_extrapolation_ns, defaults.max_extrapolation_ns);
  EXPECT_EQ(a.max_frame_wait_ns, defaults.max_frame_wait_ns);
  auto named = core::ConfigNode::from_string(
      "max_odometry_wait_s: 0.3\nmax_extrapolation_s: 0.7\nmax_frame_wait_s: 2.9\n", "pipeline.yaml");
  SlamPipelineOptions b;
  b.load(named);
  EXPECT_EQ(b.max_odometry_wait_ns, 300'000'000);
  EXPECT_EQ(b.max_extrapolation_ns, 700'000'000);
  EXPECT_EQ(b.max_frame_wait_ns, 2'900'000'000);
}

TEST(SlamPipeline, ReinsertedLandmarksComeBackWithInflatedCovariances) {
  // reinsert_inflation adds k × R (in W) to a reinserted landmark before its update, and
  // reinsert_intersection multiplies the archived covariance of the N landmarks coming back in one
  // frame by N: the landmark after its returning update is then less certain than with neither.
  auto run = [](double inflation, bool intersection, std::uint32_t window = 1, double* later = nullptr) {
    auto filt = make_filter("ekf", std::make_shared<StereoPointModel>(), ungated());
    const SlamFilter* f = filt.get();
    SlamPipelineOptions opt;
    opt.same_track_return = SlamPipelineOptions::SameTrackReturn::kReinsert;
    opt.reinsert_inflation = inflation;
    opt.reinsert_intersection = intersection;
    opt.reinsert_window_frames = window;
    opt.landmark_drift = 0;
    opt.min_track_length = 1;
    opt.max_active_landmarks = 10;
    opt.archive_unseen_frames = 2;
    SlamPipeline p(std::move(filt), opt);
    p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
    for (core::TimeNs t = 0; t <= 2000 * kMs; t += 10 * kMs) p.add_odometry(odom_at(t));
    std::vector<std::pair<std::uint64_t, std::uint32_t>> first, second;
    for (std::uint64_t id = 1; id <= 8; ++id) first.push_back({id, 5});
    for (std::uint64_t id = 11; id <= 18; ++id) second.push_back({id, 5});
    std::uint64_t k = 0;
    auto frame = [&](const std::vector<std::pair<std::uint64_t, std::uint32_t>>& tr) {
      p.add_frame(frame_at(static_cast<core::TimeNs>(100 * (k + 1)) * kMs, k, tr), 0);
      ++k;
    };
    for (int i = 0; i < 3; ++i) frame(first);
    for (int i = 0; i < 3; ++i) frame(second);
    EXPECT_FALSE(f->has_landmark(1));
    frame({{1, 9}, {2, 9}, {3, 9}});  // three come back together
    EXPECT_EQ(p.counters().reactivated, 3u);
    const double trace = f->landmark(1)->covariance.trace();
    if (later) {  // one more in the next frame: inside the window it counts the three before it
      frame({{1, 10}, {2, 10}, {3, 10}, {4, 9}});
      *later = f->landmark(4)->covariance.trace();
    }
    return trace;
  };
  const double plain = run(0, false), inflated = run(4, false), intersected = run(0, true);
  EXPECT_GT(inflated, plain * 1.01);
  EXPECT_GT(intersected, plain * 1.01);
  EXPECT_GT(run(4, true), std::max(inflated, intersected));
  double next_frame_window1 = 0, next_frame_window100 = 0;
  run(0, true, 1, &next_frame_window1);
  run(0, true, 100, &next_frame_window100);
  EXPECT_GT(next_frame_window100, next_frame_window1 * 1.01);
}
