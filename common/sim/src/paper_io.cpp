#include "dvslam/sim/paper_io.hpp"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace dvslam::sim {
namespace {

std::string g17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

core::Error err(const std::string& file, std::size_t line, const std::string& what) {
  std::string msg = file;
  if (line) msg.append(":").append(std::to_string(line));
  msg.append(": ").append(what);
  return core::make_error("format", std::move(msg));
}

/// Splits a CSV line into exactly n numeric fields.
bool parse_fields(const std::string& line, std::size_t n, std::vector<std::string>& out) {
  out.clear();
  std::string cur;
  std::istringstream ss(line);
  while (std::getline(ss, cur, ',')) out.push_back(cur);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out.size() == n;
}

bool to_double(const std::string& s, double& v) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  v = std::strtod(s.c_str(), &end);
  while (end && (*end == ' ' || *end == '\r')) ++end;
  return errno == 0 && end && *end == '\0' && std::isfinite(v);
}

bool to_int64(const std::string& s, std::int64_t& v) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  v = std::strtoll(s.c_str(), &end, 10);
  while (end && (*end == ' ' || *end == '\r')) ++end;
  return errno == 0 && end && *end == '\0';
}

/// Reads a CSV with a header line `header` and rows of `n` fields; calls row(fields, line_no).
template <class F>
core::Status read_csv(const std::string& path, const std::string& header, std::size_t n, F row) {
  std::ifstream f(path);
  if (!f) return err(path, 0, "cannot open");
  std::string line;
  std::size_t no = 0;
  if (!std::getline(f, line)) return err(path, 1, "empty file (expected header '" + header + "')");
  ++no;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != header) return err(path, 1, "header '" + line + "', expected '" + header + "'");
  std::vector<std::string> fields;
  while (std::getline(f, line)) {
    ++no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (!parse_fields(line, n, fields)) return err(path, no, "expected " + std::to_string(n) + " fields");
    if (auto st = row(fields, no); !st.ok()) return st;
  }
  return core::Ok{};
}

}  // namespace

core::Status export_scenario(const std::string& dir, const ExportedScenario& s) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return core::make_error("io", "cannot create '" + dir + "': " + ec.message());
  const auto& seq = s.sequence;
  auto open = [&](const std::string& name, std::ofstream& f) -> core::Status {
    f.open(dir + "/" + name, std::ios::trunc);
    if (!f) return core::make_error("io", "cannot write '" + dir + "/" + name + "'");
    return core::Ok{};
  };
  {
    std::ofstream f;
    if (auto st = open("controls.csv", f); !st.ok()) return st;
    f << "t_ns,v,w\n";
    for (const auto& c : seq.controls) f << c.t_ns << ',' << g17(c.v) << ',' << g17(c.w) << '\n';
    if (!f) return core::make_error("io", "write failed: controls.csv");
  }
  {
    std::ofstream f;
    if (auto st = open("observations.csv", f); !st.ok()) return st;
    f << "t_ns,landmark_id,x,y,z\n";
    for (const auto& fr : seq.frames)
      for (const auto& o : fr.observations) {
        if (o.z.size() != 3) return core::make_error("format", "export: observations must be 3D points");
        f << fr.t_ns << ',' << o.landmark_id << ',' << g17(o.z(0)) << ',' << g17(o.z(1)) << ',' << g17(o.z(2)) << '\n';
      }
    if (!f) return core::make_error("io", "write failed: observations.csv");
  }
  {
    std::ofstream f;
    if (auto st = open("groundtruth.csv", f); !st.ok()) return st;
    f << "t_ns,x,y,theta\n";
    for (const auto& g : seq.ground_truth) f << g.t_ns << ',' << g17(g.pose.x) << ',' << g17(g.pose.y) << ',' << g17(g.pose.theta) << '\n';
    if (!f) return core::make_error("io", "write failed: groundtruth.csv");
  }
  {
    std::ofstream f;
    if (auto st = open("landmarks.csv", f); !st.ok()) return st;
    f << "id,x,y,z\n";
    for (const auto& l : seq.landmarks)
      f << l.id << ',' << g17(l.position.x()) << ',' << g17(l.position.y()) << ',' << g17(l.position.z()) << '\n';
    if (!f) return core::make_error("io", "write failed: landmarks.csv");
  }
  {
    std::ofstream f;
    if (auto st = open("noise.yaml", f); !st.ok()) return st;
    f << "# The noise the filters assume (std per control sample / per measurement axis).\n"
      << "scenario: " << s.scenario << "\n"
      << "seed: " << s.seed << "\n"
      << "sigma_v: " << g17(s.noise.sigma_v) << "   # m/s\n"
      << "sigma_w: " << g17(s.noise.sigma_w) << "   # rad/s\n"
      << "control_period_s: " << g17(s.control_period_s) << "\n"
      << "sigma_z: [" << g17(s.noise.sigma_z.x()) << ", " << g17(s.noise.sigma_z.y()) << ", " << g17(s.noise.sigma_z.z())
      << "]   # m, robot frame x (forward), y (left), z (up)\n"
      << "start_covariance_diag: [" << g17(seq.start_covariance(0, 0)) << ", " << g17(seq.start_covariance(1, 1)) << ", "
      << g17(seq.start_covariance(2, 2)) << "]\n";
    if (!f) return core::make_error("io", "write failed: noise.yaml");
  }
  return core::Ok{};
}

core::Result<ExportedScenario> import_scenario(const std::string& dir) {
  ExportedScenario s;
  auto& seq = s.sequence;
  // noise.yaml
  const std::string ny = dir + "/noise.yaml";
  try {
    const YAML::Node n = YAML::LoadFile(ny);
    s.scenario = n["scenario"] ? n["scenario"].as<std::string>() : std::string("csv");
    s.seed = n["seed"] ? n["seed"].as<std::uint64_t>() : 0;
    s.noise.sigma_v = n["sigma_v"].as<double>();
    s.noise.sigma_w = n["sigma_w"].as<double>();
    s.control_period_s = n["control_period_s"].as<double>();
    const auto sz = n["sigma_z"].as<std::vector<double>>();
    if (sz.size() != 3) return err(ny, 0, "sigma_z must have 3 elements");
    s.noise.sigma_z = Eigen::Vector3d(sz[0], sz[1], sz[2]);
    if (n["start_covariance_diag"]) {
      const auto p = n["start_covariance_diag"].as<std::vector<double>>();
      if (p.size() != 3) return err(ny, 0, "start_covariance_diag must have 3 elements");
      seq.start_covariance = Eigen::Vector3d(p[0], p[1], p[2]).asDiagonal();
    }
  } catch (const YAML::Exception& e) {
    return err(ny, 0, std::string("cannot read: ") + e.what());
  }
  if (!(s.noise.sigma_v > 0 && s.noise.sigma_w > 0 && s.control_period_s > 0 && (s.noise.sigma_z.array() > 0).all()))
    return err(ny, 0, "sigma_v, sigma_w, control_period_s and sigma_z must be > 0");
  const Eigen::Matrix2d M_density =
      Eigen::Vector2d(s.noise.sigma_v * s.noise.sigma_v, s.noise.sigma_w * s.noise.sigma_w).asDiagonal() * s.control_period_s;
  const estimation::MatX6 R = s.noise.sigma_z.cwiseAbs2().asDiagonal();

  core::TimeNs last = std::numeric_limits<core::TimeNs>::min();
  const std::string fc = dir + "/controls.csv";
  auto st = read_csv(fc, "t_ns,v,w", 3, [&](const std::vector<std::string>& f, std::size_t no) -> core::Status {
    estimation::ControlSample c;
    if (!to_int64(f[0], c.t_ns) || !to_double(f[1], c.v) || !to_double(f[2], c.w)) return err(fc, no, "not a number");
    if (c.t_ns <= last) return err(fc, no, "time stamps must increase");
    last = c.t_ns;
    c.M_density = M_density;
    seq.controls.push_back(c);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();

  last = std::numeric_limits<core::TimeNs>::min();
  const std::string fo = dir + "/observations.csv";
  st = read_csv(fo, "t_ns,landmark_id,x,y,z", 5, [&](const std::vector<std::string>& f, std::size_t no) -> core::Status {
    std::int64_t t = 0, id = 0;
    double x, y, z;
    if (!to_int64(f[0], t) || !to_int64(f[1], id) || id < 0 || !to_double(f[2], x) || !to_double(f[3], y) || !to_double(f[4], z))
      return err(fo, no, "not a number");
    if (t < last) return err(fo, no, "time stamps must not decrease");
    if (seq.frames.empty() || seq.frames.back().t_ns != t) seq.frames.push_back({t, {}});
    last = t;
    estimation::Observation o;
    o.landmark_id = static_cast<std::uint64_t>(id);
    o.z = Eigen::Vector3d(x, y, z);
    o.R = R;
    seq.frames.back().observations.push_back(std::move(o));
    return core::Ok{};
  });
  if (!st.ok()) return st.error();

  last = std::numeric_limits<core::TimeNs>::min();
  const std::string fg = dir + "/groundtruth.csv";
  st = read_csv(fg, "t_ns,x,y,theta", 4, [&](const std::vector<std::string>& f, std::size_t no) -> core::Status {
    estimation::StampedPose p;
    double x, y, th;
    if (!to_int64(f[0], p.t_ns) || !to_double(f[1], x) || !to_double(f[2], y) || !to_double(f[3], th)) return err(fg, no, "not a number");
    if (p.t_ns <= last) return err(fg, no, "time stamps must increase");
    last = p.t_ns;
    p.pose = core::Pose2(x, y, th);
    seq.ground_truth.push_back(p);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  if (seq.ground_truth.empty()) return err(fg, 0, "no rows: the first row is the start pose");

  const std::string fl = dir + "/landmarks.csv";
  st = read_csv(fl, "id,x,y,z", 4, [&](const std::vector<std::string>& f, std::size_t no) -> core::Status {
    std::int64_t id = 0;
    double x, y, z;
    if (!to_int64(f[0], id) || id <= 0 || !to_double(f[1], x) || !to_double(f[2], y) || !to_double(f[3], z))
      return err(fl, no, "not a number (ids must be > 0)");
    seq.landmarks.push_back({static_cast<std::uint64_t>(id), Eigen::Vector3d(x, y, z)});
    return core::Ok{};
  });
  if (!st.ok()) return st.error();

  seq.name = s.scenario;
  seq.t0_ns = seq.ground_truth.front().t_ns;
  seq.start_pose = seq.ground_truth.front().pose;
  seq.end_ns = seq.ground_truth.back().t_ns;
  return s;
}

}  // namespace dvslam::sim
