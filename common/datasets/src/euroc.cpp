#include "dvslam/datasets/euroc.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "dvslam/datasets/tum.hpp"
#include "text_io.hpp"

namespace fs = std::filesystem;

namespace dvslam::datasets {

namespace {

core::Error config_error(const std::string& path, const std::string& key, const std::string& why) {
  return core::make_error("config", path + ": key '" + key + "': " + why);
}

/// Rows `timestamp,filename` of a camera's data.csv; rows whose file is missing are counted, not kept.
core::Result<std::vector<EurocImage>> read_camera_csv(const fs::path& cam_dir, std::size_t& missing) {
  const std::string csv = (cam_dir / "data.csv").string();
  auto text = io::read_text(csv);
  if (!text) return core::make_error("layout", csv + ": missing or unreadable");
  std::vector<EurocImage> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto f = io::split_fields(line, ",");
    if (f.size() != 2) return io::parse_error(csv, i + 1, "expected 'timestamp,filename', got " + std::to_string(f.size()) + " fields");
    const auto t = io::parse_int(f[0]);
    if (!t) return io::parse_error(csv, i + 1, "bad time stamp '" + std::string(f[0]) + "'");
    if (f[1].empty() || f[1].find("..") != std::string_view::npos || f[1].front() == '/')
      return io::parse_error(csv, i + 1, "bad file name '" + std::string(f[1]) + "'");
    if (!out.empty() && *t <= out.back().t_ns)
      return core::make_error("order", csv + ":" + std::to_string(i + 1) + ": time stamps must increase");
    const fs::path img = cam_dir / "data" / std::string(f[1]);
    std::error_code ec;
    if (!fs::is_regular_file(img, ec)) {
      ++missing;
      continue;
    }
    out.push_back({*t, img.string()});
  }
  return out;
}

std::string matrix_data(const Eigen::Matrix4d& M) {
  std::string s;
  char buf[64];
  for (int r = 0; r < 4; ++r) {
    s += r == 0 ? "  data: [" : "         ";
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buf, sizeof buf, "%.15g%s", M(r, c), (r == 3 && c == 3) ? "]\n" : (c == 3 ? ",\n" : ", "));
      s += buf;
    }
  }
  return s;
}

std::string sensor_yaml(const EurocCamera& c) {
  std::string s = "%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: " +
                  (c.comment.empty() ? std::string("dvslam synthetic camera ") + c.name : c.comment) +
                  "\n\n# Sensor extrinsics wrt. the body-frame.\nT_BS:\n  cols: 4\n  rows: 4\n" + matrix_data(c.T_B_S.matrix());
  char buf[512];
  const auto& k = c.camera;
  std::snprintf(buf, sizeof buf,
                "\n# Camera specific definitions.\nrate_hz: %.9g\nresolution: [%d, %d]\ncamera_model: %s\n"
                "intrinsics: [%.12g, %.12g, %.12g, %.12g] #fu, fv, cu, cv\ndistortion_model: %s\n"
                "distortion_coefficients: [%.12g, %.12g, %.12g, %.12g]\n",
                c.rate_hz, k.width, k.height, c.camera_model.c_str(), k.fx, k.fy, k.cx, k.cy, c.distortion_model.c_str(),
                k.distortion.k1, k.distortion.k2, k.distortion.p1, k.distortion.p2);
  return s + buf;
}

}  // namespace

core::Result<EurocCamera> read_euroc_sensor_yaml(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return core::make_error("layout", path + ": missing or unreadable");
  // OpenCV writes "%YAML:1.0", which is not a valid YAML directive: drop directive lines.
  std::string cleaned;
  for (auto line : io::split_lines(*text)) {
    if (!line.empty() && line.front() == '%') continue;
    cleaned.append(line);
    cleaned.push_back('\n');
  }
  YAML::Node n;
  try {
    n = YAML::Load(cleaned);
  } catch (const YAML::Exception& e) {
    return core::make_error("parse", path + ": YAML error: " + e.what());
  }
  if (!n.IsMap()) return core::make_error("parse", path + ": top level must be a mapping");
  EurocCamera c;
  c.name = fs::path(path).parent_path().filename().string();
  try {
    if (n["comment"]) c.comment = n["comment"].as<std::string>();
    const YAML::Node T = n["T_BS"];
    if (!T || !T["data"] || !T["data"].IsSequence() || T["data"].size() != 16) return config_error(path, "T_BS.data", "need 16 numbers");
    Eigen::Matrix4d M;
    for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = T["data"][static_cast<std::size_t>(i)].as<double>();
    if (!M.allFinite()) return config_error(path, "T_BS.data", "not finite");
    const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-3) return config_error(path, "T_BS.data", "rotation is not orthonormal");
    c.T_B_S = core::Isometry3::Identity();
    // Re-orthonormalize (the published matrices carry ~1e-6 rounding).
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    c.T_B_S.linear() = svd.matrixU() * svd.matrixV().transpose();
    c.T_B_S.translation() = M.block<3, 1>(0, 3);
    if (n["rate_hz"]) c.rate_hz = n["rate_hz"].as<double>();
    const YAML::Node res = n["resolution"];
    if (!res || !res.IsSequence() || res.size() != 2) return config_error(path, "resolution", "need [width, height]");
    c.camera.width = res[0].as<int>();
    c.camera.height = res[1].as<int>();
    if (n["camera_model"]) c.camera_model = n["camera_model"].as<std::string>();
    if (c.camera_model != "pinhole") return config_error(path, "camera_model", "only 'pinhole' is supported (got '" + c.camera_model + "')");
    const YAML::Node in = n["intrinsics"];
    if (!in || !in.IsSequence() || in.size() != 4) return config_error(path, "intrinsics", "need [fu, fv, cu, cv]");
    c.camera.fx = in[0].as<double>();
    c.camera.fy = in[1].as<double>();
    c.camera.cx = in[2].as<double>();
    c.camera.cy = in[3].as<double>();
    if (n["distortion_model"]) c.distortion_model = n["distortion_model"].as<std::string>();
    if (c.distortion_model != "radial-tangential" && c.distortion_model != "radtan" && c.distortion_model != "plumb_bob")
      return config_error(path, "distortion_model", "only radial-tangential is supported (got '" + c.distortion_model + "')");
    const YAML::Node d = n["distortion_coefficients"];
    if (d) {
      if (!d.IsSequence() || (d.size() != 4 && d.size() != 5)) return config_error(path, "distortion_coefficients", "need 4 or 5 numbers");
      c.camera.distortion.k1 = d[0].as<double>();
      c.camera.distortion.k2 = d[1].as<double>();
      c.camera.distortion.p1 = d[2].as<double>();
      c.camera.distortion.p2 = d[3].as<double>();
      if (d.size() == 5) c.camera.distortion.k3 = d[4].as<double>();
    }
  } catch (const YAML::Exception& e) {
    return core::make_error("config", path + ": wrong value type: " + e.what());
  }
  try {
    c.camera.validate();
  } catch (const std::invalid_argument& e) {
    return config_error(path, "intrinsics", e.what());
  }
  return c;
}

core::Result<std::vector<EurocGroundTruth>> read_euroc_groundtruth(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<EurocGroundTruth> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto f = io::split_fields(line, ",");
    if (f.size() < 8) return io::parse_error(path, i + 1, "expected at least 8 fields (t, p xyz, q wxyz), got " + std::to_string(f.size()));
    const auto t = io::parse_int(f[0]);
    if (!t) return io::parse_error(path, i + 1, "bad time stamp '" + std::string(f[0]) + "'");
    double v[10] = {0};
    const std::size_t n = std::min<std::size_t>(f.size() - 1, 10);
    for (std::size_t k = 0; k < n; ++k) {
      const auto x = io::parse_double(f[k + 1]);
      if (!x) return io::parse_error(path, i + 1, "field " + std::to_string(k + 2) + " is not a number: '" + std::string(f[k + 1]) + "'");
      v[k] = *x;
    }
    const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
    if (!(q.norm() > 1e-6)) return core::make_error("quaternion", path + ":" + std::to_string(i + 1) + ": zero-norm quaternion");
    if (!out.empty() && *t <= out.back().t_ns) return core::make_error("order", path + ":" + std::to_string(i + 1) + ": time stamps must increase");
    EurocGroundTruth g;
    g.t_ns = *t;
    g.T_W_B = core::make_isometry(Eigen::Vector3d(v[0], v[1], v[2]), q);
    if (f.size() >= 11) g.v_W = Eigen::Vector3d(v[7], v[8], v[9]);
    out.push_back(g);
  }
  if (out.empty()) return core::make_error("empty", path + ": no ground-truth rows");
  return out;
}

core::Result<EurocSequence> EurocSequence::open(const std::string& root_in, const EurocOptions& opt) {
  fs::path root(root_in);
  std::error_code ec;
  if (root.filename() == "mav0" || (!fs::is_directory(root / "mav0", ec) && fs::is_directory(root / "cam0", ec)))
    root = root.parent_path();
  const fs::path mav0 = root / "mav0";
  if (!fs::is_directory(mav0, ec)) return core::make_error("layout", root_in + ": no mav0/ folder");
  EurocSequence s;
  s.root_ = root.string();
  auto c0 = read_euroc_sensor_yaml((mav0 / "cam0" / "sensor.yaml").string());
  if (!c0) return c0.error();
  auto c1 = read_euroc_sensor_yaml((mav0 / "cam1" / "sensor.yaml").string());
  if (!c1) return c1.error();
  s.cam0_ = *c0;
  s.cam1_ = *c1;
  auto i0 = read_camera_csv(mav0 / "cam0", s.missing_);
  if (!i0) return i0.error();
  auto i1 = read_camera_csv(mav0 / "cam1", s.missing_);
  if (!i1) return i1.error();
  s.cam0_images_ = std::move(*i0);
  s.cam1_images_ = std::move(*i1);
  // Pair by time stamp (both lists are sorted).
  std::size_t j = 0;
  for (const auto& a : s.cam0_images_) {
    while (j < s.cam1_images_.size() && s.cam1_images_[j].t_ns < a.t_ns - opt.stereo_tolerance_ns) ++j;
    if (j < s.cam1_images_.size() && std::llabs(s.cam1_images_[j].t_ns - a.t_ns) <= opt.stereo_tolerance_ns)
      s.stereo_.push_back({a.t_ns, a.path, s.cam1_images_[j].path});
  }
  // Ground truth.
  std::string gt = opt.groundtruth_path;
  if (gt.empty()) {
    const fs::path csv = mav0 / "state_groundtruth_estimate0" / "data.csv";
    if (fs::is_regular_file(csv, ec)) {
      gt = csv.string();
    } else {
      std::vector<std::string> candidates;
      for (const auto& e : fs::directory_iterator(root, ec)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && e.path().extension() == ".txt" &&
            (name.find("gt") != std::string::npos || name.find("groundtruth") != std::string::npos))
          candidates.push_back(e.path().string());
      }
      std::sort(candidates.begin(), candidates.end());
      if (!candidates.empty()) gt = candidates.front();
    }
  }
  if (!gt.empty()) {
    auto head = io::read_text(gt);
    if (!head) return head.error();
    // Content sniffing: commas → EuRoC CSV, otherwise TUM.
    std::string_view first;
    for (auto l : io::split_lines(*head)) {
      l = io::trim(l);
      if (!l.empty() && l.front() != '#') {
        first = l;
        break;
      }
    }
    if (first.find(',') != std::string_view::npos) {
      auto g = read_euroc_groundtruth(gt);
      if (!g) return g.error();
      s.ground_truth_ = std::move(*g);
    } else {
      auto g = read_tum_trajectory(gt);
      if (!g) return g.error();
      for (const auto& p : *g) s.ground_truth_.push_back({p.t_ns, p.T, Eigen::Vector3d::Zero()});
    }
    s.gt_source_ = gt;
  }
  // dvslam extensions.
  if (fs::is_regular_file(root / "odometry.csv", ec)) {
    auto o = read_odometry_csv((root / "odometry.csv").string());
    if (!o) return o.error();
    s.odometry_ = std::move(*o);
  }
  if (fs::is_regular_file(root / "groundtruth.csv", ec)) {
    auto g = read_pose2_csv((root / "groundtruth.csv").string());
    if (!g) return g.error();
    s.gt2d_ = std::move(*g);
  }
  return s;
}

std::vector<StampedPose> EurocSequence::ground_truth_poses() const {
  std::vector<StampedPose> out;
  out.reserve(ground_truth_.size());
  for (const auto& g : ground_truth_) out.push_back({g.t_ns, g.T_W_B});
  return out;
}

std::optional<core::Isometry3> EurocSequence::ground_truth_at(core::TimeNs t_ns, core::TimeNs max_gap_ns) const {
  // Keep a pose copy only of the two neighbours: interpolate_pose needs StampedPose.
  auto it = std::lower_bound(ground_truth_.begin(), ground_truth_.end(), t_ns,
                             [](const EurocGroundTruth& g, core::TimeNs t) { return g.t_ns < t; });
  if (it != ground_truth_.end() && it->t_ns == t_ns) return it->T_W_B;
  if (it == ground_truth_.begin() || it == ground_truth_.end()) return std::nullopt;
  const std::vector<StampedPose> two{{(it - 1)->t_ns, (it - 1)->T_W_B}, {it->t_ns, it->T_W_B}};
  return interpolate_pose(two, t_ns, max_gap_ns);
}

core::Result<core::StereoRig> EurocSequence::rectified_rig(double tol) const {
  const auto& a = cam0_.camera;
  const auto& b = cam1_.camera;
  if (!a.distortion.is_zero() || !b.distortion.is_zero()) return core::make_error("not_rectified", "the cameras have lens distortion");
  if (a.width != b.width || a.height != b.height || std::abs(a.fx - b.fx) > tol || std::abs(a.fy - b.fy) > tol ||
      std::abs(a.cx - b.cx) > tol || std::abs(a.cy - b.cy) > tol)
    return core::make_error("not_rectified", "the cameras have different intrinsics");
  const core::Isometry3 T = T_cam0_cam1();
  if ((T.linear() - Eigen::Matrix3d::Identity()).norm() > tol || std::abs(T.translation().y()) > tol ||
      std::abs(T.translation().z()) > tol || !(T.translation().x() > 0))
    return core::make_error("not_rectified", "cam1 is not cam0 shifted along +x");
  core::StereoRig rig;
  rig.left = a;
  rig.baseline = T.translation().x();
  rig.T_B_C = cam0_.T_B_S;
  return rig;
}

core::Result<cv::Mat> EurocSequence::load_image(const std::string& path) {
  cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (img.empty()) return core::make_error("io", path + ": missing or not an image");
  return img;
}

core::Result<std::pair<cv::Mat, cv::Mat>> EurocSequence::load_stereo(std::size_t index) const {
  if (index >= stereo_.size()) return core::make_error("range", "stereo frame " + std::to_string(index) + " of " + std::to_string(stereo_.size()));
  auto l = load_image(stereo_[index].left_path);
  if (!l) return l.error();
  auto r = load_image(stereo_[index].right_path);
  if (!r) return r.error();
  return std::make_pair(*l, *r);
}

// ---- writer ----

core::Result<EurocWriter> EurocWriter::create(const std::string& root, const EurocCamera& cam0, const EurocCamera& cam1) {
  std::error_code ec;
  const fs::path mav0 = fs::path(root) / "mav0";
  for (const char* d : {"cam0/data", "cam1/data", "state_groundtruth_estimate0"}) {
    fs::create_directories(mav0 / d, ec);
    if (ec) return core::make_error("io", (mav0 / d).string() + ": " + ec.message());
  }
  const std::pair<const char*, const EurocCamera*> cams[2] = {{"cam0", &cam0}, {"cam1", &cam1}};
  for (const auto& [folder, c] : cams) {
    EurocCamera named = *c;
    named.name = folder;
    auto st = io::write_text((mav0 / folder / "sensor.yaml").string(), sensor_yaml(named));
    if (!st) return st.error();
  }
  auto st = io::write_text((mav0 / "state_groundtruth_estimate0" / "sensor.yaml").string(),
                           "%YAML:1.0\nsensor_type: visual-inertial\ncomment: dvslam ground truth of the robot frame B in W\n"
                           "T_BS:\n  cols: 4\n  rows: 4\n" + matrix_data(Eigen::Matrix4d::Identity()));
  if (!st) return st.error();
  st = io::write_text((mav0 / "body.yaml").string(), "%YAML:1.0\ncomment: dvslam synthetic ground robot (body = robot frame B)\n");
  if (!st) return st.error();
  EurocWriter w;
  w.root_ = root;
  return w;
}

core::Status EurocWriter::add_stereo(core::TimeNs t_ns, const cv::Mat& left, const cv::Mat& right) {
  if (!stamps_.empty() && t_ns <= stamps_.back()) return core::make_error("order", "time stamps must increase");
  const fs::path mav0 = fs::path(root_) / "mav0";
  const std::string name = std::to_string(t_ns) + ".png";
  if (!cv::imwrite((mav0 / "cam0" / "data" / name).string(), left) || !cv::imwrite((mav0 / "cam1" / "data" / name).string(), right))
    return core::make_error("io", "cannot write " + name);
  stamps_.push_back(t_ns);
  return core::Ok{};
}

core::Status EurocWriter::add_extra(const std::string& folder, core::TimeNs t_ns, const cv::Mat& image) {
  const fs::path dir = fs::path(root_) / "mav0" / folder / "data";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return core::make_error("io", dir.string() + ": " + ec.message());
  const std::string name = std::to_string(t_ns) + ".png";
  if (!cv::imwrite((dir / name).string(), image)) return core::make_error("io", "cannot write " + (dir / name).string());
  extra_.emplace_back(folder, t_ns);
  return core::Ok{};
}

core::Status EurocWriter::finish(const std::vector<EurocGroundTruth>& ground_truth) {
  const fs::path mav0 = fs::path(root_) / "mav0";
  std::string csv = "#timestamp [ns],filename\n";
  for (core::TimeNs t : stamps_) csv += std::to_string(t) + "," + std::to_string(t) + ".png\n";
  for (const char* c : {"cam0", "cam1"}) {
    auto st = io::write_text((mav0 / c / "data.csv").string(), csv);
    if (!st) return st;
  }
  std::vector<std::string> folders;
  for (const auto& [f, t] : extra_)
    if (std::find(folders.begin(), folders.end(), f) == folders.end()) folders.push_back(f);
  for (const auto& f : folders) {
    std::string x = "#timestamp [ns],filename\n";
    for (const auto& [ff, t] : extra_)
      if (ff == f) x += std::to_string(t) + "," + std::to_string(t) + ".png\n";
    auto st = io::write_text((mav0 / f / "data.csv").string(), x);
    if (!st) return st;
  }
  std::string gt =
      "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], "
      "v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
      "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n";
  char buf[512];
  for (const auto& g : ground_truth) {
    const Eigen::Quaterniond q(g.T_W_B.linear());
    const Eigen::Vector3d p = g.T_W_B.translation();
    std::snprintf(buf, sizeof buf, "%lld,%.9f,%.9f,%.9f,%.12f,%.12f,%.12f,%.12f,%.9f,%.9f,%.9f,0,0,0,0,0,0\n",
                  static_cast<long long>(g.t_ns), p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(), g.v_W.x(), g.v_W.y(), g.v_W.z());
    gt += buf;
  }
  return io::write_text((mav0 / "state_groundtruth_estimate0" / "data.csv").string(), gt);
}

}  // namespace dvslam::datasets
