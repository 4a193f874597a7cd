// The estimator's logic without DDS (runtime::EstimatorSession): the start at the ground truth
// (GroundTruthStart: anchor and interpolation), stale checkpoints (ResumeGuard), and the session
// itself on a deterministic scenario — messages per result, the map with its descriptors, frame
// bookkeeping, resume (bit-identical continuation, replayed frames skipped) and a stale resume.
#include <gtest/gtest.h>

#include <cmath>

#include <spdlog/sinks/null_sink.h>

#include "dvslam/checkpoint/writer.hpp"
#include "dvslam/runtime/estimator_session.hpp"
#include "ring_scenario.hpp"
#include "test_support.hpp"

namespace dvslam::runtime {
namespace {

core::Odometry odom_at(core::TimeNs t) {
  core::Odometry o;
  o.header.stamp_ns = t;
  return o;
}

TEST(GroundTruthStart, InterpolatesBetweenSamplesAndWrapsTheHeading) {
  GroundTruthStart g;
  g.add_ground_truth(1'000'000'000, {0.0, 0.0, 3.1});
  g.add_ground_truth(1'100'000'000, {1.0, 2.0, -3.1});  // crosses ±π
  auto p = g.at(1'050'000'000);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 0.5, 1e-12);
  EXPECT_NEAR(p->y, 1.0, 1e-12);
  EXPECT_NEAR(std::abs(p->theta), M_PI, 1e-9);  // halfway through the short way round, not 0
  EXPECT_TRUE(g.at(1'100'000'000));
  EXPECT_TRUE(g.at(1'150'000'000));   // nearest within 60 ms
  EXPECT_FALSE(g.at(1'200'000'000));  // beyond the history
  EXPECT_FALSE(g.at(500'000'000));
}

TEST(GroundTruthStart, AnchorIsTheFirstOdometrySampleTheHistoryCovers) {
  GroundTruthStart g;
  std::deque<core::Odometry> odo;
  for (int i = 0; i < 300; ++i) odo.push_back(odom_at(i * 10'000'000LL));  // 0 .. 2.99 s at 100 Hz
  EXPECT_FALSE(g.anchor(odo));  // no ground truth yet
  g.add_ground_truth(2'000'000'000, {5, 1, 0});
  g.add_ground_truth(2'100'000'000, {5.06, 1, 0});
  auto i = g.anchor(odo);
  ASSERT_TRUE(i);
  // 60 ms before the first ground truth is the earliest stamp within tolerance.
  EXPECT_EQ(odo[*i].header.stamp_ns, 1'940'000'000);
  g.add_ground_truth(1'000'000'000, {0, 0, 0});  // out of order: ignored
  EXPECT_EQ(*g.anchor(odo), *i);
}

TEST(ResumeGuard, OdometryContinuingTheCheckpointKeepsIt) {
  ResumeGuard g(10'000'000'000);  // cursor at 10 s
  EXPECT_TRUE(g.active());
  EXPECT_FALSE(g.stale(12'500'000'000, 0));  // after a 2.5 s outage: the same stream
  EXPECT_FALSE(g.active());
  for (int i = 0; i < 100; ++i) EXPECT_FALSE(g.stale(100'000'000, i * 1'000'000'000LL));  // decided: never re-judged
}

TEST(ResumeGuard, AStreamThatRestartedBehindTheCheckpointIsStale) {
  ResumeGuard g(500'000'000'000, 50);  // a checkpoint at 500 s; the drivers restarted at 0
  bool stale = false;
  int n = 0;
  // 100 Hz odometry received as it is sampled: stale after 50 samples and 3 s of the caller's clock.
  for (; n < 1000 && !stale; ++n) stale = g.stale(n * 10'000'000LL, 7'000'000'000LL + n * 10'000'000LL);
  EXPECT_TRUE(stale);
  EXPECT_EQ(n, 301);
  // Late samples a little before the cursor (reordering within the tolerance) are not stale.
  ResumeGuard h(10'000'000'000, 3);
  EXPECT_FALSE(h.stale(9'000'000'000, 0));
  EXPECT_FALSE(h.active());
}

TEST(ResumeGuard, TheReplayOfTheWritersHistoryIsNotARestartedStream) {
  // A resumed estimator's replay reader gets 10 s of history at once: 1000 samples stamped 5-15 s,
  // all more than the tolerance behind the cursor at 20 s, within 50 ms; then the stream at the cursor
  // and beyond. The checkpoint is kept.
  ResumeGuard g(20'000'000'000, 50);
  for (int i = 0; i < 1000; ++i) EXPECT_FALSE(g.stale(5'000'000'000LL + i * 10'000'000LL, 5'000'000'000LL + i * 50'000LL));
  EXPECT_TRUE(g.active());
  EXPECT_FALSE(g.stale(20'010'000'000, 5'060'000'000));
  EXPECT_FALSE(g.active());
}

TEST(PipelineCounterMirror, MirrorsEveryCounterAsDeltas) {
  estimation::PipelineCounters pc;
  PipelineCounterMirror mirror(pc);
  pc.archived = 2;
  pc.aliases_expired = 1;
  pc.constant_velocity = 4;  // the last of them
  core::ServiceCounters counters;
  mirror.mirror(pc, counters);
  pc.constant_velocity = 5;
  mirror.mirror(pc, counters);
  mirror.mirror(pc, counters);
  EXPECT_EQ(counters.get("map.archived"), 2u);
  EXPECT_EQ(counters.get("map.aliases_expired"), 1u);
  EXPECT_EQ(counters.get("motion.constant_velocity"), 5u);
  EXPECT_EQ(counters.get("map.merged"), 0u);
}

std::shared_ptr<spdlog::logger> quiet() {
  return std::make_shared<spdlog::logger>("session-test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

SessionOptions session_options() {
  SessionOptions o;
  o.instance = "ekf_test";
  o.map_every = 5;
  return o;
}

/// A session of the EKF on the ring scenario, fed as the service feeds it (now = the frame's stamp).
struct SessionRun {
  explicit SessionRun(SessionOptions o = session_options()) : session(o, [] { return test::make_pipeline("ekf"); }, counters, quiet(), 0) {}
  /// Odometry up to each frame's stamp, then the frame, for frames first..last (except `skip`).
  SessionOutput frames(int first, int last, int skip = -1) {
    SessionOutput all;
    for (int k = first; k <= last; ++k) {
      const core::TimeNs tf = k * 100 * test::kMs;
      for (core::TimeNs t = (k - 1) * 100 * test::kMs + 20 * test::kMs; t <= tf; t += 20 * test::kMs) session.add_odometry(sc.odometry(t));
      if (k == skip) continue;
      auto out = session.step(sc.frame(tf, static_cast<std::uint64_t>(k)), tf);
      all.poses.insert(all.poses.end(), out.poses.begin(), out.poses.end());
      all.diagnostics.insert(all.diagnostics.end(), out.diagnostics.begin(), out.diagnostics.end());
      all.maps.insert(all.maps.end(), out.maps.begin(), out.maps.end());
      if (out.checkpoint) {
        all.checkpoint = std::move(out.checkpoint);
        ++checkpoints;
      }
    }
    return all;
  }
  test::RingScenario sc;
  core::ServiceCounters counters;
  EstimatorSession session;
  int checkpoints{0};
};

TEST(EstimatorSession, APoseAndDiagnosticsPerFrameAndTheMapWithItsDescriptors) {
  SessionRun run;
  EXPECT_FALSE(run.session.start(""));
  ASSERT_TRUE(run.session.pipeline().initialized()) << "the configured initial pose";
  const auto out = run.frames(1, 20);
  ASSERT_EQ(out.poses.size(), 20u);
  ASSERT_EQ(out.diagnostics.size(), 20u);
  for (std::size_t i = 0; i < 20; ++i) {
    EXPECT_EQ(out.poses[i].header.stamp_ns, static_cast<core::TimeNs>(i + 1) * 100 * test::kMs);
    EXPECT_EQ(out.diagnostics[i].filter, "ekf_test");
    EXPECT_EQ(out.diagnostics[i].frame_index, i + 1);
  }
  EXPECT_GT(out.diagnostics.back().updates, 0u);
  EXPECT_EQ(run.counters.get("processed"), 20u);
  ASSERT_EQ(out.maps.size(), 4u) << "every map_every = 5 frames";
  const auto& map = out.maps.back();
  EXPECT_EQ(map.filter, "ekf_test");
  EXPECT_EQ(map.landmarks.size(), run.session.pipeline().map().size());
  ASSERT_FALSE(map.landmarks.empty());
  for (const auto& l : map.landmarks) {
    // The scenario's descriptors name their landmark and the frame that offered them: the map keeps
    // the first one offered while the landmark was in the filter (no frame copies in the service).
    EXPECT_EQ(l.descriptor[0], static_cast<float>(l.id));
    EXPECT_GE(l.descriptor[1], 1.0f);
    EXPECT_LE(l.descriptor[1], 20.0f);
  }
  const auto truth = test::RingScenario::true_pose(20 * 100 * test::kMs);
  EXPECT_NEAR(out.poses.back().position.x(), truth.x, 0.1);
  EXPECT_NEAR(out.poses.back().position.y(), truth.y, 0.1);
}

TEST(EstimatorSession, CountsFramesLostInTransitAndRefusesFramesOfTheOtherKind) {
  SessionRun run;
  run.session.start("");
  run.frames(1, 10, /*skip=*/6);
  EXPECT_EQ(run.counters.get("dropped.lost_in_transit"), 1u);
  auto mono = run.sc.frame(1100 * test::kMs, 11);
  mono.baseline = 0;  // a monocular front-end's frame
  const auto out = run.session.step(mono, 1100 * test::kMs);
  EXPECT_TRUE(out.poses.empty());
  EXPECT_EQ(run.counters.get("rejected.observation_kind"), 1u);
  EXPECT_EQ(run.session.frames(), 9u);
}

TEST(EstimatorSession, StartsAtTheGroundTruthOfTheFirstOdometrySampleItCovers) {
  auto o = session_options();
  o.initial_pose_from_ground_truth = true;
  SessionRun run(o);
  run.session.start("");
  EXPECT_FALSE(run.session.pipeline().initialized());
  EXPECT_TRUE(run.frames(1, 3).poses.empty());  // no ground truth yet: odometry and frames held
  EXPECT_FALSE(run.session.pipeline().initialized());
  // The ground truth of a world frame 5 m east and 3 m south of the odometry's origin, from t = 0.
  auto shifted = [](core::TimeNs t) {
    auto p = test::RingScenario::true_pose(t);
    return core::Pose2{p.x + 5.0, p.y - 3.0, p.theta};
  };
  for (core::TimeNs t = 0; t <= 400 * test::kMs; t += 30 * test::kMs) run.session.add_ground_truth(t, shifted(t));
  const auto held = run.session.step(std::nullopt, 400 * test::kMs);
  ASSERT_TRUE(run.session.pipeline().initialized());
  // The frames that waited for the start are processed at it, in order: none is lost.
  ASSERT_EQ(held.poses.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(held.poses[i].header.stamp_ns, static_cast<core::TimeNs>(i + 1) * 100 * test::kMs);
  EXPECT_EQ(run.counters.get("dropped.before_start"), 0u);
  // The anchor is the first odometry sample (20 ms, interpolated between the ground truth at 0 and
  // 30 ms); the held odometry since moves it on: no motion is lost.
  const auto out = run.frames(4, 6);
  ASSERT_EQ(out.poses.size(), 3u);
  const auto truth = shifted(600 * test::kMs);
  EXPECT_NEAR(out.poses.back().position.x(), truth.x, 0.05);
  EXPECT_NEAR(out.poses.back().position.y(), truth.y, 0.05);
  auto early = run.sc.frame(10 * test::kMs, 7);  // stamped before the start
  run.session.step(early, 700 * test::kMs);
  EXPECT_EQ(run.counters.get("dropped.before_start"), 1u);
}

TEST(EstimatorSession, AGroundTruthThatArrivesLateGivesTheSamePosesAsOneThatWasThereFirst) {
  // Across a lossy link the ground truth (TRANSIENT_LOCAL, from t = 0) can reach the estimator seconds
  // after the first frames: the frames wait for it, so the run is the one that had it from the start.
  auto o = session_options();
  o.initial_pose_from_ground_truth = true;
  auto ground_truth = [](SessionRun& r) {
    for (core::TimeNs t = 0; t <= 3000 * test::kMs; t += 30 * test::kMs) r.session.add_ground_truth(t, test::RingScenario::true_pose(t));
  };
  SessionRun early(o), late(o);
  early.session.start("");
  late.session.start("");
  ground_truth(early);
  auto a = early.frames(1, 25);
  auto b = late.frames(1, 12);  // 1.2 s of frames before the ground truth
  EXPECT_TRUE(b.poses.empty());
  ground_truth(late);
  const auto rest = late.frames(13, 25);
  b.poses.insert(b.poses.end(), rest.poses.begin(), rest.poses.end());
  ASSERT_EQ(a.poses.size(), 25u);
  ASSERT_EQ(b.poses.size(), 25u);
  for (std::size_t i = 0; i < a.poses.size(); ++i) {
    EXPECT_EQ(a.poses[i].header.stamp_ns, b.poses[i].header.stamp_ns);
    EXPECT_EQ(a.poses[i].position, b.poses[i].position) << "frame " << i + 1;
    EXPECT_EQ(a.poses[i].covariance, b.poses[i].covariance) << "frame " << i + 1;
  }
  EXPECT_EQ(late.counters.get("processed"), 25u);
}

TEST(EstimatorSession, FramesHeldBeforeTheStartAreBoundedAndTheOverflowIsCounted) {
  auto o = session_options();
  o.initial_pose_from_ground_truth = true;
  SessionRun run(o);
  run.session.start("");
  run.frames(1, 160);  // never started: 150 held, 10 fell out
  EXPECT_EQ(run.counters.get("dropped.before_start"), 10u);
  run.session.finish();  // the stream ended before the start: the held ones are counted too
  EXPECT_EQ(run.counters.get("dropped.before_start"), 160u);
}

TEST(EstimatorSession, AMappingSessionIsLostAfterFiveBlindFramesAndSaysSo) {
  SessionRun run;
  run.session.start("");
  auto states = [&](int first, int last, bool blind) {
    std::vector<std::string> out;
    for (int k = first; k <= last; ++k) {
      const core::TimeNs tf = k * 100 * test::kMs;
      for (core::TimeNs t = (k - 1) * 100 * test::kMs + 20 * test::kMs; t <= tf; t += 20 * test::kMs) run.session.add_odometry(run.sc.odometry(t));
      auto f = run.sc.frame(tf, static_cast<std::uint64_t>(k));
      if (blind) f.features.clear();  // a covered camera
      for (const auto& d : run.session.step(f, tf).diagnostics) out.push_back(d.tracking_state + ": " + d.tracking_reason);
    }
    return out;
  };
  for (const auto& s : states(1, 10, false)) EXPECT_EQ(s.rfind("tracking: ", 0), 0u) << s;
  const auto blind = states(11, 16, true);
  ASSERT_EQ(blind.size(), 6u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(blind[i].rfind("tracking: ", 0), 0u) << i << ": " << blind[i];
  EXPECT_EQ(blind[4], "lost: 5 frames without a usable observation (odometry alone)");
  EXPECT_EQ(blind[5].rfind("lost: 6 frames", 0), 0u);
  EXPECT_EQ(run.counters.get("tracking.lost"), 1u);
  const auto back = states(17, 18, false);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(back.front().rfind("tracking: ", 0), 0u) << back.front();
  EXPECT_EQ(run.counters.get("tracking.recovered"), 1u);
}

TEST(EstimatorSession, ResumesFromItsCheckpointAndContinuesBitIdentically) {
  const auto dir = test::scratch_dir("session-resume");
  auto o = session_options();
  o.checkpoint_every_s = 1.0;
  SessionRun a(o);
  a.session.start(dir);
  a.frames(1, 30);
  EXPECT_EQ(a.checkpoints, 3) << "one per second of the caller's clock (frames at 1, 2, 3 s)";
  auto c = a.session.checkpoint();
  EXPECT_EQ(c.last_odometry_sequence, 150u);
  EXPECT_EQ(c.descriptors.size(), a.session.pipeline().descriptors().size());
  ASSERT_TRUE(checkpoint::save_checkpoint(checkpoint::checkpoint_path(dir, o.instance, 1), c));
  const auto rest = a.frames(31, 50);

  SessionRun b(o);
  ASSERT_TRUE(b.session.start(dir));
  EXPECT_EQ(b.counters.get("checkpoint.resumed"), 1u);
  // The writers' histories deliver frames 25..30 again: already processed, skipped.
  const auto again = b.frames(25, 50);
  EXPECT_EQ(b.counters.get("replay.already_processed"), 6u);
  ASSERT_EQ(again.poses.size(), rest.poses.size());
  for (std::size_t i = 0; i < rest.poses.size(); ++i) {
    EXPECT_EQ(again.poses[i].header.stamp_ns, rest.poses[i].header.stamp_ns);
    EXPECT_EQ(again.poses[i].position, rest.poses[i].position) << "frame " << 31 + i;
    EXPECT_EQ(again.poses[i].covariance, rest.poses[i].covariance) << "frame " << 31 + i;
  }
  ASSERT_FALSE(again.maps.empty());
  ASSERT_EQ(again.maps.back().landmarks.size(), rest.maps.back().landmarks.size());
  for (std::size_t i = 0; i < rest.maps.back().landmarks.size(); ++i)
    EXPECT_EQ(again.maps.back().landmarks[i].descriptor, rest.maps.back().landmarks[i].descriptor) << "from the checkpoint";
  EXPECT_EQ(b.session.checkpoint().last_odometry_sequence, 150u + 26 * 5) << "the samples received, the replay included";
}

TEST(EstimatorSession, AbandonsTheCheckpointOfAStreamThatRestarted) {
  const auto dir = test::scratch_dir("session-stale");
  SessionRun a;
  a.session.start("");
  a.frames(1, 40);  // 4 s
  ASSERT_TRUE(checkpoint::save_checkpoint(checkpoint::checkpoint_path(dir, "ekf_test", 1), a.session.checkpoint()));

  SessionRun b;
  ASSERT_TRUE(b.session.start(dir));
  // The drivers restarted their clock: odometry from t = 0 again, for longer than the replay burst.
  core::TimeNs now = 0;
  for (core::TimeNs t = 20 * test::kMs; t <= 1000 * test::kMs && b.counters.get("checkpoint.stale") == 0; t += 20 * test::kMs) {
    b.session.add_odometry(b.sc.odometry(t));
    b.session.step(std::nullopt, now += 100 * test::kMs);
  }
  ASSERT_EQ(b.counters.get("checkpoint.stale"), 1u);
  EXPECT_EQ(b.session.pipeline().counters().frames, 0u) << "started over";
  EXPECT_EQ(b.session.pipeline().archived_landmarks(), 0u);
  EXPECT_EQ(b.session.pipeline().descriptors().size(), 0u);
}

}  // namespace
}  // namespace dvslam::runtime
