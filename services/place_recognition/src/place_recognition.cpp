#include "dvslam/place_recognition/place_recognition.hpp"

#include <filesystem>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::place_recognition {
namespace tp = transport::topics;

void Options::load(core::ConfigNode& n) {
  n.get("vocabulary", vocabulary);
  n.get("database", database);
  n.get("save_every", save_every, core::Range{0, 1000000});
  n.get("keyframe_every", keyframe_every, core::Range{1, 100000});
  n.get("keyframe_travel_m", keyframe_travel_m, core::Range{0, 1000});
  n.get("query_every_frame", query_every_frame);
  auto c = n.child("database_options");
  db.load(c);
  if (vocabulary.empty()) n.fail("vocabulary", "a vocabulary file is required (train one with dvslam-place train)");
}

PlaceRecognition::PlaceRecognition(const Options& opt, service::Context& ctx) : opt_(opt) {
  opt_.vocabulary = ctx.resolve(opt_.vocabulary);
  opt_.database = ctx.resolve(opt_.database);
  auto vocab = place::Vocabulary::load(opt_.vocabulary);
  if (!vocab) throw std::runtime_error("cannot load vocabulary: " + vocab.error().detail);
  vocabulary_ = std::make_shared<const place::Vocabulary>(std::move(vocab).value());
  ctx.log->info("vocabulary {} loaded", opt_.vocabulary);
  if (!opt_.database.empty() && std::filesystem::exists(opt_.database)) {
    auto loaded = place::PlaceDatabase::load(opt_.database, vocabulary_, opt_.db);
    if (loaded) {
      db_ = std::make_unique<place::PlaceDatabase>(std::move(loaded).value());
      ctx.log->info("resumed the place database {} ({} keyframes)", opt_.database, db_->size());
      ctx.counters->count("database.loaded");
    } else {
      // Never loaded half-way: report, keep the file for inspection, start empty.
      ctx.log->error("place database {} rejected ({}: {}); starting empty", opt_.database, loaded.error().kind, loaded.error().detail);
      ctx.counters->count("database.rejected." + loaded.error().kind);
      std::error_code ec;
      std::filesystem::rename(opt_.database, opt_.database + ".rejected", ec);
    }
  }
  if (!db_) db_ = std::make_unique<place::PlaceDatabase>(vocabulary_, opt_.db);
}

int PlaceRecognition::run(service::Context& ctx) {
  transport::Subscriber<core::FeatureFrame> frames(ctx.participant, tp::kFeatures, tp::qos::kFeatures, ctx.counters);
  std::optional<core::Pose2> odom_pose;
  std::mutex odom_mutex;
  transport::Subscriber<core::Odometry> odom(ctx.participant, tp::kOdometry, tp::qos::kOdometry, ctx.counters,
                                             [&](core::Odometry&& o, const transport::SampleMeta&) {
                                               std::lock_guard<std::mutex> lock(odom_mutex);
                                               odom_pose = o.pose2();
                                             });
  transport::Publisher<core::PlaceMatch> matches(ctx.participant, tp::kPlaceMatch, tp::qos::kPlaceMatch);
  std::uint64_t frames_seen = 0;
  std::size_t since_save = 0;
  std::optional<core::Pose2> last_kf_pose;
  auto save = [&] {
    if (opt_.database.empty()) return;
    if (auto st = db_->save(opt_.database); st) {
      ctx.counters->count("database.saved");
      ctx.log->info("saved the place database ({} keyframes) to {}", db_->size(), opt_.database);
    } else {
      ctx.counters->count("database.save_failed");
      ctx.log->error("cannot save the place database: {}", st.error().detail);
    }
    since_save = 0;
  };
  while (!ctx.stop.stop_requested()) {
    auto r = frames.wait_take(std::chrono::milliseconds(100));
    if (!r) continue;
    const auto& frame = r->msg;
    ++frames_seen;
    std::optional<core::Pose2> pose;
    {
      std::lock_guard<std::mutex> lock(odom_mutex);
      pose = odom_pose;
    }
    bool keyframe = frames_seen % static_cast<std::uint64_t>(opt_.keyframe_every) == 1 || opt_.keyframe_every == 1;
    if (opt_.keyframe_travel_m > 0 && pose && last_kf_pose &&
        std::hypot(pose->x - last_kf_pose->x, pose->y - last_kf_pose->y) >= opt_.keyframe_travel_m)
      keyframe = true;
    if (opt_.query_every_frame || keyframe) {
      const auto t0 = std::chrono::steady_clock::now();
      auto q = db_->query_detailed(frame, pose);
      ctx.counters->count("query." + q.outcome);
      if (q.match) {
        q.match->header.stamp_ns = frame.header.stamp_ns;
        if (matches.publish(*q.match)) {
          ctx.log->info("loop: frame {} matches keyframe {} ({} inliers, score {:.3f})", frame.frame_index,
                        q.match->keyframe_index, q.match->inliers, q.match->score);
        }
      }
      ctx.counters->latency_ms(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    if (keyframe) {
      auto added = db_->add_keyframe(frame, pose);
      if (added) {
        last_kf_pose = pose;
        ctx.counters->count("keyframes");
        if (opt_.save_every > 0 && ++since_save >= static_cast<std::size_t>(opt_.save_every)) save();
      } else {
        ctx.counters->count("keyframe.rejected." + added.error().kind);
      }
    }
    ctx.counters->processed();
  }
  save();
  return 0;
}

}  // namespace dvslam::place_recognition
