#include "dvslam/datasets/odometry_csv.hpp"

#include <cstdio>

#include "text_io.hpp"

namespace dvslam::datasets {

namespace {

/// Rows of `n` comma-separated numbers, the first an integer time stamp (ns), increasing.
core::Result<std::vector<std::pair<core::TimeNs, std::vector<double>>>> read_rows(const std::string& path, std::size_t n) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<std::pair<core::TimeNs, std::vector<double>>> rows;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto f = io::split_fields(line, ",");
    if (f.size() != n) return io::parse_error(path, i + 1, "expected " + std::to_string(n) + " fields, got " + std::to_string(f.size()));
    const auto t = io::parse_int(f[0]);
    if (!t) return io::parse_error(path, i + 1, "bad time stamp '" + std::string(f[0]) + "' (integer ns expected)");
    std::vector<double> v;
    for (std::size_t k = 1; k < n; ++k) {
      const auto x = io::parse_double(f[k]);
      if (!x) return io::parse_error(path, i + 1, "field " + std::to_string(k + 1) + " is not a number: '" + std::string(f[k]) + "'");
      v.push_back(*x);
    }
    if (!rows.empty() && *t <= rows.back().first)
      return core::make_error("order", path + ":" + std::to_string(i + 1) + ": time stamps must increase");
    rows.emplace_back(*t, std::move(v));
  }
  if (rows.empty()) return core::make_error("empty", path + ": no records");
  return rows;
}

}  // namespace

core::Result<std::vector<OdometryRecord>> read_odometry_csv(const std::string& path) {
  auto rows = read_rows(path, 3);
  if (!rows) return rows.error();
  std::vector<OdometryRecord> out;
  out.reserve(rows->size());
  for (const auto& [t, v] : *rows) out.push_back({t, v[0], v[1]});
  return out;
}

core::Status write_odometry_csv(const std::string& path, const std::vector<OdometryRecord>& records) {
  std::string s = "#t_ns,v [m/s],w [rad/s]\n";
  char buf[128];
  for (const auto& r : records) {
    std::snprintf(buf, sizeof buf, "%lld,%.9f,%.9f\n", static_cast<long long>(r.t_ns), r.v, r.w);
    s += buf;
  }
  return io::write_text(path, s);
}

core::Result<std::vector<Pose2Record>> read_pose2_csv(const std::string& path) {
  auto rows = read_rows(path, 6);
  if (!rows) return rows.error();
  std::vector<Pose2Record> out;
  out.reserve(rows->size());
  for (const auto& [t, v] : *rows) out.push_back({t, core::Pose2(v[0], v[1], v[2]), v[3], v[4]});
  return out;
}

core::Status write_pose2_csv(const std::string& path, const std::vector<Pose2Record>& records) {
  std::string s = "#t_ns,x [m],y [m],theta [rad],v [m/s],w [rad/s]\n";
  char buf[192];
  for (const auto& r : records) {
    std::snprintf(buf, sizeof buf, "%lld,%.9f,%.9f,%.12f,%.9f,%.9f\n", static_cast<long long>(r.t_ns), r.pose.x, r.pose.y,
                  r.pose.theta, r.v, r.w);
    s += buf;
  }
  return io::write_text(path, s);
}

}  // namespace dvslam::datasets
