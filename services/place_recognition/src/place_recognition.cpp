#include "dvslam/place_recognition/place_recognition.hpp"

#include <cstdlib>
#include <filesystem>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::place_recognition {
namespace tp = transport::topics;

void Options::load(core::ConfigNode& n) {
  n.get("vocabulary", vocabulary);
  n.get("state_dir", state_dir);
  n.get("snapshot_every", snapshot_every, core::Range{0, 1000000});
  n.get("snapshot_growth", snapshot_growth, core::Range{0.0, 100.0});
  n.get("compaction_step", compaction_step, core::Range{1, 100000});
  n.get("snapshot_on_shutdown", snapshot_on_shutdown);
  n.get("keep_snapshots", keep_snapshots, core::Range{1, 100});
  n.get("journal_sync", journal_sync);
  n.get("keyframe_every", keyframe_every, core::Range{1, 100000});
  n.get("keyframe_travel_m", keyframe_travel_m, core::Range{0, 1000});
  n.get("query_every_frame", query_every_frame);
  n.get("skip_revisit_keyframes", skip_revisit_keyframes);
  auto c = n.child("database_options");
  db.load(c);
  if (vocabulary.empty()) n.fail("vocabulary", "a vocabulary file is required (train one with dvslam-place train)");
}

PlaceRecognition::PlaceRecognition(const Options& opt, service::Context& ctx) : opt_(opt) {
  opt_.vocabulary = ctx.resolve(opt_.vocabulary);
  // A relative state_dir lies in the run's state folder, $DVSLAM_STATE_DIR (dvslam-launch: <out>/state
  // unless --state-dir / --no-state); without one the database stays in memory (as the estimator's
  // checkpoints are off without it). An absolute state_dir is used as given.
  if (!opt_.state_dir.empty() && opt_.state_dir[0] != '/') {
    const char* run_state = std::getenv("DVSLAM_STATE_DIR");
    opt_.state_dir = run_state && *run_state ? (std::filesystem::path(run_state) / opt_.state_dir).lexically_normal().string()
                                             : std::string();
    if (opt_.state_dir.empty())
      ctx.log->warn("state_dir '{}' is relative but $DVSLAM_STATE_DIR is not set: the place database is kept in memory only",
                    opt.state_dir);
  }
  auto vocab = place::Vocabulary::load(opt_.vocabulary);
  if (!vocab) throw std::runtime_error("cannot load vocabulary: " + vocab.error().detail);
  vocabulary_ = std::make_shared<const place::Vocabulary>(std::move(vocab).value());
  ctx.log->info("vocabulary {} loaded", opt_.vocabulary);
  db_ = std::make_unique<place::PlaceDatabase>(vocabulary_, opt_.db);
}

void PlaceRecognition::recover(service::Context& ctx) {
  place::PlaceStoreOptions so;
  so.dir = opt_.state_dir;
  so.keep_snapshots = opt_.keep_snapshots;
  so.sync_journal = opt_.journal_sync;
  so.compact_every = opt_.snapshot_every;
  so.compact_growth = opt_.snapshot_growth;
  ctx.log->info("recovering the place database from {}", so.dir);
  const auto t0 = std::chrono::steady_clock::now();
  auto rec = place::PlaceStore::open(so, vocabulary_, opt_.db);
  if (!rec) {
    ctx.counters->count("state.failed." + rec.error().kind);
    throw std::runtime_error("place state " + so.dir + " unusable (" + rec.error().kind + "): " + rec.error().detail);
  }
  const place::RecoveryReport& r = rec->report;
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  db_ = std::make_unique<place::PlaceDatabase>(std::move(rec->database));
  store_.emplace(std::move(rec->store));
  auto& c = *ctx.counters;
  if (!r.snapshot.empty()) c.count("database.loaded");
  c.count("database.keyframes_recovered", r.keyframes);
  c.count("journal.replayed", r.replayed);
  if (r.torn) c.count("journal.torn", r.torn);
  if (r.duplicates) c.count("journal.duplicates", r.duplicates);
  if (r.rejected) c.count("journal.rejected", r.rejected);
  if (r.gap) c.count("journal.gap");
  for (const auto& f : r.skipped_snapshots) c.count("snapshot.skipped." + f.error.kind);
  for (const auto& f : r.skipped_journals) c.count("journal.skipped." + f.error.kind);
  if (r.stale_temporaries) c.count("state.stale_temporaries", r.stale_temporaries);
  if (r.compacted) c.count("snapshot.written");
  const bool degraded = !r.skipped_snapshots.empty() || !r.skipped_journals.empty() || r.gap || r.rejected > 0;
  if (degraded)
    ctx.log->warn("place database recovered with losses in {:.0f} ms: {}", ms, r.summary());
  else if (r.torn)
    ctx.log->warn("place database recovered in {:.0f} ms (the last journal record was torn: a crash mid-write): {}", ms,
                  r.summary());
  else
    ctx.log->info("place database recovered in {:.0f} ms: {}", ms, r.summary());
}

void PlaceRecognition::compaction_work(service::Context& ctx, bool finish) {
  if (!store_) return;
  if (!store_->compacting()) {
    if (!finish && !store_->wants_compaction()) return;
    if (auto st = store_->begin_compaction(*db_); !st) {
      ctx.counters->count("snapshot.failed");
      ctx.log->error("cannot start a snapshot of the place database: {}", st.error().detail);
      return;
    }
    compaction_t0_ = std::chrono::steady_clock::now();
    ctx.log->info("writing snapshot {} of the place database ({} keyframes, {} per step)",
                  store_->snapshot_path(store_->sequence() + 1), db_->size(), opt_.compaction_step);
  }
  const std::size_t budget = finish ? static_cast<std::size_t>(-1) : static_cast<std::size_t>(opt_.compaction_step);
  auto done = store_->compaction_step(*db_, budget);
  if (!done) {
    ctx.counters->count("snapshot.failed");
    ctx.log->error("snapshot of the place database abandoned ({}); the journal keeps everything", done.error().detail);
    return;
  }
  if (*done) {
    ctx.counters->count("snapshot.written");
    ctx.log->info("snapshot {} written ({} keyframes) in {:.1f} s; new journal", store_->snapshot_path(store_->sequence()),
                  store_->snapshot_keyframes(),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - compaction_t0_).count());
  }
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
  if (!opt_.state_dir.empty()) recover(ctx);
  runtime::KeyframePolicy policy({opt_.keyframe_every, opt_.keyframe_travel_m, opt_.skip_revisit_keyframes});
  while (!ctx.stop.stop_requested()) {
    compaction_work(ctx, false);  // a few keyframes of a running snapshot per iteration, busy or idle
    auto r = frames.wait_take(std::chrono::milliseconds(100));
    if (!r) continue;
    const auto& frame = r->msg;
    std::optional<core::Pose2> pose;
    {
      std::lock_guard<std::mutex> lock(odom_mutex);
      pose = odom_pose;
    }
    const bool keyframe = policy.candidate(pose);
    if (opt_.query_every_frame || keyframe) {
      const auto t0 = std::chrono::steady_clock::now();
      auto q = db_->query_detailed(frame, pose);
      ctx.counters->count("query." + q.outcome);
      if (q.match) {
        policy.matched();
        q.match->header.stamp_ns = frame.header.stamp_ns;
        if (matches.publish(*q.match)) {
          ctx.log->info("loop: frame {} matches keyframe {} ({} inliers, score {:.3f})", frame.frame_index,
                        q.match->keyframe_index, q.match->inliers, q.match->score);
        }
      }
      ctx.counters->latency_ms(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    if (keyframe && policy.skip_revisit() && db_->skip_keyframe(frame)) {
      // A known place: the database keeps its keyframes of it (see Options::skip_revisit_keyframes).
      policy.skipped(pose);
      ctx.counters->count("keyframes.skipped_revisit");
      if (db_->skipped_keyframes() % 50 == 0)
        ctx.log->info("database: {} keyframes, {:.1f} MB in memory; {} revisit keyframes skipped", db_->size(),
                      static_cast<double>(db_->memory_bytes()) / 1048576.0, db_->skipped_keyframes());
    } else if (keyframe) {
      auto added = db_->add_keyframe(frame, pose);
      policy.offered(pose, added.ok());
      if (added) {
        ctx.counters->count("keyframes");
        if (db_->size() % 50 == 0)
          ctx.log->info("database: {} keyframes, {:.1f} MB in memory", db_->size(), static_cast<double>(db_->memory_bytes()) / 1048576.0);
        if (store_) {
          if (auto st = store_->append(*db_); !st) {
            ctx.counters->count("journal.append_failed");
            ctx.log->error("cannot journal keyframe {}: {}", frame.frame_index, st.error().detail);
          }
        }
      } else {
        ctx.counters->count("keyframe.rejected." + added.error().kind);
      }
    }
    ctx.counters->processed();
  }
  if (store_) {
    if (store_->stored_keyframes() < db_->size()) (void)store_->append(*db_);  // retry a failed append
    if (opt_.snapshot_on_shutdown && (store_->compacting() || store_->journal_records() > 0)) compaction_work(ctx, true);
    store_->abort_compaction();
    ctx.log->info("place database at shutdown: {} keyframes, {} on disk ({} in snapshot {}, {} in its journal)",
                  db_->size(), store_->stored_keyframes(), store_->snapshot_keyframes(), store_->sequence(),
                  store_->journal_records());
  }
  return 0;
}

}  // namespace dvslam::place_recognition
