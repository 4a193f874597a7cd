#pragma once
/// KITTI raw layout (Geiger et al., IJRR 2013: "Vision meets robotics: the KITTI dataset"), the parts
/// a stereo + odometry run needs:
///
///   <drive>/image_00/data/%010d.png, image_01/data/%010d.png   rectified grayscale left / right
///   <drive>/image_00/timestamps.txt                            "YYYY-MM-DD hh:mm:ss.fffffffff" a line
///   <drive>/oxts/data/%010d.txt, oxts/timestamps.txt            OXTS RT3003 GPS/INS, 30 values a line
///   <drive>/calib_cam_to_cam.txt                               K_xx, D_xx, R_rect_00, P_rect_xx, S_rect_xx
///   <drive>/calib_velo_to_cam.txt, calib_imu_to_velo.txt       R: 9 numbers, T: 3 numbers (rigid)
///
/// (the calibration files may also sit one folder up, beside the drives of a day, as KITTI ships them).
/// KittiSequence (kitti.hpp) opens this layout as well as the odometry one.
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::datasets {

/// One OXTS sample (oxts/dataformat.txt). Frames: the OXTS unit's body frame (x forward, y left,
/// z up); vf/vl/vu are parallel / perpendicular to the earth surface.
struct OxtsRecord {
  core::TimeNs t_ns{0};              ///< oxts/timestamps.txt, relative to the first image's time stamp
  double lat{0}, lon{0};             ///< deg
  double alt{0};                     ///< m
  double roll{0}, pitch{0}, yaw{0};  ///< rad (yaw 0 = east, counter-clockwise)
  double vn{0}, ve{0};               ///< m/s north / east
  double vf{0}, vl{0}, vu{0};        ///< m/s forward / left / up
  double wf{0}, wl{0}, wu{0};        ///< rad/s about forward / left / up
  double pos_accuracy{0};            ///< m
  double vel_accuracy{0};            ///< m/s
  int navstat{0}, numsats{0}, posmode{0}, velmode{0}, orimode{0};
};

/// OXTS as wheel odometry (`t v w`, odometry_bridge's `source: kitti_oxts`): v = vf, ω = wu, with the
/// error terms of a car's wheel odometry added (seeded, so runs repeat): v_meas = (1 + scale_v) v +
/// N(0, σ_v), ω_meas = (1 + scale_w) ω + bias_w + N(0, σ_ω). The GPS/INS velocities themselves are
/// far better than wheel odometry (vel_accuracy ≈ 0.03 m/s); the defaults make them behave like the
/// odometry of a car: a 2 % distance error (tyre radius, load), a 0.3°/s yaw-rate bias (differential
/// wheel speeds on a crowned road) and white noise of 0.05 m/s and 0.005 rad/s.
struct OxtsOdometryOptions {
  double scale_v{0.02};
  double scale_w{0.0};
  double bias_w{0.005};   ///< rad/s
  double sigma_v{0.05};   ///< m/s
  double sigma_w{0.005};  ///< rad/s
  std::uint64_t seed{1};
  void load(core::ConfigNode& n);
};

struct OdometrySampleVW {
  core::TimeNs t_ns{0};
  double v{0};  ///< m/s
  double w{0};  ///< rad/s
};

/// The wheel-odometry samples of an OXTS sequence (one per record, at its stamp; a stamp before the
/// sequence's t = 0 is clamped to 0).
std::vector<OdometrySampleVW> oxts_odometry(const std::vector<OxtsRecord>& oxts,
                                            const OxtsOdometryOptions& options = {});

/// "YYYY-MM-DD hh:mm:ss[.fraction]" (UTC, up to 9 decimals) → ns since the Unix epoch.
std::optional<core::TimeNs> parse_kitti_date_time(std::string_view s);

/// A timestamps.txt of the raw layout → ns since the epoch (one per line). Errors: "io", "parse",
/// "order", "empty".
core::Result<std::vector<core::TimeNs>> read_kitti_timestamps(const std::string& path);

/// oxts/data/<index>.txt for every index of oxts/timestamps.txt, stamps relative to `t0_ns` (the first
/// image's stamp, so that OXTS and images share the sequence clock). Errors: "io", "parse" (file:line:
/// expected 30 values), "layout" (a data file missing).
core::Result<std::vector<OxtsRecord>> read_kitti_oxts(const std::string& oxts_dir, core::TimeNs t0_ns);

/// The parts of calib_cam_to_cam.txt the stereo pipeline uses (rectified cameras).
struct KittiCamToCam {
  Eigen::Matrix<double, 3, 4> P_rect_00, P_rect_01;
  Eigen::Matrix3d R_rect_00{Eigen::Matrix3d::Identity()};
  int width{0}, height{0};  ///< S_rect_00
};
/// Errors: "io", "parse", "calib" (a required entry missing).
core::Result<KittiCamToCam> read_kitti_cam_to_cam(const std::string& path);

/// A rigid calibration file (calib_velo_to_cam.txt / calib_imu_to_velo.txt: "R:" 9, "T:" 3 numbers)
/// → T_to_from (maps points of the "from" sensor into the "to" sensor's frame).
core::Result<core::Isometry3> read_kitti_rigid(const std::string& path);

/// T_C0_imu: the OXTS/IMU body frame (x forward, y left, z up) in the rectified left camera's, from the
/// three files of a drive (R_rect_00 · T_cam0_velo · T_velo_imu), or nullopt when one is missing.
/// Errors of the readers when a file exists but is malformed.
core::Result<std::optional<core::Isometry3>> read_kitti_imu_to_cam(const std::string& drive_dir);

}  // namespace dvslam::datasets
