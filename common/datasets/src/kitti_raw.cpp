// KITTI raw layout readers: raw time stamps, OXTS records, calib_cam_to_cam and the rigid calibrations.
#include "dvslam/datasets/kitti_raw.hpp"

#include <Eigen/SVD>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>

#include "dvslam/vision/calibration.hpp"
#include "text_io.hpp"

namespace fs = std::filesystem;

namespace dvslam::datasets {
namespace {

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
std::int64_t days_from_civil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

std::optional<int> digits(std::string_view s, std::size_t pos, std::size_t n) {
  if (pos + n > s.size()) return std::nullopt;
  int v = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return std::nullopt;
    v = v * 10 + (s[i] - '0');
  }
  return v;
}

/// "key: numbers..." lines of a calibration file (other lines, e.g. "calib_time: 09-Jan-2012 13:57:47",
/// are kept as text and ignored by the callers).
struct CalibEntries {
  std::map<std::string, std::vector<double>> numbers;
};

core::Result<CalibEntries> read_entries(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  CalibEntries out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto colon = line.find(':');
    if (colon == std::string_view::npos) return io::parse_error(path, i + 1, "expected 'key: values'");
    const std::string key(io::trim(line.substr(0, colon)));
    if (key == "calib_time") continue;
    std::vector<double> v;
    for (auto f : io::split_fields(line.substr(colon + 1), " \t")) {
      const auto x = io::parse_double(f);
      if (!x) return io::parse_error(path, i + 1, key + ": bad number '" + std::string(f) + "'");
      v.push_back(*x);
    }
    out.numbers[key] = std::move(v);
  }
  return out;
}

core::Result<std::vector<double>> entry(const CalibEntries& e, const std::string& key, std::size_t n,
                                        const std::string& path) {
  const auto it = e.numbers.find(key);
  if (it == e.numbers.end()) return core::make_error("calib", path + ": no '" + key + ":' entry");
  if (it->second.size() != n)
    return core::make_error("calib", path + ": '" + key + ":' has " + std::to_string(it->second.size()) +
                                         " numbers, expected " + std::to_string(n));
  return it->second;
}

/// The first of `names` that exists in `dir` or its parent (KITTI ships a day's calibration beside the drives).
std::optional<std::string> find_calib(const fs::path& dir, const char* name) {
  std::error_code ec;
  for (const fs::path& d : {dir, dir.parent_path()})
    if (fs::is_regular_file(d / name, ec)) return (d / name).string();
  return std::nullopt;
}

}  // namespace

void OxtsOdometryOptions::load(core::ConfigNode& n) {
  n.get("scale_v", scale_v, core::Range{-0.5, 0.5});
  n.get("scale_w", scale_w, core::Range{-0.5, 0.5});
  n.get("bias_w", bias_w, core::Range{-1, 1});
  n.get("sigma_v", sigma_v, core::Range{0, 10});
  n.get("sigma_w", sigma_w, core::Range{0, 10});
  n.get("seed", seed);
}

std::vector<OdometrySampleVW> oxts_odometry(const std::vector<OxtsRecord>& oxts, const OxtsOdometryOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<OdometrySampleVW> out;
  out.reserve(oxts.size());
  for (const auto& r : oxts) {
    OdometrySampleVW s;
    // The OXTS unit logs a few ms before the first image (0005: −2.3 ms): a stamp before the sequence's
    // t = 0 is clamped to it, so that every sample is a valid (non-negative) odometry stamp.
    s.t_ns = std::max<core::TimeNs>(r.t_ns, 0);
    const double nv = n01(rng), nw = n01(rng);  // drawn in a fixed order whatever the sigmas
    s.v = (1.0 + o.scale_v) * r.vf + o.sigma_v * nv;
    s.w = (1.0 + o.scale_w) * r.wu + o.bias_w + o.sigma_w * nw;
    out.push_back(s);
  }
  return out;
}

std::optional<core::TimeNs> parse_kitti_date_time(std::string_view s) {
  s = io::trim(s);
  // YYYY-MM-DD hh:mm:ss[.f...]
  if (s.size() < 19 || s[4] != '-' || s[7] != '-' || (s[10] != ' ' && s[10] != 'T') || s[13] != ':' || s[16] != ':')
    return std::nullopt;
  const auto Y = digits(s, 0, 4), M = digits(s, 5, 2), D = digits(s, 8, 2);
  const auto h = digits(s, 11, 2), mi = digits(s, 14, 2), se = digits(s, 17, 2);
  if (!Y || !M || !D || !h || !mi || !se) return std::nullopt;
  if (*M < 1 || *M > 12 || *D < 1 || *D > 31 || *h > 23 || *mi > 59 || *se > 60) return std::nullopt;
  std::int64_t frac = 0;
  if (s.size() > 19) {
    if (s[19] != '.' || s.size() == 20) return std::nullopt;
    int n = 0;
    for (std::size_t i = 20; i < s.size(); ++i) {
      if (s[i] < '0' || s[i] > '9') return std::nullopt;
      if (n < 9) {
        frac = frac * 10 + (s[i] - '0');
        ++n;
      }
    }
    while (n++ < 9) frac *= 10;
  }
  const std::int64_t days = days_from_civil(*Y, static_cast<unsigned>(*M), static_cast<unsigned>(*D));
  const std::int64_t secs = days * 86400 + *h * 3600 + *mi * 60 + *se;
  return secs * core::kNsPerSec + frac;
}

core::Result<std::vector<core::TimeNs>> read_kitti_timestamps(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<core::TimeNs> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty()) continue;
    const auto t = parse_kitti_date_time(line);
    if (!t)
      return io::parse_error(path, i + 1, "expected 'YYYY-MM-DD hh:mm:ss.fffffffff', got '" + std::string(line) + "'");
    if (!out.empty() && *t < out.back())
      return core::make_error("order", path + ":" + std::to_string(i + 1) + ": time stamps must not decrease");
    out.push_back(*t);
  }
  if (out.empty()) return core::make_error("empty", path + ": no time stamps");
  return out;
}

core::Result<std::vector<OxtsRecord>> read_kitti_oxts(const std::string& oxts_dir, core::TimeNs t0_ns) {
  const fs::path dir(oxts_dir);
  auto stamps = read_kitti_timestamps((dir / "timestamps.txt").string());
  if (!stamps) return stamps.error();
  std::vector<OxtsRecord> out;
  out.reserve(stamps->size());
  for (std::size_t i = 0; i < stamps->size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%010zu.txt", i);
    const std::string path = (dir / "data" / name).string();
    std::error_code ec;
    if (!fs::is_regular_file(path, ec))
      return core::make_error(
          "layout", path + ": missing (oxts/timestamps.txt lists " + std::to_string(stamps->size()) + " samples)");
    auto text = io::read_text(path);
    if (!text) return text.error();
    const auto lines = io::split_lines(*text);
    const auto f = io::split_fields(lines.empty() ? std::string_view() : io::trim(lines.front()), " \t");
    if (f.size() != 30) return io::parse_error(path, 1, "expected 30 values, got " + std::to_string(f.size()));
    double v[30];
    for (std::size_t k = 0; k < 30; ++k) {
      const auto x = io::parse_double(f[k]);
      if (!x)
        return io::parse_error(path, 1, "value " + std::to_string(k + 1) + ": bad number '" + std::string(f[k]) + "'");
      v[k] = *x;
    }
    OxtsRecord r;
    r.t_ns = (*stamps)[i] - t0_ns;
    r.lat = v[0];
    r.lon = v[1];
    r.alt = v[2];
    r.roll = v[3];
    r.pitch = v[4];
    r.yaw = v[5];
    r.vn = v[6];
    r.ve = v[7];
    r.vf = v[8];
    r.vl = v[9];
    r.vu = v[10];
    r.wf = v[20];
    r.wl = v[21];
    r.wu = v[22];
    r.pos_accuracy = v[23];
    r.vel_accuracy = v[24];
    r.navstat = static_cast<int>(v[25]);
    r.numsats = static_cast<int>(v[26]);
    r.posmode = static_cast<int>(v[27]);
    r.velmode = static_cast<int>(v[28]);
    r.orimode = static_cast<int>(v[29]);
    out.push_back(r);
  }
  return out;
}

core::Result<KittiCamToCam> read_kitti_cam_to_cam(const std::string& path) {
  auto e = read_entries(path);
  if (!e) return e.error();
  KittiCamToCam c;
  auto p0 = entry(*e, "P_rect_00", 12, path);
  if (!p0) return p0.error();
  auto p1 = entry(*e, "P_rect_01", 12, path);
  if (!p1) return p1.error();
  for (int k = 0; k < 12; ++k) {
    c.P_rect_00(k / 4, k % 4) = (*p0)[static_cast<std::size_t>(k)];
    c.P_rect_01(k / 4, k % 4) = (*p1)[static_cast<std::size_t>(k)];
  }
  if (auto r = entry(*e, "R_rect_00", 9, path)) {
    for (int k = 0; k < 9; ++k) c.R_rect_00(k / 3, k % 3) = (*r)[static_cast<std::size_t>(k)];
    c.R_rect_00 = vision::nearest_rotation(c.R_rect_00);
  }
  if (auto s = entry(*e, "S_rect_00", 2, path)) {
    c.width = static_cast<int>((*s)[0]);
    c.height = static_cast<int>((*s)[1]);
  }
  return c;
}

core::Result<core::Isometry3> read_kitti_rigid(const std::string& path) {
  auto e = read_entries(path);
  if (!e) return e.error();
  auto R = entry(*e, "R", 9, path);
  if (!R) return R.error();
  auto T = entry(*e, "T", 3, path);
  if (!T) return T.error();
  Eigen::Matrix3d M;
  for (int k = 0; k < 9; ++k) M(k / 3, k % 3) = (*R)[static_cast<std::size_t>(k)];
  if ((M.transpose() * M - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    return core::make_error("calib", path + ": R is not a rotation");
  core::Isometry3 out = core::Isometry3::Identity();
  out.linear() = vision::nearest_rotation(M);
  out.translation() = Eigen::Vector3d((*T)[0], (*T)[1], (*T)[2]);
  return out;
}

core::Result<std::optional<core::Isometry3>> read_kitti_imu_to_cam(const std::string& drive_dir) {
  const fs::path d(drive_dir);
  const auto c2c = find_calib(d, "calib_cam_to_cam.txt");
  const auto v2c = find_calib(d, "calib_velo_to_cam.txt");
  const auto i2v = find_calib(d, "calib_imu_to_velo.txt");
  if (!c2c || !v2c || !i2v) return std::optional<core::Isometry3>{};
  auto cc = read_kitti_cam_to_cam(*c2c);
  if (!cc) return cc.error();
  auto T_cam0_velo = read_kitti_rigid(*v2c);
  if (!T_cam0_velo) return T_cam0_velo.error();
  auto T_velo_imu = read_kitti_rigid(*i2v);
  if (!T_velo_imu) return T_velo_imu.error();
  core::Isometry3 R_rect = core::Isometry3::Identity();
  R_rect.linear() = cc->R_rect_00;
  return std::optional<core::Isometry3>(R_rect * *T_cam0_velo * *T_velo_imu);
}

}  // namespace dvslam::datasets
