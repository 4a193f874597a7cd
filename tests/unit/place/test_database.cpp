#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "dvslam/persist/file.hpp"
#include "dvslam/place/database.hpp"
#include "place_test_world.hpp"
#include "test_support.hpp"

namespace dvslam::place {
namespace {

using testing::World;
using testing::WorldOptions;

std::shared_ptr<const Vocabulary> vocabulary_for(const World& w, int k = 8, int L = 4) {
  // Trained on the first lap's frames: the environment's own appearance, as a tool would train on
  // rendered images of the world. (Lap 2 descriptors are fresh noisy draws.)
  std::vector<testing::WorldFrame> lap1;
  for (const auto& f : w.frames)
    if (f.lap == 0) lap1.push_back(f);
  VocabularyOptions o;
  o.branching = k;
  o.levels = L;
  auto v = Vocabulary::train(testing::descriptors_of(lap1), o);
  EXPECT_TRUE(v);
  return std::make_shared<const Vocabulary>(std::move(v).value());
}

bool is_revisit(const core::Pose2& a, const core::Pose2& b) {
  return std::hypot(a.x - b.x, a.y - b.y) <= 1.0 &&
         std::abs(core::wrap_angle(a.theta - b.theta)) <= 30.0 * M_PI / 180.0;
}

struct RunStats {
  int queries{0}, reported{0}, false_loops{0}, revisits{0}, found_revisits{0}, wrong_pose{0};
  std::map<std::string, int> outcomes;
  std::vector<QueryResult> results;
};

// Query then add every frame in order (the service's loop), checking each report against the truth.
RunStats run(PlaceDatabase& db, const World& w, std::size_t from = 0, std::size_t to = static_cast<std::size_t>(-1)) {
  RunStats s;
  to = std::min(to, w.frames.size());
  for (std::size_t i = from; i < to; ++i) {
    const auto& f = w.frames[i];
    QueryResult r = db.query_detailed(f.frame, f.pose);
    ++s.queries;
    ++s.outcomes[r.outcome];
    // a revisit: near an earlier frame that is outside the recent-frame gap (the end of lap 1 already
    // closes on its start)
    bool revisit = false;
    for (std::size_t j = 0; j + 20 <= i; ++j)
      if (is_revisit(w.frames[j].pose, f.pose)) revisit = true;
    s.revisits += revisit ? 1 : 0;
    if (r.match) {
      ++s.reported;
      const auto& kf = w.frames[r.match->keyframe_index];
      const core::Isometry3 T_true = core::to_isometry(kf.pose).inverse() * core::to_isometry(f.pose);
      if ((r.match->T_kf_query.translation() - T_true.translation()).norm() > 0.3) ++s.wrong_pose;
      if (!is_revisit(kf.pose, f.pose)) {
        ++s.false_loops;
        std::printf("false loop: query %zu -> keyframe %llu\n", i,
                    static_cast<unsigned long long>(r.match->keyframe_index));
      } else if (revisit)
        ++s.found_revisits;
    }
    s.results.push_back(std::move(r));
    EXPECT_TRUE(db.add_keyframe(f.frame, f.pose));
  }
  return s;
}

PlaceDatabaseOptions default_options() {
  PlaceDatabaseOptions o;
  o.min_keyframe_gap = 20;
  o.min_time_gap_s = 10;
  // report only revisits in the acceptance sense (within 1 m and 30°); overlapping views farther apart
  // verify too (see VerifiedMatchesFartherAwayAreGeometricallyRight)
  o.max_match_distance_m = 1.0;
  o.max_match_yaw_rad = 30.0 * M_PI / 180.0;
  return o;
}

// A true landmark behind an id: lap-2 tracks are offset by 1e6, estimator ids (below) by 5e8.
std::uint64_t true_landmark(std::uint64_t id) { return id >= 9'000'000 && id < 500'000'000 ? 0 : id % 1'000'000; }

TEST(PlaceDatabase, TwoLapsLoopsAreFoundVerifiedAndNeverFalse) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  const RunStats s = run(db, w);
  EXPECT_EQ(s.false_loops, 0);
  ASSERT_GT(s.revisits, 50);
  EXPECT_GE(s.found_revisits, 0.8 * s.revisits) << "found " << s.found_revisits << " of " << s.revisits;
  std::printf("two laps: %d queries, %d revisits, %d found, %d reported, %d false\n", s.queries, s.revisits,
              s.found_revisits, s.reported, s.false_loops);
  // no loop during the first lap until it closes on its own start
  for (std::size_t i = 0; i < 55; ++i) EXPECT_FALSE(s.results[i].match) << i;
  // the reported relative pose is the true one and the correspondences name the true landmarks
  int checked = 0;
  for (std::size_t i = 0; i < w.frames.size(); ++i) {
    const auto& m = s.results[i].match;
    if (!m) continue;
    const auto& q = w.frames[i];
    const auto& kf = w.frames[m->keyframe_index];
    EXPECT_EQ(m->query_frame_index, q.frame.frame_index);
    EXPECT_EQ(m->keyframe_stamp_ns, kf.frame.header.stamp_ns);
    const core::Isometry3 T_true = core::to_isometry(kf.pose).inverse() * core::to_isometry(q.pose);
    EXPECT_LT((m->T_kf_query.translation() - T_true.translation()).norm(), 0.2);
    EXPECT_LT(Eigen::AngleAxisd(m->T_kf_query.linear().transpose() * T_true.linear()).angle(), 0.03);
    EXPECT_GE(m->inliers, 12u);
    EXPECT_EQ(m->correspondences.size(), m->inliers);
    int right = 0;
    for (const auto& c : m->correspondences) {
      ASSERT_LT(c.feature_index, q.frame.features.size());
      EXPECT_EQ(c.track_id, q.frame.features[c.feature_index].track_id);
      right += true_landmark(c.landmark_id) == q.landmark_of[c.feature_index] ? 1 : 0;
    }
    EXPECT_GE(right, static_cast<int>(m->correspondences.size()) - 1);
    ++checked;
  }
  EXPECT_GT(checked, 40);
}

// The place service's memory management (skip_revisit_keyframes): a keyframe whose query verified a
// match is skipped. Over four laps the database keeps about one lap of keyframes, and the revisits are
// still found (the skipped frame is the normalization reference, not the stale newest keyframe).
TEST(PlaceDatabase, SkippingRevisitKeyframesBoundsTheDatabaseAndKeepsRecall) {
  WorldOptions wo;
  wo.laps = 4;
  const World w = testing::make_world(wo);
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  int revisits_late = 0, found_late = 0, false_loops = 0;
  std::size_t size_after_lap2 = 0;
  for (std::size_t i = 0; i < w.frames.size(); ++i) {
    const auto& f = w.frames[i];
    QueryResult r = db.query_detailed(f.frame, f.pose);
    if (r.match && !is_revisit(w.frames[r.match->keyframe_index].pose, f.pose)) ++false_loops;
    if (f.lap >= 2) {  // laps 3 and 4: every frame is a revisit of lap 1
      ++revisits_late;
      found_late += r.match ? 1 : 0;
    }
    if (r.match) {
      EXPECT_TRUE(db.skip_keyframe(f.frame));
      EXPECT_TRUE(db.reference_is_skipped_frame());
    } else {
      ASSERT_TRUE(db.add_keyframe(f.frame, f.pose));
      EXPECT_FALSE(db.reference_is_skipped_frame());
    }
    if (i + 1 == 2 * static_cast<std::size_t>(wo.frames_per_lap)) size_after_lap2 = db.size();
  }
  std::printf("four laps, skipping revisits: %zu keyframes (%zu after lap 2), %llu skipped; laps 3-4: %d of %d found\n",
              db.size(), size_after_lap2, static_cast<unsigned long long>(db.skipped_keyframes()), found_late,
              revisits_late);
  EXPECT_EQ(false_loops, 0);
  EXPECT_EQ(db.size() + db.skipped_keyframes(), w.frames.size());
  EXPECT_LT(db.size(), static_cast<std::size_t>(1.6 * wo.frames_per_lap));
  EXPECT_LE(db.size() - size_after_lap2, static_cast<std::size_t>(0.1 * wo.frames_per_lap));  // laps 3-4 add ~nothing
  EXPECT_GE(found_late, 0.8 * revisits_late);
  // Without a skip the newest keyframe is the reference again.
  const std::size_t n = db.size();
  ASSERT_TRUE(db.add_keyframe(w.frames.back().frame, w.frames.back().pose));
  EXPECT_EQ(db.size(), n + 1);
  EXPECT_FALSE(db.reference_is_skipped_frame());
  core::FeatureFrame empty = w.frames.back().frame;
  empty.features.clear();
  ++empty.frame_index;
  EXPECT_FALSE(db.skip_keyframe(empty));
}

TEST(PlaceDatabase, VerifiedMatchesFartherAwayAreGeometricallyRight) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabaseOptions o = default_options();
  o.max_match_distance_m = 0;
  o.max_match_yaw_rad = 0;
  PlaceDatabase db(vocab, o);
  const RunStats s = run(db, w);
  EXPECT_GT(s.reported, 60);
  EXPECT_EQ(s.wrong_pose, 0);  // every verified match has the true relative pose, near or not
}

TEST(PlaceDatabase, GapsKeepRecentFramesOut) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  // With the gap rules off, consecutive frames of lap 1 (which overlap heavily) are "loops" at once.
  PlaceDatabaseOptions o = default_options();
  o.min_keyframe_gap = 1;
  o.min_time_gap_s = 0;
  o.temporal_consistency = 1;
  {
    PlaceDatabase db(vocab, o);
    const RunStats s = run(db, w, 0, 50);  // lap 1 before it closes on its own start
    EXPECT_GT(s.reported, 25);
  }
  // The keyframe gap alone keeps them out.
  o.min_keyframe_gap = 20;
  {
    PlaceDatabase db(vocab, o);
    EXPECT_EQ(run(db, w, 0, 50).reported, 0);
  }
  // So does the time gap alone (frames are 1 s apart) ...
  o.min_keyframe_gap = 1;
  o.min_time_gap_s = 20;
  {
    PlaceDatabase db(vocab, o);
    EXPECT_EQ(run(db, w, 0, 50).reported, 0);
  }
  // ... and the travelled distance alone (0.49 m per frame).
  o.min_time_gap_s = 0;
  o.min_travel_m = 10;
  {
    PlaceDatabase db(vocab, o);
    const RunStats s = run(db, w);
    for (std::size_t i = 0; i < 55; ++i) EXPECT_FALSE(s.results[i].match);
    EXPECT_EQ(s.false_loops, 0);
    EXPECT_GT(s.found_revisits, 40);  // the second lap is still recognized
  }
}

TEST(PlaceDatabase, TemporalConsistencyDelaysTheFirstReport) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  auto go = [&](int k) {
    PlaceDatabaseOptions o = default_options();
    o.temporal_consistency = k;
    PlaceDatabase db(vocab, o);
    return run(db, w);
  };
  const RunStats s1 = go(1), s3 = go(3);
  int first1 = -1, first3 = -1;
  for (std::size_t i = 0; i < s1.results.size(); ++i) {
    EXPECT_NE(s1.results[i].outcome, "inconsistent");  // k = 1: every candidate island is verified at once
    if (s1.results[i].match && first1 < 0) first1 = static_cast<int>(i);
    if (s3.results[i].match && first3 < 0) first3 = static_cast<int>(i);
    if (s3.results[i].match) {
      // reported only after two earlier consecutive queries agreed on the island
      ASSERT_GE(i, 2u);
      EXPECT_GE(s3.results[i].consistency, 3);
      EXPECT_GE(s3.results[i - 1].consistency, 2);
      EXPECT_GE(s3.results[i - 2].consistency, 1);
    }
  }
  ASSERT_GE(first1, 55);  // the first place lap 1 can close on its start
  EXPECT_GE(first3, first1);
  EXPECT_GT(s3.outcomes.at("inconsistent"), 0);
  EXPECT_EQ(s3.false_loops, 0);
}

TEST(PlaceDatabase, InvertedFileEqualsBruteForceScoring) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  for (const auto& f : w.frames) ASSERT_TRUE(db.add_keyframe(f.frame, f.pose));
  for (std::size_t i = 0; i < w.frames.size(); i += 7) {
    std::vector<Descriptor> d;
    for (const auto& x : w.frames[i].frame.features) d.push_back(x.descriptor);
    const BowVector v = vocab->transform(d);
    const auto a = db.score_top_k(v, 10), b = db.score_top_k_brute_force(v, 10);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t j = 0; j < a.size(); ++j) {
      EXPECT_EQ(a[j].entry, b[j].entry);
      EXPECT_NEAR(a[j].score, b[j].score, 1e-6);
    }
    EXPECT_EQ(a[0].entry, i);  // a frame is its own best match
    EXPECT_NEAR(a[0].score, 1.0, 1e-5);
  }
}

TEST(PlaceDatabase, RejectsBadFramesAndOptions) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  core::FeatureFrame empty;
  EXPECT_EQ(db.add_keyframe(empty).error().kind, "no_features");
  EXPECT_EQ(db.query_detailed(empty).outcome, "no_features");
  EXPECT_EQ(db.query_detailed(w.frames[0].frame).outcome, "empty_database");
  core::FeatureFrame nan = w.frames[0].frame;
  for (auto& f : nan.features) f.descriptor[0] = std::nanf("");
  EXPECT_EQ(db.add_keyframe(nan).error().kind, "no_features");
  core::FeatureFrame dyn = w.frames[0].frame;
  for (auto& f : dyn.features) f.dynamic = true;  // moving objects never describe a place
  EXPECT_EQ(db.add_keyframe(dyn).error().kind, "no_features");
  EXPECT_EQ(db.add_keyframe(w.frames[0].frame, std::nullopt, {1, 2, 3}).error().kind, "size_mismatch");
  EXPECT_EQ(db.size(), 0u);
  PlaceDatabaseOptions o;
  o.direct_index_level = 9;
  EXPECT_THROW(PlaceDatabase(vocab, o), std::invalid_argument);
  EXPECT_THROW(PlaceDatabase(nullptr, PlaceDatabaseOptions{}), std::invalid_argument);

  auto n = core::ConfigNode::from_string(
      "min_keyframe_gap: 30\nnormalization: none\ntemporal_consistency: 3\nverification:\n  min_inliers: 15\n");
  PlaceDatabaseOptions y;
  y.load(n);
  n.finish();
  EXPECT_EQ(y.min_keyframe_gap, 30);
  EXPECT_EQ(y.normalization, PlaceDatabaseOptions::Normalization::kNone);
  EXPECT_EQ(y.verification.min_inliers, 15);
  auto bad = core::ConfigNode::from_string("normalization: max\n");
  EXPECT_THROW(y.load(bad), core::ConfigError);
  auto unknown = core::ConfigNode::from_string("verification:\n  minimum_inliers: 3\n");
  PlaceDatabaseOptions z;
  z.load(unknown);
  EXPECT_THROW(unknown.finish(), core::ConfigError);
}

TEST(PlaceDatabase, LandmarkIdsAreReportedForOldFeatures) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  for (std::size_t i = 0; i < w.frames.size(); ++i) {
    const auto& f = w.frames[i];
    auto r = db.query_detailed(f.frame, f.pose);
    if (r.match) {
      for (const auto& c : r.match->correspondences) EXPECT_GE(c.landmark_id, 500'000'000u);
    }
    // the estimator's landmark ids (here: true id + 5e8) instead of track ids
    std::vector<std::uint64_t> ids;
    for (auto l : f.landmark_of) ids.push_back(l + 500'000'000u);
    ASSERT_TRUE(db.add_keyframe(f.frame, f.pose, ids));
  }
}

std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void expect_same(const QueryResult& a, const QueryResult& b) {
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.consistency, b.consistency);
  EXPECT_DOUBLE_EQ(a.previous_score, b.previous_score);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  for (std::size_t i = 0; i < a.candidates.size(); ++i) {
    EXPECT_EQ(a.candidates[i].entry, b.candidates[i].entry);
    EXPECT_DOUBLE_EQ(a.candidates[i].score, b.candidates[i].score);
  }
  ASSERT_EQ(a.match.has_value(), b.match.has_value());
  if (a.match) {
    EXPECT_EQ(a.match->keyframe_index, b.match->keyframe_index);
    EXPECT_EQ(a.match->inliers, b.match->inliers);
    EXPECT_TRUE(a.match->T_kf_query.isApprox(b.match->T_kf_query, 1e-12));
    ASSERT_EQ(a.match->correspondences.size(), b.match->correspondences.size());
    for (std::size_t i = 0; i < a.match->correspondences.size(); ++i) {
      EXPECT_EQ(a.match->correspondences[i].landmark_id, b.match->correspondences[i].landmark_id);
      EXPECT_EQ(a.match->correspondences[i].feature_index, b.match->correspondences[i].feature_index);
      EXPECT_EQ(a.match->correspondences[i].old_point, b.match->correspondences[i].old_point);
    }
  }
}

TEST(PlaceDatabaseFile, RoundTripGivesIdenticalQueryResults) {
  const World w = testing::make_world(WorldOptions{});
  auto vocab = vocabulary_for(w);
  PlaceDatabase db(vocab, default_options());
  // save in the middle of the revisit, with a live temporal-consistency state
  const RunStats before = run(db, w, 0, 80);
  EXPECT_GT(before.results.back().consistency, 0);
  const std::string dir = test::scratch_dir("placedb_rt");
  ASSERT_TRUE(db.save(dir + "/db.pb"));
  auto loaded = PlaceDatabase::load(dir + "/db.pb", vocab, default_options());
  ASSERT_TRUE(loaded) << loaded.error().detail;
  ASSERT_EQ(loaded->size(), db.size());
  for (std::size_t i = 0; i < db.size(); ++i) {
    EXPECT_EQ(loaded->bow(i), db.bow(i));
    EXPECT_EQ(loaded->frame_index(i), db.frame_index(i));
    EXPECT_EQ(loaded->features(i).descriptors, db.features(i).descriptors);
    EXPECT_EQ(loaded->features(i).landmark_ids, db.features(i).landmark_ids);
  }
  const RunStats a = run(db, w, 80);
  const RunStats b = run(*loaded, w, 80);
  ASSERT_EQ(a.results.size(), b.results.size());
  int matches = 0;
  for (std::size_t i = 0; i < a.results.size(); ++i) {
    expect_same(a.results[i], b.results[i]);
    matches += a.results[i].match ? 1 : 0;
  }
  EXPECT_GT(matches, 20);
  // a database saved twice is byte-identical but for the envelope's wall-clock stamp: compare payload sizes
  ASSERT_TRUE(loaded->save(dir + "/db2.pb"));
  ASSERT_TRUE(db.save(dir + "/db3.pb"));
  EXPECT_EQ(std::filesystem::file_size(dir + "/db2.pb"), std::filesystem::file_size(dir + "/db3.pb"));
  std::filesystem::remove_all(dir);
}

TEST(PlaceDatabaseFile, CorruptTruncatedAndForeignFilesAreRejected) {
  WorldOptions wo;
  wo.frames_per_lap = 30;
  wo.laps = 1;
  const World w = testing::make_world(wo);
  auto vocab = vocabulary_for(w, 6, 3);
  PlaceDatabase db(vocab, default_options());
  for (const auto& f : w.frames) ASSERT_TRUE(db.add_keyframe(f.frame, f.pose));
  const std::string dir = test::scratch_dir("placedb_bad");
  const std::string path = dir + "/db.pb";
  ASSERT_TRUE(db.save(path));
  const std::string good = read_bytes(path);
  auto write = [&](const std::string& bytes) {
    std::ofstream(dir + "/bad.pb", std::ios::binary) << bytes;
    return PlaceDatabase::load(dir + "/bad.pb", vocab, default_options());
  };
  for (std::size_t cut : {std::size_t{3}, std::size_t{16}, good.size() / 2, good.size() - 2}) {
    auto r = write(good.substr(0, cut));
    ASSERT_FALSE(r);
    EXPECT_TRUE(r.error().kind == "truncated" || r.error().kind == "bad_magic") << r.error().kind;
  }
  for (std::size_t pos : {std::size_t{30}, good.size() / 4, good.size() / 2, good.size() - 8}) {
    std::string f = good;
    f[pos] = static_cast<char>(f[pos] ^ 0x01);
    auto r = write(f);
    ASSERT_FALSE(r) << pos;
    EXPECT_TRUE(r.error().kind == "checksum" || r.error().kind == "truncated" || r.error().kind == "parse")
        << r.error().kind << ": " << r.error().detail;
  }
  // another vocabulary: refused, not silently mis-scored
  auto other = vocabulary_for(w, 5, 3);
  auto r = PlaceDatabase::load(path, other, default_options());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "vocabulary_mismatch");
  // a vocabulary file is not a database
  ASSERT_TRUE(vocab->save(dir + "/vocab.pb"));
  EXPECT_EQ(PlaceDatabase::load(dir + "/vocab.pb", vocab, default_options()).error().kind, "wrong_kind");
  // another direct-index level re-derives the nodes and still loads
  PlaceDatabaseOptions lvl = default_options();
  lvl.direct_index_level = 1;
  auto l1 = PlaceDatabase::load(path, vocab, lvl);
  ASSERT_TRUE(l1);
  EXPECT_EQ(l1->size(), db.size());
  std::filesystem::remove_all(dir);
}

TEST(PlaceDatabaseFile, MutatedPayloadsNeverCrash) {
  WorldOptions wo;
  wo.frames_per_lap = 12;
  wo.laps = 1;
  wo.landmarks = 300;
  const World w = testing::make_world(wo);
  auto vocab = vocabulary_for(w, 4, 3);
  PlaceDatabase db(vocab, default_options());
  for (const auto& f : w.frames) ASSERT_TRUE(db.add_keyframe(f.frame, f.pose));
  const std::string dir = test::scratch_dir("placedb_fuzz");
  ASSERT_TRUE(db.save(dir + "/db.pb"));
  auto payload = persist::read_file_verified(dir + "/db.pb", PlaceDatabase::kFileKind, PlaceDatabase::kFileVersion);
  ASSERT_TRUE(payload);
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::size_t> pos(0, payload->size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  PlaceDatabaseOptions o = default_options();
  o.min_keyframe_gap = 1;
  o.min_time_gap_s = 0;
  o.temporal_consistency = 1;
  for (int trial = 0; trial < 150; ++trial) {
    std::string m = *payload;
    for (int e = 0; e < 1 + trial % 3; ++e) m[pos(rng)] = static_cast<char>(byte(rng));
    if (trial % 5 == 0) m.resize(pos(rng));
    ASSERT_TRUE(persist::write_file_atomic(dir + "/m.pb", PlaceDatabase::kFileKind, PlaceDatabase::kFileVersion, m));
    auto r = PlaceDatabase::load(dir + "/m.pb", vocab, o);
    if (!r) continue;
    r->query_detailed(w.frames[trial % w.frames.size()].frame);  // a consistent database must answer
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace dvslam::place
