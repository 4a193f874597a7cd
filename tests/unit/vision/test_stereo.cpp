// Stereo matching, sub-pixel disparity and triangulation with covariance (ALGORITHMS.md §3.2).
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/stereo.hpp"
#include "dvslam/vision/surf.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

core::StereoRig test_rig() {
  core::StereoRig rig;
  rig.left.width = 752;
  rig.left.height = 480;
  rig.left.fx = 450.0;
  rig.left.fy = 452.0;  // fx ≠ fy to exercise the general form
  rig.left.cx = 370.0;
  rig.left.cy = 240.0;
  rig.baseline = 0.11;
  rig.T_B_C = core::Isometry3::Identity();
  rig.T_B_C.linear() = core::R_B_C_forward();
  rig.T_B_C.translation() = Eigen::Vector3d(0.2, 0.05, 0.6);
  return rig;
}

/// A right image that is the left shifted by a constant sub-pixel disparity d: R(x) = L(x + d).
cv::Mat shifted_right(const cv::Mat& left, double d) {
  cv::Mat R;
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, -d, 0, 1, 0);
  cv::warpAffine(left, R, M, left.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return R;
}

}  // namespace

TEST(Triangulation, JacobianMatchesCentralDifferences) {
  const core::StereoRig rig = test_rig();
  for (const Eigen::Vector3d& in :
       {Eigen::Vector3d(100, 50, 20), Eigen::Vector3d(600, 400, 3.5), Eigen::Vector3d(371, 239, 60)}) {
    const Eigen::Matrix3d J = triangulation_jacobian(rig, in.x(), in.y(), in.z());
    Eigen::Matrix3d Jn;
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-5 * std::max(1.0, std::fabs(in(k)));
      Eigen::Vector3d a = in, b = in;
      a(k) += h;
      b(k) -= h;
      Jn.col(k) = (*rig.triangulate(a.x(), a.y(), a.z()) - *rig.triangulate(b.x(), b.y(), b.z())) / (2 * h);
    }
    EXPECT_LT((J - Jn).norm(), 1e-6 * (1 + J.norm())) << "at " << in.transpose() << "\nJ=\n" << J << "\nJn=\n" << Jn;
  }
}

TEST(Triangulation, CovarianceMatchesMonteCarloOfPixelNoise) {
  const core::StereoRig rig = test_rig();
  TriangulationOptions o;
  o.pixel_sigma = 0.5;
  o.max_range = 1000;
  std::mt19937 rng(31);
  std::normal_distribution<double> n(0.0, o.pixel_sigma);
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.4, -0.2, 1.5), Eigen::Vector3d(-1.0, 0.3, 2.5), Eigen::Vector3d(0.5, 0.5, 3.5)}) {
    const auto s = rig.project_stereo(p);
    ASSERT_TRUE(s);
    const auto sp = triangulate_stereo(rig, s->x(), s->y(), s->x() - s->z(), o);
    ASSERT_TRUE(sp);
    EXPECT_TRUE(sp->p_C.isApprox(p, 1e-9));
    // Noise on u_L, v (left image only: the right row is the same after rectification) and u_R.
    const int N = 40000;
    std::vector<Eigen::Vector3d> samples;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int i = 0; i < N; ++i) {
      const double uL = s->x() + n(rng), v = s->y() + n(rng), uR = s->z() + n(rng);
      const auto q = rig.triangulate(uL, v, uL - uR);
      ASSERT_TRUE(q);
      samples.push_back(*q);
      mean += *q;
    }
    mean /= N;
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& q : samples) C += (q - mean) * (q - mean).transpose();
    C /= (N - 1);
    // First-order covariance vs the sample covariance: within the sampling error and the
    // linearization error (σ_d/d ≤ 5 % here; the variance of 1/d grows by ≈ 3 (σ_d/d)² beyond first order).
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(sp->cov_C(r, r) / C(r, r), 1.0, 0.06) << "diag " << r << " at Z=" << p.z();
      for (int c = r + 1; c < 3; ++c) {
        const double rho_lin = sp->cov_C(r, c) / std::sqrt(sp->cov_C(r, r) * sp->cov_C(c, c));
        const double rho_mc = C(r, c) / std::sqrt(C(r, r) * C(c, c));
        EXPECT_NEAR(rho_lin, rho_mc, 0.03) << "correlation " << r << c << " at Z=" << p.z();
      }
    }
    // σ_Z = Z² σ_d / (f b) with σ_d = √2 σ_px.
    EXPECT_NEAR(std::sqrt(sp->cov_C(2, 2)),
                p.z() * p.z() * std::sqrt(2.0) * o.pixel_sigma / (rig.left.fx * rig.baseline), 1e-9);
    // Robot frame: rotated by R_BC, translated by t_BC.
    EXPECT_TRUE(sp->p_B.isApprox(rig.T_B_C * p, 1e-12));
    EXPECT_TRUE(sp->cov_B.isApprox(rig.T_B_C.linear() * sp->cov_C * rig.T_B_C.linear().transpose(), 1e-12));
  }
}

TEST(Triangulation, RejectsSmallDisparityFarPointsAndNaN) {
  const core::StereoRig rig = test_rig();
  TriangulationOptions o;
  o.min_disparity = 1.0;
  o.max_range = 20.0;
  EXPECT_FALSE(triangulate_stereo(rig, 300, 200, 0.5, o));
  EXPECT_FALSE(triangulate_stereo(rig, 300, 200, -3, o));
  EXPECT_FALSE(triangulate_stereo(rig, 300, 200, 2.0, o));  // Z = 450·0.11/2 = 24.75 m > 20
  EXPECT_TRUE(triangulate_stereo(rig, 300, 200, 3.0, o));   // 16.5 m
  EXPECT_FALSE(triangulate_stereo(rig, std::nan(""), 200, 3.0, o));
  EXPECT_FALSE(triangulate_stereo(rig, 300, 200, std::numeric_limits<double>::infinity(), o));
}

TEST(StereoMatching, PatchRefinementRecoversSubPixelDisparityBetterThanKeypoints) {
  const cv::Mat L0 = euroc_image(0);
  ASSERT_FALSE(L0.empty());
  const double d_true = 12.37;
  // Independent sensor noise in the two images (σ = 2 grey levels): the keypoint positions are then
  // localized independently, as in a real pair.
  const cv::Mat R = add_noise(shifted_right(L0, d_true), 2.0, 2);
  const cv::Mat L = add_noise(L0, 2.0, 1);
  Surf surf;
  auto fl = surf.detect_and_describe(L);
  auto fr = surf.detect_and_describe(R);
  ASSERT_TRUE(fl.ok() && fr.ok());
  StereoMatchOptions o;
  o.require_refinement = false;  // keep the unrefined ones to count them
  const auto patch = match_stereo(*fl, *fr, o, L, R);
  o.subpixel = StereoMatchOptions::SubPixel::kKeypoint;
  const auto kp = match_stereo(*fl, *fr, o);
  std::vector<double> e_patch, e_kp;
  int refined = 0;
  for (const auto& m : patch) {
    if (m.refined) {
      e_patch.push_back(std::fabs(m.disparity - d_true));
      ++refined;
    }
  }
  for (const auto& m : kp) e_kp.push_back(std::fabs(m.disparity - d_true));
  ASSERT_GT(refined, 200);
  const double med_patch = core::median(e_patch), med_kp = core::median(e_kp);
  std::printf(
      "sub-pixel disparity |error| median / p90: patch %.3f / %.3f px (%d refined of %zu), keypoints %.3f / %.3f px "
      "(%zu)\n",
      med_patch, core::percentile(e_patch, 0.9), refined, patch.size(), med_kp, core::percentile(e_kp, 0.9), kp.size());
  EXPECT_LT(med_patch, 0.08);
  EXPECT_LT(med_patch, 0.8 * med_kp);
  EXPECT_LT(core::percentile(e_patch, 0.9), 0.7 * core::percentile(e_kp, 0.9));
  // Every match respects the band, the disparity range and one-to-one pairing (left-right check).
  std::set<int> rights;
  for (const auto& m : patch) {
    EXPECT_LE(std::fabs(fl->keypoints[static_cast<std::size_t>(m.left)].y -
                        fr->keypoints[static_cast<std::size_t>(m.right)].y),
              o.row_band_px);
    EXPECT_GE(m.disparity, o.min_disparity);
    EXPECT_TRUE(rights.insert(m.right).second) << "right feature used twice";
  }
}

TEST(StereoMatching, RefineDisparityRejectsTexturelessAndOutOfImage) {
  const cv::Mat flat(100, 100, CV_8UC1, cv::Scalar(90));
  EXPECT_FALSE(refine_disparity(flat, flat, 50, 50, 10, 3, 2, 0.7));
  const cv::Mat L = euroc_image(0);
  const cv::Mat R = shifted_right(L, 5.0);
  EXPECT_FALSE(refine_disparity(L, R, 2, 100, 5, 3, 2, 0.7));    // patch leaves the left image
  EXPECT_FALSE(refine_disparity(L, R, 400, 478, 5, 3, 2, 0.7));  // bottom border
  EXPECT_FALSE(refine_disparity(L, R, 6, 100, 5, 3, 2, 0.7));    // right patch leaves the right image
  EXPECT_FALSE(refine_disparity(L, cv::Mat(), 400, 200, 5, 3, 2, 0.7));
}

TEST(StereoMatching, KittiDisparitiesAgreeWithTheProvidedDisparityImage) {
  // kitti_snippets/seq00_slambook2/disparity_left.png: 8-bit, integer disparities 1..120 px of
  // left.png (slambook2 ch8 reads it as uchar disparity); so it checks to ±1 px quantization + its
  // own matching errors.
  const cv::Mat L = load_gray(kitti("seq00_slambook2/left.png")), R = load_gray(kitti("seq00_slambook2/right.png"));
  const cv::Mat D = cv::imread(kitti("seq00_slambook2/disparity_left.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(D.type(), CV_8UC1);
  ASSERT_EQ(D.size(), L.size());
  Surf surf;
  auto fl = surf.detect_and_describe(L);
  auto fr = surf.detect_and_describe(R);
  ASSERT_TRUE(fl.ok() && fr.ok());
  const auto m = match_stereo(*fl, *fr, StereoMatchOptions{}, L, R);
  std::vector<double> err;
  for (const auto& x : m)
    err.push_back(std::fabs(
        x.disparity - D.at<std::uint8_t>(static_cast<int>(std::lround(x.v)), static_cast<int>(std::lround(x.u)))));
  ASSERT_GT(err.size(), 300u);
  const double within1 = static_cast<double>(std::count_if(err.begin(), err.end(), [](double e) { return e <= 1.0; })) /
                         static_cast<double>(err.size());
  std::printf("KITTI seq00 pair: %zu stereo matches, |d - d_png| median %.3f px, within 1 px %.3f\n", err.size(),
              core::median(err), within1);
  EXPECT_LT(core::median(err), 0.5);
  EXPECT_GT(within1, 0.8);
  // Depths from the calibration: positive, and beyond the car's bonnet.
  auto calib = datasets::read_kitti_pyslam(kitti("seq00_slambook2/calib_from_pyslam_KITTI00-02.txt"));
  ASSERT_TRUE(calib.ok());
  const StereoRectifier rect(*calib);
  TriangulationOptions to;
  to.max_range = 80;
  std::vector<double> z;
  for (const auto& x : m)
    if (auto p = triangulate_stereo(rect.rig(), x.u, x.v, x.disparity, to)) z.push_back(p->p_C.z());
  EXPECT_GT(z.size(), 300u);
  // Disparities of the reference stop at 120 px, i.e. 3.2 m: nearly everything is farther.
  EXPECT_GT(core::percentile(z, 0.05), 3.0);
}

TEST(StereoMatching, EurocRectifiedPairGivesPlausibleRoomDepths) {
  auto calib = datasets::read_euroc_stereo(dvslam::test::data_path("euroc_v101_micro/mav0"));
  ASSERT_TRUE(calib.ok());
  const StereoRectifier rect(*calib);
  cv::Mat L, R;
  ASSERT_TRUE(rect.rectify(euroc_image(0, "cam0"), euroc_image(0, "cam1"), L, R).ok());
  Surf surf;
  auto fl = surf.detect_and_describe(L);
  auto fr = surf.detect_and_describe(R);
  const auto m = match_stereo(*fl, *fr, StereoMatchOptions{}, L, R);
  std::vector<double> z;
  for (const auto& x : m)
    if (auto p = triangulate_stereo(rect.rig(), x.u, x.v, x.disparity)) z.push_back(p->p_C.z());
  std::printf("EuRoC rectified pair: %zu matches, %zu points, median depth %.2f m\n", m.size(), z.size(),
              core::median(z));
  ASSERT_GT(z.size(), 250u);
  // The Vicon room is about 8 m across; the MAV sits near its middle.
  EXPECT_GT(core::median(z), 1.0);
  EXPECT_LT(core::median(z), 6.0);
  EXPECT_LT(core::percentile(z, 0.95), 15.0);
}

TEST(StereoMatching, OptionsLoadAndValidate) {
  auto n = core::ConfigNode::from_string(
      "row_band_px: 2\nmin_disparity: 2\nmax_disparity: 90\nsubpixel: keypoint\npatch_radius: 4\n");
  StereoMatchOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.subpixel, StereoMatchOptions::SubPixel::kKeypoint);
  EXPECT_EQ(o.max_disparity, 90);
  auto bad = core::ConfigNode::from_string("subpixel: magic\n");
  EXPECT_THROW(o.load(bad), core::ConfigError);
  auto inv = core::ConfigNode::from_string("min_disparity: 50\nmax_disparity: 20\n");
  StereoMatchOptions p;
  EXPECT_THROW(p.load(inv), core::ConfigError);
}
