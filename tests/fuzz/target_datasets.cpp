#include "fuzz_common.hpp"

#include <cmath>
#include <filesystem>

#include "dvslam/datasets/euroc.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/datasets/mrclam.hpp"
#include "dvslam/datasets/odometry_csv.hpp"
#include "dvslam/datasets/tum.hpp"

namespace dvslam::fuzz {
using namespace detail;

namespace {

// ---------------------------------------------------------------------------------------- datasets
/// MRCLAM needs a directory of files: a valid baseline in which the fuzzed file replaces one.
const char* const kMrclamFiles[] = {"Barcodes.dat", "Landmark_Groundtruth.dat", "Robot1_Odometry.dat",
                                    "Robot1_Measurement.dat", "Robot1_Groundtruth.dat"};
std::string mrclam_baseline(int i) {
  switch (i) {
    case 0: return "# Subject #    Barcode #\n1 5\n2 14\n6 27\n7 36\n";
    case 1: return "# Subject #    x [m]    y [m]    x std-dev [m]    y std-dev [m]\n6 1.0 2.0 0.001 0.002\n7 -1.5 0.5 0.001 0.001\n";
    case 2: return "# Time [s]    forward velocity [m/s]    angular velocity[rad/s]\n1248272272.841 0.0 0.0\n1248272272.860 0.1 -0.2\n";
    case 3: return "# Time [s]    Subject #    range [m]    bearing [rad]\n1248272272.900 27 2.5 0.1\n1248272273.000 14 1.0 0.0\n";
    default: return "# Time [s]    x [m]    y [m]    orientation [rad]\n1248272272.841 0.5 0.5 0.1\n1248272273.841 0.6 0.5 0.1\n";
  }
}

}  // namespace

int datasets(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string text = bytes_of(data + 1, size - 1);
  const int which = data[0] % 13;
  if (which >= 8) {
    const std::string dir = scratch() + "/mrclam";
    std::filesystem::create_directories(dir);
    for (int i = 0; i < 5; ++i) write_temp(std::string("mrclam/") + kMrclamFiles[i], i == which - 8 ? text : mrclam_baseline(i));
    auto d = datasets::read_mrclam_dataset(dir);
    if (!d) {
      check_error(d.error(), "read_mrclam_dataset");
      return 0;
    }
    for (const auto& l : d->landmarks) check(std::isfinite(l.x) && std::isfinite(l.y) && std::isfinite(l.sx) && std::isfinite(l.sy), "mrclam landmark");
    auto r = datasets::read_mrclam_robot(*d, 1);
    if (!r) {
      check_error(r.error(), "read_mrclam_robot");
      return 0;
    }
    note_accepted();
    for (const auto& o : r->odometry) check(std::isfinite(o.v) && std::isfinite(o.w), "mrclam odometry");
    for (const auto& m : r->measurements) check(std::isfinite(m.range) && std::isfinite(m.bearing), "mrclam measurement");
    for (const auto& g : r->groundtruth) check_finite(g.pose.vector(), "mrclam groundtruth");
    return 0;
  }
  const std::string path = write_temp("dataset.txt", text);
  switch (which) {
    case 0: {
      auto r = datasets::read_euroc_groundtruth(path);
      if (!r) return check_error(r.error(), "read_euroc_groundtruth"), 0;
      note_accepted();
      for (const auto& g : *r) check_finite(g.T_W_B.matrix(), "euroc groundtruth"), check_finite(g.v_W, "euroc groundtruth v");
      break;
    }
    case 1: {
      auto r = datasets::read_euroc_sensor_yaml(path);
      if (!r) return check_error(r.error(), "read_euroc_sensor_yaml"), 0;
      note_accepted();
      check_finite(r->T_B_S.matrix(), "euroc T_B_S");
      check_finite(Eigen::Vector4d(r->camera.fx, r->camera.fy, r->camera.cx, r->camera.cy), "euroc intrinsics");
      break;
    }
    case 2: {
      auto r = datasets::read_kitti_calib(path);
      if (!r) return check_error(r.error(), "read_kitti_calib"), 0;
      note_accepted();
      for (int i = 0; i < r->num_P && i < 4; ++i) check_finite(r->P[static_cast<std::size_t>(i)], "kitti P");
      check_finite(r->baseline, "kitti baseline");
      break;
    }
    case 3: {
      auto r = datasets::read_kitti_poses(path);
      if (!r) return check_error(r.error(), "read_kitti_poses"), 0;
      note_accepted();
      for (const auto& T : *r) check_finite(T.matrix(), "kitti pose");
      break;
    }
    case 4: {
      auto r = datasets::read_kitti_times(path);
      if (!r) return check_error(r.error(), "read_kitti_times"), 0;
      note_accepted();
      break;
    }
    case 5: {
      auto r = datasets::read_tum_trajectory(path);
      if (!r) return check_error(r.error(), "read_tum_trajectory"), 0;
      note_accepted();
      for (const auto& p : *r) check_finite(p.T.matrix(), "tum pose");
      break;
    }
    case 6: {
      auto r = datasets::read_odometry_csv(path);
      if (!r) return check_error(r.error(), "read_odometry_csv"), 0;
      note_accepted();
      for (const auto& o : *r) check(std::isfinite(o.v) && std::isfinite(o.w), "odometry csv: non-finite value accepted");
      break;
    }
    default: {
      auto r = datasets::read_pose2_csv(path);
      if (!r) return check_error(r.error(), "read_pose2_csv"), 0;
      note_accepted();
      for (const auto& o : *r) check_finite(Eigen::Vector3d(o.pose.x, o.pose.y, o.pose.theta), "pose2 csv"), check(std::isfinite(o.v) && std::isfinite(o.w), "pose2 csv v/w");
      break;
    }
  }
  return 0;
}


namespace detail {

Seeds seeds_datasets() {
  Seeds out;
    add_seed(out, "euroc_gt.csv", 0,
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], "
        "v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x, b_w_RS_S_y, b_w_RS_S_z, b_a_RS_S_x, b_a_RS_S_y, b_a_RS_S_z\n"
        "1403715273262142976,0.878612,2.142470,0.947262,0.060514,-0.828459,-0.058956,-0.553641,0.009474,-0.014009,-0.002145,"
        "-0.002229,0.020700,0.076350,-0.012492,0.547666,0.069073\n");
    add_seed(out, "sensor.yaml", 1,
        "sensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\nT_BS:\n  cols: 4\n  rows: 4\n  data: [0.0148655429818, -0.999880929698, "
        "0.00414029679422, -0.0216401454975,\n         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,\n"
        "        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,\n         0.0, 0.0, 0.0, 1.0]\n"
        "rate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375]\n"
        "distortion_model: radial-tangential\ndistortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n");
    add_seed(out, "calib.txt", 2,
        "P0: 7.188560e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0\n"
        "P1: 7.188560e+02 0 6.071928e+02 -3.861448e+02 0 7.188560e+02 1.852157e+02 0 0 0 1 0\n");
    add_seed(out, "poses.txt", 3, "1 0 0 0 0 1 0 0 0 0 1 0\n9.99e-01 5.2e-04 -4.3e-02 5.1e-02 -5.3e-04 1 -1.3e-04 -2.4e-02 4.3e-02 1.5e-04 9.99e-01 1.00\n");
    add_seed(out, "times.txt", 4, "0.000000e+00\n1.036602e-01\n2.073204e-01\n");
    add_seed(out, "tum.txt", 5, "# timestamp tx ty tz qx qy qz qw\n1305031102.1758 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n"
                      "1305031102.2158 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189\n");
    add_seed(out, "odometry.csv", 6, "#t_ns,v [m/s],w [rad/s]\n0,0.5,0.1\n20000000,0.5,0.12\n");
    add_seed(out, "pose2.csv", 7, "#t_ns,x [m],y [m],theta [rad],v [m/s],w [rad/s]\n0,0,0,0,0.5,0.1\n20000000,0.01,0,0.002,0.5,0.1\n");
    for (int i = 0; i < 5; ++i) add_seed(out, std::string("mrclam_") + kMrclamFiles[i], static_cast<std::uint8_t>(8 + i), mrclam_baseline(i));
  return out;
}

}  // namespace detail
}  // namespace dvslam::fuzz
