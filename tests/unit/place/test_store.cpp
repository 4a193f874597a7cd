// PlaceStore (common/place store.hpp): snapshot + journal recovery of the keyframe database.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "dvslam/place/store.hpp"
#include "place_test_world.hpp"
#include "test_support.hpp"

namespace dvslam::place {
namespace {

namespace fs = std::filesystem;
using testing::World;
using testing::WorldOptions;

std::shared_ptr<const Vocabulary> vocabulary_for(const World& w, int k = 8, int L = 4) {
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

PlaceDatabaseOptions db_options() {
  PlaceDatabaseOptions o;
  o.min_keyframe_gap = 20;
  o.min_time_gap_s = 10;
  o.max_match_distance_m = 1.0;
  o.max_match_yaw_rad = 30.0 * M_PI / 180.0;
  return o;
}

struct Fixture {
  World world = testing::make_world(WorldOptions{});
  std::shared_ptr<const Vocabulary> vocab = vocabulary_for(world);
};
const Fixture& fixture() {
  static const Fixture f;
  return f;
}

/// The service's loop over frames [from, to): query, add as keyframe, journal; compact when the journal
/// holds `snapshot_every` records (0: never). Returns the query results.
std::vector<QueryResult> feed(PlaceDatabase& db, PlaceStore* store, std::size_t from, std::size_t to,
                              std::size_t snapshot_every = 0) {
  const auto& w = fixture().world;
  std::vector<QueryResult> out;
  for (std::size_t i = from; i < std::min(to, w.frames.size()); ++i) {
    out.push_back(db.query_detailed(w.frames[i].frame, w.frames[i].pose));
    EXPECT_TRUE(db.add_keyframe(w.frames[i].frame, w.frames[i].pose));
    if (!store) continue;
    auto st = store->append(db);
    EXPECT_TRUE(st) << st.error().detail;
    if (snapshot_every > 0 && store->journal_records() >= snapshot_every) {
      st = store->compact(db);
      EXPECT_TRUE(st) << st.error().detail;
    }
  }
  return out;
}

void expect_same(const std::vector<QueryResult>& a, const std::vector<QueryResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].outcome, b[i].outcome) << i;
    EXPECT_EQ(a[i].consistency, b[i].consistency) << i;
    EXPECT_DOUBLE_EQ(a[i].previous_score, b[i].previous_score) << i;
    ASSERT_EQ(a[i].candidates.size(), b[i].candidates.size()) << i;
    for (std::size_t c = 0; c < a[i].candidates.size(); ++c) {
      EXPECT_EQ(a[i].candidates[c].entry, b[i].candidates[c].entry);
      EXPECT_DOUBLE_EQ(a[i].candidates[c].score, b[i].candidates[c].score);
    }
    ASSERT_EQ(a[i].match.has_value(), b[i].match.has_value()) << i;
    if (a[i].match) {
      EXPECT_EQ(a[i].match->keyframe_index, b[i].match->keyframe_index);
      EXPECT_EQ(a[i].match->inliers, b[i].match->inliers);
      EXPECT_TRUE(a[i].match->T_kf_query.isApprox(b[i].match->T_kf_query, 1e-12));
    }
  }
}

PlaceStoreOptions options_in(const std::string& dir) {
  PlaceStoreOptions o;
  o.dir = dir;
  o.keep_snapshots = 2;
  return o;
}

StoreRecovery open_ok(const std::string& dir) {
  auto r = PlaceStore::open(options_in(dir), fixture().vocab, db_options());
  EXPECT_TRUE(r) << r.error().kind << ": " << r.error().detail;
  if (!r) throw std::runtime_error("open failed");
  return std::move(r).value();
}

std::size_t count_files(const std::string& dir, const std::string& ext) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ext) ++n;
  return n;
}

TEST(PlaceStore, EmptyFolderStartsEmptyWithASnapshotAndAJournal) {
  const std::string dir = test::scratch_dir("placestore_empty");
  auto r = open_ok(dir + "/state/place");  // created, nested
  EXPECT_EQ(r.database.size(), 0u);
  EXPECT_TRUE(r.report.snapshot.empty());
  EXPECT_TRUE(r.report.compacted);
  EXPECT_EQ(r.store.sequence(), 1u);
  EXPECT_TRUE(fs::exists(r.store.snapshot_path(1)));
  EXPECT_TRUE(fs::exists(r.store.journal_path(1)));
  fs::remove_all(dir);
}

TEST(PlaceStore, RestoredDatabaseAnswersQueriesIdentically) {
  const std::string dir = test::scratch_dir("placestore_rt");
  const auto& f = fixture();
  PlaceDatabase reference(f.vocab, db_options());
  {
    auto r = open_ok(dir);
    // 80 keyframes with a compaction every 30: snapshots at 30 and 60, 20 records in the last journal.
    // The process "crashes" here (no shutdown compaction).
    feed(r.database, &r.store, 0, 80, 30);
    EXPECT_EQ(r.store.stored_keyframes(), 80u);
    feed(reference, nullptr, 0, 80);
  }
  auto r = open_ok(dir);
  EXPECT_EQ(r.database.size(), 80u);
  EXPECT_EQ(r.report.snapshot_keyframes, 60u) << r.report.summary();
  EXPECT_EQ(r.report.replayed, 20u);
  EXPECT_EQ(r.report.torn, 0u);
  EXPECT_FALSE(r.report.compacted) << "a clean journal is continued, not rewritten";
  EXPECT_EQ(count_files(dir, ".snapshot"), 2u) << "rotation keeps keep_snapshots";
  // the second lap (revisits: loops are found) gives the same answers on the restored database,
  // including the temporal-consistency state carried by the last journal record
  const auto a = feed(reference, nullptr, 80, 128);
  const auto b = feed(r.database, &r.store, 80, 128);
  expect_same(a, b);
  int matches = 0;
  for (const auto& q : a) matches += q.match ? 1 : 0;
  EXPECT_GT(matches, 10);
  fs::remove_all(dir);
}

TEST(PlaceStore, TornLastJournalRecordLosesOnlyThatKeyframe) {
  const std::string dir = test::scratch_dir("placestore_torn");
  std::string journal;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 40);
    journal = r.store.journal_path(r.store.sequence());
  }
  const auto size = fs::file_size(journal);
  fs::resize_file(journal, size - 1000);  // kill -9 in the middle of the last write
  {
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 39u) << r.report.summary();
    EXPECT_EQ(r.report.torn, 1u);
    EXPECT_GT(r.report.discarded_bytes, 0u);
    EXPECT_FALSE(r.report.compacted) << "the torn tail is truncated and the journal continued";
    EXPECT_LT(fs::file_size(journal), size - 1000);
    // keep going after the repair: the new records follow the truncated prefix
    for (std::size_t i = 39; i < 45; ++i) {
      ASSERT_TRUE(r.database.add_keyframe(fixture().world.frames[i].frame, fixture().world.frames[i].pose));
      ASSERT_TRUE(r.store.append(r.database));
    }
  }
  auto r = open_ok(dir);
  EXPECT_EQ(r.database.size(), 45u) << r.report.summary();
  EXPECT_EQ(r.report.torn, 0u);
  for (std::size_t i = 0; i < r.database.size(); ++i) EXPECT_EQ(r.database.frame_index(i), fixture().world.frames[i].frame.frame_index);
  fs::remove_all(dir);
}

TEST(PlaceStore, CorruptRecordEndsTheValidPrefix) {
  const std::string dir = test::scratch_dir("placestore_corrupt_rec");
  std::string journal;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 30);
    journal = r.store.journal_path(r.store.sequence());
  }
  // flip a byte in the middle of the file: records from the damaged one on are dropped
  const auto size = fs::file_size(journal);
  {
    std::fstream io(journal, std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(static_cast<std::streamoff>(size / 2));
    char c = 0;
    io.read(&c, 1);
    c = static_cast<char>(c ^ 0x5a);
    io.seekp(static_cast<std::streamoff>(size / 2));
    io.write(&c, 1);
  }
  auto r = open_ok(dir);
  EXPECT_GE(r.database.size(), 13u) << r.report.summary();
  EXPECT_LE(r.database.size(), 16u);
  EXPECT_EQ(r.report.torn, 1u);
  fs::remove_all(dir);
}

TEST(PlaceStore, CorruptNewestSnapshotFallsBackToThePreviousOnePlusTheJournals) {
  const std::string dir = test::scratch_dir("placestore_fallback");
  std::string newest;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 70, 25);  // snapshots at 0 (open), 25, 50; 20 records after the last
    newest = r.store.snapshot_path(r.store.sequence());
  }
  {
    std::fstream io(newest, std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(static_cast<std::streamoff>(fs::file_size(newest) / 2));
    io.write("garbage!", 8);
  }
  {
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 70u) << r.report.summary();
    ASSERT_EQ(r.report.skipped_snapshots.size(), 1u);
    EXPECT_EQ(r.report.skipped_snapshots[0].error.kind, "checksum");
    EXPECT_EQ(r.report.snapshot_keyframes, 25u);
    EXPECT_EQ(r.report.replayed, 45u);     // the previous journal (25..49) and the newest (50..69)
    EXPECT_EQ(r.report.duplicates, 0u);
    EXPECT_TRUE(r.report.compacted);       // a fresh snapshot above the broken one
    EXPECT_TRUE(fs::exists(newest + ".rejected"));
    for (std::size_t i = 0; i < 70; ++i) EXPECT_EQ(r.database.frame_index(i), fixture().world.frames[i].frame.frame_index);
  }
  auto r = open_ok(dir);
  EXPECT_EQ(r.database.size(), 70u);
  EXPECT_TRUE(r.report.skipped_snapshots.empty());
  EXPECT_EQ(r.report.replayed, 0u);
  EXPECT_FALSE(r.report.compacted);
  fs::remove_all(dir);
}

TEST(PlaceStore, KilledInTheMiddleOfACompactionLeavesALoadableState) {
  const std::string dir = test::scratch_dir("placestore_kill");
  const auto& f = fixture();
  std::uint64_t seq = 0;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 30);
    seq = r.store.sequence();
    // killed while writing the next snapshot: its temporary (half written) and a journal temporary stay
    std::ofstream(r.store.snapshot_path(seq + 1) + ".tmp.99999") << "DVSLAMF1 half a snapshot";
    std::ofstream(r.store.journal_path(seq + 1) + ".tmp.99999") << "DVSLAMJ1";
  }
  {
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 30u) << r.report.summary();
    EXPECT_EQ(r.report.stale_temporaries, 2u);
    EXPECT_EQ(r.store.sequence(), seq);
    // killed after the snapshot's rename, before its journal exists: run a compaction, remove its journal
    ASSERT_TRUE(feed(r.database, &r.store, 30, 35).size() == 5);
    ASSERT_TRUE(r.store.compact(r.database));
    ASSERT_EQ(r.store.sequence(), seq + 1);
    fs::remove(r.store.journal_path(seq + 1));
  }
  {
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 35u) << r.report.summary();
    EXPECT_EQ(r.report.snapshot_sequence, seq + 1);
    EXPECT_EQ(r.report.snapshot_keyframes, 35u);
    EXPECT_FALSE(r.report.compacted) << "only the missing journal is created";
    EXPECT_TRUE(fs::exists(r.store.journal_path(seq + 1)));
    feed(r.database, &r.store, 35, 40);
  }
  {
    // killed after the new journal, before pruning: more files than kept, still consistent
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 40u) << r.report.summary();
    EXPECT_EQ(r.report.replayed, 5u);
    // a snapshot whose journal header is broken (killed during the journal's creation is impossible:
    // it is renamed into place; a damaged header is skipped like a corrupt file)
  }
  (void)f;
  fs::remove_all(dir);
}

TEST(PlaceStore, BrokenJournalHeaderIsSkippedAForeignVocabularyRefused) {
  const std::string dir = test::scratch_dir("placestore_header");
  std::string journal;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 10, 6);  // snapshot at 6 keyframes, 4 records after it
    journal = r.store.journal_path(r.store.sequence());
  }
  {
    std::fstream io(journal, std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(9);
    io.write("\xff\xff", 2);  // inside the header record's length / checksum
  }
  {
    auto r = open_ok(dir);
    EXPECT_EQ(r.database.size(), 6u) << r.report.summary();  // the snapshot: the journal's records are lost
    ASSERT_EQ(r.report.skipped_journals.size(), 1u);
    EXPECT_TRUE(r.report.compacted);
  }
  // another vocabulary is a configuration error, not corruption: refuse rather than bury a valid map
  auto other = vocabulary_for(fixture().world, 6, 3);
  const auto files_before = count_files(dir, ".snapshot") + count_files(dir, ".journal");
  auto r = PlaceStore::open(options_in(dir), other, db_options());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "vocabulary_mismatch");
  EXPECT_EQ(count_files(dir, ".snapshot") + count_files(dir, ".journal"), files_before);
  EXPECT_EQ(open_ok(dir).database.size(), 6u);
  fs::remove_all(dir);
}

TEST(PlaceStore, MutatedJournalsRecoverAPrefixAndNeverCrash) {
  const std::string dir = test::scratch_dir("placestore_mutate");
  std::string journal, original;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 12);
    journal = r.store.journal_path(r.store.sequence());
  }
  {
    std::ifstream in(journal, std::ios::binary);
    original.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string saved = dir + "-saved";
  fs::remove_all(saved);
  fs::copy(dir, saved);
  std::mt19937_64 rng(9);
  for (int it = 0; it < 40; ++it) {
    fs::remove_all(dir);
    fs::copy(saved, dir);
    std::string m = original;
    std::uniform_int_distribution<std::size_t> pos(0, m.size() - 1);
    switch (it % 4) {
      case 0: m[pos(rng)] ^= static_cast<char>(1 + rng() % 255); break;            // bit rot
      case 1: m.resize(pos(rng)); break;                                            // torn anywhere
      case 2: m.insert(pos(rng), std::string(1 + rng() % 64, '\0')); break;         // garbage inserted
      default: for (int k = 0; k < 4; ++k) m[pos(rng)] = static_cast<char>(rng()); break;
    }
    std::ofstream(journal, std::ios::binary | std::ios::trunc) << m;
    auto r = PlaceStore::open(options_in(dir), fixture().vocab, db_options());
    ASSERT_TRUE(r) << it << ": " << r.error().detail;
    ASSERT_LE(r->database.size(), 12u);
    for (std::size_t i = 0; i < r->database.size(); ++i)
      EXPECT_EQ(r->database.frame_index(i), fixture().world.frames[i].frame.frame_index) << it;
  }
  fs::remove_all(saved);
  fs::remove_all(dir);
}

TEST(PlaceStore, IncrementalCompactionInterleavesWithNewKeyframes) {
  const std::string dir = test::scratch_dir("placestore_incr");
  const auto& w = fixture().world;
  PlaceDatabase reference(fixture().vocab, db_options());
  feed(reference, nullptr, 0, 70);
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 50);
    ASSERT_TRUE(r.store.begin_compaction(r.database));
    std::size_t steps = 0;
    // 4 snapshot keyframes per new keyframe: the snapshot catches up with a growing database
    for (std::size_t i = 50; i < 70; ++i) {
      (void)r.database.query_detailed(w.frames[i].frame, w.frames[i].pose);  // as the reference
      ASSERT_TRUE(r.database.add_keyframe(w.frames[i].frame, w.frames[i].pose));
      ASSERT_TRUE(r.store.append(r.database));
      if (!r.store.compacting()) continue;
      auto done = r.store.compaction_step(r.database, 4);
      ASSERT_TRUE(done) << done.error().detail;
      ++steps;
    }
    EXPECT_FALSE(r.store.compacting());
    EXPECT_EQ(r.store.sequence(), 2u);
    EXPECT_GT(r.store.snapshot_keyframes(), 50u);  // it caught up with keyframes added while it ran
    EXPECT_EQ(r.store.stored_keyframes(), 70u);
    EXPECT_GE(steps, 17u);
  }
  auto r = open_ok(dir);
  EXPECT_EQ(r.database.size(), 70u) << r.report.summary();
  EXPECT_EQ(r.report.snapshot_sequence, 2u);
  EXPECT_EQ(r.report.snapshot_keyframes + r.report.replayed, 70u);
  expect_same(feed(reference, nullptr, 70, 128), feed(r.database, nullptr, 70, 128));
  fs::remove_all(dir);
}

TEST(PlaceStore, CompactionPolicyGrowsGeometrically) {
  const std::string dir = test::scratch_dir("placestore_policy");
  auto o = options_in(dir);
  o.compact_every = 10;
  o.compact_growth = 1.0;
  auto opened = PlaceStore::open(o, fixture().vocab, db_options());
  ASSERT_TRUE(opened);
  auto& r = *opened;
  std::vector<std::size_t> at;  // database sizes at which a compaction was wanted
  const auto& w = fixture().world;
  for (std::size_t i = 0; i < 100; ++i) {
    ASSERT_TRUE(r.database.add_keyframe(w.frames[i].frame, w.frames[i].pose));
    ASSERT_TRUE(r.store.append(r.database));
    if (r.store.wants_compaction()) {
      at.push_back(r.database.size());
      ASSERT_TRUE(r.store.compact(r.database));
    }
  }
  EXPECT_EQ(at, (std::vector<std::size_t>{10, 20, 40, 80}));
  fs::remove_all(dir);
}

TEST(PlaceStore, IncompleteOrDamagedSnapshotsAreRejectedAsAWhole) {
  const std::string dir = test::scratch_dir("placestore_snapfile");
  std::string snap;
  {
    auto r = open_ok(dir);
    feed(r.database, &r.store, 0, 8);
    ASSERT_TRUE(r.store.compact(r.database));
    snap = r.store.snapshot_path(r.store.sequence());
  }
  auto good = PlaceStore::load_snapshot(snap, fixture().vocab, db_options());
  ASSERT_TRUE(good) << good.error().detail;
  EXPECT_EQ(good->size(), 8u);
  std::string bytes;
  {
    std::ifstream in(snap, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto load_mutated = [&](const std::string& m) {
    const std::string p = dir + "/m.snapshot";
    std::ofstream(p, std::ios::binary | std::ios::trunc) << m;
    return PlaceStore::load_snapshot(p, fixture().vocab, db_options());
  };
  // the trailer cut off (killed before the rename can never produce it, a disk can): incomplete
  auto cut = load_mutated(bytes.substr(0, bytes.size() - 20));
  ASSERT_FALSE(cut);
  EXPECT_EQ(cut.error().kind, "truncated");
  // a whole keyframe record dropped: the entries and the trailer's record checksum disagree
  std::string tail = bytes + bytes.substr(bytes.size() - 40);
  auto extra = load_mutated(tail);
  ASSERT_FALSE(extra);
  auto flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  EXPECT_EQ(load_mutated(flipped).error().kind, "checksum");
  EXPECT_EQ(load_mutated("DVSLAMJ1 a journal").error().kind, "bad_magic");
  EXPECT_EQ(load_mutated("").error().kind, "bad_magic");
  fs::remove_all(dir);
}

TEST(PlaceStore, OneWriterPerFolder) {
  const std::string dir = test::scratch_dir("placestore_lock");
  auto a = open_ok(dir);
  auto b = PlaceStore::open(options_in(dir), fixture().vocab, db_options());
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().kind, "locked");
  PlaceStoreOptions bad = options_in(dir);
  bad.keep_snapshots = 0;
  EXPECT_EQ(PlaceStore::open(bad, fixture().vocab, db_options()).error().kind, "invalid");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace dvslam::place
