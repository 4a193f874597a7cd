// The information filters behind the SLAM pipeline (the estimator service's and the offline runs' path):
// by default they keep every landmark (the SEIF's cost is bounded by sparsity, not by a window), and a
// SEIF with every landmark active and no sparsification equals the EIF through the pipeline too. With
// SeifOptions::archiving the SEIF's map is bounded by the window like the covariance filters', and its
// exact marginalization loses nothing the rest of the estimate needs.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/seif.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

constexpr core::TimeNs kMs = 1'000'000;

/// Dead-reckoned odometry of a robot driving v = 0.5 m/s, ω = 0.2 rad/s (Euler, 10 ms steps from 0).
core::Odometry odom_at(core::TimeNs t) {
  const int n = static_cast<int>(std::llround(core::to_seconds(t) / 0.01));
  core::Pose2 p;
  for (int i = 0; i < n; ++i) p = {p.x + 0.005 * std::cos(p.theta), p.y + 0.005 * std::sin(p.theta), p.theta + 0.002};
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

/// Frame k sees tracks k .. k+5 (a sliding window over 30 tracks), each at a fixed body-frame point
/// perturbed per frame, so landmarks leave view and the active window would archive them.
core::FeatureFrame frame(std::uint64_t k, std::map<std::uint64_t, std::uint32_t>& seen) {
  core::FeatureFrame f;
  f.header.stamp_ns = static_cast<core::TimeNs>(k) * 100 * kMs;
  f.frame_index = k;
  for (std::uint64_t id = k; id < k + 6; ++id) {
    core::Feature feat;
    feat.has_point = true;
    const double a = 0.37 * static_cast<double>(id), e = 0.01 * std::sin(1.3 * static_cast<double>(k + id));
    feat.point_B = Eigen::Vector3d(3.0 + std::cos(a) + e, std::sin(a) - e, 0.3 + 0.1 * std::cos(2.0 * a));
    feat.cov_B = Eigen::Matrix3d::Identity() * 1e-3;
    feat.track_id = id;
    feat.track_length = ++seen[id];
    f.features.push_back(feat);
  }
  return f;
}

SlamPipeline make_pipeline(std::unique_ptr<SlamFilter> f, std::size_t max_active_landmarks = 5) {
  SlamPipelineOptions opt;
  opt.max_active_landmarks = max_active_landmarks;  // 5: far fewer than the map: a covariance filter archives
  opt.archive_unseen_frames = 1;
  SlamPipeline p(std::move(f), opt);
  p.initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  return p;
}

void drive(SlamPipeline& p, int frames) {
  std::map<std::uint64_t, std::uint32_t> seen;
  p.add_odometry(odom_at(0));
  for (int k = 1; k <= frames; ++k) {
    const auto f = frame(static_cast<std::uint64_t>(k), seen);
    for (core::TimeNs t = p.last_odometry_stamp() + 10 * kMs; t <= f.header.stamp_ns + 10 * kMs; t += 10 * kMs)
      p.add_odometry(odom_at(t));
    p.add_frame(f, 0);
  }
}

}  // namespace

TEST(SeifPipeline, InformationFiltersKeepEveryLandmarkAndSeifEqualsEifThroughThePipeline) {
  auto model = std::make_shared<StereoPointModel>();
  SeifOptions so;
  so.max_active = 1000;
  so.sparsify = false;
  so.refine = SeifOptions::Refine::kJoint;  // re-linearize after each observation, like the EIF's sequential updates
  so.landmark_noise = true;  // the pipeline's landmark drift, as the EIF applies it (the default)
  so.archiving = false;      // keep every landmark, as the EIF does (the default archives)
  SlamPipeline seif = make_pipeline(std::make_unique<Seif>(model, FilterOptions{}, so));
  SlamPipeline eif = make_pipeline(std::make_unique<Eif>(model));
  SlamPipeline seif_default = make_pipeline(make_filter("seif", model));
  SlamPipeline ekf = make_pipeline(make_filter("ekf", model));
  for (SlamPipeline* p : {&seif, &eif, &seif_default, &ekf}) drive(*p, 24);

  // The covariance filter's window archives (fusing duplicates, culling points seen < 3 times); the
  // EIF and a SEIF with archiving off do not (supports_archiving). The default SEIF archives like the
  // EKF (issue 18: the same map management, and a bounded cost of its exact pose covariance).
  EXPECT_GT(ekf.archived_landmarks(), 0u);
  EXPECT_LE(ekf.filter().num_landmarks(), 12u);
  EXPECT_TRUE(seif_default.filter().supports_archiving());
  EXPECT_EQ(seif_default.archived_landmarks(), ekf.archived_landmarks());
  EXPECT_EQ(seif_default.filter().num_landmarks(), ekf.filter().num_landmarks());
  for (SlamPipeline* p : {&seif, &eif}) {
    EXPECT_FALSE(p->filter().supports_archiving()) << p->filter().kind();
    EXPECT_EQ(p->archived_landmarks(), 0u) << p->filter().kind();
    // every landmark the EKF started is in its map, or was fused into an archived one or culled (counted)
    EXPECT_EQ(p->filter().num_landmarks(),
              ekf.filter().num_landmarks() + ekf.archived_landmarks() + ekf.counters().merged + ekf.counters().culled)
        << p->filter().kind();
  }
  EXPECT_GE(seif.filter().num_landmarks(), 20u);
  EXPECT_LE(dynamic_cast<const Seif&>(seif_default.filter()).active_ids().size(), 30u);

  // SEIF (A ≥ N, no sparsification: its joint pose + active recovery is then exact, and with
  // refine: joint it runs after every observation) == EIF, amortized μ and exact map alike.
  const auto& s = dynamic_cast<const Seif&>(seif.filter());
  const auto& e = dynamic_cast<const Eif&>(eif.filter());
  const Eigen::VectorXd ds = s.mean_vector() - e.mean_vector();
  EXPECT_LT(ds.cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((s.pose_covariance() - e.pose_covariance()).cwiseAbs().maxCoeff(), 1e-9);
  const auto ms = seif.map(), me = eif.map();
  ASSERT_EQ(ms.size(), me.size());
  for (std::size_t i = 0; i < ms.size(); ++i) {
    EXPECT_EQ(ms[i].id, me[i].id);
    EXPECT_LT((ms[i].mean - me[i].mean).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(SeifPipeline, ArchivingSeifBoundsItsMapAndMarginalizesExactly) {
  auto model = std::make_shared<StereoPointModel>();
  SeifOptions so;
  so.max_active = 1000;
  so.sparsify = false;
  so.refine = SeifOptions::Refine::kJoint;
  so.archiving = false;
  SeifOptions sa = so;
  sa.archiving = true;
  SlamPipeline keep = make_pipeline(std::make_unique<Seif>(model, FilterOptions{}, so));
  SlamPipeline arch = make_pipeline(std::make_unique<Seif>(model, FilterOptions{}, sa));
  SeifOptions sd;  // the defaults (sparsified: PR, A = 30; archiving; landmark drift)
  sd.max_active = 5;  // fewer than the window: the sparsification is at work
  SlamPipeline arch_default = make_pipeline(std::make_unique<Seif>(model, FilterOptions{}, sd));
  SlamPipeline ekf = make_pipeline(make_filter("ekf", model));
  for (SlamPipeline* p : {&keep, &arch, &arch_default, &ekf}) drive(*p, 40);

  EXPECT_EQ(keep.archived_landmarks(), 0u);
  EXPECT_GE(keep.filter().num_landmarks(), 40u);
  for (SlamPipeline* p : {&arch, &arch_default}) {
    EXPECT_TRUE(p->filter().supports_archiving());
    EXPECT_GT(p->archived_landmarks(), 0u);
    EXPECT_LE(p->filter().num_landmarks(), 12u);
    // every landmark is in the filter, the archive, or was fused or culled (counted)
    EXPECT_EQ(p->filter().num_landmarks() + p->archived_landmarks() + p->counters().merged + p->counters().culled,
              keep.filter().num_landmarks());
  }
  // A landmark leaves the window for good here (frame k sees tracks k..k+5): marginalizing it out is
  // exact, so the archiving SEIF (no sparsification: every step exact) has the keeping SEIF's pose
  // posterior, mean and covariance.
  EXPECT_LT(
      std::hypot(arch.filter().pose().x - keep.filter().pose().x, arch.filter().pose().y - keep.filter().pose().y),
      1e-9);
  EXPECT_LT(std::abs(core::wrap_angle(arch.filter().pose().theta - keep.filter().pose().theta)), 1e-9);
  EXPECT_LT((arch.filter().pose_covariance() - keep.filter().pose_covariance()).cwiseAbs().maxCoeff(), 1e-9);
  // and the landmarks still in both filters have the same means.
  const auto& a = dynamic_cast<const Seif&>(arch.filter());
  const auto& k = dynamic_cast<const Seif&>(keep.filter());
  int compared = 0;
  for (std::uint64_t id : a.landmark_ids()) {
    const auto la = a.landmark(id), lk = k.landmark(id);
    ASSERT_TRUE(la && lk) << id;
    EXPECT_LT((la->mean - lk->mean).cwiseAbs().maxCoeff(), 1e-9) << id;
    ++compared;
  }
  EXPECT_GE(compared, 5);
  // The sparsified default stays close to the exact one.
  EXPECT_LT(std::hypot(arch_default.filter().pose().x - keep.filter().pose().x,
                       arch_default.filter().pose().y - keep.filter().pose().y),
            0.05);
}
