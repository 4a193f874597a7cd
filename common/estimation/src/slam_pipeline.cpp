#include "dvslam/estimation/slam_pipeline.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_set>

#include "dvslam/estimation/pipeline_assembly.hpp"

namespace dvslam::estimation {

void SlamPipelineOptions::load(core::ConfigNode& n) {
  // The waits are read in seconds and kept in ns, rounded (truncating made 0.3 s 299999999 ns, so a
  // config that only named other keys still changed the waits by 1 ns).
  double wait_s = static_cast<double>(max_odometry_wait_ns) * 1e-9;
  n.get("max_odometry_wait_s", wait_s, core::Range{0, 60});
  max_odometry_wait_ns = core::from_seconds(wait_s);
  double extrapolation_s = static_cast<double>(max_extrapolation_ns) * 1e-9;
  n.get("max_extrapolation_s", extrapolation_s, core::Range{0, 60});
  max_extrapolation_ns = core::from_seconds(extrapolation_s);
  double frame_wait_s = static_cast<double>(max_frame_wait_ns) * 1e-9;
  n.get("max_frame_wait_s", frame_wait_s, core::Range{0, 600});
  max_frame_wait_ns = core::from_seconds(frame_wait_s);
  n.get("min_sigma_v", min_sigma_v, core::Range{0, 10});
  n.get("min_sigma_w", min_sigma_w, core::Range{0, 10});
  n.get("odometry_noise_scale", odometry_noise_scale, core::Range{0.01, 1000});
  n.get("min_track_length", min_track_length, core::Range{1, 1000});
  n.get("max_observations", max_observations, core::Range{1, 100000});
  n.get("max_new_landmarks", max_new_landmarks, core::Range{0, 100000});
  n.get("skip_dynamic", skip_dynamic);
  n.get("max_range_m", max_range_m, core::Range{0, 1e6, false, true});
  n.get("measurement_cov_scale", measurement_cov_scale, core::Range{0.01, 1e6});
  n.get("measurement_cov_floor", measurement_cov_floor, core::Range{0, 100});
  n.get("landmark_drift", landmark_drift, core::Range{0.0, 100.0});
  n.get("reinsert_inflation", reinsert_inflation, core::Range{0.0, 1e6});
  n.get("reinsert_intersection", reinsert_intersection);
  n.get("reinsert_window_frames", reinsert_window_frames, core::Range{1, 1e9});
  n.get("tilt_sigma_rad", tilt_sigma_rad, core::Range{0, 0.5});
  std::string obs = observation == ObservationKind::kMonoPixel ? "mono_pixel" : "stereo_point";
  n.get("observation", obs, {"stereo_point", "mono_pixel"});
  observation = obs == "mono_pixel" ? ObservationKind::kMonoPixel : ObservationKind::kStereoPoint;
  n.get("pixel_sigma", pixel_sigma, core::Range{0, 1000, true});
  n.get("convert_inverse_depth", convert_inverse_depth);
  n.get("max_active_landmarks", max_active_landmarks, core::Range{0, 1e7});
  n.get("archive_unseen_frames", archive_unseen_frames, core::Range{1, 1e6});
  n.get("merge_radius_m", merge_radius_m, core::Range{0, 100});
  n.get("merge_chi2", merge_chi2, core::Range{0, 1e6});
  n.get("alias_unseen_frames", alias_unseen_frames, core::Range{1, 1e6});
  n.get("archive_min_observations", archive_min_observations, core::Range{0, 1e6});
  std::string ret = same_track_return == SameTrackReturn::kRestart ? "restart" : "reinsert";
  n.get("same_track_return", ret, {"restart", "reinsert"});
  same_track_return = ret == "restart" ? SameTrackReturn::kRestart : SameTrackReturn::kReinsert;
  std::string odo = odometry == OdometrySource::kVisual ? "visual" : odometry == OdometrySource::kNone ? "none" : "wheel";
  n.get("odometry", odo, {"wheel", "visual", "none"});
  odometry = odo == "visual" ? OdometrySource::kVisual : odo == "none" ? OdometrySource::kNone : OdometrySource::kWheel;
  n.get("visual_fallback", visual_fallback);
  auto v = n.child("visual");
  visual.load(v);
  n.get("constant_velocity_sigma_v", constant_velocity_sigma_v, core::Range{0, 100, true});
  n.get("constant_velocity_sigma_w", constant_velocity_sigma_w, core::Range{0, 100, true});
  n.get("visual_substeps", visual_substeps, core::Range{1, 1000});
}

SlamPipeline::SlamPipeline(std::unique_ptr<SlamFilter> filter, SlamPipelineOptions options)
    : filter_(std::move(filter)), opt_(options) {
  if (!filter_) throw std::invalid_argument("SlamPipeline: null filter");
  if (opt_.observation == SlamPipelineOptions::ObservationKind::kMonoPixel && opt_.convert_inverse_depth)
    convert_landmarks_ = linear_landmark_conversion(*filter_);
}

void SlamPipeline::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  filter_->initialize(r0, P0);
  initialized_ = true;
  odom_cursor_.reset();
  odom_.clear();
  frames_.clear();
  alias_.clear();
  alias_seen_.clear();
  pending_.clear();
  last_frame_stamp_ns_ = kNoFrame;
  prev_points_.clear();
  used_tracks_.clear();
  last_motion_ = core::Isometry3::Identity();
  last_motion_dt_ = 0;
  wheel_anchored_ = true;
}

void SlamPipeline::add_odometry(const core::Odometry& odom) {
  OdomSample s;
  s.stamp_ns = odom.header.stamp_ns;
  s.pose = odom.pose2();
  const double sv = std::max(opt_.min_sigma_v, std::sqrt(std::max(0.0, odom.twist_covariance(0, 0))));
  const double sw = std::max(opt_.min_sigma_w, std::sqrt(std::max(0.0, odom.twist_covariance(5, 5))));
  s.M = Eigen::Vector2d(sv * sv, sw * sw).asDiagonal();
  s.M *= opt_.odometry_noise_scale;
  ++counters_.odometry;
  if (!odom_cursor_) {
    odom_cursor_ = s;  // anchors the odometry frame: no motion before the first sample
    last_sample_ns_ = s.stamp_ns;
    last_M_ = s.M;
    return;
  }
  const core::TimeNs newest = odom_.empty() ? odom_cursor_->stamp_ns : odom_.back().stamp_ns;
  if (s.stamp_ns <= odom_cursor_->stamp_ns) {
    ++counters_.odometry_out_of_order;
    return;
  }
  if (s.stamp_ns > newest) {
    odom_.push_back(s);
  } else {
    // Late but newer than what was consumed: insert in order (duplicates dropped).
    auto it = std::lower_bound(odom_.begin(), odom_.end(), s.stamp_ns,
                               [](const OdomSample& a, core::TimeNs t) { return a.stamp_ns < t; });
    if (it != odom_.end() && it->stamp_ns == s.stamp_ns) {
      ++counters_.odometry_out_of_order;
      return;
    }
    odom_.insert(it, s);
  }
}

bool SlamPipeline::ready(const core::FeatureFrame& f) const {
  if (opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel) return true;  // needs no odometry
  if (!odom_cursor_) return false;
  if (odom_cursor_->stamp_ns >= f.header.stamp_ns) return true;
  return !odom_.empty() && odom_.back().stamp_ns >= f.header.stamp_ns;
}

namespace {
/// Unicycle (Euler, §2) step of an odometry-frame pose: the bridge's own integration.
core::Pose2 advance(const core::Pose2& p, double v, double w, double T) {
  return {p.x + T * v * std::cos(p.theta), p.y + T * v * std::sin(p.theta), p.theta + T * w};
}
/// Sub-steps of a control over T: one per nominal odometry period `step` (one if T ≤ 1.5 step).
int substeps(double T, double step) {
  if (step <= 0) return 1;
  return T > 1.5 * step ? std::clamp(static_cast<int>(std::ceil(T / step - 1e-6)), 1, 10000) : 1;
}
/// The odometry-frame pose after (v, ω) for T, integrated exactly as the filter is predicted.
core::Pose2 advance_substepped(core::Pose2 p, double v, double w, double T, double step) {
  const int n = substeps(T, step);
  for (int i = 0; i < n; ++i) p = advance(p, v, w, T / n);
  return p;
}
}  // namespace

void SlamPipeline::predict_to(core::TimeNs t, bool extrapolate, bool& extrapolated) {
  extrapolated = false;
  if (!odom_cursor_) return;
  // One control per nominal odometry period: a long interval (lost samples, extrapolation) is
  // sub-stepped, so the Euler integration follows the arc and Q grows linearly with its length
  // (a random walk), as it would have with every sample received.
  auto apply = [&](double v, double w, double T, const Eigen::Matrix2d& M) {
    if (T <= 0) return;
    const int n = substeps(T, nominal_dt_);
    Control u;
    u.v = v;
    u.w = w;
    u.dt = T / n;
    u.M = M;
    for (int i = 0; i < n; ++i) filter_->predict(u);
  };
  auto segment_velocity = [&](const OdomSample& a, const OdomSample& b, double& v, double& w) {
    const double T = core::to_seconds(b.stamp_ns - a.stamp_ns);
    const core::Pose2 d = core::Pose2::between(a.pose, b.pose);
    // Arc length from the chord of a constant-curvature motion: |Δ| / sinc(Δθ/2).
    const double half = 0.5 * d.theta;
    const double sinc = std::abs(half) < 1e-6 ? 1.0 - half * half / 6.0 : std::sin(half) / half;
    const double arc = std::hypot(d.x, d.y) / std::max(sinc, 1e-3);
    v = (d.x >= 0 ? arc : -arc) / T;
    w = d.theta / T;
    return T;
  };
  // Whole odometry intervals up to t.
  while (!odom_.empty() && odom_.front().stamp_ns <= t) {
    const OdomSample b = odom_.front();
    odom_.pop_front();
    double v = 0, w = 0;
    const double T = segment_velocity(*odom_cursor_, b, v, w);
    // The sample period is learned from real samples only: after a frame split the interval to the
    // next sample is a fraction of it (10 Hz odometry at the camera rate learned 4 ms and then took
    // every interval for a gap).
    const double Ts = core::to_seconds(b.stamp_ns - last_sample_ns_);
    const bool gap = nominal_dt_ > 0 && Ts > 3.0 * nominal_dt_;
    if (nominal_dt_ <= 0) {
      nominal_dt_ = Ts;
    } else if (Ts > 0.5 * nominal_dt_ && Ts < 1.5 * nominal_dt_) {
      nominal_dt_ = 0.9 * nominal_dt_ + 0.1 * Ts;
    }
    last_sample_ns_ = b.stamp_ns;
    if (gap) {
      // Lost samples or a restart from a checkpoint: only the dead-reckoned relative pose over the gap
      // is known, and a constant-curvature arc reproduces it only if the robot drove one (through a
      // corner followed by a straight it misses the endpoint by a good part of the turn radius).
      // Rotate toward the chord, drive it, rotate to the final heading: exact for any path, with the
      // time (hence Q) shared in proportion to each part (1 rad weighs like 1 m).
      ++counters_.odometry_gaps;
      const core::Pose2 d = core::Pose2::between(odom_cursor_->pose, b.pose);
      const double chord = std::hypot(d.x, d.y);
      double phi1 = chord > 1e-9 ? std::atan2(d.y, d.x) : 0.0;
      double dist = chord;
      if (phi1 > 0.5 * M_PI) {  // the chord points backwards: reverse along it
        phi1 -= M_PI;
        dist = -chord;
      } else if (phi1 < -0.5 * M_PI) {
        phi1 += M_PI;
        dist = -chord;
      }
      const double phi2 = core::wrap_angle(d.theta - phi1);
      const double weight = std::abs(phi1) + std::abs(phi2) + chord;
      if (weight < 1e-12) {
        apply(0.0, 0.0, T, b.M);
      } else {
        const double T1 = T * std::abs(phi1) / weight, T2 = T * chord / weight, T3 = T - T1 - T2;
        if (T1 > 0) apply(0.0, phi1 / T1, T1, b.M);
        if (T2 > 0) apply(dist / T2, 0.0, T2, b.M);
        if (T3 > 0) apply(0.0, phi2 / T3, T3, b.M);
      }
    } else {
      apply(v, w, T, b.M);
    }
    last_v_ = v;
    last_w_ = w;
    last_M_ = b.M;
    odom_cursor_ = b;
  }
  if (odom_cursor_->stamp_ns >= t) return;
  const double T = core::to_seconds(t - odom_cursor_->stamp_ns);
  if (!odom_.empty()) {
    // Split the interval that contains t.
    double v = 0, w = 0;
    segment_velocity(*odom_cursor_, odom_.front(), v, w);
    apply(v, w, T, odom_.front().M);
    odom_cursor_ = OdomSample{t, advance_substepped(odom_cursor_->pose, v, w, T, nominal_dt_), odom_.front().M};
    return;
  }
  if (!extrapolate) return;
  // No odometry reaches t: extrapolate the last velocity (the next real sample corrects it, since its
  // dead-reckoned pose is differenced against this extrapolated cursor).
  apply(last_v_, last_w_, T, last_M_ * 4.0);
  odom_cursor_ = OdomSample{t, advance_substepped(odom_cursor_->pose, last_v_, last_w_, T, nominal_dt_), last_M_};
  extrapolated = true;
}

std::vector<Observation> SlamPipeline::observations(const core::FeatureFrame& f, std::size_t& candidates, std::size_t& loops) {
  struct Cand {
    const core::Feature* feat;
    std::uint64_t id;
    bool known;
    bool loop;
    bool archived;  ///< an archived landmark: reactivated only when it is used
  };
  std::vector<Cand> known, fresh;
  const bool mono = opt_.observation == SlamPipelineOptions::ObservationKind::kMonoPixel;
  for (const auto& feat : f.features) {
    if (feat.track_id == 0) continue;
    if (opt_.skip_dynamic && feat.dynamic) continue;
    if (mono) {
      if (!std::isfinite(feat.u) || !std::isfinite(feat.v)) continue;
    } else if (!feat.has_point || !feat.point_B.allFinite() || feat.point_B.norm() > opt_.max_range_m) {
      continue;
    }
    const std::uint64_t id = landmark_of(feat.track_id);
    const bool loop = id != feat.track_id;
    if (loop) alias_seen_[feat.track_id] = counters_.frames;
    if (filter_->has_landmark(id)) {
      known.push_back({&feat, id, true, loop, false});
      continue;
    }
    if (archive_.count(id)) {  // brought back only if it is among the observations used (below)
      // A place match is a loop closure: reinserted. Its own track returning restarts it (by default).
      if (loop || opt_.same_track_return == SlamPipelineOptions::SameTrackReturn::kReinsert) {
        known.push_back({&feat, id, true, loop, true});
      } else {
        fresh.push_back({&feat, id, false, false, true});  // restarted from this observation
      }
      continue;
    }
    if (loop) continue;  // aliased to a landmark this filter does not have
    auto& seen = pending_[feat.track_id];
    seen = std::max<std::uint32_t>(seen + 1, feat.track_length);
    if (seen >= opt_.min_track_length) fresh.push_back({&feat, id, false, false, false});
  }
  candidates = known.size() + fresh.size();
  // Known landmarks first (they correct the pose), loop closures before the rest; then new landmarks
  // from the longest tracks.
  std::stable_sort(known.begin(), known.end(), [](const Cand& a, const Cand& b) {
    if (a.loop != b.loop) return a.loop;
    return a.feat->track_length > b.feat->track_length;
  });
  std::stable_sort(fresh.begin(), fresh.end(), [](const Cand& a, const Cand& b) {
    if (a.feat->track_length != b.feat->track_length) return a.feat->track_length > b.feat->track_length;
    return a.feat->response > b.feat->response;
  });
  std::vector<Observation> out;
  loops = 0;
  const bool track_visual = opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel || opt_.visual_fallback;
  auto push = [&](const Cand& c) {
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
  };
  // Archived landmarks come back into the filter only when they are observed: reactivating every
  // archived landmark a frame sees (also beyond max_observations) filled the window with landmarks
  // that were then not updated but counted as seen, and the EKF's state grew to 4x the window on the
  // demo's second lap (647 landmarks, 100-300 ms per frame).
  double scale = 1.0;  // reinsert_intersection: the landmarks coming back in this frame and the recent ones
  if (opt_.reinsert_intersection) {
    std::size_t n = 0;
    for (std::size_t k = 0; k < known.size() && k < opt_.max_observations; ++k) n += known[k].archived;
    while (!recent_returns_.empty() && recent_returns_.front().first + opt_.reinsert_window_frames <= counters_.frames)
      recent_returns_.pop_front();
    std::size_t earlier = 0;
    for (const auto& [frame, count] : recent_returns_) earlier += count;
    if (n > 0) recent_returns_.emplace_back(counters_.frames, n);
    scale = std::max<double>(1.0, static_cast<double>(n + earlier));
  }
  for (const auto& c : known) {
    if (out.size() >= opt_.max_observations) break;
    if (c.archived && !filter_->has_landmark(c.id) && !reactivate(c.id, scale)) continue;
    push(c);
  }
  std::size_t added = 0;
  for (const auto& c : fresh) {
    if (out.size() >= opt_.max_observations || added >= opt_.max_new_landmarks) break;
    if (c.archived) {
      // Its archived estimate gives way to the new initialization (the map keeps the id).
      archive_.erase(c.id);
      ++counters_.restarted;
    }
    push(c);
    pending_.erase(c.feat->track_id);
    ++added;
  }
  // Forget pending tracks this frame did not continue: a track the front-end lost does not come back,
  // and one that does carries its length (track_length) anyway. Keeps the table (and checkpoints) at
  // the size of one frame instead of every short track ever seen.
  std::unordered_set<std::uint64_t> in_frame;
  in_frame.reserve(f.features.size());
  for (const auto& x : f.features) in_frame.insert(x.track_id);
  for (auto it = pending_.begin(); it != pending_.end();) it = in_frame.count(it->first) ? std::next(it) : pending_.erase(it);
  expire_aliases();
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
  if (wheel && (!opt_.visual_fallback || wheel_covers(f))) {
    predict_to(f.header.stamp_ns, extrapolate, r.extrapolated);
    if (r.extrapolated) ++counters_.extrapolated;
    obs = observations(f, r.candidates, r.loop_observations);
  } else {
    // The observations first: the visual motion must not use the tracks they update with.
    obs = observations(f, r.candidates, r.loop_observations);
    if (wheel) ++counters_.visual_fallback;
    predict_visual(f, r);
    if (wheel) reanchor_wheel(f.header.stamp_ns);
  }
  if (opt_.landmark_drift > 0 || !returned_.empty()) apply_landmark_drift(obs);
  returned_.clear();
  r.report = filter_->update(obs);
  // §4.2: inverse-depth landmarks that have become linear enough continue as XYZ points.
  if (convert_landmarks_) r.converted = convert_landmarks_(*filter_);
  manage_window(r.report);
  for (const auto& feat : f.features) {  // a descriptor of every landmark this frame updated or created
    const auto id = landmark_of(feat.track_id);
    if (feat.track_id != 0 && filter_->has_landmark(id)) descriptors_.offer(id, feat.descriptor);
  }
  if (!wheel || opt_.visual_fallback) remember_points(f);
  if (opt_.odometry == SlamPipelineOptions::OdometrySource::kNone && last_frame_stamp_ns_ != kNoFrame) {
    // Constant velocity: the next prediction continues the estimated motion of this interval.
    const double T = core::to_seconds(f.header.stamp_ns - last_frame_stamp_ns_);
    const core::Pose2 d = core::Pose2::between(last_frame_pose_, filter_->pose());
    if (T > 0) {
      last_v_ = d.x / T;
      last_vy_ = d.y / T;
      last_w_ = core::wrap_angle(d.theta) / T;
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
      if (filter_->has_landmark(id) || archive_.count(id)) continue;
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
    const int n = std::max(1, opt_.visual_substeps);
    for (int i = 0; i < n; ++i) {
      const double c = std::cos(guess.theta), sn = std::sin(guess.theta);
      guess = {guess.x + T / n * (last_v_ * c - last_vy_ * sn), guess.y + T / n * (last_v_ * sn + last_vy_ * c),
               guess.theta + T / n * last_w_};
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
      last_v_ = v;
      last_vy_ = vy;
      last_w_ = w;
      last_M_ = M;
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
  apply_control(last_v_, last_w_, T, M, opt_.visual_substeps, last_vy_, M(0, 0));
  ++counters_.constant_velocity;
  r.motion = "constant_velocity";
}

bool SlamPipeline::wheel_covers(const core::FeatureFrame& f) const {
  return wheel_anchored_ && ready(f) && !in_odometry_gap(f.header.stamp_ns);
}

void SlamPipeline::reanchor_wheel(core::TimeNs t) {
  // The samples that bracket t (the last at or before it, the first after it), if no gap lies between.
  std::optional<OdomSample> a;
  while (!odom_.empty() && odom_.front().stamp_ns <= t) {
    a = odom_.front();
    odom_.pop_front();
  }
  if (!a && odom_cursor_ && wheel_anchored_ && odom_cursor_->stamp_ns <= t) a = odom_cursor_;
  const double gap_s = 3.0 * (nominal_dt_ > 0 ? nominal_dt_ : 0.1);
  if (a && !odom_.empty() && core::to_seconds(odom_.front().stamp_ns - a->stamp_ns) <= gap_s) {
    const OdomSample& b = odom_.front();
    const double s = static_cast<double>(t - a->stamp_ns) / static_cast<double>(b.stamp_ns - a->stamp_ns);
    const core::Pose2 d = core::Pose2::between(a->pose, b.pose);
    const core::Pose2 p = a->pose * core::Pose2(s * d.x, s * d.y, s * d.theta);
    odom_cursor_ = OdomSample{t, p, b.M};
    last_sample_ns_ = a->stamp_ns;
    wheel_anchored_ = true;
    return;
  }
  if (a && a->stamp_ns == t) {
    odom_cursor_ = OdomSample{t, a->pose, a->M};
    last_sample_ns_ = t;
    wheel_anchored_ = true;
    return;
  }
  // Not covered (yet): the next frames stay visual until the odometry brackets one of them.
  if (odom_cursor_) odom_cursor_->stamp_ns = t;
  wheel_anchored_ = false;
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
         (ready(p.frame) && in_odometry_gap(p.frame.header.stamp_ns)))) {
      // The wheel odometry does not cover it (dropped out, or a gap): the visual motion does.
      out.push_back(process(p.frame, false));
      frames_.pop_front();
      continue;
    }
    if (!ready(p.frame)) {
      const core::TimeNs waited = now_ns - p.queued_ns;
      if (waited < opt_.max_odometry_wait_ns || !odom_cursor_) break;
      // Extrapolate only a short way: a frame far beyond the odometry (the odometry link is down, or a
      // restarted estimator has not received any yet) waits for it, up to max_frame_wait_ns.
      if (p.frame.header.stamp_ns - odom_cursor_->stamp_ns > opt_.max_extrapolation_ns) {
        if (waited < opt_.max_frame_wait_ns) break;
        ++counters_.frames_dropped_no_odometry;
        frames_.pop_front();
        continue;
      }
    } else if (in_odometry_gap(p.frame.header.stamp_ns)) {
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

bool SlamPipeline::in_odometry_gap(core::TimeNs t) const {
  if (!odom_cursor_ || odom_cursor_->stamp_ns >= t) return false;
  double nominal = nominal_dt_;
  if (nominal <= 0) {  // not learned yet: the smallest interval queued
    core::TimeNs prev = last_sample_ns_;
    for (const auto& s : odom_) {
      const double dt = core::to_seconds(s.stamp_ns - prev);
      if (dt > 0 && (nominal <= 0 || dt < nominal)) nominal = dt;
      prev = s.stamp_ns;
    }
    if (nominal <= 0) return false;
  }
  core::TimeNs before = last_sample_ns_;
  for (const auto& s : odom_) {
    if (s.stamp_ns >= t) return core::to_seconds(s.stamp_ns - before) > 3.0 * nominal;
    before = s.stamp_ns;
  }
  return false;
}

std::vector<FrameResult> SlamPipeline::flush() {
  std::vector<FrameResult> out;
  if (!initialized_) return out;
  const bool any_motion = opt_.odometry != SlamPipelineOptions::OdometrySource::kWheel || opt_.visual_fallback;
  while (!frames_.empty()) {
    if (odom_cursor_ || any_motion) out.push_back(process(frames_.front().frame, true));
    frames_.pop_front();
  }
  return out;
}

std::size_t SlamPipeline::add_place_match(const core::PlaceMatch& match) {
  ++counters_.place_matches;
  std::size_t added = 0;
  for (const auto& c : match.correspondences) {
    if (c.track_id == 0 || c.track_id == c.landmark_id) continue;
    // Chains collapse: the old landmark may itself be an alias of an older one.
    const std::uint64_t target = landmark_of(c.landmark_id);
    if (!filter_->has_landmark(target) && !archive_.count(target)) continue;
    auto [it, inserted] = alias_.emplace(c.track_id, target);
    alias_seen_[c.track_id] = counters_.frames;
    if (!inserted) {
      if (it->second == target) continue;
      it->second = target;
    }
    pending_.erase(c.track_id);
    ++added;
  }
  counters_.aliases += added;
  return added;
}

void SlamPipeline::apply_landmark_drift(const std::vector<Observation>& obs) {
  const double th = filter_->pose().theta, c = std::cos(th), s = std::sin(th);
  Eigen::Matrix3d Rz;
  Rz << c, -s, 0, s, c, 0, 0, 0, 1;
  for (const auto& o : obs) {
    if (o.R.rows() != 3) continue;  // stereo points (XYZ landmarks) only
    if (returned_.count(o.landmark_id)) {
      if (opt_.reinsert_inflation > 0)
        filter_->add_landmark_noise(o.landmark_id, opt_.reinsert_inflation * (Rz * o.R * Rz.transpose()));
      continue;
    }
    if (!(opt_.landmark_drift > 0)) continue;
    const auto it = last_seen_.find(o.landmark_id);
    if (it == last_seen_.end() || !filter_->has_landmark(o.landmark_id)) continue;
    const double frames = static_cast<double>(counters_.frames - it->second);
    if (!(frames > 0)) continue;
    filter_->add_landmark_noise(o.landmark_id, opt_.landmark_drift * frames * (Rz * o.R * Rz.transpose()));
  }
}

bool SlamPipeline::reactivate(std::uint64_t id, double scale) {
  auto it = archive_.find(id);
  if (it == archive_.end()) return false;
  LandmarkEstimate est = it->second;
  est.covariance *= scale;
  if (!filter_->insert_landmark(est)) return false;
  archive_.erase(it);
  last_seen_[id] = counters_.frames;
  returned_.insert(id);
  ++counters_.reactivated;
  return true;
}

void SlamPipeline::manage_window(const UpdateReport& report) {
  for (auto id : report.associated_ids)
    if (id != 0) last_seen_[id] = counters_.frames;
  if (opt_.max_active_landmarks == 0 || !filter_->supports_archiving()) return;
  if (filter_->num_landmarks() <= opt_.max_active_landmarks) return;
  // The least recently observed landmarks not seen for archive_unseen_frames leave first, down to 80 %
  // of the bound (so this O(n²) step runs rarely).
  // Above 1.5x the bound the rule gives way: the least recently observed of those this frame did not
  // observe leave too (a loop closure can bring back more landmarks than leave in 10 frames).
  const bool hard = filter_->num_landmarks() > opt_.max_active_landmarks * 3 / 2;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> candidates;  // (last seen, id)
  for (auto id : filter_->landmark_ids()) {
    const std::uint64_t seen = last_seen_.count(id) ? last_seen_[id] : 0;
    if (counters_.frames >= seen + opt_.archive_unseen_frames || (hard && seen < counters_.frames)) candidates.emplace_back(seen, id);
  }
  std::sort(candidates.begin(), candidates.end());
  const std::size_t target = opt_.max_active_landmarks * 4 / 5;
  std::vector<std::uint64_t> out;
  std::vector<LandmarkEstimate> archived;
  for (const auto& [seen, id] : candidates) {
    if (filter_->num_landmarks() - out.size() <= target) break;
    if (auto est = filter_->landmark(id)) {
      archived.push_back(*est);
      out.push_back(id);
    }
  }
  const std::size_t removed = filter_->remove_landmarks(out);
  for (auto id : out) last_seen_.erase(id);
  for (const auto& est : archived)
    if (!filter_->has_landmark(est.id)) archive(est);
  counters_.archived += removed;
}

void SlamPipeline::archive(const LandmarkEstimate& est) {
  if (opt_.merge_radius_m > 0 && est.kind == LandmarkKind::kPoint3 && est.mean.size() == 3) {
    const Eigen::Vector3d p = est.mean.head<3>();
    const Eigen::Matrix3d P = est.covariance.topLeftCorner<3, 3>();
    const double r2 = opt_.merge_radius_m * opt_.merge_radius_m;
    auto best = archive_.end();
    double best_d2 = opt_.merge_chi2;
    for (auto it = archive_.begin(); it != archive_.end(); ++it) {
      const LandmarkEstimate& a = it->second;
      if (a.kind != LandmarkKind::kPoint3 || a.mean.size() != 3) continue;
      const Eigen::Vector3d d = a.mean.head<3>() - p;
      if (d.squaredNorm() > r2) continue;
      const Eigen::Matrix3d S = P + a.covariance.topLeftCorner<3, 3>();
      Eigen::LLT<Eigen::Matrix3d> llt(S);
      if (llt.info() != Eigen::Success) continue;
      const double d2 = d.dot(llt.solve(d));
      if (d2 < best_d2) {
        best_d2 = d2;
        best = it;
      }
    }
    if (best != archive_.end()) {
      const LandmarkEstimate& a = best->second;
      LandmarkEstimate fused = est.covariance.trace() < a.covariance.trace() ? est : a;
      fused.id = std::min(est.id, a.id);
      fused.observations = est.observations + a.observations;
      fused.active = false;
      const std::uint64_t gone = fused.id == est.id ? a.id : est.id;
      archive_.erase(best);
      archive_[fused.id] = fused;
      for (auto& [track, target] : alias_)
        if (target == gone) target = fused.id;
      ++counters_.merged;
      return;
    }
  }
  if (est.observations < opt_.archive_min_observations) {
    // Culled: aliases to it are forgotten, so their tracks may start landmarks of their own.
    for (auto it = alias_.begin(); it != alias_.end();) {
      if (it->second == est.id) {
        alias_seen_.erase(it->first);
        it = alias_.erase(it);
      } else {
        ++it;
      }
    }
    ++counters_.culled;
    return;
  }
  archive_[est.id] = est;
}

void SlamPipeline::expire_aliases() {
  for (auto it = alias_seen_.begin(); it != alias_seen_.end();) {
    if (counters_.frames > it->second + opt_.alias_unseen_frames) {
      alias_.erase(it->first);
      it = alias_seen_.erase(it);
      ++counters_.aliases_expired;
    } else {
      ++it;
    }
  }
}

std::vector<LandmarkEstimate> SlamPipeline::map() const {
  auto out = filter_->landmarks();
  for (const auto& [id, est] : archive_) out.push_back(est);
  return out;
}

std::uint64_t SlamPipeline::landmark_of(std::uint64_t track_id) const {
  auto it = alias_.find(track_id);
  return it == alias_.end() ? track_id : it->second;
}

SlamPipeline::State SlamPipeline::state() const {
  State s;
  s.initialized = initialized_;
  s.has_cursor = odom_cursor_.has_value();
  if (odom_cursor_) {
    s.cursor_stamp_ns = odom_cursor_->stamp_ns;
    s.cursor_pose = odom_cursor_->pose;
  }
  s.last_v = last_v_;
  s.last_w = last_w_;
  s.last_frame_stamp_ns = last_frame_stamp_ns_;
  s.aliases.assign(alias_.begin(), alias_.end());
  s.pending_tracks.assign(pending_.begin(), pending_.end());
  for (const auto& [id, est] : archive_) s.archive.push_back(est);
  s.last_seen.assign(last_seen_.begin(), last_seen_.end());
  std::sort(s.last_seen.begin(), s.last_seen.end());
  s.nominal_dt = nominal_dt_;
  s.frames = counters_.frames;
  s.last_M = last_M_;
  return s;
}

void SlamPipeline::restore(const State& s) {
  initialized_ = s.initialized;
  odom_.clear();
  frames_.clear();
  odom_cursor_.reset();
  last_M_ = s.last_M;
  if (s.has_cursor) odom_cursor_ = OdomSample{s.cursor_stamp_ns, s.cursor_pose, last_M_};
  last_sample_ns_ = s.has_cursor ? s.cursor_stamp_ns : 0;
  last_v_ = s.last_v;
  last_w_ = s.last_w;
  last_frame_stamp_ns_ = s.last_frame_stamp_ns;
  alias_ = {s.aliases.begin(), s.aliases.end()};
  alias_seen_.clear();
  for (const auto& [track, target] : s.aliases) alias_seen_[track] = s.frames;
  pending_ = {s.pending_tracks.begin(), s.pending_tracks.end()};
  archive_.clear();
  for (const auto& est : s.archive) archive_[est.id] = est;
  last_seen_ = {s.last_seen.begin(), s.last_seen.end()};
  nominal_dt_ = s.nominal_dt;
  counters_.frames = s.frames;  // last_seen is measured in frames: the clock continues
  descriptors_.clear();         // a checkpoint brings them in its own section
  // The visual motion restarts from the next two frames (constant velocity in between).
  prev_points_.clear();
  used_tracks_.clear();
  wheel_anchored_ = true;
}

}  // namespace dvslam::estimation
