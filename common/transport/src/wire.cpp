#include "dvslam/transport/wire.hpp"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <string>

namespace dvslam::transport {
namespace {

using core::Error;
using core::make_error;

namespace gm = geometry_msgs::msg::dds_;
namespace dm = dvslam_msgs::msg::dds_;

// ---- helpers: core → wire ----
std_msgs::msg::dds_::Header_ header_to_wire(const core::Header& h) {
  std_msgs::msg::dds_::Header_ w;
  w.stamp(to_wire_time(h.stamp_ns));
  w.frame_id(h.frame_id);
  return w;
}
gm::Point_ to_point(const Eigen::Vector3d& p) {
  gm::Point_ w;
  w.x(p.x());
  w.y(p.y());
  w.z(p.z());
  return w;
}
gm::Vector3_ to_vector3(const Eigen::Vector3d& p) {
  gm::Vector3_ w;
  w.x(p.x());
  w.y(p.y());
  w.z(p.z());
  return w;
}
gm::Quaternion_ to_quaternion(const Eigen::Quaterniond& q) {
  gm::Quaternion_ w;
  w.x(q.x());
  w.y(q.y());
  w.z(q.z());
  w.w(q.w());
  return w;
}
gm::Pose_ to_pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  gm::Pose_ w;
  w.position(to_point(p));
  w.orientation(to_quaternion(q));
  return w;
}
gm::Pose_ to_pose(const core::Isometry3& T) { return to_pose(T.translation(), Eigen::Quaterniond(T.linear())); }
template <int N, class M>
std::array<double, N> to_array(const M& m) {
  std::array<double, N> a{};
  int k = 0;
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) a[k++] = m(r, c);  // row-major
  return a;
}

// ---- helpers: wire → core, with validation ----
bool finite(double x) { return std::isfinite(x); }
template <std::size_t N>
bool all_finite(const std::array<double, N>& a) {
  for (double x : a)
    if (!std::isfinite(x)) return false;
  return true;
}
Eigen::Vector3d from_point(const gm::Point_& p) { return {p.x(), p.y(), p.z()}; }

// The compact FeatureFrame encodings (Feature.idl): half-precision descriptors, float vectors and the
// upper triangle of a symmetric 3×3 in float.
std::uint16_t to_half(float x) { return Eigen::numext::bit_cast<std::uint16_t>(Eigen::half(x)); }
float from_half(std::uint16_t bits) { return static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(bits)); }
std::array<float, 3> to_float3(const Eigen::Vector3d& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}
Eigen::Vector3d from_float3(const std::array<float, 3>& a) { return {a[0], a[1], a[2]}; }
std::array<float, 6> to_upper6(const Eigen::Matrix3d& m) {
  return {static_cast<float>(m(0, 0)),
          static_cast<float>(0.5 * (m(0, 1) + m(1, 0))),
          static_cast<float>(0.5 * (m(0, 2) + m(2, 0))),
          static_cast<float>(m(1, 1)),
          static_cast<float>(0.5 * (m(1, 2) + m(2, 1))),
          static_cast<float>(m(2, 2))};
}
std::array<double, 9> from_upper6(const std::array<float, 6>& u) {
  return {u[0], u[1], u[2], u[1], u[3], u[4], u[2], u[4], u[5]};
}
Eigen::Vector3d from_vector3(const gm::Vector3_& p) { return {p.x(), p.y(), p.z()}; }

core::Result<core::Header> header_from_wire(const std_msgs::msg::dds_::Header_& h, const Limits& lim) {
  auto t = from_wire_time(h.stamp());
  if (!t) return t.error();
  if (h.frame_id().size() > lim.max_string)
    return make_error("too_large", "frame_id longer than " + std::to_string(lim.max_string));
  return core::Header{*t, h.frame_id()};
}

core::Result<Eigen::Quaterniond> from_quaternion(const gm::Quaternion_& q) {
  if (!finite(q.x()) || !finite(q.y()) || !finite(q.z()) || !finite(q.w()))
    return make_error("nan", "quaternion is not finite");
  const Eigen::Quaterniond e(q.w(), q.x(), q.y(), q.z());
  const double n = e.norm();
  if (n < 0.9 || n > 1.1) return make_error("bad_value", "quaternion norm " + std::to_string(n) + " is not ~1");
  return e.normalized();
}

struct Pose3 {
  Eigen::Vector3d p;
  Eigen::Quaterniond q;
};
core::Result<Pose3> from_pose(const gm::Pose_& w) {
  const Eigen::Vector3d p = from_point(w.position());
  if (!p.allFinite()) return make_error("nan", "position is not finite");
  auto q = from_quaternion(w.orientation());
  if (!q) return q.error();
  return Pose3{p, *q};
}

template <int N>
core::Result<Eigen::Matrix<double, N, N>> from_covariance(const std::array<double, N * N>& a, const char* what) {
  if (!all_finite(a)) return make_error("nan", std::string(what) + " covariance is not finite");
  Eigen::Matrix<double, N, N> m;
  for (int r = 0; r < N; ++r)
    for (int c = 0; c < N; ++c) m(r, c) = a[static_cast<std::size_t>(r * N + c)];
  for (int i = 0; i < N; ++i)
    if (m(i, i) < 0) return make_error("bad_value", std::string(what) + " covariance has a negative variance");
  return m;
}

}  // namespace

builtin_interfaces::msg::dds_::Time_ to_wire_time(core::TimeNs t) {
  builtin_interfaces::msg::dds_::Time_ w;
  core::TimeNs sec = t / core::kNsPerSec;
  core::TimeNs ns = t % core::kNsPerSec;
  if (ns < 0) {
    ns += core::kNsPerSec;
    sec -= 1;
  }
  w.sec(static_cast<std::int32_t>(sec));
  w.nanosec(static_cast<std::uint32_t>(ns));
  return w;
}

core::Result<core::TimeNs> from_wire_time(const builtin_interfaces::msg::dds_::Time_& t) {
  if (t.nanosec() >= 1'000'000'000u)
    return make_error("bad_stamp", "nanosec " + std::to_string(t.nanosec()) + " ≥ 1e9");
  if (t.sec() < 0) return make_error("bad_stamp", "negative stamp");
  return static_cast<core::TimeNs>(t.sec()) * core::kNsPerSec + t.nanosec();
}

int bytes_per_pixel(const std::string& enc) {
  if (enc == "mono8" || enc == "8UC1") return 1;
  if (enc == "mono16" || enc == "16UC1") return 2;
  if (enc == "rgb8" || enc == "bgr8" || enc == "8UC3") return 3;
  if (enc == "rgba8" || enc == "bgra8" || enc == "8UC4") return 4;
  return 0;
}

// ============================== Image ==============================
Wire<core::Image>::Type Wire<core::Image>::to_wire(const core::Image& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.height(m.height);
  w.width(m.width);
  w.encoding(m.encoding);
  w.is_bigendian(m.is_bigendian);
  w.step(m.step);
  w.data(m.data);
  return w;
}

core::Result<core::Image> Wire<core::Image>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  const int bpp = bytes_per_pixel(w.encoding());
  if (bpp == 0) return make_error("bad_encoding", "unsupported encoding '" + w.encoding().substr(0, 32) + "'");
  if (w.width() == 0 || w.height() == 0) return make_error("size_mismatch", "empty image (width or height 0)");
  if (w.width() > lim.max_image_side || w.height() > lim.max_image_side)
    return make_error("too_large",
                      "image " + std::to_string(w.width()) + "x" + std::to_string(w.height()) + " exceeds limit");
  if (static_cast<std::uint64_t>(w.step()) < static_cast<std::uint64_t>(w.width()) * bpp)
    return make_error("size_mismatch", "step " + std::to_string(w.step()) + " < width × bytes per pixel");
  const std::uint64_t expected = static_cast<std::uint64_t>(w.step()) * w.height();
  if (expected > lim.max_image_bytes)
    return make_error("too_large", "image of " + std::to_string(expected) + " bytes exceeds limit");
  if (w.data().size() != expected)
    return make_error("size_mismatch", "data has " + std::to_string(w.data().size()) + " bytes, header says " +
                                           std::to_string(expected) + " (step × height)");
  core::Image m;
  m.header = *h;
  m.width = w.width();
  m.height = w.height();
  m.encoding = w.encoding();
  m.is_bigendian = w.is_bigendian();
  m.step = w.step();
  m.data = w.data();
  return m;
}

std::optional<core::TimeNs> Wire<core::Image>::stamp(const core::Image& m) { return m.header.stamp_ns; }

// ============================== CameraInfo ==============================
Wire<core::CameraInfo>::Type Wire<core::CameraInfo>::to_wire(const core::CameraInfo& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.height(m.height);
  w.width(m.width);
  w.distortion_model(m.distortion_model);
  w.d(m.d);
  w.k(m.k);
  w.r(m.r);
  w.p(m.p);
  w.binning_x(m.binning_x);
  w.binning_y(m.binning_y);
  sensor_msgs::msg::dds_::RegionOfInterest_ roi;
  roi.x_offset(m.roi.x_offset);
  roi.y_offset(m.roi.y_offset);
  roi.height(m.roi.height);
  roi.width(m.roi.width);
  roi.do_rectify(m.roi.do_rectify);
  w.roi(roi);
  return w;
}

core::Result<core::CameraInfo> Wire<core::CameraInfo>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  if (w.width() == 0 || w.height() == 0) return make_error("size_mismatch", "camera info with zero image size");
  if (w.width() > lim.max_image_side || w.height() > lim.max_image_side)
    return make_error("too_large", "camera info image size exceeds limit");
  if (!all_finite(w.k()) || !all_finite(w.r()) || !all_finite(w.p()))
    return make_error("nan", "camera matrix is not finite");
  for (double x : w.d())
    if (!std::isfinite(x)) return make_error("nan", "distortion is not finite");
  if (!(w.k()[0] > 0) || !(w.k()[4] > 0)) return make_error("bad_value", "focal lengths must be positive");
  const auto& dm_name = w.distortion_model();
  const std::size_t nd = w.d().size();
  const bool d_ok = nd == 0 || (dm_name == "plumb_bob" && nd == 5) || (dm_name == "rational_polynomial" && nd == 8) ||
                    (dm_name == "equidistant" && nd == 4);
  if (!d_ok)
    return make_error("size_mismatch",
                      "distortion model '" + dm_name.substr(0, 32) + "' with " + std::to_string(nd) + " coefficients");
  core::CameraInfo m;
  m.header = *h;
  m.height = w.height();
  m.width = w.width();
  m.distortion_model = dm_name;
  m.d = w.d();
  m.k = w.k();
  m.r = w.r();
  m.p = w.p();
  m.binning_x = w.binning_x();
  m.binning_y = w.binning_y();
  m.roi = {w.roi().x_offset(), w.roi().y_offset(), w.roi().height(), w.roi().width(), w.roi().do_rectify()};
  return m;
}

std::optional<core::TimeNs> Wire<core::CameraInfo>::stamp(const core::CameraInfo&) {
  return std::nullopt;  // latched, re-sent on (re)connection: no ordering check
}

// ============================== Odometry ==============================
Wire<core::Odometry>::Type Wire<core::Odometry>::to_wire(const core::Odometry& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.child_frame_id(m.child_frame_id);
  gm::PoseWithCovariance_ pc;
  pc.pose(to_pose(m.position, m.orientation));
  pc.covariance(to_array<36>(m.pose_covariance));
  w.pose(pc);
  gm::TwistWithCovariance_ tc;
  gm::Twist_ t;
  t.linear(to_vector3(m.linear));
  t.angular(to_vector3(m.angular));
  tc.twist(t);
  tc.covariance(to_array<36>(m.twist_covariance));
  w.twist(tc);
  return w;
}

core::Result<core::Odometry> Wire<core::Odometry>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  if (w.child_frame_id().size() > lim.max_string) return make_error("too_large", "child_frame_id too long");
  auto pose = from_pose(w.pose().pose());
  if (!pose) return pose.error();
  auto pc = from_covariance<6>(w.pose().covariance(), "pose");
  if (!pc) return pc.error();
  const Eigen::Vector3d lin = from_vector3(w.twist().twist().linear());
  const Eigen::Vector3d ang = from_vector3(w.twist().twist().angular());
  if (!lin.allFinite() || !ang.allFinite()) return make_error("nan", "twist is not finite");
  auto tc = from_covariance<6>(w.twist().covariance(), "twist");
  if (!tc) return tc.error();
  core::Odometry m;
  m.header = *h;
  m.child_frame_id = w.child_frame_id();
  m.position = pose->p;
  m.orientation = pose->q;
  m.pose_covariance = *pc;
  m.linear = lin;
  m.angular = ang;
  m.twist_covariance = *tc;
  return m;
}

std::optional<core::TimeNs> Wire<core::Odometry>::stamp(const core::Odometry& m) { return m.header.stamp_ns; }

// ============================== PoseWithCovarianceStamped ==============================
Wire<core::PoseWithCovarianceStamped>::Type Wire<core::PoseWithCovarianceStamped>::to_wire(
    const core::PoseWithCovarianceStamped& m) {
  Type w;
  w.header(header_to_wire(m.header));
  gm::PoseWithCovariance_ pc;
  pc.pose(to_pose(m.position, m.orientation));
  pc.covariance(to_array<36>(m.covariance));
  w.pose(pc);
  return w;
}

core::Result<core::PoseWithCovarianceStamped> Wire<core::PoseWithCovarianceStamped>::from_wire(const Type& w,
                                                                                               const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  auto pose = from_pose(w.pose().pose());
  if (!pose) return pose.error();
  auto pc = from_covariance<6>(w.pose().covariance(), "pose");
  if (!pc) return pc.error();
  core::PoseWithCovarianceStamped m;
  m.header = *h;
  m.position = pose->p;
  m.orientation = pose->q;
  m.covariance = *pc;
  return m;
}

std::optional<core::TimeNs> Wire<core::PoseWithCovarianceStamped>::stamp(const core::PoseWithCovarianceStamped& m) {
  return m.header.stamp_ns;
}

// ============================== FeatureFrame ==============================
Wire<core::FeatureFrame>::Type Wire<core::FeatureFrame>::to_wire(const core::FeatureFrame& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.camera_id(m.camera_id);
  w.frame_index(m.frame_index);
  w.image_width(m.image_width);
  w.image_height(m.image_height);
  w.fx(m.fx);
  w.fy(m.fy);
  w.cx(m.cx);
  w.cy(m.cy);
  w.baseline(m.baseline);
  w.camera_pose(to_pose(m.T_B_C));
  w.capture_wall_ns(m.capture_wall_ns);
  w.processed_wall_ns(m.processed_wall_ns);
  auto& fs = w.features();
  fs.resize(m.features.size());
  for (std::size_t i = 0; i < m.features.size(); ++i) {
    const auto& f = m.features[i];
    auto& o = fs[i];
    o.u(f.u);
    o.v(f.v);
    o.scale(f.scale);
    o.orientation(f.orientation);
    o.response(f.response);
    o.laplacian(f.laplacian);
    for (std::size_t k = 0; k < f.descriptor.size(); ++k) o.descriptor()[k] = to_half(f.descriptor[k]);
    o.has_point(f.has_point);
    o.point(to_float3(f.point_B));
    o.covariance(to_upper6(f.cov_B));
    o.ray(to_float3(f.ray_B));
    o.disparity(f.disparity);
    o.track_id(f.track_id);
    o.track_length(f.track_length);
    o.dynamic(f.dynamic);
  }
  return w;
}

core::Result<core::FeatureFrame> Wire<core::FeatureFrame>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  if (w.camera_id().size() > lim.max_string) return make_error("too_large", "camera_id too long");
  if (w.features().size() > lim.max_features)
    return make_error("too_large", std::to_string(w.features().size()) + " features exceed the limit of " +
                                       std::to_string(lim.max_features));
  if (!finite(w.fx()) || !finite(w.fy()) || !finite(w.cx()) || !finite(w.cy()) || !finite(w.baseline()))
    return make_error("nan", "intrinsics are not finite");
  if (!(w.fx() > 0) || !(w.fy() > 0) || w.baseline() < 0)
    return make_error("bad_value", "focal lengths must be positive, baseline ≥ 0");
  auto cam = from_pose(w.camera_pose());
  if (!cam) return cam.error();
  core::FeatureFrame m;
  m.header = *h;
  m.camera_id = w.camera_id();
  m.frame_index = w.frame_index();
  m.image_width = w.image_width();
  m.image_height = w.image_height();
  m.fx = w.fx();
  m.fy = w.fy();
  m.cx = w.cx();
  m.cy = w.cy();
  m.baseline = w.baseline();
  m.T_B_C = core::make_isometry(cam->p, cam->q);
  m.capture_wall_ns = w.capture_wall_ns();
  m.processed_wall_ns = w.processed_wall_ns();
  m.features.resize(w.features().size());
  for (std::size_t i = 0; i < w.features().size(); ++i) {
    const auto& f = w.features()[i];
    auto& o = m.features[i];
    if (!finite(f.u()) || !finite(f.v()) || !finite(f.scale()) || !finite(f.orientation()) || !finite(f.response()) ||
        !finite(f.disparity()))
      return make_error("nan", "feature " + std::to_string(i) + " has non-finite keypoint values");
    if (m.image_width > 0 && m.image_height > 0 &&
        (f.u() < -1.0f || f.v() < -1.0f || f.u() > static_cast<float>(m.image_width) ||
         f.v() > static_cast<float>(m.image_height)))
      return make_error("out_of_bounds", "feature " + std::to_string(i) + " lies outside the image");
    if (f.laplacian() != 1 && f.laplacian() != -1)
      return make_error("bad_value", "feature " + std::to_string(i) + " laplacian sign not ±1");
    for (std::size_t k = 0; k < o.descriptor.size(); ++k) {
      o.descriptor[k] = from_half(f.descriptor()[k]);
      if (!std::isfinite(o.descriptor[k]))
        return make_error("nan", "feature " + std::to_string(i) + " descriptor is not finite");
    }
    o.u = f.u();
    o.v = f.v();
    o.scale = f.scale();
    o.orientation = f.orientation();
    o.response = f.response();
    o.laplacian = f.laplacian();
    o.has_point = f.has_point();
    o.point_B = from_float3(f.point());
    o.ray_B = from_float3(f.ray());
    o.disparity = f.disparity();
    o.track_id = f.track_id();
    o.track_length = f.track_length();
    o.dynamic = f.dynamic();
    if (!o.ray_B.allFinite()) return make_error("nan", "feature " + std::to_string(i) + " ray is not finite");
    if (o.has_point) {
      if (!o.point_B.allFinite()) return make_error("nan", "feature " + std::to_string(i) + " point is not finite");
      auto c = from_covariance<3>(from_upper6(f.covariance()), "feature point");
      if (!c) return c.error();
      o.cov_B = *c;
    } else {
      o.cov_B.setZero();
    }
  }
  return m;
}

std::optional<core::TimeNs> Wire<core::FeatureFrame>::stamp(const core::FeatureFrame& m) { return m.header.stamp_ns; }

// ============================== LandmarkArray ==============================
Wire<core::LandmarkArray>::Type Wire<core::LandmarkArray>::to_wire(const core::LandmarkArray& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.filter(m.filter);
  auto& ls = w.landmarks();
  ls.resize(m.landmarks.size());
  for (std::size_t i = 0; i < m.landmarks.size(); ++i) {
    const auto& l = m.landmarks[i];
    ls[i].id(l.id);
    ls[i].position(to_point(l.position));
    ls[i].covariance(to_array<9>(l.covariance));
    ls[i].descriptor(l.descriptor);
    ls[i].observations(l.observations);
    ls[i].active(l.active);
  }
  return w;
}

core::Result<core::LandmarkArray> Wire<core::LandmarkArray>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  if (w.filter().size() > lim.max_string) return make_error("too_large", "filter name too long");
  if (w.landmarks().size() > lim.max_landmarks) return make_error("too_large", "too many landmarks");
  core::LandmarkArray m;
  m.header = *h;
  m.filter = w.filter();
  m.landmarks.resize(w.landmarks().size());
  for (std::size_t i = 0; i < w.landmarks().size(); ++i) {
    const auto& l = w.landmarks()[i];
    auto& o = m.landmarks[i];
    o.id = l.id();
    o.position = from_point(l.position());
    if (!o.position.allFinite())
      return make_error("nan", "landmark " + std::to_string(l.id()) + " position is not finite");
    auto c = from_covariance<3>(l.covariance(), "landmark");
    if (!c) return c.error();
    o.covariance = *c;
    for (float x : l.descriptor())
      if (!std::isfinite(x)) return make_error("nan", "landmark descriptor is not finite");
    o.descriptor = l.descriptor();
    o.observations = l.observations();
    o.active = l.active();
  }
  return m;
}

std::optional<core::TimeNs> Wire<core::LandmarkArray>::stamp(const core::LandmarkArray& m) { return m.header.stamp_ns; }

// ============================== PlaceMatch ==============================
Wire<core::PlaceMatch>::Type Wire<core::PlaceMatch>::to_wire(const core::PlaceMatch& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.query_frame_index(m.query_frame_index);
  w.keyframe_index(m.keyframe_index);
  w.keyframe_stamp(to_wire_time(m.keyframe_stamp_ns));
  w.score(m.score);
  w.inliers(m.inliers);
  w.relative_pose(to_pose(m.T_kf_query));
  auto& cs = w.correspondences();
  cs.resize(m.correspondences.size());
  for (std::size_t i = 0; i < m.correspondences.size(); ++i) {
    const auto& c = m.correspondences[i];
    cs[i].feature_index(c.feature_index);
    cs[i].track_id(c.track_id);
    cs[i].landmark_id(c.landmark_id);
    cs[i].query_point(to_point(c.query_point));
    cs[i].old_point(to_point(c.old_point));
  }
  return w;
}

core::Result<core::PlaceMatch> Wire<core::PlaceMatch>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  auto kf = from_wire_time(w.keyframe_stamp());
  if (!kf) return kf.error();
  if (!finite(w.score())) return make_error("nan", "score is not finite");
  auto rel = from_pose(w.relative_pose());
  if (!rel) return rel.error();
  if (w.correspondences().size() > lim.max_correspondences) return make_error("too_large", "too many correspondences");
  core::PlaceMatch m;
  m.header = *h;
  m.query_frame_index = w.query_frame_index();
  m.keyframe_index = w.keyframe_index();
  m.keyframe_stamp_ns = *kf;
  m.score = w.score();
  m.inliers = w.inliers();
  m.T_kf_query = core::make_isometry(rel->p, rel->q);
  m.correspondences.resize(w.correspondences().size());
  for (std::size_t i = 0; i < w.correspondences().size(); ++i) {
    const auto& c = w.correspondences()[i];
    auto& o = m.correspondences[i];
    o.feature_index = c.feature_index();
    o.track_id = c.track_id();
    o.landmark_id = c.landmark_id();
    o.query_point = from_point(c.query_point());
    o.old_point = from_point(c.old_point());
    if (!o.query_point.allFinite() || !o.old_point.allFinite())
      return make_error("nan", "correspondence point is not finite");
  }
  return m;
}

std::optional<core::TimeNs> Wire<core::PlaceMatch>::stamp(const core::PlaceMatch& m) { return m.header.stamp_ns; }

// ============================== ServiceStatus ==============================
Wire<core::ServiceStatus>::Type Wire<core::ServiceStatus>::to_wire(const core::ServiceStatus& m) {
  Type w;
  w.stamp(to_wire_time(m.stamp_ns));
  w.service(m.service);
  w.host(m.host);
  w.pid(m.pid);
  w.state(static_cast<std::uint8_t>(m.state));
  w.received(m.received);
  w.processed(m.processed);
  w.dropped(m.dropped);
  w.rejected(m.rejected);
  w.rate_in_hz(m.rate_in_hz);
  w.rate_out_hz(m.rate_out_hz);
  w.latency_ms_p50(m.latency_ms_p50);
  w.latency_ms_p99(m.latency_ms_p99);
  w.cpu_s(m.cpu_s);
  w.rss_mb(m.rss_mb);
  w.message(m.message);
  auto& cs = w.counters();
  cs.resize(m.counters.size());
  for (std::size_t i = 0; i < m.counters.size(); ++i) {
    cs[i].name(m.counters[i].first);
    cs[i].value(m.counters[i].second);
  }
  return w;
}

core::Result<core::ServiceStatus> Wire<core::ServiceStatus>::from_wire(const Type& w, const Limits& lim) {
  auto t = from_wire_time(w.stamp());
  if (!t) return t.error();
  if (w.service().size() > lim.max_string || w.host().size() > lim.max_string || w.message().size() > lim.max_string)
    return make_error("too_large", "status strings too long");
  if (w.counters().size() > lim.max_counters) return make_error("too_large", "too many counters");
  if (w.state() > static_cast<std::uint8_t>(core::ServiceStatus::State::kError))
    return make_error("bad_value", "unknown state");
  for (double x : {w.rate_in_hz(), w.rate_out_hz(), w.latency_ms_p50(), w.latency_ms_p99(), w.cpu_s(), w.rss_mb()})
    if (!std::isfinite(x)) return make_error("nan", "status value is not finite");
  core::ServiceStatus m;
  m.stamp_ns = *t;
  m.service = w.service();
  m.host = w.host();
  m.pid = w.pid();
  m.state = static_cast<core::ServiceStatus::State>(w.state());
  m.received = w.received();
  m.processed = w.processed();
  m.dropped = w.dropped();
  m.rejected = w.rejected();
  m.rate_in_hz = w.rate_in_hz();
  m.rate_out_hz = w.rate_out_hz();
  m.latency_ms_p50 = w.latency_ms_p50();
  m.latency_ms_p99 = w.latency_ms_p99();
  m.cpu_s = w.cpu_s();
  m.rss_mb = w.rss_mb();
  m.message = w.message();
  for (const auto& c : w.counters()) {
    if (c.name().size() > lim.max_string) return make_error("too_large", "counter name too long");
    m.counters.emplace_back(c.name(), c.value());
  }
  return m;
}

std::optional<core::TimeNs> Wire<core::ServiceStatus>::stamp(const core::ServiceStatus&) {
  return std::nullopt;  // wall-clock stamps of many publishers: no ordering check
}

// ============================== EstimatorDiagnostics ==============================
Wire<core::EstimatorDiagnostics>::Type Wire<core::EstimatorDiagnostics>::to_wire(const core::EstimatorDiagnostics& m) {
  Type w;
  w.header(header_to_wire(m.header));
  w.filter(m.filter);
  w.frame_index(m.frame_index);
  w.nis(m.nis);
  w.updates(m.updates);
  w.rejected(m.rejected);
  w.new_landmarks(m.new_landmarks);
  w.landmarks(m.landmarks);
  w.active_landmarks(m.active_landmarks);
  w.step_time_us(m.step_time_us);
  w.pose_covariance_trace(m.pose_covariance_trace);
  w.psi_diagonal(m.psi_diagonal);
  w.posterior_errors(m.posterior_errors);
  w.capture_wall_ns(m.capture_wall_ns);
  w.features_wall_ns(m.features_wall_ns);
  w.tracking_state(m.tracking_state);
  w.tracking_reason(m.tracking_reason);
  return w;
}

core::Result<core::EstimatorDiagnostics> Wire<core::EstimatorDiagnostics>::from_wire(const Type& w, const Limits& lim) {
  auto h = header_from_wire(w.header(), lim);
  if (!h) return h.error();
  if (w.filter().size() > lim.max_string) return make_error("too_large", "filter name too long");
  if (w.tracking_state().size() > lim.max_string || w.tracking_reason().size() > lim.max_string)
    return make_error("too_large", "tracking state or reason too long");
  if (w.psi_diagonal().size() > lim.max_diagnostic_values || w.posterior_errors().size() > lim.max_diagnostic_values)
    return make_error("too_large", "too many diagnostic values");
  for (double x : {w.nis(), w.step_time_us(), w.pose_covariance_trace()})
    if (!std::isfinite(x)) return make_error("nan", "diagnostic value is not finite");
  for (double x : w.psi_diagonal())
    if (!std::isfinite(x)) return make_error("nan", "psi value is not finite");
  for (double x : w.posterior_errors())
    if (!std::isfinite(x)) return make_error("nan", "posterior error is not finite");
  core::EstimatorDiagnostics m;
  m.header = *h;
  m.filter = w.filter();
  m.frame_index = w.frame_index();
  m.nis = w.nis();
  m.updates = w.updates();
  m.rejected = w.rejected();
  m.new_landmarks = w.new_landmarks();
  m.landmarks = w.landmarks();
  m.active_landmarks = w.active_landmarks();
  m.step_time_us = w.step_time_us();
  m.pose_covariance_trace = w.pose_covariance_trace();
  m.psi_diagonal = w.psi_diagonal();
  m.posterior_errors = w.posterior_errors();
  m.capture_wall_ns = w.capture_wall_ns();
  m.features_wall_ns = w.features_wall_ns();
  m.tracking_state = w.tracking_state();
  m.tracking_reason = w.tracking_reason();
  return m;
}

std::optional<core::TimeNs> Wire<core::EstimatorDiagnostics>::stamp(const core::EstimatorDiagnostics& m) {
  return m.header.stamp_ns;
}

}  // namespace dvslam::transport
