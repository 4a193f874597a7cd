#include "dvslam/camera_capture/camera_capture.hpp"

#include <condition_variable>
#include <cstdlib>

#include "dvslam/service/source_clock.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/vision/image.hpp"

namespace dvslam::camera_capture {
namespace tp = transport::topics;

CameraCapture::CameraCapture(const Options& opt, service::Context& ctx) : opt_(opt) {
  // One deployment file for any sequence folder (./dvslam demo --sequence kitti:DIR sets it).
  if (const char* dir = std::getenv("DVSLAM_SEQUENCE_DIR"); dir && *dir && opt_.source == Options::Source::kKitti) opt_.path = dir;
  opt_.path = ctx.resolve(opt_.path);
  opt_.right_path = ctx.resolve(opt_.right_path);
  opt_.calibration = ctx.resolve(opt_.calibration);
}

int CameraCapture::run(service::Context& ctx) {
  auto source = make_source(opt_, ctx);
  transport::Publisher<core::Image> left_pub(ctx.participant, tp::kLeftImage, tp::qos::kImage);
  std::unique_ptr<transport::Publisher<core::Image>> right_pub;
  if (source->stereo()) right_pub = std::make_unique<transport::Publisher<core::Image>>(ctx.participant, tp::kRightImage, tp::qos::kImage);
  transport::Publisher<core::CameraInfo> left_info(ctx.participant, tp::kLeftCameraInfo, tp::qos::kCameraInfo);
  transport::Publisher<core::CameraInfo> right_info(ctx.participant, tp::kRightCameraInfo, tp::qos::kCameraInfo);
  transport::Publisher<core::PoseWithCovarianceStamped> gt_pub(ctx.participant, tp::kGroundTruth, tp::qos::kGroundTruth);
  auto [ci_left, ci_right] = service::camera_infos(source->calibration());
  ci_left.header.frame_id = "camera_left";
  ci_right.header.frame_id = "camera_right";
  left_info.publish(ci_left);  // latched (TRANSIENT_LOCAL): late subscribers get it
  right_info.publish(ci_right);
  std::unique_ptr<transport::Publisher<core::PoseWithCovarianceStamped>> extrinsics;
  if (const auto T_B_C = source->mounting()) {
    extrinsics = std::make_unique<transport::Publisher<core::PoseWithCovarianceStamped>>(ctx.participant, tp::kCameraExtrinsics,
                                                                                          tp::qos::kCameraInfo);
    core::PoseWithCovarianceStamped m;
    m.header = {0, "base_link"};
    m.position = T_B_C->translation();
    m.orientation = Eigen::Quaterniond(T_B_C->linear());
    extrinsics->publish(m);  // latched, like camera_info
  }

  // Consumer pacing: wait until the front-end published the features of the previous frame.
  std::mutex m;
  std::condition_variable cv;
  core::TimeNs last_feature_stamp = -1;
  std::unique_ptr<transport::Subscriber<core::FeatureFrame>> features;
  if (opt_.pace == Options::Pace::kConsumer) {
    transport::SubscriberOptions so;
    so.check_stamp_order = false;
    features = std::make_unique<transport::Subscriber<core::FeatureFrame>>(
        ctx.participant, tp::kFeatures, tp::qos::kFeatures, nullptr,
        [&](core::FeatureFrame&& f, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(m);
          last_feature_stamp = std::max(last_feature_stamp, f.header.stamp_ns);
          cv.notify_all();
        },
        so);
  }
  service::SourceClock clock(opt_.rate, opt_.start_delay_s);
  std::uint64_t published = 0;
  core::TimeNs last_stamp = -1;
  const core::TimeNs skip_late_ns = 1'000'000'000;  // a restarted source resumes at the current time
  while (!ctx.stop.stop_requested()) {
    if (opt_.pace == Options::Pace::kRealtime) {
      if (auto rel = source->next_relative_time()) {
        const core::TimeNs due = clock.epoch_wall_ns() + static_cast<core::TimeNs>(static_cast<double>(*rel) / opt_.rate);
        if (core::wall_now_ns() - due > skip_late_ns) {
          // Far behind schedule (we were restarted, or the machine stalled): drop the frame.
          if (!source->next()) break;
          ctx.counters->dropped("late");
          continue;
        }
        if (!clock.wait_until(*rel, ctx.stop)) break;
      }
    } else if (last_stamp >= 0) {
      std::unique_lock<std::mutex> lock(m);
      if (!cv.wait_for(lock, std::chrono::duration<double>(opt_.consumer_timeout_s), [&] {
            return last_feature_stamp >= last_stamp || ctx.stop.stop_requested();
          }))
        ctx.counters->count("consumer_timeout");
    }
    auto cap = source->next();
    if (!cap) break;
    if (cap->stamp_ns <= last_stamp) {
      ctx.counters->rejected("out_of_order");
      continue;
    }
    last_stamp = cap->stamp_ns;
    const core::Header header{cap->stamp_ns, "camera_left"};
    auto left = vision::to_image(cap->left, header);
    if (!left) {
      ctx.counters->rejected(left.error().kind);
      continue;
    }
    bool ok = left_pub.publish(*left);
    if (right_pub && !cap->right.empty()) {
      auto right = vision::to_image(cap->right, core::Header{cap->stamp_ns, "camera_right"});
      ok = ok && right && right_pub->publish(*right);
    }
    if (opt_.publish_ground_truth && cap->ground_truth) gt_pub.publish(*cap->ground_truth);
    if (ok) {
      ctx.counters->processed();
      ++published;
    } else {
      ctx.counters->dropped("publish_failed");
    }
    if (published % 100 == 0) ctx.log->info("published {} frames (t = {:.1f} s)", published, core::to_seconds(cap->stamp_ns));
  }
  ctx.log->info("source finished: {} frames published", published);
  // Let the last samples (best effort images, reliable ground truth) leave before the writers go.
  ctx.stop.wait_for(std::chrono::milliseconds(500));
  return 0;
}

}  // namespace dvslam::camera_capture
