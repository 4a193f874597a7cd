#pragma once
/// KITTI odometry layout, read and written; the raw layout (kitti_raw.hpp) read.
///
///   <seq>/image_0/%06d.png, <seq>/image_1/%06d.png   rectified left / right grayscale (cam0, cam1)
///   (raw: <drive>/image_00/data/%010d.png, image_01/data/%010d.png, image_00/timestamps.txt,
///    calib_cam_to_cam.txt, oxts/; see kitti_raw.hpp)
///   <seq>/times.txt                                  one time stamp per frame (s)
///   <seq>/calib.txt                                  `P0: 12 numbers` … `P3:` (3×4 projection matrices,
///                                                    row-major; P1 = K [I | (−b, 0, 0)]), optional `Tr:`
///   poses: one line per frame, 12 numbers, row-major 3×4 T_W_C0 (camera 0 → world, where the world is
///          camera 0 at the first frame), e.g. dataset/poses/00.txt or <seq>/poses.txt
///
/// Calibration is also accepted in the key=value form of the shared snippets
/// (`fx=718.856 fy=718.856 cx=607.1928 cy=185.2157 width=1241 height=376 bf=386.1448`, '#' comments).
/// The individual readers (calibration, poses, times, images) work on any file names; KittiSequence
/// ties a sequence folder together.
#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/datasets/kitti_raw.hpp"
#include "dvslam/datasets/odometry_csv.hpp"

namespace dvslam::datasets {

using Matrix34d = Eigen::Matrix<double, 3, 4>;

struct KittiCalib {
  core::PinholeCamera camera;   ///< rectified cam0 intrinsics (width/height 0 when the file has none)
  double baseline{0};           ///< m (cam1 at +baseline along x of cam0)
  std::array<Matrix34d, 4> P{}; ///< P0..P3 (synthesized from fx, cx, cy, bf in the key=value form)
  int num_P{0};                 ///< how many P lines the file had (0 for the key=value form)
  std::optional<core::Isometry3> Tr;  ///< `Tr:` (velodyne → cam0 in KITTI; robot B → cam0 in dvslam's files)

  /// The rig (left intrinsics, baseline; T_B_C = Tr⁻¹ if present, else identity).
  core::StereoRig rig() const;
};

/// Errors: "io", "parse" (file:line), "calib" (inconsistent or missing values).
core::Result<KittiCalib> read_kitti_calib(const std::string& path);
core::Status write_kitti_calib(const std::string& path, const core::StereoRig& rig, const std::optional<core::Isometry3>& Tr);

/// 12 numbers per line (row-major 3×4). Errors: "io", "parse", "empty".
core::Result<std::vector<core::Isometry3>> read_kitti_poses(const std::string& path);
core::Status write_kitti_poses(const std::string& path, const std::vector<core::Isometry3>& poses);

/// One time stamp (s) per line → ns. Errors: "io", "parse", "order", "empty".
core::Result<std::vector<core::TimeNs>> read_kitti_times(const std::string& path);
core::Status write_kitti_times(const std::string& path, const std::vector<core::TimeNs>& times);

/// Grayscale image (colour files are converted). Error "io" if missing or unreadable.
core::Result<cv::Mat> load_gray_image(const std::string& path);

struct KittiOptions {
  std::string calib_path;   ///< default <seq>/calib.txt
  std::string times_path;   ///< default <seq>/times.txt
  /// default <seq>/poses.txt, <seq>/poses_cam0_from_oxts.txt, then <seq>/../../poses/<seq name>.txt; optional
  std::string poses_path;
};

class KittiSequence {
 public:
  /// Errors: "layout" (no image_0 + image_1 pair, nor image_00/data + image_01/data), "calib" (the
  /// calibration's image size or principal point does not fit the images), and the readers' errors.
  /// Frames are the indices present in both image folders (an image without its partner is listed by
  /// missing_frames()); times and poses, when present, must cover every frame index. Times: times.txt
  /// (s), else the raw image_00/timestamps.txt relative to its first stamp. Calibration: calib.txt, else
  /// calib_cam_to_cam.txt (here or one folder up).
  static core::Result<KittiSequence> open(const std::string& dir, const KittiOptions& options = {});

  /// "odometry" or "raw".
  const std::string& layout() const { return layout_; }
  /// File indices that have only one of the two images (skipped).
  const std::vector<int>& missing_frames() const { return missing_; }
  std::size_t size() const { return frames_.size(); }
  /// The file index of frame i (the %06d number).
  int index(std::size_t i) const { return frames_[i]; }
  core::TimeNs time(std::size_t i) const;
  bool has_poses() const { return !poses_.empty(); }
  /// T_W_C0 of frame i (requires has_poses()).
  const core::Isometry3& pose(std::size_t i) const { return poses_[static_cast<std::size_t>(frames_[i])]; }
  const KittiCalib& calib() const { return calib_; }
  std::string left_path(std::size_t i) const;
  std::string right_path(std::size_t i) const;
  core::Result<std::pair<cv::Mat, cv::Mat>> load_stereo(std::size_t i) const;
  const std::vector<OdometryRecord>& odometry() const { return odometry_; }  ///< <seq>/odometry.csv if present
  const std::vector<Pose2Record>& ground_truth_2d() const { return gt2d_; }   ///< <seq>/groundtruth.csv if present
  /// Raw layout: <drive>/oxts (stamps on the images' clock), empty otherwise.
  const std::vector<OxtsRecord>& oxts() const { return oxts_; }
  /// Raw layout: the OXTS/IMU body frame (x forward, y left, z up) in the rectified left camera, when
  /// the drive's three calibration files are there.
  const std::optional<core::Isometry3>& T_C0_imu() const { return T_C0_imu_; }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_, left_dir_, right_dir_, layout_;
  std::vector<int> frames_, missing_;
  std::vector<OxtsRecord> oxts_;
  std::optional<core::Isometry3> T_C0_imu_;
  std::vector<core::TimeNs> times_;
  std::vector<core::Isometry3> poses_;
  KittiCalib calib_;
  std::vector<OdometryRecord> odometry_;
  std::vector<Pose2Record> gt2d_;
};

/// Writes <dir>/image_0, image_1, times.txt, calib.txt, poses.txt (T_W_C0 relative to the first
/// frame's camera, the KITTI convention). Frames must be added in time order.
class KittiWriter {
 public:
  static core::Result<KittiWriter> create(const std::string& dir, const core::StereoRig& rig);
  /// `T_W_C0`: the left camera's pose in any fixed world frame; it is re-expressed relative to the
  /// first frame's camera when written.
  core::Status add_stereo(core::TimeNs t_ns, const cv::Mat& left, const cv::Mat& right, const core::Isometry3& T_W_C0);
  core::Status finish();
  /// The first frame's camera pose in the caller's world frame (poses.txt is relative to it).
  const core::Isometry3& first_camera_pose() const { return first_; }

 private:
  std::string dir_;
  core::StereoRig rig_;
  std::vector<core::TimeNs> times_;
  std::vector<core::Isometry3> poses_;
  core::Isometry3 first_{core::Isometry3::Identity()};
};

}  // namespace dvslam::datasets
