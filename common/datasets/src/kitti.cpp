#include "dvslam/datasets/kitti.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "dvslam/datasets/kitti_raw.hpp"
#include "text_io.hpp"

namespace fs = std::filesystem;

namespace dvslam::datasets {

namespace {

Matrix34d projection(const core::PinholeCamera& c, double tx) {
  Matrix34d P = Matrix34d::Zero();
  P(0, 0) = c.fx;
  P(0, 2) = c.cx;
  P(0, 3) = c.fx * tx;
  P(1, 1) = c.fy;
  P(1, 2) = c.cy;
  P(2, 2) = 1.0;
  return P;
}

std::string row12(const Matrix34d& M) {
  std::string s;
  char buf[40];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buf, sizeof buf, "%s%.12e", (r == 0 && c == 0) ? "" : " ", M(r, c));
      s += buf;
    }
  return s;
}

std::optional<Matrix34d> parse12(const std::vector<std::string_view>& f, std::size_t first) {
  if (f.size() != first + 12) return std::nullopt;
  Matrix34d M;
  for (std::size_t k = 0; k < 12; ++k) {
    const auto v = io::parse_double(f[first + k]);
    if (!v) return std::nullopt;
    M(static_cast<int>(k / 4), static_cast<int>(k % 4)) = *v;
  }
  return M;
}

core::Isometry3 to_isometry(const Matrix34d& M) {
  core::Isometry3 T = core::Isometry3::Identity();
  // Re-orthonormalize the rotation (files carry 6-7 significant digits).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M.leftCols<3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = M.col(3);
  return T;
}

}  // namespace

core::StereoRig KittiCalib::rig() const {
  core::StereoRig r;
  r.left = camera;
  r.baseline = baseline;
  r.T_B_C = Tr ? Tr->inverse() : core::Isometry3::Identity();
  return r;
}

core::Result<KittiCalib> read_kitti_calib(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  KittiCalib c;
  c.camera.width = c.camera.height = 0;
  std::map<std::string, double> kv;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto colon = line.find(':');
    if (colon != std::string_view::npos && line.find('=') == std::string_view::npos) {
      const std::string key(io::trim(line.substr(0, colon)));
      const auto f = io::split_fields(line.substr(colon + 1), " \t");
      const auto M = parse12(f, 0);
      if (key.size() == 2 && key[0] == 'P' && key[1] >= '0' && key[1] <= '3') {
        if (!M) return io::parse_error(path, i + 1, key + ": expected 12 numbers");
        c.P[static_cast<std::size_t>(key[1] - '0')] = *M;
        c.num_P = std::max(c.num_P, key[1] - '0' + 1);
      } else if (key == "Tr" || key == "Tr_velo_to_cam") {
        if (!M) return io::parse_error(path, i + 1, key + ": expected 12 numbers");
        c.Tr = to_isometry(*M);
      } else if (key == "Tr_imu_to_velo") {
        // present in some calib files; not used
      } else {
        return io::parse_error(path, i + 1, "unknown calibration entry '" + key + "'");
      }
      continue;
    }
    // key=value pairs separated by whitespace.
    for (auto tok : io::split_fields(line, " \t")) {
      if (tok.front() == '(') break;  // "(baseline=0.53716 m)" annotations end the line
      const auto eq = tok.find('=');
      if (eq == std::string_view::npos) {
        return io::parse_error(path, i + 1, "expected key=value, got '" + std::string(tok) + "'");
      }
      std::string_view val = tok.substr(eq + 1);
      const auto v = io::parse_double(val);
      if (!v) return io::parse_error(path, i + 1, "bad number in '" + std::string(tok) + "'");
      kv[std::string(tok.substr(0, eq))] = *v;
    }
  }
  if (c.num_P >= 2) {
    const Matrix34d& P0 = c.P[0];
    const Matrix34d& P1 = c.P[1];
    c.camera.fx = P0(0, 0);
    c.camera.fy = P0(1, 1);
    c.camera.cx = P0(0, 2);
    c.camera.cy = P0(1, 2);
    if (!(c.camera.fx > 0)) return core::make_error("calib", path + ": P0 has no positive focal length");
    c.baseline = -(P1(0, 3) - P0(0, 3)) / P1(0, 0);
    if (!(c.baseline > 0)) return core::make_error("calib", path + ": P1 does not place cam1 to the right of cam0 (baseline ≤ 0)");
    if (kv.count("width")) c.camera.width = static_cast<int>(kv["width"]);
    if (kv.count("height")) c.camera.height = static_cast<int>(kv["height"]);
    return c;
  }
  if (c.num_P == 1) return core::make_error("calib", path + ": P1 is missing");
  for (const char* k : {"fx", "cx", "cy", "bf"})
    if (!kv.count(k)) return core::make_error("calib", path + ": missing '" + std::string(k) + "' (and no P0/P1 lines)");
  c.camera.fx = kv["fx"];
  c.camera.fy = kv.count("fy") ? kv["fy"] : kv["fx"];
  c.camera.cx = kv["cx"];
  c.camera.cy = kv["cy"];
  if (kv.count("width")) c.camera.width = static_cast<int>(kv["width"]);
  if (kv.count("height")) c.camera.height = static_cast<int>(kv["height"]);
  if (!(c.camera.fx > 0) || !(c.camera.fy > 0)) return core::make_error("calib", path + ": focal length must be > 0");
  c.baseline = kv["bf"] / c.camera.fx;
  if (!(c.baseline > 0)) return core::make_error("calib", path + ": bf must be > 0");
  c.P[0] = projection(c.camera, 0.0);
  c.P[1] = projection(c.camera, -c.baseline);
  c.P[2] = c.P[0];
  c.P[3] = c.P[1];
  return c;
}

core::Status write_kitti_calib(const std::string& path, const core::StereoRig& rig, const std::optional<core::Isometry3>& Tr) {
  const Matrix34d P0 = projection(rig.left, 0.0), P1 = projection(rig.left, -rig.baseline);
  std::string s;
  s += "P0: " + row12(P0) + "\n";
  s += "P1: " + row12(P1) + "\n";
  s += "P2: " + row12(P0) + "\n";
  s += "P3: " + row12(P1) + "\n";
  if (Tr) s += "Tr: " + row12(Tr->matrix().topRows<3>()) + "\n";
  return io::write_text(path, s);
}

core::Result<std::vector<core::Isometry3>> read_kitti_poses(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<core::Isometry3> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto f = io::split_fields(line, " \t");
    const auto M = parse12(f, 0);
    if (!M) return io::parse_error(path, i + 1, "expected 12 numbers (row-major 3x4), got " + std::to_string(f.size()) + " fields");
    if ((M->leftCols<3>().transpose() * M->leftCols<3>() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
      return io::parse_error(path, i + 1, "rotation is not orthonormal");
    out.push_back(to_isometry(*M));
  }
  if (out.empty()) return core::make_error("empty", path + ": no poses");
  return out;
}

core::Status write_kitti_poses(const std::string& path, const std::vector<core::Isometry3>& poses) {
  std::string s;
  for (const auto& T : poses) s += row12(T.matrix().topRows<3>()) + "\n";
  return io::write_text(path, s);
}

core::Result<std::vector<core::TimeNs>> read_kitti_times(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<core::TimeNs> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto t = io::parse_seconds_ns(line);
    if (!t) return io::parse_error(path, i + 1, "bad time stamp '" + std::string(line) + "'");
    if (!out.empty() && *t < out.back()) return core::make_error("order", path + ":" + std::to_string(i + 1) + ": time stamps must not decrease");
    out.push_back(*t);
  }
  if (out.empty()) return core::make_error("empty", path + ": no time stamps");
  return out;
}

core::Status write_kitti_times(const std::string& path, const std::vector<core::TimeNs>& times) {
  std::string s;
  for (core::TimeNs t : times) s += io::format_seconds_ns(t) + "\n";
  return io::write_text(path, s);
}

core::Result<cv::Mat> load_gray_image(const std::string& path) {
  cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (img.empty()) return core::make_error("io", path + ": missing or not an image");
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  else if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  if (img.depth() != CV_8U) img.convertTo(img, CV_8U, img.depth() == CV_16U ? 1.0 / 256.0 : 1.0);
  return img;
}

// ---- sequence ----

namespace {
std::map<int, std::string> list_frames(const fs::path& dir) {
  std::map<int, std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string stem = e.path().stem().string();
    if (e.path().extension() != ".png" || stem.empty() || stem.find_first_not_of("0123456789") != std::string::npos) continue;
    out[std::stoi(stem)] = e.path().string();
  }
  return out;
}
}  // namespace

namespace {
/// The stereo image folders of a sequence: odometry (image_0 + image_1, or the colour image_2 +
/// image_3) or raw (image_00/data + image_01/data, or image_02/data + image_03/data).
struct ImageFolders {
  std::string left, right, layout;
};
std::optional<ImageFolders> find_image_folders(const fs::path& d) {
  std::error_code ec;
  for (const auto& [l, r] : {std::pair<const char*, const char*>{"image_0", "image_1"}, {"image_2", "image_3"}})
    if (fs::is_directory(d / l, ec) && fs::is_directory(d / r, ec)) return ImageFolders{(d / l).string(), (d / r).string(), "odometry"};
  for (const auto& [l, r] : {std::pair<const char*, const char*>{"image_00", "image_01"}, {"image_02", "image_03"}})
    if (fs::is_directory(d / l / "data", ec) && fs::is_directory(d / r / "data", ec))
      return ImageFolders{(d / l / "data").string(), (d / r / "data").string(), "raw"};
  return std::nullopt;
}

/// calib.txt (odometry form), else the raw layout's calib_cam_to_cam.txt (here or one folder up).
core::Result<KittiCalib> read_sequence_calib(const fs::path& d, const KittiOptions& opt) {
  std::error_code ec;
  if (!opt.calib_path.empty()) {
    if (opt.calib_path.find("cam_to_cam") == std::string::npos) return read_kitti_calib(opt.calib_path);
  } else if (fs::is_regular_file(d / "calib.txt", ec)) {
    return read_kitti_calib((d / "calib.txt").string());
  }
  std::string c2c = opt.calib_path;
  if (c2c.empty())
    for (const fs::path& dir : {d, d.parent_path()})
      if (fs::is_regular_file(dir / "calib_cam_to_cam.txt", ec)) {
        c2c = (dir / "calib_cam_to_cam.txt").string();
        break;
      }
  if (c2c.empty()) return core::make_error("layout", d.string() + ": no calib.txt and no calib_cam_to_cam.txt");
  auto cc = read_kitti_cam_to_cam(c2c);
  if (!cc) return cc.error();
  KittiCalib c;
  c.P[0] = cc->P_rect_00;
  c.P[1] = cc->P_rect_01;
  c.P[2] = c.P[0];
  c.P[3] = c.P[1];
  c.num_P = 2;
  c.camera.fx = c.P[0](0, 0);
  c.camera.fy = c.P[0](1, 1);
  c.camera.cx = c.P[0](0, 2);
  c.camera.cy = c.P[0](1, 2);
  c.camera.width = cc->width;
  c.camera.height = cc->height;
  c.baseline = -(c.P[1](0, 3) - c.P[0](0, 3)) / c.P[1](0, 0);
  if (!(c.camera.fx > 0) || !(c.baseline > 0)) return core::make_error("calib", c2c + ": P_rect_00 / P_rect_01 give no positive focal length and baseline");
  return c;
}

/// times.txt (seconds), else the raw layout's <left>/../timestamps.txt (dates), relative to its first line.
core::Result<std::vector<core::TimeNs>> read_sequence_times(const fs::path& d, const ImageFolders& f, const KittiOptions& opt) {
  std::error_code ec;
  const std::string times = opt.times_path.empty() ? (d / "times.txt").string() : opt.times_path;
  if (fs::is_regular_file(times, ec)) return read_kitti_times(times);
  const fs::path raw = fs::path(f.left).parent_path() / "timestamps.txt";
  if (f.layout == "raw" && fs::is_regular_file(raw, ec)) {
    auto t = read_kitti_timestamps(raw.string());
    if (!t) return t.error();
    const core::TimeNs t0 = t->front();
    for (auto& x : *t) x -= t0;
    return t;
  }
  return std::vector<core::TimeNs>{};
}

std::string find_poses(const fs::path& d, const KittiOptions& opt) {
  if (!opt.poses_path.empty()) return opt.poses_path;
  std::error_code ec;
  for (const char* name : {"poses.txt", "poses_cam0_from_oxts.txt"})
    if (fs::is_regular_file(d / name, ec)) return (d / name).string();
  const fs::path up = d.parent_path().parent_path() / "poses" / (d.filename().string() + ".txt");
  if (fs::is_regular_file(up, ec)) return up.string();
  return {};
}
}  // namespace

core::Result<KittiSequence> KittiSequence::open(const std::string& dir, const KittiOptions& opt) {
  const fs::path d(dir);
  std::error_code ec;
  KittiSequence s;
  s.dir_ = dir;
  const auto folders = find_image_folders(d);
  if (!folders)
    return core::make_error("layout", dir + ": no image_0/ + image_1/ (odometry) or image_00/data/ + image_01/data/ (raw) folders");
  s.left_dir_ = folders->left;
  s.right_dir_ = folders->right;
  s.layout_ = folders->layout;
  const auto left = list_frames(s.left_dir_), right = list_frames(s.right_dir_);
  for (const auto& [i, p] : left) {
    if (right.count(i)) s.frames_.push_back(i);
    else s.missing_.push_back(i);
  }
  for (const auto& [i, p] : right)
    if (!left.count(i)) s.missing_.push_back(i);
  std::sort(s.missing_.begin(), s.missing_.end());
  if (s.frames_.empty()) return core::make_error("layout", dir + ": no stereo pair of numbered .png images");
  auto calib = read_sequence_calib(d, opt);
  if (!calib) return calib.error();
  s.calib_ = *calib;
  auto img = load_gray_image(s.left_path(0));
  if (!img) return img.error();
  if (s.calib_.camera.width == 0) {
    s.calib_.camera.width = img->cols;
    s.calib_.camera.height = img->rows;
  } else if (s.calib_.camera.width != img->cols || s.calib_.camera.height != img->rows) {
    return core::make_error("calib", dir + ": the calibration is for " + std::to_string(s.calib_.camera.width) + "x" +
                                         std::to_string(s.calib_.camera.height) + " images, " + s.left_path(0) + " is " +
                                         std::to_string(img->cols) + "x" + std::to_string(img->rows));
  }
  if (!(s.calib_.camera.cx > 0 && s.calib_.camera.cx < img->cols && s.calib_.camera.cy > 0 && s.calib_.camera.cy < img->rows))
    return core::make_error("calib", dir + ": the principal point (" + std::to_string(s.calib_.camera.cx) + ", " +
                                         std::to_string(s.calib_.camera.cy) + ") lies outside the " + std::to_string(img->cols) +
                                         "x" + std::to_string(img->rows) + " images: calibration of another camera?");
  auto t = read_sequence_times(d, *folders, opt);
  if (!t) return t.error();
  s.times_ = std::move(*t);
  const std::size_t last = static_cast<std::size_t>(std::max(s.frames_.back(), s.missing_.empty() ? 0 : s.missing_.back()));
  if (!s.times_.empty() && last >= s.times_.size())
    return core::make_error("layout", dir + ": " + std::to_string(s.times_.size()) + " time stamps, but frame " + std::to_string(last) +
                                          " exists");
  if (const std::string poses = find_poses(d, opt); !poses.empty()) {
    auto p = read_kitti_poses(poses);
    if (!p) return p.error();
    s.poses_ = std::move(*p);
    if (static_cast<std::size_t>(s.frames_.back()) >= s.poses_.size())
      return core::make_error("layout", poses + ": " + std::to_string(s.poses_.size()) + " poses, but frame " +
                                            std::to_string(s.frames_.back()) + " exists");
  }
  if (fs::is_directory(d / "oxts" / "data", ec)) {
    const core::TimeNs t0 = 0;  // oxts stamps on the images' clock: relative to image 0's raw stamp
    const fs::path raw_left = fs::path(s.left_dir_).parent_path() / "timestamps.txt";
    core::TimeNs image0 = t0;
    if (fs::is_regular_file(raw_left, ec)) {
      auto rt = read_kitti_timestamps(raw_left.string());
      if (!rt) return rt.error();
      image0 = rt->front();
    }
    auto o = read_kitti_oxts((d / "oxts").string(), image0);
    if (!o) return o.error();
    s.oxts_ = std::move(*o);
  }
  auto imu = read_kitti_imu_to_cam(dir);
  if (!imu) return imu.error();
  s.T_C0_imu_ = *imu;
  if (fs::is_regular_file(d / "odometry.csv", ec)) {
    auto o = read_odometry_csv((d / "odometry.csv").string());
    if (!o) return o.error();
    s.odometry_ = std::move(*o);
  }
  if (fs::is_regular_file(d / "groundtruth.csv", ec)) {
    auto g = read_pose2_csv((d / "groundtruth.csv").string());
    if (!g) return g.error();
    s.gt2d_ = std::move(*g);
  }
  return s;
}

core::TimeNs KittiSequence::time(std::size_t i) const {
  const auto k = static_cast<std::size_t>(frames_[i]);
  return k < times_.size() ? times_[k] : 0;
}

std::string KittiSequence::left_path(std::size_t i) const {
  char name[32];
  std::snprintf(name, sizeof name, layout_ == "raw" ? "%010d.png" : "%06d.png", frames_[i]);
  return (fs::path(left_dir_) / name).string();
}

std::string KittiSequence::right_path(std::size_t i) const {
  char name[32];
  std::snprintf(name, sizeof name, layout_ == "raw" ? "%010d.png" : "%06d.png", frames_[i]);
  return (fs::path(right_dir_) / name).string();
}

core::Result<std::pair<cv::Mat, cv::Mat>> KittiSequence::load_stereo(std::size_t i) const {
  if (i >= frames_.size()) return core::make_error("range", "frame " + std::to_string(i) + " of " + std::to_string(frames_.size()));
  auto l = load_gray_image(left_path(i));
  if (!l) return l.error();
  auto r = load_gray_image(right_path(i));
  if (!r) return r.error();
  return std::make_pair(*l, *r);
}

// ---- writer ----

core::Result<KittiWriter> KittiWriter::create(const std::string& dir, const core::StereoRig& rig) {
  std::error_code ec;
  for (const char* f : {"image_0", "image_1"}) {
    fs::create_directories(fs::path(dir) / f, ec);
    if (ec) return core::make_error("io", (fs::path(dir) / f).string() + ": " + ec.message());
  }
  KittiWriter w;
  w.dir_ = dir;
  w.rig_ = rig;
  return w;
}

core::Status KittiWriter::add_stereo(core::TimeNs t_ns, const cv::Mat& left, const cv::Mat& right, const core::Isometry3& T_W_C0) {
  if (!times_.empty() && t_ns <= times_.back()) return core::make_error("order", "time stamps must increase");
  char name[32];
  std::snprintf(name, sizeof name, "%06zu.png", times_.size());
  if (!cv::imwrite((fs::path(dir_) / "image_0" / name).string(), left) || !cv::imwrite((fs::path(dir_) / "image_1" / name).string(), right))
    return core::make_error("io", std::string("cannot write ") + name);
  if (times_.empty()) first_ = T_W_C0;
  times_.push_back(t_ns);
  poses_.push_back(first_.inverse() * T_W_C0);
  return core::Ok{};
}

core::Status KittiWriter::finish() {
  auto st = write_kitti_times((fs::path(dir_) / "times.txt").string(), times_);
  if (!st) return st;
  st = write_kitti_calib((fs::path(dir_) / "calib.txt").string(), rig_, rig_.T_B_C.inverse());
  if (!st) return st;
  return write_kitti_poses((fs::path(dir_) / "poses.txt").string(), poses_);
}

}  // namespace dvslam::datasets
