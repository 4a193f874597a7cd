// Real data: KITTI odometry seq 06, frame 12 as a stereo keyframe (AKAZE M-SURF features matched along the
// rectified rows and triangulated), frame 13 as a monocular query. The database retrieves frame 12 and
// PnP verification recovers the ground-truth motion between the two frames (~1.2 m forward).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "dvslam/place/database.hpp"
#include "dvslam/place/extractor.hpp"
#include "test_support.hpp"

namespace dvslam::place {
namespace {

// KITTI 04-12 rectified cam0 (calib_from_pyslam_KITTI04-12.txt)
constexpr double kFx = 707.0912, kCx = 601.8873, kCy = 183.1104, kBf = 379.8145;

core::FeatureFrame frame_of(const ExtractedFeatures& f, std::uint64_t index) {
  core::FeatureFrame fr = to_feature_frame(f, index, static_cast<core::TimeNs>(index) * 100'000'000);
  fr.fx = fr.fy = kFx;
  fr.cx = kCx;
  fr.cy = kCy;
  fr.baseline = kBf / kFx;
  fr.T_B_C.linear() = core::R_B_C_forward();  // KITTI camera: x right, y down, z forward
  return fr;
}

// Left-right matching along rows and triangulation (§3.2), σ_d = 0.5 px.
void add_stereo_points(core::FeatureFrame& fr, const ExtractedFeatures& L, const ExtractedFeatures& R) {
  const Eigen::Matrix3d R_B_C = core::R_B_C_forward();
  int n = 0;
  for (std::size_t i = 0; i < L.descriptors.size(); ++i) {
    float best = 1e9f, second = 1e9f;
    std::size_t bj = 0;
    for (std::size_t j = 0; j < R.descriptors.size(); ++j) {
      const double d = L.keypoints[i].pt.x - R.keypoints[j].pt.x;
      if (std::abs(L.keypoints[i].pt.y - R.keypoints[j].pt.y) > 1.5 || d <= 1.0 || d > 200) continue;
      const float dist = distance2(L.descriptors[i], R.descriptors[j]);
      if (dist < best) {
        second = best;
        best = dist;
        bj = j;
      } else if (dist < second) {
        second = dist;
      }
    }
    if (best > 0.3f * 0.3f || best > 0.8f * 0.8f * second) continue;
    const double disp = L.keypoints[i].pt.x - R.keypoints[bj].pt.x;
    const double z = kBf / disp, u = L.keypoints[i].pt.x, v = L.keypoints[i].pt.y;
    const Eigen::Vector3d p_C((u - kCx) * z / kFx, (v - kCy) * z / kFx, z);
    // J of (x, y, z) w.r.t. (u, v, d)
    Eigen::Matrix3d J;
    J << z / kFx, 0, -p_C.x() / disp, 0, z / kFx, -p_C.y() / disp, 0, 0, -z / disp;
    const Eigen::Matrix3d C_C = J * (0.25 * Eigen::Matrix3d::Identity()) * J.transpose();
    auto& f = fr.features[i];
    f.has_point = true;
    f.point_B = R_B_C * p_C;
    f.cov_B = R_B_C * C_C * R_B_C.transpose();
    f.disparity = static_cast<float>(disp);
    ++n;
  }
  ASSERT_GT(n, 50);
}

core::Isometry3 kitti_pose(const std::string& path, int frame) {
  std::ifstream in(path);
  std::string line;
  for (int i = 0; i <= frame; ++i) std::getline(in, line);
  std::istringstream s(line);
  core::Isometry3 T = core::Isometry3::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) s >> T.matrix()(r, c);
  return T;
}

TEST(PlaceRealKitti, StereoKeyframeMonocularQueryPnpMatchesGroundTruth) {
  const std::string d06 = test::data_path("kitti_snippets/seq06_pyslam/");
  const std::string d00 = test::data_path("kitti_snippets/seq00_slambook2/");
  KazeOptions ko;
  ko.max_features = 1500;
  const auto ex = make_akaze_msurf_extractor(ko);
  auto load = [&](const std::string& p) {
    cv::Mat im = cv::imread(p, cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(im.empty()) << p;
    return ex(im);
  };
  // vocabulary from another sequence (seq 00), never from the frames under test
  std::vector<std::vector<Descriptor>> train;
  for (const char* f : {"000001.png", "000002.png", "000003.png", "000004.png", "000005.png", "left.png", "right.png"})
    train.push_back(load(d00 + f).descriptors);
  VocabularyOptions vo;
  vo.branching = 8;
  vo.levels = 3;
  vo.descriptor_type = "msurf64";
  auto vocab = Vocabulary::train(train, vo);
  ASSERT_TRUE(vocab);
  auto vp = std::make_shared<const Vocabulary>(std::move(vocab).value());

  const auto L12 = load(d06 + "kitti06-12.png"), R12 = load(d06 + "kitti06-12-R.png"),
             L13 = load(d06 + "kitti06-13.png"), L435 = load(d06 + "kitti06-435.png");
  core::FeatureFrame kf = frame_of(L12, 12);
  add_stereo_points(kf, L12, R12);
  const core::FeatureFrame other = frame_of(L435, 435);  // another place of the same sequence, no depth
  const core::FeatureFrame query = frame_of(L13, 13);

  PlaceDatabaseOptions o;
  o.min_keyframe_gap = 1;
  o.min_time_gap_s = 0;
  o.temporal_consistency = 1;
  o.normalization = PlaceDatabaseOptions::Normalization::kNone;
  o.min_normalized_score = 0.0;
  o.direct_index_level = 1;
  PlaceDatabase db(vp, o);
  ASSERT_TRUE(db.add_keyframe(other));
  ASSERT_TRUE(db.add_keyframe(kf));
  const QueryResult r = db.query_detailed(query);
  ASSERT_FALSE(r.candidates.empty());
  EXPECT_EQ(r.candidates[0].frame_index, 12u);  // retrieval: the neighbouring frame scores best
  ASSERT_TRUE(r.match) << r.outcome << (r.verifications.empty() ? "" : ": " + r.verifications.back().reason);
  EXPECT_EQ(r.match->keyframe_index, 12u);
  EXPECT_EQ(r.verifications.back().method, "pnp");
  EXPECT_GE(r.match->inliers, 30u);

  // ground truth: poses are T_W_C (camera 0); in the robot frame T_kf_query = T_B_C T_C12_C13 T_C_B
  const std::string poses = test::data_path("kitti_snippets/poses/06_poses.txt");
  const core::Isometry3 T_C12_C13 = kitti_pose(poses, 12).inverse() * kitti_pose(poses, 13);
  const core::Isometry3 T_true = kf.T_B_C * T_C12_C13 * kf.T_B_C.inverse();
  ASSERT_GT(T_true.translation().norm(), 1.0);
  std::printf("kitti 06 12->13: %u inliers, translation error %.3f m of %.3f m, rotation error %.4f rad\n",
              r.match->inliers, (r.match->T_kf_query.translation() - T_true.translation()).norm(),
              T_true.translation().norm(),
              Eigen::AngleAxisd(r.match->T_kf_query.linear().transpose() * T_true.linear()).angle());
  EXPECT_LT((r.match->T_kf_query.translation() - T_true.translation()).norm(), 0.15)
      << "estimated " << r.match->T_kf_query.translation().transpose() << " true " << T_true.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(r.match->T_kf_query.linear().transpose() * T_true.linear()).angle(), 0.02);
  // the correspondences point at keyframe features that have 3D points, and query features of frame 13
  for (const auto& c : r.match->correspondences) {
    EXPECT_LT(c.feature_index, query.features.size());
    EXPECT_EQ(c.track_id, query.features[c.feature_index].track_id);
    EXPECT_GT(c.old_point.x(), 0.5);  // in front of the keyframe's robot
  }
}

}  // namespace
}  // namespace dvslam::place
