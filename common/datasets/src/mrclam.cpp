#include "dvslam/datasets/mrclam.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace dvslam::datasets {
namespace {

core::Error err(const std::string& file, std::size_t line, const std::string& what) {
  std::string msg = file;
  if (line) msg.append(":").append(std::to_string(line));
  msg.append(": ").append(what);
  return core::make_error("format", std::move(msg));
}

bool to_double(const std::string& s, double& v) {
  char* end = nullptr;
  errno = 0;
  v = std::strtod(s.c_str(), &end);
  return errno == 0 && end && *end == '\0' && !s.empty() && std::isfinite(v);
}

bool to_int(const std::string& s, int& v) {
  char* end = nullptr;
  errno = 0;
  const long x = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || !end || *end != '\0' || s.empty() || x < -1000000 || x > 1000000) return false;
  v = static_cast<int>(x);
  return true;
}

/// Calls row(tokens, line_no) for every non-comment, non-empty line (whitespace-separated tokens).
template <class F>
core::Status read_table(const std::string& path, std::size_t ncols, F row) {
  std::ifstream f(path);
  if (!f) return err(path, 0, "cannot open");
  std::string line;
  std::size_t no = 0;
  std::vector<std::string> tok;
  while (std::getline(f, line)) {
    ++no;
    std::size_t i = line.find_first_not_of(" \t\r");
    if (i == std::string::npos || line[i] == '#') continue;
    tok.clear();
    std::istringstream ss(line);
    std::string t;
    while (ss >> t) tok.push_back(t);
    if (tok.size() != ncols) return err(path, no, "expected " + std::to_string(ncols) + " columns, got " + std::to_string(tok.size()));
    if (auto st = row(tok, no); !st.ok()) return st;
  }
  return core::Ok{};
}

}  // namespace

bool parse_time_ns(const std::string& s, core::TimeNs& t_ns) {
  if (s.empty() || s.size() > 30) return false;
  std::size_t i = 0;
  bool neg = false;
  if (s[0] == '-') neg = true, i = 1;
  core::TimeNs sec = 0, frac = 0;
  int digits = 0, fdigits = 0;
  for (; i < s.size() && std::isdigit(static_cast<unsigned char>(s[i])); ++i, ++digits) {
    if (digits >= 11) return false;
    sec = sec * 10 + (s[i] - '0');
  }
  if (i < s.size() && s[i] == '.') {
    ++i;
    for (; i < s.size() && std::isdigit(static_cast<unsigned char>(s[i])); ++i) {
      if (fdigits < 9) frac = frac * 10 + (s[i] - '0'), ++fdigits;
    }
  }
  if (i != s.size() || (digits == 0 && fdigits == 0)) return false;
  for (int k = fdigits; k < 9; ++k) frac *= 10;
  t_ns = sec * core::kNsPerSec + frac;
  if (neg) t_ns = -t_ns;
  return true;
}

core::Result<MrclamDataset> read_mrclam_dataset(const std::string& dir) {
  MrclamDataset d;
  d.dir = dir;
  const std::string fb = dir + "/Barcodes.dat";
  auto st = read_table(fb, 2, [&](const std::vector<std::string>& t, std::size_t no) -> core::Status {
    int subject = 0, barcode = 0;
    if (!to_int(t[0], subject) || !to_int(t[1], barcode) || subject <= 0) return err(fb, no, "not a subject/barcode pair");
    if (d.barcode_to_subject.count(barcode)) return err(fb, no, "duplicate barcode " + t[1]);
    d.barcode_to_subject[barcode] = subject;
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  if (d.barcode_to_subject.empty()) return err(fb, 0, "no barcodes");
  const std::string fl = dir + "/Landmark_Groundtruth.dat";
  st = read_table(fl, 5, [&](const std::vector<std::string>& t, std::size_t no) -> core::Status {
    MrclamLandmark l;
    if (!to_int(t[0], l.subject) || !to_double(t[1], l.x) || !to_double(t[2], l.y) || !to_double(t[3], l.sx) || !to_double(t[4], l.sy))
      return err(fl, no, "not a number");
    if (l.subject <= MrclamDataset::kRobots) return err(fl, no, "landmark subject ids must be > 5");
    d.landmarks.push_back(l);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  if (d.landmarks.empty()) return err(fl, 0, "no landmarks");
  return d;
}

core::Result<MrclamRobotData> read_mrclam_robot(const MrclamDataset& d, int robot) {
  if (robot < 1 || robot > MrclamDataset::kRobots) return core::make_error("argument", "robot must be 1..5, got " + std::to_string(robot));
  MrclamRobotData r;
  r.robot = robot;
  const std::string base = d.dir + "/Robot" + std::to_string(robot) + "_";
  const std::string fo = base + "Odometry.dat";
  auto st = read_table(fo, 3, [&](const std::vector<std::string>& t, std::size_t no) -> core::Status {
    MrclamOdometry o;
    if (!parse_time_ns(t[0], o.t_ns) || !to_double(t[1], o.v) || !to_double(t[2], o.w)) return err(fo, no, "not a number");
    r.odometry.push_back(o);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  std::vector<int> landmark_subjects;
  for (const auto& l : d.landmarks) landmark_subjects.push_back(l.subject);
  const std::string fm = base + "Measurement.dat";
  st = read_table(fm, 4, [&](const std::vector<std::string>& t, std::size_t no) -> core::Status {
    MrclamMeasurement m;
    int barcode = 0;
    if (!parse_time_ns(t[0], m.t_ns) || !to_int(t[1], barcode) || !to_double(t[2], m.range) || !to_double(t[3], m.bearing))
      return err(fm, no, "not a number");
    const auto it = d.barcode_to_subject.find(barcode);
    if (it == d.barcode_to_subject.end()) {
      ++r.skipped_unknown_barcodes;
      return core::Ok{};
    }
    m.subject = it->second;
    if (m.subject <= MrclamDataset::kRobots) {
      ++r.skipped_robot_measurements;
      return core::Ok{};
    }
    if (std::find(landmark_subjects.begin(), landmark_subjects.end(), m.subject) == landmark_subjects.end()) {
      ++r.skipped_unknown_barcodes;
      return core::Ok{};
    }
    r.measurements.push_back(m);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  const std::string fg = base + "Groundtruth.dat";
  st = read_table(fg, 4, [&](const std::vector<std::string>& t, std::size_t no) -> core::Status {
    MrclamPose p;
    double x, y, th;
    if (!parse_time_ns(t[0], p.t_ns) || !to_double(t[1], x) || !to_double(t[2], y) || !to_double(t[3], th)) return err(fg, no, "not a number");
    p.pose = core::Pose2(x, y, th);
    r.groundtruth.push_back(p);
    return core::Ok{};
  });
  if (!st.ok()) return st.error();
  if (r.odometry.empty()) return err(fo, 0, "no odometry");
  auto by_time = [](const auto& a, const auto& b) { return a.t_ns < b.t_ns; };
  std::stable_sort(r.odometry.begin(), r.odometry.end(), by_time);
  std::stable_sort(r.measurements.begin(), r.measurements.end(), by_time);
  std::stable_sort(r.groundtruth.begin(), r.groundtruth.end(), by_time);
  return r;
}

}  // namespace dvslam::datasets
