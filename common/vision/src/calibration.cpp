#include "dvslam/vision/calibration.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace dvslam::vision {
namespace fs = std::filesystem;

namespace {

core::Error bad(const std::string& source, const std::string& what) {
  return core::make_error("bad_calibration", source + ": " + what);
}

bool is_rotation(const Eigen::Matrix3d& R) {
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-5 && std::fabs(R.determinant() - 1.0) < 1e-5;
}

std::string fmt_list(const std::vector<double>& v) {
  std::ostringstream o;
  o << std::setprecision(17) << "[";
  for (std::size_t i = 0; i < v.size(); ++i) o << (i ? ", " : "") << v[i];
  o << "]";
  return o.str();
}

std::vector<double> to_list(const core::Isometry3& T) {
  std::vector<double> v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.push_back(T.linear()(r, c));
    v.push_back(T.translation()(r));
  }
  return v;
}

std::string fmt_camera(const core::PinholeCamera& c) {
  std::ostringstream o;
  o << std::setprecision(17) << "{fx: " << c.fx << ", fy: " << c.fy << ", cx: " << c.cx << ", cy: " << c.cy
    << ", distortion: "
    << fmt_list({c.distortion.k1, c.distortion.k2, c.distortion.p1, c.distortion.p2, c.distortion.k3}) << "}";
  return o.str();
}

cv::Mat to_cv(const Eigen::Matrix3d& M) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = M(r, c);
  return m;
}

cv::Mat dist_of(const core::PinholeCamera& c) {
  return (cv::Mat_<double>(1, 5) << c.distortion.k1, c.distortion.k2, c.distortion.p1, c.distortion.p2,
          c.distortion.k3);
}

}  // namespace

std::optional<core::Isometry3> isometry_from_row_major(const std::vector<double>& v) {
  if (v.size() != 12 && v.size() != 16) return std::nullopt;
  for (double x : v)
    if (!std::isfinite(x)) return std::nullopt;
  if (v.size() == 16 &&
      (std::fabs(v[12]) > 1e-9 || std::fabs(v[13]) > 1e-9 || std::fabs(v[14]) > 1e-9 || std::fabs(v[15] - 1) > 1e-9))
    return std::nullopt;
  core::Isometry3 T = core::Isometry3::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
    T.translation()(r) = v[static_cast<std::size_t>(r * 4 + 3)];
  }
  return T;
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& R) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d Q = svd.matrixU() * svd.matrixV().transpose();
  if (Q.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) *= -1;
    Q = U * svd.matrixV().transpose();
  }
  return Q;
}

core::Status StereoCalibration::check() const {
  const std::string src = source.empty() ? "<stereo calibration>" : source;
  try {
    left.validate();
    right.validate();
  } catch (const std::invalid_argument& e) {
    return bad(src, e.what());
  }
  if (left.width != right.width || left.height != right.height) return bad(src, "left and right image sizes differ");
  if (!T_R_L.matrix().allFinite() || !T_B_L.matrix().allFinite()) return bad(src, "non-finite extrinsics");
  if (!is_rotation(T_R_L.linear())) return bad(src, "T_R_L rotation is not a rotation matrix");
  if (!is_rotation(T_B_L.linear())) return bad(src, "T_B_L rotation is not a rotation matrix");
  if (!(baseline() > 1e-6)) return bad(src, "zero baseline");
  return core::Ok{};
}

core::Result<StereoCalibration> read_stereo_yaml(const std::string& path) {
  try {
    auto root = core::ConfigNode::load_file(path);
    int version = 0;
    root.require("dvslam_stereo_calibration", version);
    if (version != 1)
      root.fail("dvslam_stereo_calibration", "unsupported version " + std::to_string(version) + " (expected 1)");
    StereoCalibration c;
    int w = 0, h = 0;
    root.require("width", w);
    root.require("height", h);
    root.get("rectified", c.rectified);
    auto read_cam = [&](const std::string& key, core::PinholeCamera& cam) {
      if (!root.has(key)) root.fail(key, "missing required key");
      auto n = root.child(key);
      n.require("fx", cam.fx);
      n.require("fy", cam.fy);
      n.require("cx", cam.cx);
      n.require("cy", cam.cy);
      std::vector<double> d{0, 0, 0, 0, 0};
      n.get("distortion", d);
      if (d.size() != 4 && d.size() != 5) n.fail("distortion", "expected 4 or 5 numbers (k1 k2 p1 p2 [k3])");
      cam.distortion = {d[0], d[1], d[2], d[3], d.size() == 5 ? d[4] : 0.0};
      cam.width = w;
      cam.height = h;
    };
    read_cam("left", c.left);
    read_cam("right", c.right);
    auto read_T = [&](const std::string& key, core::Isometry3& T, bool required) {
      std::vector<double> v;
      if (required)
        root.require(key, v);
      else if (!root.get(key, v))
        return;
      const auto t = isometry_from_row_major(v);
      if (!t) root.fail(key, "expected 12 (3×4) or 16 (4×4) finite numbers, row-major");
      T = *t;
      if (!is_rotation(T.linear())) {
        if ((T.linear().transpose() * T.linear() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
          root.fail(key, "the 3×3 block is not a rotation");
        T.linear() = nearest_rotation(T.linear());
      }
    };
    read_T("T_R_L", c.T_R_L, true);
    read_T("T_B_L", c.T_B_L, false);
    root.finish();
    c.source = path;
    if (auto st = c.check(); !st) return st.error();
    return c;
  } catch (const core::ConfigError& e) {
    return core::make_error("bad_calibration", e.what());
  }
}

core::Status write_stereo_yaml(const StereoCalibration& c, const std::string& path) {
  if (auto st = c.check(); !st) return st;
  std::ostringstream o;
  o << std::setprecision(17);
  o << "# dvslam stereo calibration (see common/vision/include/dvslam/vision/calibration.hpp)\n";
  o << "dvslam_stereo_calibration: 1\n";
  o << "width: " << c.left.width << "\nheight: " << c.left.height << "\n";
  o << "rectified: " << (c.rectified ? "true" : "false") << "\n";
  o << "left: " << fmt_camera(c.left) << "\n";
  o << "right: " << fmt_camera(c.right) << "\n";
  o << "T_R_L: " << fmt_list(to_list(c.T_R_L)) << "  # x_R = R x_L + t (m)\n";
  o << "T_B_L: " << fmt_list(to_list(c.T_B_L)) << "  # left camera in the robot frame (m)\n";
  // Write to a temporary file and rename: a crash never leaves a half-written calibration.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) return core::make_error("io", "cannot write " + tmp);
    out << o.str();
    if (!out.flush()) return core::make_error("io", "write failed: " + tmp);
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return core::make_error("io", "cannot rename " + tmp + " to " + path + ": " + ec.message());
  return core::Ok{};
}

StereoCalibration rectified_calibration(const core::StereoRig& rig, const std::string& source) {
  StereoCalibration c;
  c.left = rig.left;
  c.right = rig.left;
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(-rig.baseline, 0, 0);
  c.T_B_L = rig.T_B_C;
  c.rectified = true;
  c.source = source;
  return c;
}

void RectifyOptions::load(core::ConfigNode& n) { n.get("alpha", alpha, core::Range{-1.0, 1.0}); }

StereoRectifier::StereoRectifier(const StereoCalibration& calib, RectifyOptions options) : calib_(calib) {
  if (auto st = calib.check(); !st) throw std::invalid_argument(st.error().detail);
  const cv::Size size(calib.left.width, calib.left.height);
  if (calib.rectified) {
    identity_ = true;
    rig_.left = calib.left;
    rig_.left.distortion = {};
    rig_.baseline = calib.baseline();
    rig_.T_B_C = calib.T_B_L;
    R1_ = cv::Mat::eye(3, 3, CV_64F);
    R2_ = cv::Mat::eye(3, 3, CV_64F);
    P1_ =
        (cv::Mat_<double>(3, 4) << calib.left.fx, 0, calib.left.cx, 0, 0, calib.left.fy, calib.left.cy, 0, 0, 0, 1, 0);
    P2_ = P1_.clone();
    P2_.at<double>(0, 3) = -calib.left.fx * rig_.baseline;
    return;
  }
  const cv::Mat K1 = to_cv(calib.left.K()), K2 = to_cv(calib.right.K());
  const cv::Mat D1 = dist_of(calib.left), D2 = dist_of(calib.right);
  const cv::Mat R = to_cv(calib.T_R_L.linear());
  const cv::Mat T = (cv::Mat_<double>(3, 1) << calib.T_R_L.translation().x(), calib.T_R_L.translation().y(),
                     calib.T_R_L.translation().z());
  cv::Mat Q;
  cv::stereoRectify(K1, D1, K2, D2, size, R, T, R1_, R2_, P1_, P2_, Q, cv::CALIB_ZERO_DISPARITY, options.alpha, size);
  if (std::fabs(P2_.at<double>(1, 3)) > std::fabs(P2_.at<double>(0, 3)))
    throw std::invalid_argument(calib.source + ": vertical stereo rig (baseline along y) is not supported");
  cv::initUndistortRectifyMap(K1, D1, R1_, P1_, size, CV_16SC2, map_l1_, map_l2_);
  cv::initUndistortRectifyMap(K2, D2, R2_, P2_, size, CV_16SC2, map_r1_, map_r2_);
  rig_.left.width = size.width;
  rig_.left.height = size.height;
  rig_.left.fx = P1_.at<double>(0, 0);
  rig_.left.fy = P1_.at<double>(1, 1);
  rig_.left.cx = P1_.at<double>(0, 2);
  rig_.left.cy = P1_.at<double>(1, 2);
  rig_.left.distortion = {};
  rig_.baseline = -P2_.at<double>(0, 3) / P2_.at<double>(0, 0);
  if (!(rig_.baseline > 0))
    throw std::invalid_argument(calib.source + ": the right camera is not to the right of the left one");
  Eigen::Matrix3d R1;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R1(r, c) = R1_.at<double>(r, c);
  core::Isometry3 T_L_rect = core::Isometry3::Identity();
  T_L_rect.linear() = R1.transpose();  // x_rect = R1 x_L
  rig_.T_B_C = calib.T_B_L * T_L_rect;
  rig_.validate();
}

core::Status StereoRectifier::rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out,
                                      cv::Mat& right_out) const {
  const cv::Size size(calib_.left.width, calib_.left.height);
  if (left.empty() || right.empty()) return core::make_error("bad_image", "rectify: empty image");
  if (left.size() != size || right.size() != size)
    return core::make_error("size_mismatch", "rectify: images are " + std::to_string(left.cols) + "x" +
                                                 std::to_string(left.rows) + " / " + std::to_string(right.cols) + "x" +
                                                 std::to_string(right.rows) + ", calibration is " +
                                                 std::to_string(size.width) + "x" + std::to_string(size.height));
  if (left.depth() != CV_8U || right.depth() != CV_8U)
    return core::make_error("bad_image", "rectify: expected 8-bit images");
  if (identity_) {
    left_out = left;
    right_out = right;
    return core::Ok{};
  }
  cv::remap(left, left_out, map_l1_, map_l2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right, right_out, map_r1_, map_r2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return core::Ok{};
}

core::Status StereoRectifier::rectify_left(const cv::Mat& left, cv::Mat& left_out) const {
  const cv::Size size(calib_.left.width, calib_.left.height);
  if (left.empty()) return core::make_error("bad_image", "rectify: empty image");
  if (left.size() != size)
    return core::make_error("size_mismatch", "rectify: image is " + std::to_string(left.cols) + "x" +
                                                 std::to_string(left.rows) + ", calibration is " +
                                                 std::to_string(size.width) + "x" + std::to_string(size.height));
  if (left.depth() != CV_8U) return core::make_error("bad_image", "rectify: expected an 8-bit image");
  if (identity_) {
    left_out = left;
    return core::Ok{};
  }
  cv::remap(left, left_out, map_l1_, map_l2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return core::Ok{};
}

namespace {
/// Undistort (core's fixed-point iteration, more precise than cv::undistortPoints' default 5
/// iterations at EuRoC's corners), rotate by R and project with P.
Eigen::Vector2d rectify_point(const Eigen::Vector2d& uv, const core::PinholeCamera& cam, const cv::Mat& R,
                              const cv::Mat& P) {
  const Eigen::Vector2d xn = cam.undistort(Eigen::Vector2d((uv.x() - cam.cx) / cam.fx, (uv.y() - cam.cy) / cam.fy));
  Eigen::Vector3d ray(xn.x(), xn.y(), 1.0), q;
  for (int r = 0; r < 3; ++r)
    q(r) = R.at<double>(r, 0) * ray.x() + R.at<double>(r, 1) * ray.y() + R.at<double>(r, 2) * ray.z();
  const double x = P.at<double>(0, 0) * q.x() + P.at<double>(0, 1) * q.y() + P.at<double>(0, 2) * q.z();
  const double y = P.at<double>(1, 0) * q.x() + P.at<double>(1, 1) * q.y() + P.at<double>(1, 2) * q.z();
  const double w = P.at<double>(2, 0) * q.x() + P.at<double>(2, 1) * q.y() + P.at<double>(2, 2) * q.z();
  return {x / w, y / w};
}
}  // namespace

Eigen::Vector2d StereoRectifier::rectify_left_point(const Eigen::Vector2d& uv) const {
  if (identity_) return uv;
  return rectify_point(uv, calib_.left, R1_, P1_);
}
Eigen::Vector2d StereoRectifier::rectify_right_point(const Eigen::Vector2d& uv) const {
  if (identity_) return uv;
  return rectify_point(uv, calib_.right, R2_, P2_);
}

}  // namespace dvslam::vision
