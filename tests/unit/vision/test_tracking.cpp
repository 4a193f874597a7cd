// Frame-to-frame tracking and the moving-object labels (ALGORITHMS.md §6, §8).
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <map>
#include <random>
#include <set>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/stereo.hpp"
#include "dvslam/vision/surf.hpp"
#include "dvslam/vision/tracking.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

core::StereoRig rig_640() {
  core::StereoRig rig;
  rig.left.width = 640;
  rig.left.height = 480;
  rig.left.fx = rig.left.fy = 450;
  rig.left.cx = 319.5;
  rig.left.cy = 239.5;
  rig.baseline = 0.12;
  rig.T_B_C = core::Isometry3::Identity();
  rig.T_B_C.linear() = core::R_B_C_forward();
  rig.T_B_C.translation() = Eigen::Vector3d(0.1, 0, 0.5);
  return rig;
}

std::vector<core::Feature> features_of(const FeatureSet& fs) {
  std::vector<core::Feature> out;
  for (std::size_t i = 0; i < fs.size(); ++i) {
    core::Feature f;
    f.u = fs.keypoints[i].x;
    f.v = fs.keypoints[i].y;
    f.scale = fs.keypoints[i].scale;
    f.laplacian = fs.keypoints[i].laplacian;
    f.descriptor = fs.descriptors[i];
    out.push_back(f);
  }
  return out;
}

core::Descriptor random_descriptor(std::mt19937& rng) {
  std::normal_distribution<float> n(0, 1);
  core::Descriptor d;
  double s = 0;
  for (float& v : d) {
    v = n(rng);
    s += static_cast<double>(v) * v;
  }
  for (float& v : d) v = static_cast<float>(v / std::sqrt(s));
  return d;
}

core::Isometry3 planar_motion(double dx, double dy, double dyaw) {
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = core::rot_z(dyaw);
  T.translation() = Eigen::Vector3d(dx, dy, 0);
  return T;
}

}  // namespace

TEST(Tracking, NearlyStaticEurocSequenceKeepsStableTracks) {
  auto calib = datasets::read_euroc_stereo(dvslam::test::data_path("euroc_v101_micro/mav0"));
  ASSERT_TRUE(calib.ok());
  const StereoRectifier rect(*calib);
  Tracker tracker(TrackerOptions{}, rect.rig());
  Surf surf;
  std::map<std::uint64_t, Eigen::Vector2d> first_pos;
  std::size_t n0 = 0;
  const int frames = 10;
  std::vector<core::Feature> last;
  for (int k = 0; k < frames; ++k) {
    cv::Mat L, R;
    ASSERT_TRUE(rect.rectify(euroc_image(k, "cam0"), euroc_image(k, "cam1"), L, R).ok());
    auto fs = surf.detect_and_describe(L);
    ASSERT_TRUE(fs.ok());
    auto feats = features_of(*fs);
    const TrackStats st = tracker.update(feats, core::Isometry3::Identity());
    std::set<std::uint64_t> ids;
    for (const auto& f : feats) {
      EXPECT_TRUE(ids.insert(f.track_id).second) << "duplicate track id in frame " << k;
      EXPECT_GE(f.track_length, 1u);
      EXPECT_FALSE(f.dynamic);  // no points: no §8 test
      if (k == 0) first_pos[f.track_id] = {f.u, f.v};
    }
    if (k == 0) {
      n0 = feats.size();
      EXPECT_EQ(st.started, feats.size());
    } else {
      EXPECT_GT(st.continued, feats.size() * 6 / 10) << "frame " << k;
    }
    last = feats;
  }
  // Tracks of frame 0 still alive after 10 frames, observed every time. The MAV drifts slowly, so the
  // image moves coherently: each track's displacement must agree with the median displacement (a
  // track that hopped to another feature would not).
  std::vector<Eigen::Vector2d> disp;
  for (const auto& f : last) {
    const auto it = first_pos.find(f.track_id);
    if (it == first_pos.end() || f.track_length != static_cast<std::uint32_t>(frames)) continue;
    disp.push_back(Eigen::Vector2d(f.u, f.v) - it->second);
  }
  std::vector<double> dx, dy;
  for (const auto& d : disp) {
    dx.push_back(d.x());
    dy.push_back(d.y());
  }
  const Eigen::Vector2d med(core::median(dx), core::median(dy));
  int coherent = 0;
  for (const auto& d : disp) coherent += (d - med).norm() < 4.0;
  std::printf(
      "EuRoC 10 frames: %zu of %zu frame-0 features tracked through all frames, median image motion (%.1f, %.1f) px, "
      "%d coherent\n",
      disp.size(), n0, med.x(), med.y(), coherent);
  EXPECT_GT(disp.size(), n0 * 4 / 10);
  EXPECT_GT(coherent, static_cast<int>(disp.size() * 9 / 10));
}

TEST(Tracking, PredictionFollowsAShiftedImage) {
  const cv::Mat I0 = euroc_image(4);
  ASSERT_FALSE(I0.empty());
  const double sx = 37.0, sy = -5.0;
  cv::Mat I1;
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, sx, 0, 1, sy);
  cv::warpAffine(I0, I1, M, I0.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  Surf surf;
  auto f0 = features_of(*surf.detect_and_describe(I0));
  auto f1_template = features_of(*surf.detect_and_describe(I1));
  core::StereoRig rig = rig_640();
  rig.left.width = I0.cols;
  rig.left.height = I0.rows;
  // Without a prediction the 37 px shift is outside the 24 px search disc: only chance look-alikes of
  // EuRoC's repetitive texture continue.
  {
    Tracker t(TrackerOptions{}, rig);
    auto a = f0;
    t.update(a, core::Isometry3::Identity());
    auto b = f1_template;
    const auto st = t.update(b, core::Isometry3::Identity());
    EXPECT_LT(st.continued, b.size() / 5);
  }
  // With the shift predicted the tracks continue, onto the right features.
  Tracker t(TrackerOptions{}, rig);
  auto a = f0;
  t.update(a, core::Isometry3::Identity());
  std::map<std::uint64_t, Eigen::Vector2d> pos0;
  for (const auto& f : a) pos0[f.track_id] = {f.u, f.v};
  auto b = f1_template;
  const auto st = t.update(b, core::Isometry3::Identity(), [&](const TrackState& s) {
    return std::optional<Eigen::Vector2d>(s.uv + Eigen::Vector2d(sx, sy));
  });
  int correct = 0;
  for (const auto& f : b) {
    if (f.track_length != 2) continue;
    const Eigen::Vector2d expect = pos0.at(f.track_id) + Eigen::Vector2d(sx, sy);
    correct += (Eigen::Vector2d(f.u, f.v) - expect).norm() < 2.0 + 0.5 * f.scale;
  }
  std::printf("shifted image: %zu continued of %zu, %d at the right place\n", st.continued, b.size(), correct);
  EXPECT_GT(st.continued, b.size() * 6 / 10);
  EXPECT_GT(correct, static_cast<int>(st.continued * 97 / 100));
}

TEST(Tracking, RigPredictionFromOdometryKeepsIdsOfMovingCamera) {
  // Synthetic 3D points seen by a robot moving forward and turning; features carry their true points.
  const core::StereoRig rig = rig_640();
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> ux(4, 12), uy(-4, 4), uz(-0.3, 2.0);
  struct P {
    Eigen::Vector3d p_W;
    core::Descriptor d;
  };
  std::vector<P> world;
  for (int i = 0; i < 400; ++i) world.push_back({Eigen::Vector3d(ux(rng), uy(rng), uz(rng)), random_descriptor(rng)});
  const core::Isometry3 step = planar_motion(0.25, 0.0, 0.04);
  for (bool use_odometry : {true, false}) {
    Tracker tracker(TrackerOptions{}, rig);
    core::Isometry3 T_W_B = core::Isometry3::Identity();
    std::map<std::uint64_t, int> id_to_point;
    int swaps = 0;
    std::size_t continued = 0, observed = 0;
    for (int k = 0; k < 6; ++k) {
      if (k > 0) T_W_B = T_W_B * step;
      std::vector<core::Feature> feats;
      std::vector<int> which;
      for (int i = 0; i < static_cast<int>(world.size()); ++i) {
        const Eigen::Vector3d p_B = T_W_B.inverse() * world[static_cast<std::size_t>(i)].p_W;
        const auto uv = rig.left.project(rig.T_B_C.inverse() * p_B);
        if (!uv || !rig.left.in_image(*uv, 5)) continue;
        core::Feature f;
        f.u = static_cast<float>(uv->x());
        f.v = static_cast<float>(uv->y());
        f.scale = 2;
        f.descriptor = world[static_cast<std::size_t>(i)].d;
        f.has_point = true;
        f.point_B = p_B;
        f.cov_B = 1e-4 * Eigen::Matrix3d::Identity();
        feats.push_back(f);
        which.push_back(i);
      }
      const auto st = tracker.update(feats, k == 0 || !use_odometry ? core::Isometry3::Identity() : step);
      if (k > 0) {
        continued += st.continued;
        observed += feats.size();
      }
      for (std::size_t j = 0; j < feats.size(); ++j) {
        auto [it, inserted] = id_to_point.emplace(feats[j].track_id, which[j]);
        if (!inserted && it->second != which[j]) ++swaps;
      }
    }
    std::printf("odometry prediction %s: %zu of %zu observations continued a track, %d id swaps\n",
                use_odometry ? "on" : "off", continued, observed, swaps);
    EXPECT_EQ(swaps, 0);
    if (use_odometry)
      EXPECT_GT(continued, observed * 9 / 10);
    else
      EXPECT_LT(continued, observed / 2);  // a 0.25 m + 2.3° step moves points beyond the search disc
  }
}

TEST(Tracking, TracksSurviveShortGapsAndAgeOut) {
  const core::StereoRig rig = rig_640();
  std::mt19937 rng(52);
  core::Feature f;
  f.u = 300;
  f.v = 200;
  f.scale = 2;
  f.descriptor = random_descriptor(rng);
  TrackerOptions o;
  o.max_missed_frames = 2;
  Tracker t(o, rig);
  std::vector<core::Feature> one{f}, none;
  t.update(one, core::Isometry3::Identity());
  const auto id = one[0].track_id;
  t.update(none, core::Isometry3::Identity());
  t.update(none, core::Isometry3::Identity());
  one = {f};
  t.update(one, core::Isometry3::Identity());
  EXPECT_EQ(one[0].track_id, id);  // missed 2 frames: still the same track
  EXPECT_EQ(one[0].track_length, 2u);
  for (int i = 0; i < 3; ++i) t.update(none, core::Isometry3::Identity());
  one = {f};
  const auto st = t.update(one, core::Isometry3::Identity());
  EXPECT_NE(one[0].track_id, id);  // missed 3 > 2: a new track
  EXPECT_EQ(st.started, 1u);
  EXPECT_EQ(one[0].track_length, 1u);
  t.reset();
  EXPECT_TRUE(t.tracks().empty());
}

class DynamicLabels : public ::testing::TestWithParam<bool> {};

TEST_P(DynamicLabels, MovingObjectTracksAreLabelledDynamic) {
  // §8 on synthetic geometry: static points and points on an object moving 0.15 m per frame sideways
  // while the robot drives forward; stereo points with their §3.2 covariance and pixel noise.
  const core::StereoRig rig = rig_640();
  std::mt19937 rng(53);
  std::uniform_real_distribution<double> ux(3, 10), uy(-3, 3), uz(-0.2, 1.5);
  std::normal_distribution<double> px(0, 0.5);
  TriangulationOptions to;
  to.pixel_sigma = 0.5;
  struct P {
    Eigen::Vector3d p_W;
    core::Descriptor d;
    bool moving;
  };
  std::vector<P> world;
  for (int i = 0; i < 300; ++i)
    world.push_back({Eigen::Vector3d(ux(rng), uy(rng), uz(rng)), random_descriptor(rng), i % 5 == 0});
  const core::Isometry3 step = planar_motion(0.2, 0.0, 0.02);
  const Eigen::Vector3d object_velocity(0.0, 0.15, 0.0);  // m per frame, world
  std::normal_distribution<double> odo_t(0, 0.01), odo_r(0, 0.003);
  const bool ransac = GetParam();
  TrackerOptions o;
  o.ego_motion_ransac = ransac;
  // The anchor test's per-observation noise is this test's: 0.5 px pixels, disparity √2 · 0.5 px
  // (the defaults describe the front-end's patch-refined disparity).
  o.anchor_pixel_sigma = 0.5;
  o.anchor_disparity_sigma = 0.75;
  if (!ransac) {
    // Without the consensus the odometry must be good and its noise stated: perfect odometry here.
    o.motion_sigma_m = 0.002;
    o.motion_sigma_rad = 0.0005;
  }
  Tracker tracker(o, rig);
  core::Isometry3 T_W_B = core::Isometry3::Identity();
  std::size_t refined = 0;
  std::map<std::uint64_t, bool> last_label;
  std::map<std::uint64_t, bool> is_moving;
  for (int k = 0; k < 8; ++k) {
    if (k > 0) T_W_B = T_W_B * step;
    std::vector<core::Feature> feats;
    std::vector<bool> moving;
    for (const auto& w : world) {
      const Eigen::Vector3d p_W = w.moving ? Eigen::Vector3d(w.p_W + k * object_velocity) : w.p_W;
      const Eigen::Vector3d p_C = rig.T_B_C.inverse() * (T_W_B.inverse() * p_W);
      const auto s = rig.project_stereo(p_C);
      if (!s || !rig.left.in_image(s->head<2>(), 5)) continue;
      const double uL = s->x() + px(rng), v = s->y() + px(rng), uR = s->z() + px(rng);
      const auto sp = triangulate_stereo(rig, uL, v, uL - uR, to);
      if (!sp) continue;
      core::Feature f;
      f.u = static_cast<float>(uL);
      f.v = static_cast<float>(v);
      f.scale = 2;
      f.descriptor = w.d;
      f.has_point = true;
      f.point_B = sp->p_B;
      f.cov_B = sp->cov_B;
      feats.push_back(f);
      moving.push_back(w.moving);
    }
    // Odometry: the true step, with noise when the consensus is there to correct it.
    const core::Isometry3 odo = ransac ? step * planar_motion(odo_t(rng), odo_t(rng), odo_r(rng)) : step;
    const auto st = tracker.update(feats, k == 0 ? core::Isometry3::Identity() : odo);
    if (k > 0 && ransac) {
      EXPECT_TRUE(st.ego_motion_refined) << "frame " << k;
      EXPECT_LT((st.T_prev_curr.translation() - step.translation()).norm(), 0.01);
      refined += st.ego_motion_refined;
    }
    for (std::size_t j = 0; j < feats.size(); ++j) {
      last_label[feats[j].track_id] = feats[j].dynamic;
      is_moving[feats[j].track_id] = moving[j];
      if (feats[j].track_length < 4) last_label.erase(feats[j].track_id);  // too young to judge
    }
  }
  if (ransac) {
    EXPECT_EQ(refined, 7u);
  }
  int mov = 0, mov_dyn = 0, stat = 0, stat_dyn = 0;
  for (const auto& [id, dyn] : last_label) {
    if (is_moving[id]) {
      ++mov;
      mov_dyn += dyn;
    } else {
      ++stat;
      stat_dyn += dyn;
    }
  }
  std::printf("dynamic labels (%s): moving %d/%d labelled, static %d/%d mislabelled\n",
              ransac ? "noisy odometry + RANSAC consensus" : "exact odometry", mov_dyn, mov, stat_dyn, stat);
  ASSERT_GT(mov, 20);
  ASSERT_GT(stat, 100);
  EXPECT_GE(mov_dyn, 0.95 * mov);
  EXPECT_LE(stat_dyn, 0.05 * stat);
}

INSTANTIATE_TEST_SUITE_P(Tracking, DynamicLabels, ::testing::Values(true, false));

TEST(Tracking, OptionsLoad) {
  auto n = core::ConfigNode::from_string(
      "search_radius_px: 20\nmax_missed_frames: 4\ndynamic_window: 6\ndynamic_min_votes: 4\n");
  TrackerOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.search_radius_px, 20);
  EXPECT_EQ(o.max_missed_frames, 4);
  auto bad = core::ConfigNode::from_string("dynamic_window: 2\ndynamic_min_votes: 3\n");
  TrackerOptions b;
  EXPECT_THROW(b.load(bad), core::ConfigError);
}
