// Estimator checkpoints: round trip for every covariance filter of make_filter (snapshot → save →
// load → restore gives the identical pose, covariance and map, and the restored pipeline continues
// bit-identically on the same input), and corrupt / truncated / wrong-version / inconsistent files are
// rejected with a clear error; the newest-valid scan skips a corrupt newest file and reports it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>

#include "dvslam/checkpoint/writer.hpp"

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/persist/file.hpp"
#include "ring_scenario.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using dvslam::test::noise;
using dvslam::test::RingScenario;
using dvslam::test::drive;
using dvslam::test::kMs;
using dvslam::test::make_pipeline;

namespace {

using dvslam::test::slurp;
using dvslam::test::spit;

void expect_same_map(const SlamPipeline& a, const SlamPipeline& b) {
  const auto ma = a.map(), mb = b.map();
  ASSERT_EQ(ma.size(), mb.size());
  for (std::size_t i = 0; i < ma.size(); ++i) {
    EXPECT_EQ(ma[i].id, mb[i].id);
    EXPECT_EQ(ma[i].mean, mb[i].mean) << "landmark " << ma[i].id;
    EXPECT_EQ(ma[i].covariance, mb[i].covariance) << "landmark " << ma[i].id;
    EXPECT_EQ(ma[i].observations, mb[i].observations);
    EXPECT_EQ(ma[i].active, mb[i].active);
  }
}

void expect_same_pipeline(const SlamPipeline& a, const SlamPipeline& b) {
  EXPECT_EQ(a.filter().pose().x, b.filter().pose().x);
  EXPECT_EQ(a.filter().pose().y, b.filter().pose().y);
  EXPECT_EQ(a.filter().pose().theta, b.filter().pose().theta);
  EXPECT_EQ(a.filter().pose_covariance(), b.filter().pose_covariance());
  EXPECT_EQ(a.filter().landmark_ids(), b.filter().landmark_ids());
  EXPECT_EQ(a.archived_landmarks(), b.archived_landmarks());
  expect_same_map(a, b);
}

checkpoint::Checkpoint sample_checkpoint(const std::string& kind = "ekf") {
  RingScenario sc;
  auto p = make_pipeline(kind);
  p->initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  drive(sc, *p, 1, 12);
  auto c = checkpoint::capture(*p);
  c.sequence = 7;
  c.instance = "estimator_" + kind;
  c.last_odometry_sequence = 60;
  return c;
}

/// Writes `c` without validation (as a buggy or hostile writer would).
void write_unvalidated(const std::string& path, const checkpoint::Checkpoint& c, std::uint32_t version = checkpoint::kSchemaVersion,
                       const std::string& kind = checkpoint::kFileKind) {
  auto bytes = checkpoint::encode(c);
  ASSERT_TRUE(bytes);
  ASSERT_TRUE(persist::write_file_atomic(path, kind, version, *bytes));
}

}  // namespace

class CheckpointRoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(CheckpointRoundTrip, SaveLoadRestoreContinuesIdentically) {
  const std::string kind = GetParam();
  const auto dir = test::scratch_dir("checkpoint-rt-" + kind);
  RingScenario sc;
  auto a = make_pipeline(kind);
  a->initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  drive(sc, *a, 1, 40);  // 4 s: half a lap, landmarks enter and leave the window
  ASSERT_GT(a->archived_landmarks(), 0u) << "the scenario should archive landmarks";
  ASSERT_GT(a->filter().num_landmarks(), 0u);

  auto c = checkpoint::capture(*a);
  c.sequence = 3;
  c.instance = "estimator_" + kind;
  c.last_odometry_sequence = 200;
  // The pipeline's descriptors are in the capture: one per landmark, from the first frame that
  // offered it while the landmark was in the filter.
  ASSERT_TRUE(c.has_descriptors);
  ASSERT_GE(c.descriptors.size(), 2u);
  EXPECT_EQ(c.descriptors.size(), a->descriptors().size());
  EXPECT_GE(c.descriptors.size(), a->map().size()) << "every landmark of the map has its descriptor";
  for (const auto& d : c.descriptors) {
    ASSERT_EQ(d.views.size(), 1u);
    EXPECT_EQ(d.views[0][0], static_cast<float>(d.landmark_id));
    EXPECT_GE(d.views[0][1], 1.0f) << "frame 1 or later";
  }
  // The format holds several views: two landmarks get three each.
  for (std::size_t k = 0; k < 2; ++k) {
    auto& d = c.descriptors[k];
    d.observations = 4;
    d.views.clear();
    for (int v = 0; v < 3; ++v) {
      std::array<float, 64> desc{};
      for (int j = 0; j < 64; ++j) desc[static_cast<std::size_t>(j)] = static_cast<float>(noise(d.landmark_id * 10 + v, j));
      d.views.push_back(desc);
    }
  }
  const std::string path = checkpoint::checkpoint_path(dir, "est", c.sequence);
  ASSERT_TRUE(checkpoint::save_checkpoint(path, c));
  auto back = checkpoint::load_checkpoint(path);
  ASSERT_TRUE(back) << back.error().kind << ": " << back.error().detail;

  // The decoded checkpoint equals the saved one field by field.
  EXPECT_EQ(back->sequence, 3u);
  EXPECT_EQ(back->filter, kind);
  EXPECT_EQ(back->instance, "estimator_" + kind);
  EXPECT_EQ(back->stamp_ns, 4000 * kMs);
  EXPECT_EQ(back->last_odometry_sequence, 200u);
  EXPECT_EQ(back->last_odometry_stamp_ns, a->last_odometry_stamp());
  EXPECT_EQ(back->filter_state.mean, c.filter_state.mean);
  EXPECT_EQ(back->filter_state.dense, c.filter_state.dense);
  EXPECT_EQ(back->filter_state.extra, c.filter_state.extra);
  ASSERT_EQ(back->filter_state.landmarks.size(), c.filter_state.landmarks.size());
  for (std::size_t i = 0; i < c.filter_state.landmarks.size(); ++i) {
    EXPECT_EQ(back->filter_state.landmarks[i].id, c.filter_state.landmarks[i].id);
    EXPECT_EQ(back->filter_state.landmarks[i].posterior_error, c.filter_state.landmarks[i].posterior_error);
    EXPECT_EQ(back->filter_state.landmarks[i].observations, c.filter_state.landmarks[i].observations);
  }
  EXPECT_EQ(back->pipeline.aliases, c.pipeline.aliases);
  EXPECT_EQ(back->pipeline.pending_tracks, c.pipeline.pending_tracks);
  EXPECT_EQ(back->pipeline.last_seen, c.pipeline.last_seen);
  EXPECT_EQ(back->pipeline.archive.size(), c.pipeline.archive.size());
  EXPECT_EQ(back->pipeline.nominal_dt, c.pipeline.nominal_dt);
  EXPECT_EQ(back->pipeline.frames, 40u);
  EXPECT_EQ(back->pipeline.last_M, c.pipeline.last_M);
  ASSERT_TRUE(back->has_descriptors);
  ASSERT_EQ(back->descriptors.size(), c.descriptors.size());
  EXPECT_EQ(back->descriptors[1].landmark_id, c.descriptors[1].landmark_id);
  EXPECT_EQ(back->descriptors[1].views, c.descriptors[1].views);
  if (kind != "ekf") {
    const bool any_error = std::any_of(c.filter_state.landmarks.begin(), c.filter_state.landmarks.end(),
                                       [](const auto& s) { return s.posterior_error.size() > 0; });
    EXPECT_TRUE(any_error) << "SVSF-family snapshots carry posterior errors";
  }

  // A fresh pipeline restored from the file is identical to the running one ...
  auto b = make_pipeline(kind);
  ASSERT_TRUE(checkpoint::restore(*back, *b));
  expect_same_pipeline(*a, *b);
  EXPECT_EQ(b->last_odometry_stamp(), a->last_odometry_stamp());
  // ... with the checkpoint's descriptors (the first view of each).
  ASSERT_EQ(b->descriptors().size(), c.descriptors.size());
  for (const auto& d : c.descriptors) {
    const auto* kept = b->descriptors().find(d.landmark_id);
    ASSERT_NE(kept, nullptr) << "landmark " << d.landmark_id;
    EXPECT_EQ(*kept, d.views.front());
  }

  // ... and continues identically on the same input (frames 41..90: the lap closes, archived
  // landmarks are re-observed and come back).
  std::vector<FrameResult> ra, rb;
  drive(sc, *a, 41, 90, &ra);
  drive(sc, *b, 41, 90, &rb);
  ASSERT_EQ(ra.size(), rb.size());
  for (std::size_t i = 0; i < ra.size(); ++i) {
    EXPECT_EQ(ra[i].pose.x, rb[i].pose.x) << "frame " << i;
    EXPECT_EQ(ra[i].pose.theta, rb[i].pose.theta) << "frame " << i;
    EXPECT_EQ(ra[i].P_rr, rb[i].P_rr) << "frame " << i;
    EXPECT_EQ(ra[i].report.updates, rb[i].report.updates);
    EXPECT_EQ(ra[i].report.new_landmarks, rb[i].report.new_landmarks);
  }
  // (their own tracks: restarted, SlamPipelineOptions::same_track_return)
  EXPECT_GT(b->counters().reactivated + b->counters().restarted, 0u) << "archived landmarks come back after the restart";
  expect_same_pipeline(*a, *b);
  // A frame beyond the odometry (extrapolated with the last velocity and its noise) agrees too.
  auto ea = a->add_frame(sc.frame(9050 * kMs, 91), 0);
  auto eb = b->add_frame(sc.frame(9050 * kMs, 91), 0);
  auto fa = a->flush(), fb = b->flush();
  ASSERT_EQ(fa.size(), 1u);
  ASSERT_EQ(fb.size(), 1u);
  EXPECT_TRUE(fa[0].extrapolated);
  EXPECT_EQ(fa[0].P_rr, fb[0].P_rr);
  expect_same_pipeline(*a, *b);
}

INSTANTIATE_TEST_SUITE_P(Filters, CheckpointRoundTrip, ::testing::Values("ekf", "svsf", "asvsf"));

TEST(Checkpoint, RestoreIntoAnotherFilterKindIsRefused) {
  const auto c = sample_checkpoint("ekf");
  auto p = make_pipeline("svsf");
  auto st = checkpoint::restore(c, *p);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().kind, "wrong_filter");
}

TEST(Checkpoint, RestoreRefusesLandmarksOfAnotherModel) {
  auto c = sample_checkpoint("ekf");
  ASSERT_FALSE(c.filter_state.landmarks.empty());
  // Consistent in itself (point2 slots, mean resized to match) but not for a stereo-point filter.
  for (auto& s : c.filter_state.landmarks) s.kind = LandmarkKind::kPoint2;
  const auto n = 3 + 2 * static_cast<Eigen::Index>(c.filter_state.landmarks.size());
  c.filter_state.mean.conservativeResize(n);
  c.filter_state.dense = Eigen::MatrixXd::Identity(n, n);
  ASSERT_TRUE(checkpoint::validate(c));
  auto p = make_pipeline("ekf");
  p->initialize({1, 2, 0.5}, Eigen::Matrix3d::Identity());
  auto st = checkpoint::restore(c, *p);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().kind, "invalid");
  EXPECT_NE(st.error().detail.find("kind 2"), std::string::npos) << st.error().detail;
  EXPECT_EQ(p->filter().pose().x, 1.0) << "nothing restored";
}

TEST(Checkpoint, CorruptTruncatedAndWrongFilesAreRejected) {
  const auto dir = test::scratch_dir("checkpoint-corrupt");
  const auto c = sample_checkpoint();
  const std::string good = dir + "/good.ckpt";
  ASSERT_TRUE(checkpoint::save_checkpoint(good, c));
  ASSERT_TRUE(checkpoint::load_checkpoint(good));
  const std::string bytes = slurp(good);

  // One bit flipped anywhere: rejected (magic, length, checksum), never loaded.
  for (std::size_t pos : {std::size_t{3}, std::size_t{9}, bytes.size() / 2, bytes.size() - 2}) {
    std::string b = bytes;
    b[pos] = static_cast<char>(b[pos] ^ 0x10);
    spit(dir + "/flip.ckpt", b);
    auto r = checkpoint::load_checkpoint(dir + "/flip.ckpt");
    ASSERT_FALSE(r) << "flip at " << pos;
    EXPECT_TRUE(r.error().kind == "bad_magic" || r.error().kind == "truncated" || r.error().kind == "checksum")
        << r.error().kind << " at " << pos;
  }
  // Truncated.
  spit(dir + "/trunc.ckpt", bytes.substr(0, bytes.size() / 3));
  auto t = checkpoint::load_checkpoint(dir + "/trunc.ckpt");
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().kind, "truncated");
  spit(dir + "/empty.ckpt", "");
  EXPECT_FALSE(checkpoint::load_checkpoint(dir + "/empty.ckpt"));
  EXPECT_EQ(checkpoint::load_checkpoint(dir + "/missing.ckpt").error().kind, "io");
  // Newer schema, other kind.
  write_unvalidated(dir + "/v2.ckpt", c, checkpoint::kSchemaVersion + 1);
  EXPECT_EQ(checkpoint::load_checkpoint(dir + "/v2.ckpt").error().kind, "version");
  write_unvalidated(dir + "/kind.ckpt", c, checkpoint::kSchemaVersion, "place-database");
  EXPECT_EQ(checkpoint::load_checkpoint(dir + "/kind.ckpt").error().kind, "wrong_kind");
  // A valid envelope around garbage.
  ASSERT_TRUE(persist::write_file_atomic(dir + "/garbage.ckpt", checkpoint::kFileKind, 1, std::string("\xff\xff\xff\xff\x0f", 5)));
  EXPECT_EQ(checkpoint::load_checkpoint(dir + "/garbage.ckpt").error().kind, "parse");
}

TEST(Checkpoint, InconsistentContentIsRejectedWithTheFieldNamed) {
  const auto dir = test::scratch_dir("checkpoint-invalid");
  const auto base = sample_checkpoint("svsf");
  ASSERT_GE(base.filter_state.landmarks.size(), 2u);
  ASSERT_TRUE(checkpoint::validate(base));
  struct Case {
    std::string name, field;
    std::function<void(checkpoint::Checkpoint&)> mutate;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const std::vector<Case> cases = {
      {"mean longer than the slots", "filter_state.mean",
       [](auto& c) { c.filter_state.mean.conservativeResize(c.filter_state.mean.size() + 1); c.filter_state.mean.tail(1).setZero(); }},
      {"P not n x n", "filter_state.dense", [](auto& c) { c.filter_state.dense.conservativeResize(c.filter_state.dense.rows() - 3, c.filter_state.dense.cols() - 3); }},
      {"slot dropped", "filter_state.mean", [](auto& c) { c.filter_state.landmarks.pop_back(); }},
      {"NaN in P", "filter_state.dense", [nan](auto& c) { c.filter_state.dense(4, 2) = nan; }},
      {"inf in mean", "filter_state.mean", [inf](auto& c) { c.filter_state.mean(0) = inf; }},
      {"NaN in extra", "filter_state.extra", [nan](auto& c) { c.filter_state.extra.back() = nan; }},
      {"unknown landmark kind", "filter_state.landmarks[0]", [](auto& c) { c.filter_state.landmarks[0].kind = static_cast<LandmarkKind>(4); }},
      {"duplicate id", "filter_state.landmarks[1]", [](auto& c) { c.filter_state.landmarks[1].id = c.filter_state.landmarks[0].id; }},
      {"posterior error non-finite", "posterior_error",
       [inf](auto& c) { c.filter_state.landmarks[0].posterior_error = VecX6::Zero(6); c.filter_state.landmarks[0].posterior_error(5) = inf; }},
      {"xi of the wrong size", "filter_state.xi", [](auto& c) { c.filter_state.xi = Eigen::VectorXd::Zero(2); }},
      {"triplet outside", "filter_state.triplets[0]",
       [](auto& c) { c.filter_state.sparse_triplets.emplace_back(0, static_cast<int>(c.filter_state.mean.size()), 1.0); }},
      {"filter name mismatch", "filter", [](auto& c) { c.filter = "ekf"; }},
      {"no matrix", "filter_state", [](auto& c) { c.filter_state.dense.resize(0, 0); }},
      {"NaN cursor", "pipeline.cursor_pose", [nan](auto& c) { c.pipeline.cursor_pose.y = nan; }},
      {"negative nominal dt", "pipeline.nominal_dt", [](auto& c) { c.pipeline.nominal_dt = -1; }},
      {"archive covariance size", "pipeline.archive[0]",
       [](auto& c) { c.pipeline.archive.resize(1); c.pipeline.archive[0].kind = LandmarkKind::kPoint3; c.pipeline.archive[0].id = 999; c.pipeline.archive[0].mean = VecX6::Zero(3); c.pipeline.archive[0].covariance = MatX6::Zero(2, 2); }},
      {"archived and in the filter", "pipeline.archive[0]",
       [](auto& c) { c.pipeline.archive.resize(1); c.pipeline.archive[0].kind = LandmarkKind::kPoint3; c.pipeline.archive[0].id = c.filter_state.landmarks[0].id; c.pipeline.archive[0].mean = VecX6::Zero(3); c.pipeline.archive[0].covariance = MatX6::Identity(3, 3); }},
      {"NaN descriptor", "descriptors[0]",
       [](auto& c) { c.has_descriptors = true; c.descriptors.resize(1); c.descriptors[0].views.resize(1); c.descriptors[0].views[0][7] = std::numeric_limits<float>::quiet_NaN(); }},
  };
  for (const auto& k : cases) {
    auto c = base;
    k.mutate(c);
    const std::string path = dir + "/bad.ckpt";
    // save_checkpoint refuses to write it ...
    auto st = checkpoint::save_checkpoint(path, c);
    ASSERT_FALSE(st) << k.name;
    EXPECT_EQ(st.error().kind, "invalid") << k.name;
    // ... and a file holding it (written by something else) is rejected on load, naming the field.
    write_unvalidated(path, c);
    auto r = checkpoint::load_checkpoint(path);
    ASSERT_FALSE(r) << k.name;
    EXPECT_EQ(r.error().kind, "invalid") << k.name << ": " << r.error().detail;
    EXPECT_NE(r.error().detail.find(k.field), std::string::npos) << k.name << ": " << r.error().detail;
    EXPECT_NE(r.error().detail.find(path), std::string::npos) << k.name << ": " << r.error().detail;
  }
}

TEST(Checkpoint, SparseInformationFormRoundTrips) {
  // SEIF-style snapshot (triplets + xi, no dense matrix): the format carries it exactly.
  auto c = sample_checkpoint("ekf");
  c.filter = c.filter_state.filter = "seif";
  const auto n = static_cast<int>(c.filter_state.mean.size());
  c.filter_state.xi = c.filter_state.mean * 2.0;
  for (int i = 0; i < n; ++i) c.filter_state.sparse_triplets.emplace_back(i, i, 1.0 + i);
  c.filter_state.sparse_triplets.emplace_back(0, n - 1, -0.25);
  c.filter_state.sparse_triplets.emplace_back(n - 1, 0, -0.25);
  c.filter_state.dense.resize(0, 0);
  auto bytes = checkpoint::encode(c);
  ASSERT_TRUE(bytes);
  auto back = checkpoint::decode(*bytes);
  ASSERT_TRUE(back) << back.error().detail;
  EXPECT_EQ(back->filter_state.dense.size(), 0);
  EXPECT_EQ(back->filter_state.xi, c.filter_state.xi);
  ASSERT_EQ(back->filter_state.sparse_triplets.size(), c.filter_state.sparse_triplets.size());
  for (std::size_t i = 0; i < c.filter_state.sparse_triplets.size(); ++i) {
    EXPECT_EQ(back->filter_state.sparse_triplets[i].row(), c.filter_state.sparse_triplets[i].row());
    EXPECT_EQ(back->filter_state.sparse_triplets[i].col(), c.filter_state.sparse_triplets[i].col());
    EXPECT_EQ(back->filter_state.sparse_triplets[i].value(), c.filter_state.sparse_triplets[i].value());
  }
}

TEST(Checkpoint, NewestValidSkipsCorruptNewestAndReportsIt) {
  const auto dir = test::scratch_dir("checkpoint-scan");
  auto c = sample_checkpoint();
  auto nf = checkpoint::newest_valid_checkpoint(dir, "est");
  ASSERT_FALSE(nf);
  EXPECT_EQ(nf.error().kind, "not_found");

  for (std::uint64_t seq : {1, 2, 3, 4}) {
    c.sequence = seq;
    auto p = checkpoint::save_rotating(dir, "est", c, 3);
    ASSERT_TRUE(p) << p.error().detail;
  }
  // Keep 3: sequence 1 was pruned. Other prefixes and stray names are ignored.
  spit(dir + "/est-000000000099.ckpt.tmp.123", "partial");
  spit(dir + "/estimator-000000000100.ckpt", "other prefix");
  spit(dir + "/est-latest.ckpt", "not a sequence");
  const auto files = checkpoint::list_checkpoints(dir, "est");
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].sequence, 4u);
  EXPECT_EQ(files[2].sequence, 2u);

  // Newest truncated (a crash mid-copy by some other tool), the next one bit-flipped.
  const std::string p4 = checkpoint::checkpoint_path(dir, "est", 4), p3 = checkpoint::checkpoint_path(dir, "est", 3);
  const std::string b4 = slurp(p4);
  spit(p4, b4.substr(0, b4.size() - 100));
  std::string b3 = slurp(p3);
  b3[b3.size() / 2] = static_cast<char>(b3[b3.size() / 2] ^ 1);
  spit(p3, b3);
  auto r = checkpoint::newest_valid_checkpoint(dir, "est");
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_EQ(r->path, checkpoint::checkpoint_path(dir, "est", 2));
  EXPECT_EQ(r->checkpoint.sequence, 2u);
  ASSERT_EQ(r->skipped.size(), 2u);
  EXPECT_EQ(r->skipped[0].path, p4);
  EXPECT_EQ(r->skipped[0].error.kind, "truncated");
  EXPECT_EQ(r->skipped[1].path, p3);
  EXPECT_EQ(r->skipped[1].error.kind, "checksum");

  // A higher sequence written without zero padding still sorts first (numeric order).
  c.sequence = 10;
  ASSERT_TRUE(checkpoint::save_checkpoint(dir + "/est-10.ckpt", c));
  EXPECT_EQ(checkpoint::newest_valid_checkpoint(dir, "est")->checkpoint.sequence, 10u);

  // None valid: not_found listing every file and why.
  spit(dir + "/est-10.ckpt", "junk");
  spit(checkpoint::checkpoint_path(dir, "est", 2), "junk");
  auto none = checkpoint::newest_valid_checkpoint(dir, "est");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, "not_found");
  EXPECT_NE(none.error().detail.find("est-10.ckpt (bad_magic"), std::string::npos) << none.error().detail;
  EXPECT_NE(none.error().detail.find("checksum"), std::string::npos) << none.error().detail;
}

TEST(CheckpointWriter, BackgroundWritesContinueTheSequenceRotateAndKeepTheNewestState) {
  const auto dir = test::scratch_dir("checkpoint-writer");
  auto c = sample_checkpoint();
  c.sequence = 41;  // a previous run's file: the writer continues after it, never overwrites it
  ASSERT_TRUE(checkpoint::save_checkpoint(checkpoint::checkpoint_path(dir, "est", 41), c));
  std::vector<checkpoint::WriteResult> results;
  std::mutex m;
  {
    checkpoint::AsyncWriter w(dir, "est", 2, [&](const checkpoint::WriteResult& r) {
      std::lock_guard<std::mutex> lock(m);
      results.push_back(r);
    });
    for (std::uint64_t k = 0; k < 20; ++k) {
      auto ck = c;
      ck.last_odometry_sequence = 1000 + k;  // marks which state a file holds
      w.submit(std::move(ck));
    }
    auto last = c;
    last.last_odometry_sequence = 5000;
    const auto r = w.write_now(std::move(last));
    ASSERT_FALSE(r.error) << r.error->detail;
    EXPECT_EQ(r.sequence, 62u);  // 42..61 were handed to submit()
    // Written or superseded: nothing queued up without bound.
    std::lock_guard<std::mutex> lock(m);
    EXPECT_EQ(results.size() + w.superseded(), 21u);
  }
  for (const auto& r : results) EXPECT_FALSE(r.error) << r.error->detail;
  const auto files = checkpoint::list_checkpoints(dir, "est");
  ASSERT_EQ(files.size(), 2u);  // keep = 2
  EXPECT_EQ(files[0].sequence, 62u);
  auto newest = checkpoint::load_checkpoint(files[0].path);
  ASSERT_TRUE(newest) << newest.error().detail;
  EXPECT_EQ(newest->last_odometry_sequence, 5000u);
  EXPECT_EQ(newest->sequence, 62u);
}

TEST(CheckpointWriter, ResumeSkipsCorruptAndForeignFilesAndContinuesIdentically) {
  const auto dir = test::scratch_dir("checkpoint-resume");
  RingScenario sc;
  auto ref = make_pipeline("ekf");
  ref->initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  drive(sc, *ref, 1, 12);
  auto good = checkpoint::capture(*ref);
  good.sequence = 3;
  ASSERT_TRUE(checkpoint::save_checkpoint(checkpoint::checkpoint_path(dir, "est", 3), good));
  // Newer: a checkpoint of another filter kind (the config changed) and a torn file.
  auto other = sample_checkpoint("asvsf");
  ASSERT_TRUE(checkpoint::save_checkpoint(checkpoint::checkpoint_path(dir, "est", 4), other));
  spit(checkpoint::checkpoint_path(dir, "est", 5), slurp(checkpoint::checkpoint_path(dir, "est", 3)).substr(0, 200));

  auto resumed = make_pipeline("ekf");
  auto r = checkpoint::resume(dir, "est", *resumed);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_EQ(r->path, checkpoint::checkpoint_path(dir, "est", 3));
  ASSERT_EQ(r->skipped.size(), 2u);
  EXPECT_EQ(r->skipped[0].error.kind, "truncated");
  EXPECT_EQ(r->skipped[1].error.kind, "wrong_filter");
  expect_same_pipeline(*ref, *resumed);
  // Continuing on the same input gives the same result as never stopping.
  drive(sc, *ref, 13, 20);
  drive(sc, *resumed, 13, 20);
  expect_same_pipeline(*ref, *resumed);

  auto empty_dir = test::scratch_dir("checkpoint-resume-none");
  auto fresh = make_pipeline("ekf");
  auto none = checkpoint::resume(empty_dir, "est", *fresh);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, "not_found");
  EXPECT_FALSE(fresh->initialized());
}
