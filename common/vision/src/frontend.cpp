#include "dvslam/vision/frontend.hpp"

#include <chrono>

namespace dvslam::vision {

void StereoFrontendOptions::load(core::ConfigNode& n) {
  auto s = n.child("surf");
  surf.load(s);
  auto st = n.child("stereo");
  stereo.load(st);
  auto tr = n.child("triangulation");
  triangulation.load(tr);
  auto tk = n.child("tracker");
  tracker.load(tk);
  auto rc = n.child("rectify");
  rectify.load(rc);
  n.get("keep_unmatched", keep_unmatched);
  n.get("bootstrap_search_scale", bootstrap_search_scale, core::Range{1.0, 100.0});
  n.get("track", track);
  n.get("camera_id", camera_id);
}

StereoFrontendOptions StereoFrontendOptions::from_file(const std::string& path) {
  auto root = core::ConfigNode::load_file(path);
  StereoFrontendOptions o;
  o.load(root);
  root.finish();
  return o;
}

StereoFrontend::StereoFrontend(StereoFrontendOptions options, const StereoCalibration& calibration)
    : options_(std::move(options)),
      rectifier_(calibration, options_.rectify),
      surf_left_(options_.surf),
      surf_right_(options_.surf),
      tracker_(options_.tracker, rectifier_.rig()) {}

void StereoFrontend::reset() {
  tracker_.reset();
  frame_index_ = 0;
  motion_.reset();
  velocity_.reset();
  last_stamp_.reset();
}

void StereoFrontend::track(core::FeatureFrame& frame, const core::Isometry3& T_prev_curr, bool bootstrap) {
  TrackSearch search;
  if (bootstrap) {
    search.radius_scale = options_.bootstrap_search_scale;
    search.any_motion = true;
  }
  const core::TimeNs stamp = frame.header.stamp_ns;
  track_stats_ = tracker_.update(frame.features, T_prev_curr, [this](const TrackState& t) { return tracker_.predict(t); }, search);
  motion_.reset();
  if (track_stats_.ego_motion_refined && last_stamp_ && stamp > *last_stamp_) {
    Motion m;
    m.T_prev_curr = track_stats_.T_prev_curr;
    m.dt_s = core::to_seconds(stamp - *last_stamp_);
    m.inliers = track_stats_.ego_inliers;
    m.rms_px = track_stats_.ego_rms_px;
    motion_ = m;
    velocity_ = m;
  } else if (bootstrap || !track_stats_.ego_motion_refined) {
    velocity_.reset();  // no motion to continue: the next predicted frame bootstraps again
  }
  last_stamp_ = stamp;
}

core::Result<core::FeatureFrame> StereoFrontend::process_predicted(const cv::Mat& left, const cv::Mat& right, core::TimeNs stamp_ns) {
  core::Isometry3 T = core::Isometry3::Identity();
  bool bootstrap = true;
  if (velocity_ && last_stamp_ && stamp_ns > *last_stamp_ && velocity_->dt_s > 0) {
    // Constant velocity: the last motion's twist over this interval.
    const double s = core::to_seconds(stamp_ns - *last_stamp_) / velocity_->dt_s;
    const Eigen::AngleAxisd aa(velocity_->T_prev_curr.linear());
    T.linear() = Eigen::AngleAxisd(aa.angle() * s, aa.axis()).toRotationMatrix();
    T.translation() = velocity_->T_prev_curr.translation() * s;
    bootstrap = false;
  }
  return process_impl(left, right, stamp_ns, T, bootstrap);
}

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

core::FeatureFrame StereoFrontend::make_frame(core::TimeNs stamp_ns, bool mono) {
  const core::StereoRig& rig = rectifier_.rig();
  core::FeatureFrame frame;
  frame.header.stamp_ns = stamp_ns;
  frame.header.frame_id = "base_link";
  frame.camera_id = options_.camera_id;
  frame.frame_index = frame_index_++;
  frame.image_width = static_cast<std::uint32_t>(rig.left.width);
  frame.image_height = static_cast<std::uint32_t>(rig.left.height);
  frame.fx = rig.left.fx;
  frame.fy = rig.left.fy;
  frame.cx = rig.left.cx;
  frame.cy = rig.left.cy;
  frame.baseline = mono ? 0.0 : rig.baseline;
  frame.T_B_C = rig.T_B_C;
  return frame;
}

core::Result<core::FeatureFrame> StereoFrontend::process_mono(const cv::Mat& left, core::TimeNs stamp_ns,
                                                              const core::Isometry3& T_prev_curr) {
  timings_ = {};
  const auto t_start = std::chrono::steady_clock::now();
  if (!T_prev_curr.matrix().allFinite()) return core::make_error("bad_motion", "front-end: non-finite T_prev_curr");
  if (auto st = rectifier_.rectify_left(left, left_rect_); !st) return st.error();
  right_rect_ = cv::Mat();
  timings_.rectify_ms = ms_since(t_start);
  auto t0 = std::chrono::steady_clock::now();
  auto fl = surf_left_.detect_and_describe(left_rect_);
  if (!fl) return fl.error();
  left_ = std::move(*fl);
  right_ = FeatureSet{};
  matches_.clear();
  timings_.extract_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  const core::StereoRig& rig = rectifier_.rig();
  core::FeatureFrame frame = make_frame(stamp_ns, true);
  const Eigen::Matrix3d R_BC = rig.T_B_C.linear();
  frame.features.reserve(left_.size());
  for (std::size_t i = 0; i < left_.size(); ++i) {
    const Keypoint& k = left_.keypoints[i];
    core::Feature f;
    f.u = k.x;
    f.v = k.y;
    f.scale = k.scale;
    f.orientation = k.orientation;
    f.response = k.response;
    f.laplacian = k.laplacian;
    f.descriptor = left_.descriptors[i];
    f.ray_B = R_BC * rig.left.unproject(Eigen::Vector2d(k.x, k.y));
    frame.features.push_back(f);
  }
  timings_.stereo_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  if (options_.track) tracker_.update(frame.features, T_prev_curr);
  timings_.tracking_ms = ms_since(t0);
  timings_.total_ms = ms_since(t_start);
  return frame;
}

core::Result<core::FeatureFrame> StereoFrontend::process(const cv::Mat& left, const cv::Mat& right,
                                                         core::TimeNs stamp_ns, const core::Isometry3& T_prev_curr) {
  return process_impl(left, right, stamp_ns, T_prev_curr, false);
}

core::Result<core::FeatureFrame> StereoFrontend::process_impl(const cv::Mat& left, const cv::Mat& right,
                                                              core::TimeNs stamp_ns, const core::Isometry3& T_prev_curr,
                                                              bool bootstrap) {
  timings_ = {};
  const auto t_start = std::chrono::steady_clock::now();
  if (!T_prev_curr.matrix().allFinite()) return core::make_error("bad_motion", "front-end: non-finite T_prev_curr");
  cv::Mat lg = left, rg = right;
  if (auto st = rectifier_.rectify(lg, rg, left_rect_, right_rect_); !st) return st.error();
  timings_.rectify_ms = ms_since(t_start);

  auto t0 = std::chrono::steady_clock::now();
  auto fl = surf_left_.detect_and_describe(left_rect_);
  if (!fl) return fl.error();
  auto fr = surf_right_.detect_and_describe(right_rect_);
  if (!fr) return fr.error();
  left_ = std::move(*fl);
  right_ = std::move(*fr);
  timings_.extract_ms = ms_since(t0);

  t0 = std::chrono::steady_clock::now();
  // The patch refinement needs gray images; SURF converted colour input internally, so do it here too.
  const bool gray = left_rect_.type() == CV_8UC1 && right_rect_.type() == CV_8UC1;
  matches_ =
      match_stereo(left_, right_, options_.stereo, gray ? left_rect_ : cv::Mat(), gray ? right_rect_ : cv::Mat());
  const core::StereoRig& rig = rectifier_.rig();
  core::FeatureFrame frame = make_frame(stamp_ns, false);
  std::vector<int> match_of(left_.size(), -1);
  for (std::size_t m = 0; m < matches_.size(); ++m)
    match_of[static_cast<std::size_t>(matches_[m].left)] = static_cast<int>(m);
  const Eigen::Matrix3d R_BC = rig.T_B_C.linear();
  frame.features.reserve(left_.size());
  for (std::size_t i = 0; i < left_.size(); ++i) {
    const Keypoint& k = left_.keypoints[i];
    core::Feature f;
    f.u = k.x;
    f.v = k.y;
    f.scale = k.scale;
    f.orientation = k.orientation;
    f.response = k.response;
    f.laplacian = k.laplacian;
    f.descriptor = left_.descriptors[i];
    f.ray_B = R_BC * rig.left.unproject(Eigen::Vector2d(k.x, k.y));
    if (match_of[i] >= 0) {
      const StereoMatch& m = matches_[static_cast<std::size_t>(match_of[i])];
      if (auto p = triangulate_stereo(rig, m.u, m.v, m.disparity, options_.triangulation)) {
        f.has_point = true;
        f.point_B = p->p_B;
        f.cov_B = p->cov_B;
        f.disparity = static_cast<float>(m.disparity);
      }
    }
    if (!f.has_point && !options_.keep_unmatched) continue;
    frame.features.push_back(f);
  }
  timings_.stereo_ms = ms_since(t0);

  t0 = std::chrono::steady_clock::now();
  if (options_.track) track(frame, T_prev_curr, bootstrap);
  timings_.tracking_ms = ms_since(t0);
  timings_.total_ms = ms_since(t_start);
  return frame;
}

}  // namespace dvslam::vision
