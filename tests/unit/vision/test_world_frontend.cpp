// The stereo front-end on rendered frames of the default synthetic world (common/sim), against the
// renderer's ground truth (issue #6 acceptance):
// - stereo triangulation (§3.2): ≥ 95 % of the points inside the 3σ ellipsoid of the true surface point;
// - moving objects (§8): ≥ 95 % of the tracks on moving objects labelled dynamic, ≤ 5 % of the static
//   tracks mislabelled.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "dvslam/core/pose_history.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/frontend.hpp"

using namespace dvslam;

namespace {

// The rendered rig is already rectified: left = right intrinsics, right at +baseline along x_C.
vision::StereoCalibration calib_of(const core::StereoRig& rig) {
  vision::StereoCalibration c;
  c.left = rig.left;
  c.right = rig.left;
  c.T_R_L.translation() = Eigen::Vector3d(-rig.baseline, 0, 0);
  c.T_B_L = rig.T_B_C;
  c.rectified = true;
  return c;
}

// (u, v, d) of a point in the left camera frame of the rectified rig.
Eigen::Vector3d uvd(const core::StereoRig& rig, const Eigen::Vector3d& p_C) {
  return {rig.left.cx + rig.left.fx * p_C.x() / p_C.z(), rig.left.cy + rig.left.fy * p_C.y() / p_C.z(),
          rig.left.fx * rig.baseline / p_C.z()};
}

}  // namespace

TEST(WorldFrontend, StereoPointsLieInsideTheirThreeSigmaEllipsoid) {
  auto world = sim::World::load("office_loop");
  sim::StereoRenderer ren(world);
  vision::StereoFrontendOptions fo;
  fo.track = false;
  vision::StereoFrontend fe(fo, calib_of(world->rig()));
  std::vector<double> d2;
  std::size_t inside = 0;
  const double T = world->trajectory().duration_s();
  for (double t = 1.0; t < T; t += 6.0) {
    const auto tn = core::from_seconds(t);
    const auto f = ren.render(tn);
    auto fr = fe.process(f.left, f.right, tn);
    ASSERT_TRUE(fr.ok()) << fr.error().detail;
    const core::Isometry3 T_B_W = f.T_W_B.inverse();
    for (const auto& ft : fr->features) {
      if (!ft.has_point) continue;
      // The true surface point seen through the feature's left pixel (static world or moving object).
      const auto hit = ren.surface_point(tn, sim::Eye::kLeft, ft.u, ft.v);
      if (!hit) continue;
      const Eigen::Vector3d e = ft.point_B - T_B_W * hit->point_W;
      const double m2 = e.dot(ft.cov_B.ldlt().solve(e));
      d2.push_back(m2);
      inside += m2 <= 9.0;
    }
  }
  const double frac = static_cast<double>(inside) / static_cast<double>(d2.size());
  std::printf("[triangulation] %zu points, inside 3 sigma: %.4f, squared Mahalanobis median %.3f p99 %.3f\n", d2.size(),
              frac, core::median(d2), core::percentile(d2, 0.99));
  EXPECT_GT(d2.size(), 5000u);
  EXPECT_GE(frac, 0.95);
  // Not vacuous: the covariance is not inflated beyond the errors (median d² of a consistent 3-D
  // Gaussian is 2.37; the §3.2 model is conservative for the noise-free rendered pixels, not absurdly so).
  EXPECT_GT(core::median(d2), 0.002);
}

namespace {

struct TrackTruth {
  Eigen::Vector3d p_W0;  ///< true surface point of the first observation (W, at t0)
  int object{-1};
  core::TimeNs t0{0};
  int observations{0};   ///< with a stereo point
  bool last_dynamic{false};
  bool ever_dynamic{false};
  double max_motion_sigma{0};  ///< largest (u, v, d) displacement from the static hypothesis (σ units)
};

struct DynamicStats {
  std::size_t moving{0}, moving_dynamic{0}, observable{0}, observable_dynamic{0}, stat{0}, static_dynamic{0};
};

// Runs the tracking front-end at the world's rate over [t0, t1) with odometry-predicted motion.
void run_window(const std::shared_ptr<const sim::World>& world, double t0, double t1,
                std::map<std::uint64_t, TrackTruth>& tracks) {
  sim::StereoRenderer ren(world);
  vision::StereoFrontendOptions fo;
  vision::StereoFrontend fe(fo, calib_of(world->rig()));
  sim::OdometrySimulator odo(world->trajectory(), world->odometry_options());
  const auto samples = odo.generate_all();
  const auto dr = sim::dead_reckon(samples, core::Pose2());
  core::PoseHistory prior;
  for (std::size_t i = 0; i < samples.size(); ++i) prior.add(samples[i].t_ns, dr[i]);
  const auto& rig = world->rig();
  const double dt = 1.0 / world->camera_rate_hz();
  core::TimeNs tprev = -1;
  for (double t = t0; t < t1; t += dt) {
    const auto tn = core::from_seconds(t);
    const auto f = ren.render(tn);
    core::Isometry3 T_prev_curr = core::Isometry3::Identity();
    if (tprev >= 0) {
      const auto rel = prior.relative(tprev, tn);
      ASSERT_TRUE(rel);
      T_prev_curr = *rel;
    }
    auto fr = fe.process(f.left, f.right, tn, T_prev_curr);
    ASSERT_TRUE(fr.ok()) << fr.error().detail;
    tprev = tn;
    const core::Isometry3 T_C_W = f.T_W_CL.inverse();
    for (const auto& ft : fr->features) {
      auto it = tracks.find(ft.track_id);
      if (it == tracks.end()) {
        const auto hit = ren.surface_point(tn, sim::Eye::kLeft, ft.u, ft.v);
        if (!hit) continue;
        TrackTruth tr;
        tr.p_W0 = hit->point_W;
        tr.object = hit->object;
        tr.t0 = tn;
        it = tracks.emplace(ft.track_id, tr).first;
      }
      TrackTruth& tr = it->second;
      if (!ft.has_point) continue;
      ++tr.observations;
      tr.last_dynamic = ft.dynamic;
      tr.ever_dynamic = tr.ever_dynamic || ft.dynamic;
      if (tr.object >= 0) {
        // Where a static point would be vs. where the object carried it (σ: 1 px in u, v; 0.3 px in d).
        const auto k = static_cast<std::size_t>(tr.object);
        const Eigen::Vector3d p_O = world->object_pose(k, tr.t0).inverse() * tr.p_W0;
        const Eigen::Vector3d p_W = world->object_pose(k, tn) * p_O;
        const Eigen::Vector3d a = T_C_W * tr.p_W0, b = T_C_W * p_W;
        if (a.z() > 0.1 && b.z() > 0.1) {
          const Eigen::Vector3d d = uvd(rig, a) - uvd(rig, b);
          tr.max_motion_sigma = std::max(tr.max_motion_sigma, std::hypot(d.x(), d.y(), d.z() / 0.3));
        }
      }
    }
  }
}

DynamicStats dynamic_stats(const std::map<std::uint64_t, TrackTruth>& tracks, int min_observations,
                           double observable_sigma) {
  DynamicStats s;
  for (const auto& [id, tr] : tracks) {
    if (tr.observations < min_observations) continue;
    if (tr.object >= 0) {
      ++s.moving;
      s.moving_dynamic += tr.last_dynamic;
      if (tr.max_motion_sigma >= observable_sigma) {
        ++s.observable;
        s.observable_dynamic += tr.last_dynamic;
      }
    } else {
      ++s.stat;
      s.static_dynamic += tr.last_dynamic;
    }
  }
  return s;
}

}  // namespace

// §8 on the default world's two moving objects (a cart on the first corridor, a person on the third):
// one window of the first lap per object (the frames in which it is in view). A track's label is the
// front-end's at its last stereo observation. The bounds apply to tracks of ≥ 8 stereo observations;
// shorter ones are reported (and must mostly be labelled too). "Observable" (reported only): the
// moving point's displacement from the static hypothesis exceeded 4 σ of one observation at least once
// (an object far away moving along the viewing ray looks static to any ego-motion test).
TEST(WorldFrontend, TracksOnMovingObjectsAreLabelledDynamic) {
  auto world = sim::World::load("office_loop");
  ASSERT_EQ(world->moving_objects().size(), 2u);
  std::map<std::uint64_t, TrackTruth> cart, person;
  run_window(world, 29.0, 40.0, person);  // the person, seen from the second corridor
  run_window(world, 61.0, 80.0, cart);    // the cart, from the fourth corridor and the turn
  std::map<std::uint64_t, TrackTruth> all = cart;
  for (const auto& [id, tr] : person) all.emplace(id + (1ull << 40), tr);
  for (int mo : {5, 8, 10}) {
    const DynamicStats q = dynamic_stats(all, mo, 4.0);
    std::printf("[dynamic] tracks with >= %d stereo observations: moving %zu, labelled dynamic %zu (%.3f; observable %zu: "
                "%.3f); static %zu, mislabelled %zu (%.4f)\n",
                mo, q.moving, q.moving_dynamic, double(q.moving_dynamic) / double(q.moving), q.observable,
                double(q.observable_dynamic) / double(q.observable), q.stat, q.static_dynamic,
                double(q.static_dynamic) / double(q.stat));
  }
  // The bound on tracks of ≥ 8 observations (0.8 s): shorter ones have had 2-4 votes at most.
  const DynamicStats sc = dynamic_stats(cart, 8, 4.0), sp = dynamic_stats(person, 8, 4.0);
  const DynamicStats s = dynamic_stats(all, 8, 4.0);
  ASSERT_GT(sc.moving, 30u);
  ASSERT_GT(sp.moving, 30u);
  ASSERT_GT(s.stat, 2000u);
  EXPECT_GE(static_cast<double>(s.moving_dynamic), 0.95 * static_cast<double>(s.moving));
  EXPECT_LE(static_cast<double>(s.static_dynamic), 0.05 * static_cast<double>(s.stat));
  // Short tracks (5-7 observations) are not ignored: most are labelled too.
  const DynamicStats s5 = dynamic_stats(all, 5, 4.0);
  EXPECT_GE(static_cast<double>(s5.moving_dynamic), 0.85 * static_cast<double>(s5.moving));
  EXPECT_LE(static_cast<double>(s5.static_dynamic), 0.05 * static_cast<double>(s5.stat));
}
