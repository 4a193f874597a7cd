#pragma once
/// The public datasets' stereo calibration files, read into vision::StereoCalibration (frames as in
/// dvslam/vision/calibration.hpp: L / R the raw cameras, B the robot): EuRoC `sensor.yaml` (cam0 + cam1,
/// T_BS), the KITTI `calib_from_pyslam_*.txt` one-liner (fx= fy= cx= cy= width= height= bf=), the
/// standard KITTI odometry `calib.txt` (P0..P3 3×4 projection matrices, already rectified), and the
/// reader that picks the format (which also reads the project's own YAML, vision::read_stereo_yaml).
/// Errors are of kind "bad_calibration".
#include <string>

#include "dvslam/core/error.hpp"
#include "dvslam/vision/calibration.hpp"

namespace dvslam::datasets {

/// EuRoC: `path` is the `mav0` directory (reads cam0/sensor.yaml and cam1/sensor.yaml) or a cam0
/// sensor.yaml (cam1 is its sibling directory). T_B_L = T_BS of cam0 (B = the MAV body/IMU frame),
/// T_R_L = T_BS(cam1)⁻¹ T_BS(cam0).
core::Result<vision::StereoCalibration> read_euroc_stereo(const std::string& path);

/// KITTI as stored by pyslam/slambook: one line `fx=… fy=… cx=… cy=… width=… height=… bf=…` (comments
/// start with #). Rectified; baseline = bf / fx. KITTI has no robot frame: T_B_L = core::R_B_C_forward()
/// at the origin (override with the YAML format).
core::Result<vision::StereoCalibration> read_kitti_pyslam(const std::string& path);

/// The standard KITTI odometry calib.txt: lines `P0: 12 numbers` … `P3:` (row-major 3×4). Uses P0 (left
/// gray) and P1 (right gray): baseline = −P1(0,3) / P1(0,0). The image size is not in the file: pass it
/// (KITTI odometry: 1241×376 for seq 00-02, 1226×370 for 04-12). (read_kitti_calib in kitti.hpp reads
/// the same file into the sequence reader's KittiCalib.)
core::Result<vision::StereoCalibration> read_kitti_stereo_calib(const std::string& path, int width, int height);

/// Any of the formats above or the project's YAML, chosen from the path and the content (a directory or
/// a sensor.yaml: EuRoC; `P0:` lines: KITTI calib.txt, which then needs width/height; `fx=` and `bf=`:
/// pyslam; else vision::read_stereo_yaml).
core::Result<vision::StereoCalibration> load_stereo_calibration(const std::string& path, int width = 0, int height = 0);

}  // namespace dvslam::datasets
