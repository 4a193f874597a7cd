#include "dvslam/estimation/slam_pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <unordered_set>

#include "dvslam/estimation/pipeline_assembly.hpp"

namespace dvslam::estimation {

SlamPipeline::SlamPipeline(std::unique_ptr<SlamFilter> filter, SlamPipelineOptions options)
    : filter_(std::move(filter)), opt_(options), odometry_(opt_), map_(opt_) {
  if (!filter_) throw std::invalid_argument("SlamPipeline: null filter");
  opt_.validate();
  if (opt_.observation == SlamPipelineOptions::ObservationKind::kMonoPixel && opt_.convert_inverse_depth)
    convert_landmarks_ = linear_landmark_conversion(*filter_);
}

void SlamPipeline::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  filter_->initialize(r0, P0);
  initialized_ = true;
  odometry_.reset();
  frames_.clear();
  map_.clear_tracks();
  last_frame_stamp_ns_ = kNoFrame;
  prev_points_.clear();
  used_tracks_.clear();
  last_motion_ = core::Isometry3::Identity();
  last_motion_dt_ = 0;
}

bool SlamPipeline::ready(const core::FeatureFrame& f) const {
  if (opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel) return true;  // needs no odometry
  return odometry_.reaches(f.header.stamp_ns);
}

void SlamPipeline::predict_to(core::TimeNs t, bool extrapolate, bool& extrapolated) {
  for (const ControlStep& s : odometry_.controls_to(t, extrapolate, extrapolated, counters_))
    for (int i = 0; i < s.n; ++i) filter_->predict(s.u);
}

std::vector<Observation> SlamPipeline::observations(const core::FeatureFrame& f, std::size_t& candidates, std::size_t& loops) {
  std::vector<const core::Feature*> usable;
  usable.reserve(f.features.size());
  const bool mono = opt_.observation == SlamPipelineOptions::ObservationKind::kMonoPixel;
  for (const auto& feat : f.features) {
    if (feat.track_id == 0) continue;
    if (opt_.skip_dynamic && feat.dynamic) continue;
    if (mono) {
      if (!std::isfinite(feat.u) || !std::isfinite(feat.v)) continue;
    } else if (!feat.has_point || !feat.point_B.allFinite() || feat.point_B.norm() > opt_.max_range_m) {
      continue;
    }
    usable.push_back(&feat);
  }
  const std::vector<LandmarkMap::Selected> selected = map_.select(*filter_, f, usable, candidates, counters_);
  std::vector<Observation> out;
  loops = 0;
  const bool track_visual = opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel || opt_.visual_fallback;
  for (const auto& c : selected) {
    Observation o;
    o.landmark_id = c.id;
    if (mono) {
      o.z = Eigen::Vector2d(c.feat->u, c.feat->v);
      o.R = Eigen::Matrix2d::Identity() * (opt_.pixel_sigma * opt_.pixel_sigma);
    } else {
      o.z = c.feat->point_B;
      o.R = c.feat->cov_B * opt_.measurement_cov_scale + Eigen::Matrix3d::Identity() * opt_.measurement_cov_floor;
      if (opt_.tilt_sigma_rad > 0) {
        const Eigen::Vector3d& q = c.feat->point_B;
        const Eigen::Vector3d a(0, -q.z(), q.y()), b(q.z(), 0, -q.x());  // e_x × q, e_y × q
        o.R += opt_.tilt_sigma_rad * opt_.tilt_sigma_rad * (a * a.transpose() + b * b.transpose());
      }
    }
    out.push_back(o);
    loops += c.loop;
    if (track_visual) used_tracks_.insert(c.feat->track_id);
  }
  return out;
}

FrameResult SlamPipeline::process(const core::FeatureFrame& f, bool extrapolate) {
  const auto t0 = std::chrono::steady_clock::now();
  FrameResult r;
  r.stamp_ns = f.header.stamp_ns;
  r.frame_index = f.frame_index;
  r.capture_wall_ns = f.capture_wall_ns;
  r.features_wall_ns = f.processed_wall_ns;
  std::vector<Observation> obs;
  const bool wheel = opt_.odometry == SlamPipelineOptions::OdometrySource::kWheel;
  if (wheel && (!opt_.visual_fallback || odometry_.wheel_covers(f.header.stamp_ns))) {
    predict_to(f.header.stamp_ns, extrapolate, r.extrapolated);
    if (r.extrapolated) ++counters_.extrapolated;
    obs = observations(f, r.candidates, r.loop_observations);
  } else {
    // The observations first: the visual motion must not use the tracks they update with.
    obs = observations(f, r.candidates, r.loop_observations);
    if (wheel) ++counters_.visual_fallback;
    predict_visual(f, r);
    if (wheel) odometry_.reanchor_wheel(f.header.stamp_ns);
  }
  map_.prepare_update(*filter_, obs, counters_);
  r.report = filter_->update(obs);
  // §4.2: inverse-depth landmarks that have become linear enough continue as XYZ points.
  if (convert_landmarks_) r.converted = convert_landmarks_(*filter_);
  map_.manage_window(*filter_, r.report, counters_);
  map_.offer_descriptors(*filter_, f);
  if (!wheel || opt_.visual_fallback) remember_points(f);
  if (opt_.odometry == SlamPipelineOptions::OdometrySource::kNone && last_frame_stamp_ns_ != kNoFrame) {
    // Constant velocity: the next prediction continues the estimated motion of this interval.
    const double T = core::to_seconds(f.header.stamp_ns - last_frame_stamp_ns_);
    const core::Pose2 d = core::Pose2::between(last_frame_pose_, filter_->pose());
    if (T > 0) {
      odometry_.set_last_velocity(d.x / T, core::wrap_angle(d.theta) / T);
      last_vy_ = d.y / T;
    }
  }
  last_frame_pose_ = filter_->pose();
  r.pose = filter_->pose();
  r.P_rr = filter_->pose_covariance();
  r.step_time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  last_frame_stamp_ns_ = f.header.stamp_ns;
  ++counters_.frames;
  return r;
}

void SlamPipeline::apply_control(double v, double w, double T, const Eigen::Matrix2d& M, int n, double vy, double var_vy) {
  if (!(T > 0)) return;
  n = std::max(1, n);
  Control u;
  u.v = v;
  u.w = w;
  u.vy = vy;
  u.dt = T / n;
  // Q of one step ∝ dt² M: n steps of dt/n with n·M give the covariance of one step over T.
  u.M = M * static_cast<double>(n);
  u.var_vy = var_vy * static_cast<double>(n);
  for (int i = 0; i < n; ++i) filter_->predict(u);
}

void SlamPipeline::predict_visual(const core::FeatureFrame& f, FrameResult& r) {
  r.motion = "none";
  if (last_frame_stamp_ns_ == kNoFrame) return;  // the first frame: nothing to move from
  const double T = core::to_seconds(f.header.stamp_ns - last_frame_stamp_ns_);
  if (!(T > 0)) return;
  if (opt_.odometry != SlamPipelineOptions::OdometrySource::kNone) {
    std::vector<MotionPoint> pts;
    pts.reserve(f.features.size());
    for (const auto& feat : f.features) {
      if (feat.track_id == 0 || feat.dynamic || used_tracks_.count(feat.track_id)) continue;
      // A landmark's track (also one not updated in this frame, or marked before a restore) is the filter's.
      const std::uint64_t id = landmark_of(feat.track_id);
      if (filter_->has_landmark(id) || map_.is_archived(id)) continue;
      const auto it = prev_points_.find(feat.track_id);
      if (it == prev_points_.end()) continue;
      MotionPoint m = it->second;
      m.uv = Eigen::Vector2d(feat.u, feat.v);
      m.disparity = feat.has_point ? feat.disparity : 0.0;
      m.q = feat.point_B;
      pts.push_back(m);
    }
    core::StereoRig rig;
    rig.left.fx = f.fx;
    rig.left.fy = f.fy;
    rig.left.cx = f.cx;
    rig.left.cy = f.cy;
    rig.left.width = static_cast<int>(f.image_width);
    rig.left.height = static_cast<int>(f.image_height);
    rig.baseline = f.baseline;
    rig.T_B_C = f.T_B_C;
    // Initial guess: the last velocity over this interval.
    core::Pose2 guess;
    const double last_v = odometry_.last_v(), last_w = odometry_.last_w();
    const int n = std::max(1, opt_.visual_substeps);
    for (int i = 0; i < n; ++i) {
      const double c = std::cos(guess.theta), sn = std::sin(guess.theta);
      guess = {guess.x + T / n * (last_v * c - last_vy_ * sn), guess.y + T / n * (last_v * sn + last_vy_ * c),
               guess.theta + T / n * last_w};
    }
    auto m = estimate_visual_motion(pts, rig, core::to_isometry(guess), opt_.visual);
    if (m) {
      const core::Pose2 d = core::to_pose2(m->T_prev_curr);
      // The constant body velocity (v, vy) and yaw rate ω that reach (Δx, Δy, Δθ) over T (SE(2)
      // exponential: [Δx, Δy] = V(Δθ) [v, vy] T, V = [[sin θ, −(1 − cos θ)], [1 − cos θ, sin θ]] / θ),
      // so that the prediction ends where the visual motion does, also when the robot frame's origin
      // is not on the rear axle (KITTI: under the camera) and slides sideways in a turn.
      const double th = d.theta;
      double a = 1.0, b = 0.0;  // V = [[a, −b], [b, a]]
      if (std::abs(th) > 1e-9) {
        a = std::sin(th) / th;
        b = (1.0 - std::cos(th)) / th;
      }
      const double det = a * a + b * b;
      const double v = (a * d.x + b * d.y) / (det * T), vy = (-b * d.x + a * d.y) / (det * T), w = th / T;
      const Eigen::Matrix3d& Pp = m->planar_covariance;
      const Eigen::Matrix2d M = Eigen::Vector2d(Pp(0, 0) / (T * T), Pp(2, 2) / (T * T)).asDiagonal();
      apply_control(v, w, T, M, opt_.visual_substeps, vy, Pp(1, 1) / (T * T));
      odometry_.set_last_velocity(v, w);
      last_vy_ = vy;
      odometry_.set_last_covariance(M);
      last_motion_ = m->T_prev_curr;
      last_motion_dt_ = T;
      ++counters_.visual_motion;
      r.motion = "visual";
      r.motion_points = m->inliers;
      r.motion_delta = d;
      r.motion_covariance = m->planar_covariance;
      return;
    }
    ++counters_.visual_motion_failed;
  }
  const Eigen::Matrix2d M = Eigen::Vector2d(opt_.constant_velocity_sigma_v * opt_.constant_velocity_sigma_v,
                                            opt_.constant_velocity_sigma_w * opt_.constant_velocity_sigma_w)
                                .asDiagonal();
  apply_control(odometry_.last_v(), odometry_.last_w(), T, M, opt_.visual_substeps, last_vy_, M(0, 0));
  ++counters_.constant_velocity;
  r.motion = "constant_velocity";
}

void SlamPipeline::remember_points(const core::FeatureFrame& f) {
  prev_points_.clear();
  std::unordered_set<std::uint64_t> in_frame;
  in_frame.reserve(f.features.size());
  for (const auto& feat : f.features) {
    if (feat.track_id == 0) continue;
    in_frame.insert(feat.track_id);
    if (!feat.has_point || feat.dynamic || !feat.point_B.allFinite() || !feat.cov_B.allFinite()) continue;
    MotionPoint m;
    m.p = feat.point_B;
    m.C = feat.cov_B * opt_.measurement_cov_scale + Eigen::Matrix3d::Identity() * opt_.measurement_cov_floor;
    prev_points_[feat.track_id] = m;
  }
  // A track the front-end lost does not come back: forget its "used" mark.
  for (auto it = used_tracks_.begin(); it != used_tracks_.end();) it = in_frame.count(*it) ? std::next(it) : used_tracks_.erase(it);
}

std::vector<FrameResult> SlamPipeline::add_frame(core::FeatureFrame frame, core::TimeNs now_ns) {
  const core::TimeNs newest_queued = frames_.empty() ? last_frame_stamp_ns_ : frames_.back().frame.header.stamp_ns;
  if (frame.header.stamp_ns <= newest_queued) {
    ++counters_.frames_out_of_order;
    return poll(now_ns);
  }
  frames_.push_back({std::move(frame), now_ns});
  return poll(now_ns);
}

std::vector<FrameResult> SlamPipeline::poll(core::TimeNs now_ns) {
  std::vector<FrameResult> out;
  if (!initialized_) return out;
  while (!frames_.empty()) {
    const auto& p = frames_.front();
    if (opt_.visual_fallback && opt_.odometry == SlamPipelineOptions::OdometrySource::kWheel &&
        ((!ready(p.frame) && now_ns - p.queued_ns >= opt_.max_odometry_wait_ns) ||
         (ready(p.frame) && odometry_.in_odometry_gap(p.frame.header.stamp_ns)))) {
      // The wheel odometry does not cover it (dropped out, or a gap): the visual motion does.
      out.push_back(process(p.frame, false));
      frames_.pop_front();
      continue;
    }
    if (!ready(p.frame)) {
      const core::TimeNs waited = now_ns - p.queued_ns;
      if (waited < opt_.max_odometry_wait_ns || !odometry_.has_cursor()) break;
      // Extrapolate only a short way: a frame far beyond the odometry (the odometry link is down, or a
      // restarted estimator has not received any yet) waits for it, up to max_frame_wait_ns.
      if (p.frame.header.stamp_ns - odometry_.last_odometry_stamp() > opt_.max_extrapolation_ns) {
        if (waited < opt_.max_frame_wait_ns) break;
        ++counters_.frames_dropped_no_odometry;
        frames_.pop_front();
        continue;
      }
    } else if (odometry_.in_odometry_gap(p.frame.header.stamp_ns)) {
      // Captured while odometry was missing (the estimator was restarting, the link was down): only
      // the motion over the whole gap is known, not where in it the robot was at this stamp — a
      // constant-curvature guess through a corner is decimetres off. Dropped, counted; the motion
      // itself is integrated exactly by the next frame.
      ++counters_.frames_dropped_no_odometry;
      frames_.pop_front();
      continue;
    }
    out.push_back(process(p.frame, true));
    frames_.pop_front();
  }
  return out;
}

std::vector<FrameResult> SlamPipeline::flush() {
  std::vector<FrameResult> out;
  if (!initialized_) return out;
  const bool any_motion = opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel || opt_.visual_fallback;
  while (!frames_.empty()) {
    if (odometry_.has_cursor() || any_motion) out.push_back(process(frames_.front().frame, true));
    frames_.pop_front();
  }
  return out;
}

SlamPipeline::State SlamPipeline::state() const {
  State s;
  static_cast<OdometryControls::State&>(s) = odometry_.state();
  static_cast<LandmarkMap::State&>(s) = map_.state();
  s.initialized = initialized_;
  s.last_frame_stamp_ns = last_frame_stamp_ns_;
  s.frames = counters_.frames;
  return s;
}

void SlamPipeline::restore(const State& s) {
  initialized_ = s.initialized;
  frames_.clear();
  odometry_.restore(s);
  last_frame_stamp_ns_ = s.last_frame_stamp_ns;
  map_.restore(s, s.frames);
  counters_.frames = s.frames;  // last_seen is measured in frames: the clock continues
  // The visual motion restarts from the next two frames (constant velocity in between).
  prev_points_.clear();
  used_tracks_.clear();
}

}  // namespace dvslam::estimation
