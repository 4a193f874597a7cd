#pragma once
/// EuRoC MAV data set layout (ASL format), read and written.
///
///   <root>/mav0/cam0/sensor.yaml        intrinsics [fu fv cu cv], radial-tangential distortion,
///                                       resolution, rate_hz, T_BS (camera S in the body frame B, 4×4)
///   <root>/mav0/cam0/data.csv           `#timestamp [ns],filename`
///   <root>/mav0/cam0/data/<t_ns>.png    8-bit grayscale
///   <root>/mav0/cam1/...                the same for the right camera
///   <root>/mav0/state_groundtruth_estimate0/data.csv
///       `#timestamp, p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x, q_RS_y, q_RS_z, v_RS_R_x, ...` (T_W_B)
///   <root>/odometry.csv                 (dvslam extension, optional) `t_ns,v,w`
///   <root>/groundtruth.csv              (dvslam extension, optional) `t_ns,x,y,theta,v,w`
///
/// Real data and ours are read alike. Rows of data.csv whose image file is missing are skipped and
/// counted (the shared micro excerpt lists 4 such cam1 rows). Stereo frames pair cam0 and cam1 rows by
/// time stamp. Ground truth comes from state_groundtruth_estimate0/data.csv when present, otherwise
/// from a TUM trajectory in <root> whose name contains "gt" or "groundtruth" (the shared excerpt ships
/// V101_gt_evo_tum.txt instead of the 4 MiB CSV), or from EurocOptions::groundtruth_path.
/// `dvslam-world render --format euroc` writes this layout with the robot frame B as the body frame,
/// so T_BS of cam0 is the rig's T_B_C and the ground truth is T_W_B.
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/datasets/odometry_csv.hpp"
#include "dvslam/datasets/types.hpp"

namespace dvslam::datasets {

/// One camera's sensor.yaml.
struct EurocCamera {
  std::string name;                  ///< "cam0" / "cam1"
  core::PinholeCamera camera;        ///< intrinsics, resolution and distortion (k1 k2 p1 p2)
  core::Isometry3 T_B_S{core::Isometry3::Identity()};  ///< camera in the body frame
  double rate_hz{20};
  std::string camera_model{"pinhole"};
  std::string distortion_model{"radial-tangential"};
  std::string comment;
};

struct EurocImage {
  core::TimeNs t_ns{0};
  std::string path;  ///< absolute or relative to the working directory, as opened
};

struct EurocStereoFrame {
  core::TimeNs t_ns{0};  ///< cam0 time stamp
  std::string left_path, right_path;
};

/// One row of the ground-truth CSV: T_W_B and the world-frame velocity (zero when the source has none).
struct EurocGroundTruth {
  core::TimeNs t_ns{0};
  core::Isometry3 T_W_B{core::Isometry3::Identity()};
  Eigen::Vector3d v_W{Eigen::Vector3d::Zero()};  ///< m/s
};

struct EurocOptions {
  std::string groundtruth_path;           ///< overrides the search (EuRoC CSV or TUM, by content)
  core::TimeNs stereo_tolerance_ns{1'000'000};  ///< max |t_cam0 − t_cam1| for a stereo pair
};

class EurocSequence {
 public:
  /// `root` is the folder that contains mav0/ (or mav0 itself). Errors: "io", "parse" (file:line),
  /// "layout" (a required file or folder is missing), "config" (a bad sensor.yaml, naming the key).
  static core::Result<EurocSequence> open(const std::string& root, const EurocOptions& options = {});

  const std::string& root() const { return root_; }
  const EurocCamera& cam0() const { return cam0_; }
  const EurocCamera& cam1() const { return cam1_; }
  const std::vector<EurocImage>& cam0_images() const { return cam0_images_; }
  const std::vector<EurocImage>& cam1_images() const { return cam1_images_; }
  const std::vector<EurocStereoFrame>& stereo_frames() const { return stereo_; }
  /// data.csv rows (both cameras) whose image file does not exist.
  std::size_t missing_images() const { return missing_; }

  bool has_ground_truth() const { return !ground_truth_.empty(); }
  const std::vector<EurocGroundTruth>& ground_truth() const { return ground_truth_; }
  std::vector<StampedPose> ground_truth_poses() const;
  const std::string& ground_truth_source() const { return gt_source_; }
  /// Interpolated T_W_B at t (empty outside the ground truth or across gaps > max_gap).
  std::optional<core::Isometry3> ground_truth_at(core::TimeNs t_ns, core::TimeNs max_gap_ns = 100'000'000) const;

  /// odometry.csv / groundtruth.csv of a dvslam sequence (empty for real EuRoC data).
  const std::vector<OdometryRecord>& odometry() const { return odometry_; }
  const std::vector<Pose2Record>& ground_truth_2d() const { return gt2d_; }

  /// cam1 in the cam0 frame: T_cam0_cam1 = T_B_S0⁻¹ T_B_S1.
  core::Isometry3 T_cam0_cam1() const { return cam0_.T_B_S.inverse() * cam1_.T_B_S; }
  /// The rig if the pair is already rectified (no distortion, equal intrinsics, cam1 = cam0 shifted
  /// along +x, as in dvslam's rendered sequences); Error "not_rectified" otherwise (real EuRoC data
  /// must be undistorted and rectified first).
  core::Result<core::StereoRig> rectified_rig(double tolerance = 1e-6) const;

  /// Grayscale image (Error "io" if missing or unreadable).
  static core::Result<cv::Mat> load_image(const std::string& path);
  core::Result<std::pair<cv::Mat, cv::Mat>> load_stereo(std::size_t index) const;

 private:
  std::string root_;
  EurocCamera cam0_, cam1_;
  std::vector<EurocImage> cam0_images_, cam1_images_;
  std::vector<EurocStereoFrame> stereo_;
  std::size_t missing_{0};
  std::vector<EurocGroundTruth> ground_truth_;
  std::string gt_source_;
  std::vector<OdometryRecord> odometry_;
  std::vector<Pose2Record> gt2d_;
};

/// Reads one camera's sensor.yaml (the OpenCV-style "%YAML:1.0" header is accepted).
core::Result<EurocCamera> read_euroc_sensor_yaml(const std::string& path);
/// Reads a ground-truth CSV in the EuRoC format (state_groundtruth_estimate0/data.csv).
core::Result<std::vector<EurocGroundTruth>> read_euroc_groundtruth(const std::string& path);

/// Writes a sequence in the EuRoC layout: create(), then add_stereo() per frame, then finish() with
/// the ground truth (and optional dvslam extensions). Images are written as PNG immediately; the CSV
/// indexes are written by finish().
class EurocWriter {
 public:
  static core::Result<EurocWriter> create(const std::string& root, const EurocCamera& cam0, const EurocCamera& cam1);
  core::Status add_stereo(core::TimeNs t_ns, const cv::Mat& left, const cv::Mat& right);
  /// Optional extra per-frame images (e.g. depth as 16-bit PNG in mm) in mav0/<folder>/data/<t>.png.
  core::Status add_extra(const std::string& folder, core::TimeNs t_ns, const cv::Mat& image);
  core::Status finish(const std::vector<EurocGroundTruth>& ground_truth);
  const std::string& root() const { return root_; }

 private:
  std::string root_;
  std::vector<core::TimeNs> stamps_;
  std::vector<std::pair<std::string, core::TimeNs>> extra_;
};

}  // namespace dvslam::datasets
