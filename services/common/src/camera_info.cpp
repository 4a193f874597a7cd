#include "dvslam/service/camera_info.hpp"

#include <cmath>

namespace dvslam::service {
namespace {

core::CameraInfo info_of(const core::PinholeCamera& cam, const cv::Mat& R, const cv::Mat& P) {
  core::CameraInfo ci;
  ci.width = static_cast<std::uint32_t>(cam.width);
  ci.height = static_cast<std::uint32_t>(cam.height);
  ci.distortion_model = "plumb_bob";
  ci.d = {cam.distortion.k1, cam.distortion.k2, cam.distortion.p1, cam.distortion.p2, cam.distortion.k3};
  ci.k = {cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) ci.r[static_cast<std::size_t>(r * 3 + c)] = R.at<double>(r, c);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) ci.p[static_cast<std::size_t>(r * 4 + c)] = P.at<double>(r, c);
  ci.binning_x = ci.binning_y = 1;
  return ci;
}

core::PinholeCamera camera_of(const core::CameraInfo& ci) {
  core::PinholeCamera cam;
  cam.width = static_cast<int>(ci.width);
  cam.height = static_cast<int>(ci.height);
  cam.fx = ci.k[0];
  cam.fy = ci.k[4];
  cam.cx = ci.k[2];
  cam.cy = ci.k[5];
  if (ci.d.size() >= 5) cam.distortion = {ci.d[0], ci.d[1], ci.d[2], ci.d[3], ci.d[4]};
  return cam;
}

Eigen::Matrix3d rotation_of(const std::array<double, 9>& r) {
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = r[static_cast<std::size_t>(i * 3 + j)];
  return R;
}

}  // namespace

std::pair<core::CameraInfo, core::CameraInfo> camera_infos(const vision::StereoCalibration& calib) {
  const vision::StereoRectifier rect(calib);
  return {info_of(calib.left, rect.R1(), rect.P1()), info_of(calib.right, rect.R2(), rect.P2())};
}

core::Result<vision::StereoCalibration> calibration_from_camera_infos(const core::CameraInfo& left,
                                                                      const core::CameraInfo& right,
                                                                      const core::Isometry3& T_B_L) {
  vision::StereoCalibration c;
  c.left = camera_of(left);
  c.right = camera_of(right);
  c.T_B_L = T_B_L;
  c.source = "camera_info";
  if (!(right.p[0] > 0)) return core::make_error("bad_calibration", "right camera_info has no projection matrix");
  const double baseline = -right.p[3] / right.p[0];
  if (!(baseline > 0) || !std::isfinite(baseline)) return core::make_error("bad_calibration", "camera_info baseline is not positive");
  // Rectified frames share their orientation: x_rect = R_L x_L = R_R x_R, and the right rectified
  // camera sits at +baseline along x: x_R = R_Rᵀ (R_L x_L − (b, 0, 0)).
  const Eigen::Matrix3d R_L = rotation_of(left.r), R_R = rotation_of(right.r);
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.linear() = R_R.transpose() * R_L;
  c.T_R_L.translation() = R_R.transpose() * Eigen::Vector3d(-baseline, 0, 0);
  const bool no_distortion = c.left.distortion.is_zero() && c.right.distortion.is_zero();
  c.rectified = no_distortion && R_L.isIdentity(1e-12) && R_R.isIdentity(1e-12) &&
                std::abs(left.p[0] - left.k[0]) < 1e-9 && std::abs(left.p[2] - left.k[2]) < 1e-9;
  if (auto st = c.check(); !st) return st.error();
  return c;
}

}  // namespace dvslam::service
