#pragma once
/// Deterministic, fully populated core messages (every field non-default) for round-trip and
/// cross-process tests, and field-by-field comparison that reports the first differing field.
#include <cstdint>
#include <random>
#include <sstream>
#include <string>

#include "dvslam/core/messages.hpp"

namespace dvslam::test {

class SampleFactory {
 public:
  explicit SampleFactory(std::uint32_t seed) : rng_(seed) {}

  double real(double lo = -10, double hi = 10) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
  std::uint64_t u64() { return std::uniform_int_distribution<std::uint64_t>(1, 1ull << 62)(rng_); }
  std::uint32_t u32(std::uint32_t lo, std::uint32_t hi) { return std::uniform_int_distribution<std::uint32_t>(lo, hi)(rng_); }
  core::TimeNs stamp() { return static_cast<core::TimeNs>(std::uniform_int_distribution<std::int64_t>(1, 1'700'000'000)(rng_)) * 1'000'000'000 + u32(0, 999'999'999); }
  core::Header header(const std::string& frame) { return {stamp(), frame}; }
  Eigen::Vector3d vec3() { return {real(), real(), real()}; }
  Eigen::Quaterniond quat() { return Eigen::Quaterniond(real(), real(), real(), real()).normalized(); }
  template <int N>
  Eigen::Matrix<double, N, N> spd() {
    Eigen::Matrix<double, N, N> A;
    for (int i = 0; i < A.size(); ++i) A.data()[i] = real(-1, 1);
    return A * A.transpose() + Eigen::Matrix<double, N, N>::Identity() * 0.01;
  }
  core::Descriptor descriptor() {
    core::Descriptor d{};
    for (auto& x : d) x = static_cast<float>(real(-1, 1));
    return d;
  }

  core::Image image() {
    core::Image m;
    m.header = header("camera_left");
    m.width = u32(8, 64);
    m.height = u32(8, 48);
    m.encoding = "mono8";
    m.step = m.width + u32(0, 3);
    m.data.resize(static_cast<std::size_t>(m.step) * m.height);
    for (auto& b : m.data) b = static_cast<std::uint8_t>(u32(0, 255));
    return m;
  }
  core::CameraInfo camera_info() {
    core::CameraInfo m;
    m.header = header("camera_left");
    m.width = 640;
    m.height = 480;
    m.distortion_model = "plumb_bob";
    m.d = {real(-0.3, 0.3), real(-0.1, 0.1), real(-0.01, 0.01), real(-0.01, 0.01), real(-0.01, 0.01)};
    m.k = {real(300, 600), 0, real(300, 340), 0, real(300, 600), real(220, 260), 0, 0, 1};
    for (auto& x : m.r) x = real();
    for (auto& x : m.p) x = real();
    m.binning_x = u32(1, 4);
    m.binning_y = u32(1, 4);
    m.roi = {u32(0, 10), u32(0, 10), u32(100, 400), u32(100, 600), true};
    return m;
  }
  core::Odometry odometry() {
    core::Odometry m;
    m.header = header("odom");
    m.child_frame_id = "base_link";
    m.position = vec3();
    m.orientation = quat();
    m.pose_covariance = spd<6>();
    m.linear = vec3();
    m.angular = vec3();
    m.twist_covariance = spd<6>();
    return m;
  }
  core::PoseWithCovarianceStamped pose() {
    core::PoseWithCovarianceStamped m;
    m.header = header("map");
    m.position = vec3();
    m.orientation = quat();
    m.covariance = spd<6>();
    return m;
  }
  core::FeatureFrame feature_frame(int n = 37) {
    core::FeatureFrame m;
    m.header = header("base_link");
    m.camera_id = "stereo0";
    m.frame_index = u64();
    m.image_width = 640;
    m.image_height = 480;
    m.fx = real(300, 600);
    m.fy = real(300, 600);
    m.cx = real(300, 340);
    m.cy = real(220, 260);
    m.baseline = real(0.05, 0.5);
    m.T_B_C = core::make_isometry(vec3(), quat());
    m.capture_wall_ns = stamp();
    m.processed_wall_ns = stamp();
    for (int i = 0; i < n; ++i) {
      core::Feature f;
      f.u = static_cast<float>(real(0, 639));
      f.v = static_cast<float>(real(0, 479));
      f.scale = static_cast<float>(real(1.2, 20));
      f.orientation = static_cast<float>(real(-3, 3));
      f.response = static_cast<float>(real(0, 1000));
      f.laplacian = (i % 2) ? 1 : -1;
      f.descriptor = descriptor();
      f.has_point = (i % 5) != 0;
      f.point_B = vec3();
      f.cov_B = f.has_point ? spd<3>() : Eigen::Matrix3d::Zero();
      f.ray_B = vec3().normalized();
      f.disparity = static_cast<float>(real(1, 60));
      f.track_id = u64();
      f.track_length = u32(1, 100);
      f.dynamic = (i % 7) == 0;
      m.features.push_back(f);
    }
    return m;
  }
  core::LandmarkArray landmarks(int n = 25) {
    core::LandmarkArray m;
    m.header = header("map");
    m.filter = "seif";
    for (int i = 0; i < n; ++i) {
      core::Landmark l;
      l.id = u64();
      l.position = vec3();
      l.covariance = spd<3>();
      l.descriptor = descriptor();
      l.observations = u32(1, 1000);
      l.active = (i % 3) == 0;
      m.landmarks.push_back(l);
    }
    return m;
  }
  core::PlaceMatch place_match(int n = 12) {
    core::PlaceMatch m;
    m.header = header("base_link");
    m.query_frame_index = u64();
    m.keyframe_index = u64();
    m.keyframe_stamp_ns = stamp();
    m.score = real(0, 1);
    m.inliers = u32(3, 200);
    m.T_kf_query = core::make_isometry(vec3(), quat());
    for (int i = 0; i < n; ++i) {
      core::Correspondence c;
      c.feature_index = u32(0, 500);
      c.track_id = u64();
      c.landmark_id = u64();
      c.query_point = vec3();
      c.old_point = vec3();
      m.correspondences.push_back(c);
    }
    return m;
  }
  core::ServiceStatus status() {
    core::ServiceStatus m;
    m.stamp_ns = stamp();
    m.service = "estimator-ekf";
    m.host = "backend";
    m.pid = static_cast<std::int32_t>(u32(2, 100000));
    m.state = core::ServiceStatus::State::kDegraded;
    m.received = u64();
    m.processed = u64();
    m.dropped = u64();
    m.rejected = u64();
    m.rate_in_hz = real(0, 100);
    m.rate_out_hz = real(0, 100);
    m.latency_ms_p50 = real(0, 50);
    m.latency_ms_p99 = real(0, 100);
    m.cpu_s = real(0, 1000);
    m.rss_mb = real(1, 1000);
    m.message = "restarted from checkpoint";
    m.counters = {{"rejected.nan", u64()}, {"dropped.gap", u64()}};
    return m;
  }
  core::EstimatorDiagnostics diagnostics() {
    core::EstimatorDiagnostics m;
    m.header = header("map");
    m.filter = "asvsf";
    m.frame_index = u64();
    m.nis = real(0, 10);
    m.updates = u32(0, 100);
    m.rejected = u32(0, 100);
    m.new_landmarks = u32(0, 100);
    m.landmarks = u32(0, 10000);
    m.active_landmarks = u32(0, 20);
    m.step_time_us = real(0, 1000);
    m.pose_covariance_trace = real(0, 1);
    for (int i = 0; i < 9; ++i) m.psi_diagonal.push_back(real(0, 30));
    for (int i = 0; i < 9; ++i) m.posterior_errors.push_back(real(-1, 1));
    m.capture_wall_ns = stamp();
    m.features_wall_ns = stamp();
    m.tracking_state = "relocalized";
    m.tracking_reason = "relocalized: 40 of 52 matches fit";
    return m;
  }

 private:
  std::mt19937 rng_;
};

/// Field-by-field equality: returns "" when equal, else the name of the first differing field.
namespace detail {
inline bool near(double a, double b) { return a == b || std::abs(a - b) <= 1e-12 * std::max(1.0, std::abs(a)); }
template <class M>
bool mat_near(const M& a, const M& b) {
  for (int i = 0; i < a.size(); ++i)
    if (!near(a.data()[i], b.data()[i])) return false;
  return true;
}
inline bool quat_near(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return mat_near(a.coeffs(), b.coeffs()) || mat_near(a.coeffs(), Eigen::Vector4d(-b.coeffs()));
}
}  // namespace detail

#define DVSLAM_CMP(cond, field) \
  if (!(cond)) return field

inline std::string diff(const core::Header& a, const core::Header& b) {
  DVSLAM_CMP(a.stamp_ns == b.stamp_ns, "header.stamp");
  DVSLAM_CMP(a.frame_id == b.frame_id, "header.frame_id");
  return "";
}
inline std::string diff(const core::Image& a, const core::Image& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.width == b.width && a.height == b.height, "size");
  DVSLAM_CMP(a.encoding == b.encoding, "encoding");
  DVSLAM_CMP(a.is_bigendian == b.is_bigendian, "is_bigendian");
  DVSLAM_CMP(a.step == b.step, "step");
  DVSLAM_CMP(a.data == b.data, "data");
  return "";
}
inline std::string diff(const core::CameraInfo& a, const core::CameraInfo& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.width == b.width && a.height == b.height, "size");
  DVSLAM_CMP(a.distortion_model == b.distortion_model, "distortion_model");
  DVSLAM_CMP(a.d == b.d, "d");
  DVSLAM_CMP(a.k == b.k, "k");
  DVSLAM_CMP(a.r == b.r, "r");
  DVSLAM_CMP(a.p == b.p, "p");
  DVSLAM_CMP(a.binning_x == b.binning_x && a.binning_y == b.binning_y, "binning");
  DVSLAM_CMP(a.roi == b.roi, "roi");
  return "";
}
inline std::string diff(const core::Odometry& a, const core::Odometry& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.child_frame_id == b.child_frame_id, "child_frame_id");
  DVSLAM_CMP(detail::mat_near(a.position, b.position), "pose.position");
  DVSLAM_CMP(detail::quat_near(a.orientation, b.orientation), "pose.orientation");
  DVSLAM_CMP(detail::mat_near(a.pose_covariance, b.pose_covariance), "pose.covariance");
  DVSLAM_CMP(detail::mat_near(a.linear, b.linear), "twist.linear");
  DVSLAM_CMP(detail::mat_near(a.angular, b.angular), "twist.angular");
  DVSLAM_CMP(detail::mat_near(a.twist_covariance, b.twist_covariance), "twist.covariance");
  return "";
}
inline std::string diff(const core::PoseWithCovarianceStamped& a, const core::PoseWithCovarianceStamped& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(detail::mat_near(a.position, b.position), "position");
  DVSLAM_CMP(detail::quat_near(a.orientation, b.orientation), "orientation");
  DVSLAM_CMP(detail::mat_near(a.covariance, b.covariance), "covariance");
  return "";
}
inline std::string diff(const core::FeatureFrame& a, const core::FeatureFrame& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.camera_id == b.camera_id, "camera_id");
  DVSLAM_CMP(a.frame_index == b.frame_index, "frame_index");
  DVSLAM_CMP(a.image_width == b.image_width && a.image_height == b.image_height, "image size");
  DVSLAM_CMP(a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy, "intrinsics");
  DVSLAM_CMP(a.baseline == b.baseline, "baseline");
  DVSLAM_CMP(a.T_B_C.isApprox(b.T_B_C, 1e-12), "camera_pose");
  DVSLAM_CMP(a.capture_wall_ns == b.capture_wall_ns, "capture_wall_ns");
  DVSLAM_CMP(a.processed_wall_ns == b.processed_wall_ns, "processed_wall_ns");
  DVSLAM_CMP(a.features.size() == b.features.size(), "features.size");
  for (std::size_t i = 0; i < a.features.size(); ++i) {
    const auto &f = a.features[i], &g = b.features[i];
    const std::string p = "features[" + std::to_string(i) + "].";
    DVSLAM_CMP(f.u == g.u && f.v == g.v, p + "uv");
    DVSLAM_CMP(f.scale == g.scale && f.orientation == g.orientation && f.response == g.response, p + "scale/orientation/response");
    DVSLAM_CMP(f.laplacian == g.laplacian, p + "laplacian");
    DVSLAM_CMP(f.descriptor == g.descriptor, p + "descriptor");
    DVSLAM_CMP(f.has_point == g.has_point, p + "has_point");
    DVSLAM_CMP(detail::mat_near(f.point_B, g.point_B), p + "point");
    DVSLAM_CMP(!f.has_point || detail::mat_near(f.cov_B, g.cov_B), p + "covariance");
    DVSLAM_CMP(detail::mat_near(f.ray_B, g.ray_B), p + "ray");
    DVSLAM_CMP(f.disparity == g.disparity, p + "disparity");
    DVSLAM_CMP(f.track_id == g.track_id && f.track_length == g.track_length, p + "track");
    DVSLAM_CMP(f.dynamic == g.dynamic, p + "dynamic");
  }
  return "";
}
inline std::string diff(const core::LandmarkArray& a, const core::LandmarkArray& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.filter == b.filter, "filter");
  DVSLAM_CMP(a.landmarks.size() == b.landmarks.size(), "landmarks.size");
  for (std::size_t i = 0; i < a.landmarks.size(); ++i) {
    const auto &l = a.landmarks[i], &m = b.landmarks[i];
    const std::string p = "landmarks[" + std::to_string(i) + "].";
    DVSLAM_CMP(l.id == m.id, p + "id");
    DVSLAM_CMP(detail::mat_near(l.position, m.position), p + "position");
    DVSLAM_CMP(detail::mat_near(l.covariance, m.covariance), p + "covariance");
    DVSLAM_CMP(l.descriptor == m.descriptor, p + "descriptor");
    DVSLAM_CMP(l.observations == m.observations && l.active == m.active, p + "observations/active");
  }
  return "";
}
inline std::string diff(const core::PlaceMatch& a, const core::PlaceMatch& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.query_frame_index == b.query_frame_index && a.keyframe_index == b.keyframe_index, "indices");
  DVSLAM_CMP(a.keyframe_stamp_ns == b.keyframe_stamp_ns, "keyframe_stamp");
  DVSLAM_CMP(a.score == b.score && a.inliers == b.inliers, "score/inliers");
  DVSLAM_CMP(a.T_kf_query.isApprox(b.T_kf_query, 1e-12), "relative_pose");
  DVSLAM_CMP(a.correspondences.size() == b.correspondences.size(), "correspondences.size");
  for (std::size_t i = 0; i < a.correspondences.size(); ++i) {
    const auto &c = a.correspondences[i], &d = b.correspondences[i];
    DVSLAM_CMP(c.feature_index == d.feature_index && c.track_id == d.track_id && c.landmark_id == d.landmark_id,
               "correspondences[" + std::to_string(i) + "].ids");
    DVSLAM_CMP(detail::mat_near(c.query_point, d.query_point) && detail::mat_near(c.old_point, d.old_point),
               "correspondences[" + std::to_string(i) + "].points");
  }
  return "";
}
inline std::string diff(const core::ServiceStatus& a, const core::ServiceStatus& b) {
  DVSLAM_CMP(a.stamp_ns == b.stamp_ns, "stamp");
  DVSLAM_CMP(a.service == b.service && a.host == b.host && a.pid == b.pid, "identity");
  DVSLAM_CMP(a.state == b.state, "state");
  DVSLAM_CMP(a.received == b.received && a.processed == b.processed && a.dropped == b.dropped && a.rejected == b.rejected, "counts");
  DVSLAM_CMP(a.rate_in_hz == b.rate_in_hz && a.rate_out_hz == b.rate_out_hz, "rates");
  DVSLAM_CMP(a.latency_ms_p50 == b.latency_ms_p50 && a.latency_ms_p99 == b.latency_ms_p99, "latency");
  DVSLAM_CMP(a.cpu_s == b.cpu_s && a.rss_mb == b.rss_mb, "resources");
  DVSLAM_CMP(a.message == b.message, "message");
  DVSLAM_CMP(a.counters == b.counters, "counters");
  return "";
}
inline std::string diff(const core::EstimatorDiagnostics& a, const core::EstimatorDiagnostics& b) {
  if (auto d = diff(a.header, b.header); !d.empty()) return d;
  DVSLAM_CMP(a.filter == b.filter && a.frame_index == b.frame_index, "filter/frame");
  DVSLAM_CMP(a.nis == b.nis, "nis");
  DVSLAM_CMP(a.updates == b.updates && a.rejected == b.rejected && a.new_landmarks == b.new_landmarks, "counts");
  DVSLAM_CMP(a.landmarks == b.landmarks && a.active_landmarks == b.active_landmarks, "landmarks");
  DVSLAM_CMP(a.step_time_us == b.step_time_us && a.pose_covariance_trace == b.pose_covariance_trace, "timing/trace");
  DVSLAM_CMP(a.psi_diagonal == b.psi_diagonal, "psi_diagonal");
  DVSLAM_CMP(a.posterior_errors == b.posterior_errors, "posterior_errors");
  DVSLAM_CMP(a.capture_wall_ns == b.capture_wall_ns, "capture_wall_ns");
  DVSLAM_CMP(a.features_wall_ns == b.features_wall_ns, "features_wall_ns");
  DVSLAM_CMP(a.tracking_state == b.tracking_state && a.tracking_reason == b.tracking_reason, "tracking");
  return "";
}
#undef DVSLAM_CMP

}  // namespace dvslam::test
