#include "dvslam/datasets/tum.hpp"

#include <algorithm>
#include <cstdio>

#include "text_io.hpp"

namespace dvslam::datasets {

std::optional<core::Isometry3> interpolate_pose(const std::vector<StampedPose>& poses, core::TimeNs t_ns, core::TimeNs max_gap_ns) {
  if (poses.empty()) return std::nullopt;
  auto it = std::lower_bound(poses.begin(), poses.end(), t_ns, [](const StampedPose& p, core::TimeNs t) { return p.t_ns < t; });
  if (it != poses.end() && it->t_ns == t_ns) return it->T;
  if (it == poses.begin() || it == poses.end()) return std::nullopt;
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  if (b.t_ns - a.t_ns > max_gap_ns) return std::nullopt;
  const double u = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  const Eigen::Quaterniond qa(a.T.linear()), qb(b.T.linear());
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = qa.slerp(u, qb).toRotationMatrix();
  T.translation() = (1 - u) * a.T.translation() + u * b.T.translation();
  return T;
}

core::Result<std::vector<StampedPose>> read_tum_trajectory(const std::string& path) {
  auto text = io::read_text(path);
  if (!text) return text.error();
  std::vector<StampedPose> out;
  const auto lines = io::split_lines(*text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = io::trim(lines[i]);
    if (line.empty() || line.front() == '#') continue;
    const auto f = io::split_fields(line, " \t");
    if (f.size() != 8) return io::parse_error(path, i + 1, "expected 8 fields 't tx ty tz qx qy qz qw', got " + std::to_string(f.size()));
    const auto t = io::parse_seconds_ns(f[0]);
    if (!t) return io::parse_error(path, i + 1, "bad time stamp '" + std::string(f[0]) + "'");
    double v[7];
    for (int k = 0; k < 7; ++k) {
      const auto x = io::parse_double(f[static_cast<std::size_t>(k) + 1]);
      if (!x) return io::parse_error(path, i + 1, "field " + std::to_string(k + 2) + " is not a number: '" + std::string(f[k + 1]) + "'");
      v[k] = *x;
    }
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // w, x, y, z
    if (!(q.norm() > 1e-6)) return core::make_error("quaternion", path + ":" + std::to_string(i + 1) + ": zero-norm quaternion");
    if (!out.empty() && *t < out.back().t_ns)
      return core::make_error("order", path + ":" + std::to_string(i + 1) + ": time stamps must not decrease");
    if (!out.empty() && *t == out.back().t_ns) continue;  // repeated stamp (seen in published estimates): keep the first
    out.push_back({*t, core::make_isometry(Eigen::Vector3d(v[0], v[1], v[2]), q)});
  }
  if (out.empty()) return core::make_error("empty", path + ": no poses");
  return out;
}

core::Status write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  std::string s = "# timestamp tx ty tz qx qy qz qw\n";
  char buf[256];
  for (const auto& p : poses) {
    const Eigen::Quaterniond q(p.T.linear());
    const Eigen::Vector3d t = p.T.translation();
    std::snprintf(buf, sizeof buf, " %.9f %.9f %.9f %.12f %.12f %.12f %.12f\n", t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    s += io::format_seconds_ns(p.t_ns);
    s += buf;
  }
  return io::write_text(path, s);
}

}  // namespace dvslam::datasets
