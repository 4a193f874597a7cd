#pragma once
/// Reader of the UTIAS Multi-Robot Cooperative Localization and Mapping data set (MRCLAM, Leung et al.
/// 2011), one dataset folder (e.g. MRCLAM_Dataset6): Barcodes.dat, Landmark_Groundtruth.dat and per
/// robot n = 1..5 Robot<n>_Odometry.dat (`time v w`), Robot<n>_Measurement.dat (`time barcode range
/// bearing`) and Robot<n>_Groundtruth.dat (`time x y theta`, Vicon). Lines starting with '#' are
/// comments (4 header lines per file). Times are seconds (Unix epoch) and are parsed exactly into ns.
///
/// Measurement barcodes are mapped to subject ids through Barcodes.dat; subjects 1..5 are the robots
/// (measurements of other robots are skipped, counted); barcodes not in the table are skipped
/// (counted); the landmarks are the subjects of Landmark_Groundtruth.dat.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::datasets {

struct MrclamOdometry {
  core::TimeNs t_ns{0};
  double v{0.0};  ///< forward velocity (m/s)
  double w{0.0};  ///< angular velocity (rad/s)
};

struct MrclamMeasurement {
  core::TimeNs t_ns{0};
  int subject{0};       ///< subject id (barcode already mapped)
  double range{0.0};    ///< m
  double bearing{0.0};  ///< rad, in the robot frame (x forward, anticlockwise positive)
};

struct MrclamPose {
  core::TimeNs t_ns{0};
  core::Pose2 pose;  ///< Vicon ground truth in W
};

struct MrclamLandmark {
  int subject{0};
  double x{0.0}, y{0.0};    ///< m, in W
  double sx{0.0}, sy{0.0};  ///< std of the surveyed position (m)
};

struct MrclamDataset {
  std::string dir;
  std::map<int, int> barcode_to_subject;
  std::vector<MrclamLandmark> landmarks;
  static constexpr int kRobots = 5;  ///< subjects 1..5
};

struct MrclamRobotData {
  int robot{0};
  std::vector<MrclamOdometry> odometry;         ///< sorted by time
  std::vector<MrclamMeasurement> measurements;  ///< landmarks only, sorted by time
  std::vector<MrclamPose> groundtruth;          ///< sorted by time
  int skipped_robot_measurements{0};  ///< measurements of other robots
  int skipped_unknown_barcodes{0};    ///< barcodes not in Barcodes.dat or not a landmark
};

/// Reads Barcodes.dat and Landmark_Groundtruth.dat of `dir`.
core::Result<MrclamDataset> read_mrclam_dataset(const std::string& dir);
/// Reads the three files of robot 1..5. Malformed lines are errors naming the file and line; rows are
/// sorted by time (stable) since the files are not guaranteed to be.
core::Result<MrclamRobotData> read_mrclam_robot(const MrclamDataset& dataset, int robot);

/// Parses a decimal time in seconds ("1248444189.599") exactly into ns; false when malformed.
bool parse_time_ns(const std::string& s, core::TimeNs& t_ns);

}  // namespace dvslam::datasets
