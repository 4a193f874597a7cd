#include "dvslam/feature_frontend/feature_frontend.hpp"

#include <condition_variable>
#include <map>
#include <mutex>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/estimation/visual_odometry.hpp"
#include "dvslam/service/camera_info.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/vision/image.hpp"

namespace dvslam::feature_frontend {
namespace tp = transport::topics;

void Options::load(core::ConfigNode& n) {
  n.get("calibration", calibration);
  n.get("T_B_L", T_B_L);
  if (n.has("T_B_L_world"))
    n.fail("T_B_L_world", "no longer read: the camera publishes its mounting (T_B_L_from: camera, the default), or give T_B_L");
  n.get("queue_depth", queue_depth, core::Range{1, 1000});
  n.get("pair_timeout_s", pair_timeout_s, core::Range{0.01, 60});
  n.get("odometry_history_s", odometry_history_s, core::Range{0.1, 3600});
  n.get("max_odometry_wait_s", max_odometry_wait_s, core::Range{0.0, 5.0});
  n.get("frontend_config", frontend_config);
  n.get("features_topic", features_topic);
  n.get_enum("T_B_L_from", T_B_L_from, {{"camera", MountingSource::kCamera}, {"config", MountingSource::kConfig}});
  n.get_enum("motion_prior", motion_prior, runtime::kMotionPriorNames);
  n.get("publish_visual_odom", publish_visual_odom);
  n.get("mono", mono);
  auto vn = n.child("visual");
  visual.load(vn);
  if (auto why = tp::check_name(features_topic); !why.empty()) n.fail("features_topic", why);
  auto f = n.child("frontend");
  frontend.load(f);
  if (!T_B_L.empty() && T_B_L.size() != 12)
    n.fail("T_B_L", "expected 12 numbers (row-major 3x4), got " + std::to_string(T_B_L.size()));
  if (T_B_L_from == MountingSource::kConfig && T_B_L.empty() && calibration == "camera_info")
    n.fail("T_B_L", "T_B_L_from: config needs the left camera's pose on the robot (12 numbers, row-major 3x4)");
  if (calibration.rfind("world:", 0) == 0)
    n.fail("calibration", "'" + calibration + "': a rendered world's calibration comes from its camera (calibration: camera_info)");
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

core::Isometry3 matrix34(const std::vector<double>& v) {
  core::Isometry3 T = core::Isometry3::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
    T.translation()(r) = v[static_cast<std::size_t>(r * 4 + 3)];
  }
  return T;
}

/// The camera_info topics (and the camera's mounting), under the service's mutex.
struct Calibration {
  std::optional<core::CameraInfo> left, right;
  std::optional<core::Isometry3> camera_T_B_L;  ///< from the camera's extrinsics (T_B_L_from: camera)
};
}  // namespace

FeatureFrontend::FeatureFrontend(const Options& opt, service::Context& ctx) : opt_(opt) {
  if (!opt_.frontend_config.empty())
    opt_.frontend = vision::StereoFrontendOptions::from_file(ctx.resolve(opt_.frontend_config));
  if (opt_.calibration != "camera_info") opt_.calibration = ctx.resolve(opt_.calibration);
}

std::unique_ptr<vision::StereoFrontend> FeatureFrontend::make_frontend(const vision::StereoCalibration& c, service::Context& ctx) const {
  auto fe = std::make_unique<vision::StereoFrontend>(opt_.frontend, c);
  const auto& rig = fe->rig();
  ctx.log->info("calibration from {}: {}x{}, fx {:.1f}, baseline {:.3f} m{}", c.source, rig.left.width, rig.left.height, rig.left.fx,
                rig.baseline, c.rectified ? " (rectified)" : " (rectifying)");
  return fe;
}

std::unique_ptr<vision::StereoFrontend> FeatureFrontend::frontend_from_file(service::Context& ctx) const {
  if (opt_.calibration == "camera_info") return nullptr;
  auto c = datasets::load_stereo_calibration(opt_.calibration);
  if (!c) throw std::runtime_error("calibration: " + c.error().detail);
  return make_frontend(*c, ctx);
}

runtime::PairingPolicy FeatureFrontend::pairing_policy() const {
  return {.mono = opt_.mono, .queue_depth = opt_.queue_depth, .pair_timeout_s = opt_.pair_timeout_s, .motion_prior = opt_.motion_prior,
          .max_odometry_wait_s = opt_.max_odometry_wait_s};
}

namespace {
/// What the subscribers deliver, under one mutex: images into the pairer, odometry into its history,
/// the camera_infos and the camera's mounting; `cv` wakes the loop.
struct Inbox {
  Inbox(const Options& opt, const runtime::PairingPolicy& policy, service::Context& ctx)
      : pairer(policy), odom(runtime::odometry_history_options(opt.odometry_history_s)) {
    auto on_image = [this, &ctx](bool left) {
      return [this, &ctx, left](core::Image&& img, const transport::SampleMeta& meta) {
        std::lock_guard<std::mutex> lock(m);
        if (const auto lost = pairer.add(left, {std::move(img), meta.source_wall_ns, core::steady_now_ns()}); lost > 0)
          ctx.counters->dropped("lost_in_transit", lost);
        cv.notify_all();
      };
    };
    left_sub = std::make_unique<transport::Subscriber<core::Image>>(ctx.participant, tp::kLeftImage, tp::qos::kImage, ctx.counters,
                                                                    on_image(true));
    if (!opt.mono)
      right_sub = std::make_unique<transport::Subscriber<core::Image>>(ctx.participant, tp::kRightImage, tp::qos::kImage, ctx.counters,
                                                                       on_image(false));
    transport::SubscriberOptions latched;
    latched.check_stamp_order = false;
    auto on_info = [this](std::optional<core::CameraInfo>& slot) {
      return [this, target = &slot](core::CameraInfo&& c, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(m);
        *target = std::move(c);
        cv.notify_all();
      };
    };
    left_info = std::make_unique<transport::Subscriber<core::CameraInfo>>(ctx.participant, tp::kLeftCameraInfo, tp::qos::kCameraInfo,
                                                                          nullptr, on_info(infos.left), latched);
    right_info = std::make_unique<transport::Subscriber<core::CameraInfo>>(ctx.participant, tp::kRightCameraInfo, tp::qos::kCameraInfo,
                                                                           nullptr, on_info(infos.right), latched);
    // motion_prior: visual reads no odometry (a reader without writer is reported: transport.no_writer).
    if (opt.motion_prior != runtime::MotionPrior::kVisual)
      odom_sub = std::make_unique<transport::Subscriber<core::Odometry>>(
          ctx.participant, tp::kOdometry, tp::qos::kOdometry, nullptr,
          [this](core::Odometry&& o, const transport::SampleMeta&) {
            std::lock_guard<std::mutex> lock(m);
            odom.add(o.header.stamp_ns, o.pose2());
            cv.notify_one();  // a pair may be waiting for this sample
          });
    if (opt.T_B_L_from == Options::MountingSource::kCamera) extrinsics = subscribe_extrinsics(ctx.participant, m, cv, infos.camera_T_B_L);
  }
  std::mutex m;
  std::condition_variable cv;
  runtime::StereoPairer pairer;
  runtime::OdometryHistory odom;
  Calibration infos;
  std::unique_ptr<transport::Subscriber<core::Image>> left_sub, right_sub;
  std::unique_ptr<transport::Subscriber<core::CameraInfo>> left_info, right_info;
  std::unique_ptr<transport::Subscriber<core::Odometry>> odom_sub;
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> extrinsics;
};
}  // namespace

int FeatureFrontend::run(service::Context& ctx) {
  Inbox in(opt_, pairing_policy(), ctx);
  auto [m, cv, pairer, odom, infos] = std::tie(in.m, in.cv, in.pairer, in.odom, in.infos);
  transport::Publisher<core::FeatureFrame> pub(ctx.participant, opt_.features_topic, tp::qos::kFeatures);
  std::unique_ptr<VisualOdometryOut> visual_odom;
  if (opt_.publish_visual_odom && !opt_.mono) visual_odom = std::make_unique<VisualOdometryOut>(ctx.participant, opt_.visual);

  // The calibration: from a file right away, from camera_info once the infos (and the mounting) arrived.
  std::unique_ptr<vision::StereoFrontend> frontend = frontend_from_file(ctx);
  std::optional<runtime::PairProcessor> processor;
  // Track ids must stay unique across restarts of this service: offset them by the start time (ns).
  const std::uint64_t id_base = static_cast<std::uint64_t>(core::wall_now_ns());
  if (frontend) processor.emplace(*frontend, opt_.motion_prior, opt_.mono, id_base);
  core::RateLimitedLog refusals;
  std::uint64_t frames = 0;
  const core::TimeNs started_ns = core::steady_now_ns();
  bool told_waiting = false;
  while (!ctx.stop.stop_requested()) {
    std::optional<std::pair<runtime::ArrivedImage, runtime::ArrivedImage>> pair;
    runtime::OdometryHistory odom_now;  // a copy: the pair is processed outside the lock
    {
      std::unique_lock<std::mutex> lock(m);
      auto calibration_arrived = [&] {
        return infos.left && (infos.right || opt_.mono) && (opt_.T_B_L_from != Options::MountingSource::kCamera || infos.camera_T_B_L);
      };
      // Wait only when there is nothing to do: a pair that completed while the last one was being
      // processed must not wait for a notification that already happened (that cost up to 100 ms).
      cv.wait_for(lock, std::chrono::milliseconds(20),
                  [&] { return frontend ? pairer.ready(odom.newest(), core::steady_now_ns()) : calibration_arrived(); });
      if (!frontend && calibration_arrived()) {
        const auto T_B_L = opt_.T_B_L_from == Options::MountingSource::kCamera ? *infos.camera_T_B_L : matrix34(opt_.T_B_L);
        auto c = service::calibration_from_camera_infos(*infos.left, opt_.mono ? mono_partner(*infos.left) : *infos.right, T_B_L);
        if (!c) {
          ctx.counters->rejected("calibration");
          ctx.log->error("unusable camera_info: {}", c.error().detail);
          infos.left.reset();
          infos.right.reset();
          continue;
        }
        frontend = make_frontend(*c, ctx);
        processor.emplace(*frontend, opt_.motion_prior, opt_.mono, id_base);
      }
      // Drop images whose partner never came, then take the oldest complete pair.
      const core::TimeNs now = core::steady_now_ns();
      if (!frontend && !told_waiting && core::to_seconds(now - started_ns) > 5.0) {
        told_waiting = true;
        ctx.log->warn("no calibration after 5 s: waiting for {}{}", opt_.mono ? "the left camera_info" : "both camera_infos",
                      opt_.T_B_L_from == Options::MountingSource::kCamera ? " and the camera's mounting on rt/dvslam/camera/extrinsics (a camera that does not "
                                                    "publish one needs T_B_L_from: config and T_B_L)"
                                                  : "");
      }
      if (const auto n = pairer.drop_unpaired(now); n > 0) ctx.counters->dropped("unpaired", n);
      if (!frontend) continue;
      auto taken = pairer.take(odom.newest(), now);
      if (taken.overload > 0) ctx.counters->dropped("overload", taken.overload);
      if (!taken.pair) continue;
      pair = std::move(taken.pair);
      odom_now = odom;
    }
    auto frame = processor->process(pair->first, pair->second, odom_now, *ctx.counters);
    if (!frame) {
      unsigned long long suppressed = 0;
      if (refusals.should_log(frame.error().kind, core::steady_now_ns(), suppressed))
        ctx.log->warn("pair {} refused: {} ({} more of this kind since the last report)", pair->first.image.header.stamp_ns,
                      frame.error().detail, suppressed);
      continue;
    }
    if (visual_odom) visual_odom->add(*frame, *ctx.counters);
    if (pub.publish(*frame))
      ctx.counters->processed();
    else
      ctx.counters->dropped("publish_failed");
    ctx.counters->latency_ms(static_cast<double>(frame->processed_wall_ns - frame->capture_wall_ns) * 1e-6);
    if (++frames % 100 == 0)
      ctx.log->info("{} frames, {} features in the last ({:.1f} ms)", frames, frame->features.size(), frontend->last_timings().total_ms);
  }
  return 0;
}

}  // namespace dvslam::feature_frontend
