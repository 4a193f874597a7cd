#include "dvslam/datasets/stereo_calibration.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <vector>

namespace dvslam::datasets {
namespace fs = std::filesystem;

namespace {

core::Error bad(const std::string& source, const std::string& what) {
  return core::make_error("bad_calibration", source + ": " + what);
}

std::optional<std::string> read_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<double> numbers_of(const YAML::Node& n) {
  std::vector<double> v;
  if (!n.IsSequence()) return v;
  for (const auto& x : n) v.push_back(x.as<double>());
  return v;
}

core::Result<std::pair<core::PinholeCamera, core::Isometry3>> read_euroc_camera(const std::string& path) {
  const auto text = read_text(path);
  if (!text) return bad(path, "cannot open file");
  // EuRoC files start with the OpenCV directive "%YAML:1.0", which yaml-cpp rejects: drop directives.
  std::stringstream in(*text), cleaned;
  for (std::string line; std::getline(in, line);)
    if (line.empty() || line[0] != '%') cleaned << line << '\n';
  try {
    const YAML::Node y = YAML::Load(cleaned.str());
    if (!y.IsMap()) return bad(path, "top level is not a mapping");
    if (y["camera_model"] && y["camera_model"].as<std::string>() != "pinhole")
      return bad(path, "camera_model '" + y["camera_model"].as<std::string>() + "' is not supported (pinhole only)");
    if (y["distortion_model"] && y["distortion_model"].as<std::string>() != "radial-tangential")
      return bad(path, "distortion_model '" + y["distortion_model"].as<std::string>() +
                           "' is not supported (radial-tangential only)");
    const auto res = numbers_of(y["resolution"]);
    const auto K = numbers_of(y["intrinsics"]);
    const auto D = numbers_of(y["distortion_coefficients"]);
    if (res.size() != 2) return bad(path, "resolution: expected [width, height]");
    if (K.size() != 4) return bad(path, "intrinsics: expected [fu, fv, cu, cv]");
    if (D.size() != 4 && D.size() != 5) return bad(path, "distortion_coefficients: expected 4 or 5 numbers");
    if (!y["T_BS"] || !y["T_BS"].IsMap()) return bad(path, "missing T_BS");
    const auto T = vision::isometry_from_row_major(numbers_of(y["T_BS"]["data"]));
    if (!T) return bad(path, "T_BS.data: expected 16 finite numbers with last row 0 0 0 1");
    core::PinholeCamera cam;
    cam.width = static_cast<int>(res[0]);
    cam.height = static_cast<int>(res[1]);
    cam.fx = K[0];
    cam.fy = K[1];
    cam.cx = K[2];
    cam.cy = K[3];
    cam.distortion = {D[0], D[1], D[2], D[3], D.size() == 5 ? D[4] : 0.0};
    core::Isometry3 T_BS = *T;
    T_BS.linear() = vision::nearest_rotation(T_BS.linear());
    return std::make_pair(cam, T_BS);
  } catch (const YAML::Exception& e) {
    return bad(path, std::string("YAML error: ") + e.what());
  }
}

}  // namespace

core::Result<vision::StereoCalibration> read_euroc_stereo(const std::string& path) {
  fs::path cam0, cam1;
  if (fs::is_directory(path)) {
    cam0 = fs::path(path) / "cam0" / "sensor.yaml";
    cam1 = fs::path(path) / "cam1" / "sensor.yaml";
  } else {
    cam0 = path;
    cam1 = fs::path(path).parent_path().parent_path() / "cam1" / "sensor.yaml";
  }
  auto l = read_euroc_camera(cam0.string());
  if (!l) return l.error();
  auto r = read_euroc_camera(cam1.string());
  if (!r) return r.error();
  vision::StereoCalibration c;
  c.left = l->first;
  c.right = r->first;
  c.T_B_L = l->second;
  c.T_R_L = r->second.inverse() * l->second;
  c.rectified = false;
  c.source = cam0.string() + " + " + cam1.string();
  if (auto st = c.check(); !st) return st.error();
  return c;
}

core::Result<vision::StereoCalibration> read_kitti_pyslam(const std::string& path) {
  const auto text = read_text(path);
  if (!text) return bad(path, "cannot open file");
  std::map<std::string, double> kv;
  std::stringstream in(*text);
  for (std::string line; std::getline(in, line);) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::stringstream ls(line);
    for (std::string tok; ls >> tok;) {
      const auto eq = tok.find('=');
      if (eq == std::string::npos || eq == 0) continue;  // e.g. "(baseline=0.5 m)" fragments
      try {
        std::size_t used = 0;
        const double v = std::stod(tok.substr(eq + 1), &used);
        kv[tok.substr(0, eq)] = v;
      } catch (const std::exception&) {
        return bad(path, "cannot parse '" + tok + "'");
      }
    }
  }
  for (const char* k : {"fx", "fy", "cx", "cy", "width", "height", "bf"})
    if (!kv.count(k)) return bad(path, std::string("missing '") + k + "='");
  vision::StereoCalibration c;
  c.left.width = static_cast<int>(kv["width"]);
  c.left.height = static_cast<int>(kv["height"]);
  c.left.fx = kv["fx"];
  c.left.fy = kv["fy"];
  c.left.cx = kv["cx"];
  c.left.cy = kv["cy"];
  c.right = c.left;
  if (!(kv["fx"] > 0)) return bad(path, "fx must be positive");
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(-kv["bf"] / kv["fx"], 0, 0);
  c.T_B_L = core::Isometry3::Identity();
  c.T_B_L.linear() = core::R_B_C_forward();
  c.rectified = true;
  c.source = path;
  if (auto st = c.check(); !st) return st.error();
  return c;
}

core::Result<vision::StereoCalibration> read_kitti_stereo_calib(const std::string& path, int width, int height) {
  const auto text = read_text(path);
  if (!text) return bad(path, "cannot open file");
  std::map<std::string, std::vector<double>> P;
  std::stringstream in(*text);
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, colon);
    std::stringstream ls(line.substr(colon + 1));
    std::vector<double> v;
    for (double x; ls >> x;) v.push_back(x);
    if (!ls.eof()) return bad(path, "line '" + key + "': not a list of numbers");
    P[key] = v;
  }
  for (const char* k : {"P0", "P1"}) {
    if (!P.count(k)) return bad(path, std::string("missing ") + k);
    if (P[k].size() != 12)
      return bad(path, std::string(k) + ": expected 12 numbers, got " + std::to_string(P[k].size()));
  }
  if (width <= 0 || height <= 0) return bad(path, "KITTI calib.txt has no image size: pass width and height");
  const auto& P0 = P["P0"];
  const auto& P1 = P["P1"];
  vision::StereoCalibration c;
  c.left.width = width;
  c.left.height = height;
  c.left.fx = P0[0];
  c.left.fy = P0[5];
  c.left.cx = P0[2];
  c.left.cy = P0[6];
  c.right = c.left;
  c.right.fx = P1[0];
  c.right.fy = P1[5];
  c.right.cx = P1[2];
  c.right.cy = P1[6];
  if (std::fabs(P1[0] - P0[0]) > 1e-6 * std::fabs(P0[0]) || std::fabs(P1[2] - P0[2]) > 1e-6 * std::fabs(P0[0]) ||
      std::fabs(P1[6] - P0[6]) > 1e-6 * std::fabs(P0[0]))
    return bad(path, "P0 and P1 do not describe a rectified pair (different intrinsics)");
  if (!(P0[0] > 0)) return bad(path, "P0: focal length must be positive");
  // P_i = K [I | t_i] with t_i the rectified camera's offset; x_R = x_L + (t1 − t0).
  const double t0x = P0[3] / P0[0], t1x = P1[3] / P1[0];
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(t1x - t0x, 0, 0);
  c.T_B_L = core::Isometry3::Identity();
  c.T_B_L.linear() = core::R_B_C_forward();
  c.rectified = true;
  c.source = path;
  if (auto st = c.check(); !st) return st.error();
  return c;
}

core::Result<vision::StereoCalibration> load_stereo_calibration(const std::string& path, int width, int height) {
  if (fs::is_directory(path)) return read_euroc_stereo(path);
  if (fs::path(path).filename() == "sensor.yaml") return read_euroc_stereo(path);
  const auto text = read_text(path);
  if (!text) return bad(path, "cannot open file");
  if (text->find("P0:") != std::string::npos) return read_kitti_stereo_calib(path, width, height);
  if (text->find("fx=") != std::string::npos && text->find("bf=") != std::string::npos) return read_kitti_pyslam(path);
  return vision::read_stereo_yaml(path);
}

}  // namespace dvslam::datasets
