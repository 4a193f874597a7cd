#include "dvslam/feature_frontend/feature_frontend.hpp"

#include <condition_variable>
#include <map>
#include <mutex>

#include "dvslam/estimation/visual_odometry.hpp"
#include "dvslam/service/camera_info.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/vision/image.hpp"

namespace dvslam::feature_frontend {
namespace tp = transport::topics;

void Options::load(core::ConfigNode& n) {
  n.get("calibration", calibration);
  n.get("T_B_L", T_B_L);
  n.get("T_B_L_world", T_B_L_world);
  n.get("queue_depth", queue_depth, core::Range{1, 1000});
  n.get("pair_timeout_s", pair_timeout_s, core::Range{0.01, 60});
  n.get("odometry_history_s", odometry_history_s, core::Range{0.1, 3600});
  n.get("max_odometry_wait_s", max_odometry_wait_s, core::Range{0.0, 5.0});
  n.get("frontend_config", frontend_config);
  n.get("features_topic", features_topic);
  n.get("T_B_L_from", T_B_L_from, {"config", "camera"});
  n.get("motion_prior", motion_prior, {"auto", "odometry", "visual"});
  n.get("publish_visual_odom", publish_visual_odom);
  n.get("mono", mono);
  auto vn = n.child("visual");
  visual.load(vn);
  if (auto why = tp::check_name(features_topic); !why.empty()) n.fail("features_topic", why);
  auto f = n.child("frontend");
  frontend.load(f);
  if (!T_B_L.empty() && T_B_L.size() != 12)
    n.fail("T_B_L", "expected 12 numbers (row-major 3x4), got " + std::to_string(T_B_L.size()));
}

void OdometryHistory::add(core::TimeNs t, const core::Pose2& p, double keep_s) {
  if (!poses_.empty() && t <= poses_.back().first) return;
  poses_.emplace_back(t, p);
  while (!poses_.empty() && core::to_seconds(t - poses_.front().first) > keep_s) poses_.pop_front();
}

PriorChoice choose_prior(const std::string& mode, bool covered, bool first) {
  if (mode == "visual") return PriorChoice::kPredicted;
  if (covered) return PriorChoice::kOdometry;
  if (mode == "auto" && !first) return PriorChoice::kPredicted;
  return PriorChoice::kIdentity;
}

bool waits_for_odometry(const std::string& mode, std::optional<core::TimeNs> newest, core::TimeNs pair_stamp, double dropout_s) {
  if (mode == "visual") return false;
  if (mode == "odometry") return true;
  return newest && core::to_seconds(pair_stamp - *newest) <= dropout_s;
}

namespace {
/// rt/dvslam/visual_odom: the frames' visual odometry (counted visual_odom_failed where a motion failed).
struct VisualOdometryOut {
  VisualOdometryOut(transport::Participant& p, const estimation::VisualMotionOptions& o)
      : pub(p, tp::kVisualOdometry, tp::qos::kOdometry), vo(o) {}
  void add(const core::FeatureFrame& f, transport::ServiceCounters& counters) {
    const std::uint64_t failed = vo.failures();
    if (auto o = vo.add(f)) pub.publish(*o);
    if (vo.failures() > failed) counters.count("visual_odom_failed");
  }
  transport::Publisher<core::Odometry> pub;
  estimation::VisualOdometry vo;
};

/// The camera's latched mounting (rt/dvslam/camera/extrinsics) into `target`, under `m`, notifying `cv`.
std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> subscribe_extrinsics(transport::Participant& p, std::mutex& m,
                                                                                             std::condition_variable& cv,
                                                                                             std::optional<core::Isometry3>& target) {
  transport::SubscriberOptions latched;
  latched.check_stamp_order = false;
  return std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
      p, tp::kCameraExtrinsics, tp::qos::kCameraInfo, nullptr,
      [&m, &cv, &target](core::PoseWithCovarianceStamped&& msg, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(m);
        target = core::make_isometry(msg.position, msg.orientation);
        cv.notify_all();
      },
      latched);
}

/// Monocular with camera_info: the left camera's info as its own rectified partner at a nominal 1 m
/// baseline (the stereo calibration type needs a right camera; nothing monocular uses it).
core::CameraInfo mono_partner(const core::CameraInfo& left) {
  core::CameraInfo right = left;
  right.p[3] = -right.p[0] * 1.0;
  return right;
}

/// The front-end on one pair with the chosen prior (counted: visual_prior, no_odometry_prediction).
core::Result<core::FeatureFrame> process_pair(vision::StereoFrontend& fe, PriorChoice prior, const cv::Mat& left, const cv::Mat& right,
                                              core::TimeNs stamp, const std::optional<core::Pose2>& prev_pose,
                                              const std::optional<core::Pose2>& cur_pose, bool has_prev, transport::ServiceCounters& counters) {
  if (right.empty()) {  // monocular: the odometry's prediction or none
    core::Isometry3 T_prev_curr = core::Isometry3::Identity();
    if (prior == PriorChoice::kOdometry) T_prev_curr = core::to_isometry(core::Pose2::between(*prev_pose, *cur_pose));
    else if (has_prev) counters.count("no_odometry_prediction");
    return fe.process_mono(left, stamp, T_prev_curr);
  }
  if (prior == PriorChoice::kPredicted) {
    counters.count("visual_prior");
    return fe.process_predicted(left, right, stamp);
  }
  core::Isometry3 T_prev_curr = core::Isometry3::Identity();
  if (prior == PriorChoice::kOdometry) T_prev_curr = core::to_isometry(core::Pose2::between(*prev_pose, *cur_pose));
  else if (has_prev) counters.count("no_odometry_prediction");
  return fe.process(left, right, stamp, T_prev_curr);
}
}  // namespace

bool pair_ready(std::size_t complete_pairs, int queue_depth, core::TimeNs pair_stamp, core::TimeNs arrived_ns,
                std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns, double max_wait_s) {
  if (complete_pairs > static_cast<std::size_t>(queue_depth)) return true;
  if (newest_odometry && *newest_odometry >= pair_stamp) return true;
  return core::to_seconds(now_ns - arrived_ns) >= max_wait_s;
}

std::optional<core::Pose2> OdometryHistory::at(core::TimeNs t) const {
  if (poses_.empty() || t < poses_.front().first) return std::nullopt;
  if (t >= poses_.back().first) {
    // Slightly ahead of the newest sample: hold it (the prediction only needs to be close).
    if (core::to_seconds(t - poses_.back().first) > 0.2) return std::nullopt;
    return poses_.back().second;
  }
  auto it =
      std::lower_bound(poses_.begin(), poses_.end(), t, [](const auto& a, core::TimeNs s) { return a.first < s; });
  if (it->first == t) return it->second;  // exact stamp (also the very first sample)
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double f = static_cast<double>(t - a.first) / static_cast<double>(b.first - a.first);
  return core::Pose2(a.second.x + f * (b.second.x - a.second.x), a.second.y + f * (b.second.y - a.second.y),
                     a.second.theta + f * core::wrap_angle(b.second.theta - a.second.theta));
}

FeatureFrontend::FeatureFrontend(const Options& opt, service::Context& ctx) : opt_(opt) {
  if (!opt_.frontend_config.empty())
    opt_.frontend = vision::StereoFrontendOptions::from_file(ctx.resolve(opt_.frontend_config));
  if (opt_.calibration != "camera_info" && opt_.calibration.rfind("world:", 0) != 0)
    opt_.calibration = ctx.resolve(opt_.calibration);
}

namespace {
core::Isometry3 matrix34(const std::vector<double>& v) {
  core::Isometry3 T = core::Isometry3::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
    T.translation()(r) = v[static_cast<std::size_t>(r * 4 + 3)];
  }
  return T;
}
}  // namespace

std::uint64_t StreamGapCounter::missing(core::TimeNs stamp_ns) {
  if (!has_last_) {
    has_last_ = true;
    last_ = stamp_ns;
    return 0;
  }
  if (stamp_ns <= last_) return 0;
  const core::TimeNs dt = stamp_ns - last_;
  last_ = stamp_ns;
  if (period_ == 0 || dt < period_) period_ = dt;
  const double n = static_cast<double>(dt) / static_cast<double>(period_);
  return n > 1.5 ? static_cast<std::uint64_t>(std::llround(n)) - 1 : 0;
}

int FeatureFrontend::run(service::Context& ctx) {
  std::mutex m;
  std::condition_variable cv;
  struct Pending {
    core::Image image;
    core::TimeNs capture_wall_ns;
    core::TimeNs arrived_ns;
  };
  std::map<core::TimeNs, Pending> lefts, rights;
  std::optional<core::CameraInfo> info_left, info_right;
  OdometryHistory odom;
  StreamGapCounter left_gaps;  // left images that never arrived (counted as dropped.lost_in_transit)
  auto on_image = [&](bool left) {
    return [&, left](core::Image&& img, const transport::SampleMeta& meta) {
      std::lock_guard<std::mutex> lock(m);
      if (left)
        if (const auto n = left_gaps.missing(img.header.stamp_ns); n > 0) ctx.counters->dropped("lost_in_transit", n);
      const core::TimeNs stamp = img.header.stamp_ns;
      (left ? lefts : rights)[stamp] = Pending{std::move(img), meta.source_wall_ns, core::steady_now_ns()};
      if (opt_.mono && left) {  // no partner needed: an empty placeholder completes the pair
        Pending none;
        none.capture_wall_ns = meta.source_wall_ns;
        none.arrived_ns = core::steady_now_ns();
        rights[stamp] = std::move(none);
      }
      cv.notify_all();
    };
  };
  transport::Subscriber<core::Image> left_sub(ctx.participant, tp::kLeftImage, tp::qos::kImage, ctx.counters,
                                              on_image(true));
  std::unique_ptr<transport::Subscriber<core::Image>> right_sub;
  if (!opt_.mono)
    right_sub = std::make_unique<transport::Subscriber<core::Image>>(ctx.participant, tp::kRightImage, tp::qos::kImage,
                                                                     ctx.counters, on_image(false));
  transport::SubscriberOptions latched;
  latched.check_stamp_order = false;
  auto on_info = [&](std::optional<core::CameraInfo>& slot) {
    return [&m, &cv, target = &slot](core::CameraInfo&& c, const transport::SampleMeta&) {
      std::lock_guard<std::mutex> lock(m);
      *target = std::move(c);
      cv.notify_all();
    };
  };
  transport::Subscriber<core::CameraInfo> li(ctx.participant, tp::kLeftCameraInfo, tp::qos::kCameraInfo, nullptr,
                                             on_info(info_left), latched);
  transport::Subscriber<core::CameraInfo> ri(ctx.participant, tp::kRightCameraInfo, tp::qos::kCameraInfo, nullptr,
                                             on_info(info_right), latched);
  // motion_prior: visual reads no odometry (a reader without writer is reported: transport.no_writer).
  std::unique_ptr<transport::Subscriber<core::Odometry>> odom_sub;
  if (opt_.motion_prior != "visual")
    odom_sub = std::make_unique<transport::Subscriber<core::Odometry>>(
        ctx.participant, tp::kOdometry, tp::qos::kOdometry, nullptr, [&](core::Odometry&& o, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(m);
          odom.add(o.header.stamp_ns, o.pose2(), opt_.odometry_history_s);
          cv.notify_one();  // a pair may be waiting for this sample
        });
  std::optional<core::Isometry3> camera_T_B_L;  // from the camera's extrinsics (T_B_L_from: camera)
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> extrinsics;
  if (opt_.T_B_L_from == "camera") extrinsics = subscribe_extrinsics(ctx.participant, m, cv, camera_T_B_L);
  transport::Publisher<core::FeatureFrame> pub(ctx.participant, opt_.features_topic, tp::qos::kFeatures);
  std::unique_ptr<VisualOdometryOut> visual_odom;
  if (opt_.publish_visual_odom && !opt_.mono) visual_odom = std::make_unique<VisualOdometryOut>(ctx.participant, opt_.visual);

  // The calibration: from a file or a world right away, from camera_info once both arrived.
  std::unique_ptr<vision::StereoFrontend> frontend;
  auto make_frontend = [&](const vision::StereoCalibration& c) {
    frontend = std::make_unique<vision::StereoFrontend>(opt_.frontend, c);
    const auto& rig = frontend->rig();
    ctx.log->info("calibration from {}: {}x{}, fx {:.1f}, baseline {:.3f} m{}", c.source, rig.left.width,
                  rig.left.height, rig.left.fx, rig.baseline, c.rectified ? " (rectified)" : " (rectifying)");
  };
  core::Isometry3 T_B_L = core::Isometry3::Identity();
  if (!opt_.T_B_L.empty()) {
    T_B_L = matrix34(opt_.T_B_L);
  } else {
    T_B_L = sim::World::load(opt_.T_B_L_world)->rig().T_B_C;
  }
  if (opt_.calibration.rfind("world:", 0) == 0) {
    const auto world = sim::World::load(opt_.calibration.substr(6));
    vision::StereoCalibration c;
    c.left = c.right = world->rig().left;
    c.T_R_L = core::Isometry3::Identity();
    c.T_R_L.translation() = Eigen::Vector3d(-world->rig().baseline, 0, 0);
    c.T_B_L = world->rig().T_B_C;
    c.rectified = true;
    c.source = opt_.calibration;
    make_frontend(c);
  } else if (opt_.calibration != "camera_info") {
    auto c = vision::load_stereo_calibration(opt_.calibration);
    if (!c) throw std::runtime_error("calibration: " + c.error().detail);
    make_frontend(*c);
  }

  // Track ids must stay unique across restarts of this service: offset them by the start time (ns).
  const std::uint64_t id_base = static_cast<std::uint64_t>(core::wall_now_ns());
  std::optional<core::TimeNs> prev_stamp;
  std::uint64_t frames = 0;
  while (!ctx.stop.stop_requested()) {
    Pending L, R;
    std::optional<core::Pose2> prev_pose, cur_pose;
    {
      std::unique_lock<std::mutex> lock(m);
      // Wait only when there is nothing to do: a pair that completed while the last one was being
      // processed must not wait for a notification that already happened (that cost up to 100 ms).
      auto oldest_pair_ready = [&] {
        std::size_t complete = 0;
        std::optional<core::TimeNs> oldest;
        for (const auto& kv : lefts)
          if (rights.count(kv.first)) {
            if (!oldest) oldest = kv.first;
            ++complete;
          }
        if (!oldest) return false;
        const double wait_s = waits_for_odometry(opt_.motion_prior, odom.newest(), *oldest) ? opt_.max_odometry_wait_s : 0.0;
        return pair_ready(complete, opt_.queue_depth, *oldest,
                          std::max(lefts.at(*oldest).arrived_ns, rights.at(*oldest).arrived_ns), odom.newest(),
                          core::steady_now_ns(), wait_s);
      };
      auto calibration_arrived = [&] {
        return info_left && (info_right || opt_.mono) && (opt_.T_B_L_from != "camera" || camera_T_B_L);
      };
      cv.wait_for(lock, std::chrono::milliseconds(20), [&] {
        if (!frontend && calibration_arrived()) return true;
        if (!frontend) return false;
        return oldest_pair_ready();
      });
      if (!frontend && calibration_arrived()) {
        auto c = service::calibration_from_camera_infos(*info_left, opt_.mono ? mono_partner(*info_left) : *info_right,
                                                        camera_T_B_L.value_or(T_B_L));
        if (!c) {
          ctx.counters->rejected("calibration");
          ctx.log->error("unusable camera_info: {}", c.error().detail);
          info_left.reset();
          info_right.reset();
          continue;
        }
        make_frontend(*c);
      }
      // Drop images whose partner never came, then take the oldest complete pair.
      const core::TimeNs now = core::steady_now_ns();
      for (auto* side : {&lefts, &rights}) {
        for (auto it = side->begin(); it != side->end();) {
          const auto* other = side == &lefts ? &rights : &lefts;
          if (!other->count(it->first) && core::to_seconds(now - it->second.arrived_ns) > opt_.pair_timeout_s) {
            ctx.counters->dropped("unpaired");
            it = side->erase(it);
          } else {
            ++it;
          }
        }
      }
      std::vector<core::TimeNs> complete;
      for (const auto& [t, p] : lefts)
        if (rights.count(t)) complete.push_back(t);
      if (complete.empty() || !frontend || !oldest_pair_ready()) continue;
      while (complete.size() > static_cast<std::size_t>(opt_.queue_depth)) {
        lefts.erase(complete.front());
        rights.erase(complete.front());
        complete.erase(complete.begin());
        ctx.counters->dropped("overload");
      }
      const core::TimeNs t = complete.front();
      L = std::move(lefts[t]);
      R = std::move(rights[t]);
      lefts.erase(t);
      rights.erase(t);
      // Anything older than this pair can never be completed now.
      lefts.erase(lefts.begin(), lefts.lower_bound(t));
      rights.erase(rights.begin(), rights.lower_bound(t));
      if (const auto newest = odom.newest(); newest && *newest < t) ctx.counters->count("odometry_late");
      cur_pose = odom.at(t);
      if (prev_stamp) prev_pose = odom.at(*prev_stamp);
    }
    auto lm = vision::to_gray_mat(L.image);
    auto rm = opt_.mono ? core::Result<cv::Mat>(cv::Mat()) : vision::to_gray_mat(R.image);
    if (!lm || !rm) {
      ctx.counters->rejected(lm ? rm.error().kind : lm.error().kind);
      continue;
    }
    const core::TimeNs stamp = L.image.header.stamp_ns;
    if (prev_stamp && stamp <= *prev_stamp) {
      ctx.counters->rejected("out_of_order");
      continue;
    }
    auto frame = process_pair(*frontend, choose_prior(opt_.motion_prior, prev_pose && cur_pose, !prev_stamp), *lm, *rm, stamp,
                              prev_pose, cur_pose, prev_stamp.has_value(), *ctx.counters);
    if (!frame) {
      ctx.counters->rejected(frame.error().kind);
      ctx.log->warn("frame {} rejected: {}", stamp, frame.error().detail);
      continue;
    }
    prev_stamp = stamp;
    for (auto& f : frame->features)
      if (f.track_id != 0) f.track_id += id_base;
    frame->capture_wall_ns = L.capture_wall_ns;
    frame->processed_wall_ns = core::wall_now_ns();
    if (visual_odom) visual_odom->add(*frame, *ctx.counters);
    if (pub.publish(*frame))
      ctx.counters->processed();
    else
      ctx.counters->dropped("publish_failed");
    ctx.counters->latency_ms(static_cast<double>(frame->processed_wall_ns - frame->capture_wall_ns) * 1e-6);
    if (++frames % 100 == 0)
      ctx.log->info("{} frames, {} features in the last ({:.1f} ms)", frames, frame->features.size(),
                    frontend->last_timings().total_ms);
  }
  return 0;
}

}  // namespace dvslam::feature_frontend
