// Fuzz target place_store: the crash-safe state folder of the place database (place::PlaceStore,
// common/place store.hpp: <prefix>-<seq>.snapshot and <prefix>-<seq>.journal record logs with CRC-32C,
// recovery in open()). The input encodes the contents of a state folder (layout in targets.hpp); the
// target writes it into a fresh private folder, opens a PlaceStore on it and checks the contract: a clean
// error, or a usable database (consistent with the recovery report, finite, answering a query) that
// keeps what is appended to it across a re-open.
#include <google/protobuf/stubs/logging.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "dvslam/persist/file.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/store.hpp"
#include "fuzz_common.hpp"
#include "place.pb.h"
#include "place_fixtures.hpp"

namespace dvslam::fuzz {
using namespace detail;
namespace fs = std::filesystem;

namespace {

constexpr const char* kPrefix = "place";
constexpr int kFeatures = 4;  // features per keyframe (small records: a small corpus, fast iterations)

// Input layout (see targets.hpp): byte 0 = flags, then for each file present, in slot order,
// u32 LE length | body (a length beyond the input takes the rest).
enum Flag : std::uint8_t {
  kSnapshotA = 1 << 0,
  kJournalA = 1 << 1,
  kSnapshotB = 1 << 2,
  kJournalB = 1 << 3,
  kFixChecksums = 1 << 4,  // the target rewrites every record's CRC (and a snapshot trailer's chained CRC)
  kStaleTemporary = 1 << 5,
  kSequenceShift = 6,  // bits 6-7: the slots' sequence numbers (kSequences)
};
constexpr int kSlots = 5;  // snapshot a, journal a, snapshot b, journal b, stale temporary
/// (a, b) sequence numbers: consecutive, with a hole, swapped, and b at the 18-digit limit of the names.
constexpr std::uint64_t kSequences[4][2] = {{1, 2}, {1, 3}, {2, 1}, {1, 999'999'999'999'999'999ull}};

std::uint32_t get_u32(const std::string& s, std::size_t p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(s[p + i])) << (8 * i);
  return v;
}
void put_u32(std::string& s, std::size_t p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s[p + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}
std::string u32_bytes(std::uint32_t v) {
  std::string s(4, '\0');
  put_u32(s, 0, v);
  return s;
}
std::uint32_t chain_crc(std::uint32_t chain, std::uint32_t record_crc) {
  const std::string b = u32_bytes(record_crc);
  return persist::crc32c(b.data(), b.size(), chain);
}

/// Makes every complete record's CRC match its payload, so that mutations of the payloads reach the
/// protobuf parsing and the validation behind the checksums; in a snapshot, also the trailer's CRC
/// chained over the earlier records (store.hpp).
std::string fix_checksums(std::string b, bool snapshot) {
  std::size_t p = 8, last = std::string::npos;  // after the magic
  std::uint32_t chain = 0, chain_before_last = 0;
  while (p + 8 <= b.size()) {
    const std::uint32_t len = get_u32(b, p);
    if (len > b.size() - p - 8) break;
    const std::uint32_t crc = persist::crc32c(b.data() + p + 8, len);
    put_u32(b, p + 4, crc);
    last = p;
    chain_before_last = chain;
    chain = chain_crc(chain, crc);
    p += 8 + len;
  }
  if (snapshot && last != std::string::npos) {
    const std::uint32_t len = get_u32(b, last);
    place::pb::PlaceStoreRecord r;
    if (r.ParseFromArray(b.data() + last + 8, static_cast<int>(len)) && r.has_trailer()) {
      r.mutable_trailer()->set_records_crc(chain_before_last);
      const std::string payload = r.SerializeAsString();
      const std::string rec = u32_bytes(static_cast<std::uint32_t>(payload.size())) +
                              u32_bytes(persist::crc32c(payload.data(), payload.size())) + payload;
      b.replace(last, 8 + len, rec);
    }
  }
  return b;
}

std::string slot_name(int slot, std::uint8_t flags) {
  const auto& seq = kSequences[flags >> kSequenceShift];
  std::string digits = std::to_string(seq[slot < 2 ? 0 : 1]);
  if (digits.size() < 12) digits.insert(0, 12 - digits.size(), '0');
  switch (slot) {
    case 0:
    case 2: return std::string(kPrefix) + "-" + digits + ".snapshot";
    case 1:
    case 3: return std::string(kPrefix) + "-" + digits + ".journal";
    default: return std::string(kPrefix) + "-000000000007.snapshot.tmp.4242";
  }
}
bool slot_present(int slot, std::uint8_t flags) { return slot < 4 ? (flags >> slot) & 1 : (flags & kStaleTemporary) != 0; }

/// A fresh, empty state folder inside this process's scratch directory.
std::string fresh_folder() {
  const std::string dir = scratch() + "/state";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  return dir;
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  check(static_cast<bool>(out), "cannot write " + path);
}

place::PlaceStoreOptions store_options(const std::string& dir) {
  place::PlaceStoreOptions o;
  o.dir = dir;
  o.prefix = kPrefix;
  o.sync_journal = false;  // a scratch folder: no need to wait for the disk (compactions still fsync)
  return o;
}

/// The database is finite and its parts agree with each other.
void check_database(const place::PlaceDatabase& db) {
  for (std::size_t e = 0; e < db.size(); ++e) {
    const auto& f = db.features(e);
    const std::size_t n = f.size();
    check(n > 0, "recovered keyframe " + std::to_string(e) + " without features");
    check(f.pixels.size() == n && f.laplacian.size() == n && f.has_point.size() == n && f.points_B.size() == n &&
              f.cov_B.size() == n && f.track_ids.size() == n && f.landmark_ids.size() == n,
          "recovered keyframe " + std::to_string(e) + ": feature arrays of different sizes");
    for (std::size_t i = 0; i < n; ++i) {
      for (float x : f.descriptors[i]) check_finite(static_cast<double>(x), "recovered descriptor");
      check_finite(f.pixels[i], "recovered pixel");
      check_finite(f.points_B[i], "recovered point");
      check_finite(f.cov_B[i], "recovered covariance");
    }
    for (const auto& [w, weight] : db.bow(e).entries) {
      check(w < db.vocabulary().num_words(), "recovered bag of words: word out of range");
      check(std::isfinite(weight) && weight >= 0.f, "recovered bag of words: bad weight");
    }
  }
}

}  // namespace

int place_store(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  google::protobuf::LogSilencer quiet;
  const std::uint8_t flags = data[0];
  const std::string in = bytes_of(data + 1, size - 1);
  const std::string dir = fresh_folder();
  std::size_t p = 0;
  for (int slot = 0; slot < kSlots; ++slot) {
    if (!slot_present(slot, flags)) continue;
    std::size_t len = in.size() - p;
    if (p + 4 <= in.size()) {
      len = std::min<std::size_t>(get_u32(in, p), in.size() - p - 4);
      p += 4;
    }
    std::string body = in.substr(p, len);
    p += len;
    if ((flags & kFixChecksums) && slot < 4) body = fix_checksums(std::move(body), slot % 2 == 0);
    write_file(dir + "/" + slot_name(slot, flags), body);
  }

  const auto vocab = tiny_vocabulary();
  std::size_t n1 = 0;
  std::vector<std::uint64_t> frames;
  {
    auto rec = place::PlaceStore::open(store_options(dir), vocab, {});
    if (!rec) {
      check_error(rec.error(), "PlaceStore::open");
      return 0;
    }
    note_accepted();
    auto& db = rec->database;
    auto& store = rec->store;
    const auto& r = rec->report;
    const std::string what = "PlaceStore::open (" + r.summary() + ")";
    check(!r.summary().empty(), what + ": empty summary");
    check(r.keyframes == db.size(), what + ": the report counts " + std::to_string(r.keyframes) + " keyframes, the database holds " +
                                        std::to_string(db.size()));
    check(r.snapshot_keyframes + r.replayed == db.size(), what + ": snapshot + replayed records != keyframes");
    check(store.stored_keyframes() == db.size(), what + ": the store has " + std::to_string(store.stored_keyframes()) +
                                                     " keyframes on disk, the database " + std::to_string(db.size()));
    check(store.journal_records() <= db.size(), what + ": more journal records than keyframes");
    check(!store.compacting(), what + ": a compaction left running");
    check(r.stale_temporaries == (slot_present(4, flags) ? 1u : 0u), what + ": stale temporaries miscounted");
    check_database(db);
    // A query works on what was recovered.
    const auto q = db.query_detailed(place_frame(91, kFeatures), core::Pose2(3.0, 1.0, 0.2));
    check(!q.outcome.empty(), what + ": query without an outcome");
    for (const auto& c : q.candidates)
      check(c.entry < db.size() && std::isfinite(c.score) && std::isfinite(c.normalized), what + ": bad query candidate");
    // One more keyframe is journaled ...
    check(db.add_keyframe(place_frame(92, kFeatures), core::Pose2(3.5, 1.0, 0.2)).ok(), what + ": add_keyframe failed");
    auto st = store.append(db);
    check(st.ok(), what + ": append failed: " + (st ? std::string() : st.error().detail));
    check(store.stored_keyframes() == db.size(), what + ": append did not store the keyframe");
    n1 = db.size();
    for (std::size_t e = 0; e < n1; ++e) frames.push_back(db.frame_index(e));
  }  // store closed (lock released)
  // ... and recovered by the next open, with everything before it.
  auto again = place::PlaceStore::open(store_options(dir), vocab, {});
  check(again.ok(), "re-open after an append failed: " + (again ? std::string() : again.error().kind + ": " + again.error().detail));
  const std::string what = "re-open (" + again->report.summary() + ")";
  check(again->database.size() == n1, what + ": " + std::to_string(again->database.size()) + " keyframes, " + std::to_string(n1) +
                                          " were stored");
  check(!again->report.gap && again->report.torn == 0 && again->report.rejected == 0 && again->report.skipped_snapshots.empty(),
        what + ": the store's own files did not recover cleanly");
  for (std::size_t e = 0; e < n1; ++e) check(again->database.frame_index(e) == frames[e], what + ": keyframe " + std::to_string(e) + " differs");
  return 0;
}

namespace detail {

/// An input of the layout above from (slot → file bytes).
std::string encode_folder(std::uint8_t flags, const std::vector<std::pair<int, std::string>>& files) {
  for (const auto& [slot, bytes] : files) flags = static_cast<std::uint8_t>(flags | (slot < 4 ? 1u << slot : 1u * kStaleTemporary));
  std::string out(1, static_cast<char>(flags));
  for (int slot = 0; slot < kSlots; ++slot)
    for (const auto& [s, bytes] : files)
      if (s == slot) out += u32_bytes(static_cast<std::uint32_t>(bytes.size())) + bytes;
  return out;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

Seeds seeds_place_store() {
  // The store's own writer: open an empty folder (snapshot 1, empty, + journal 1), journal keyframes 0 and 1,
  // compact (snapshot 2 with both + journal 2), journal keyframe 2. keep_snapshots 2 keeps all four files.
  const std::string dir = fresh_folder();
  std::string s1, j1, s2, j2;
  {
    auto rec = place::PlaceStore::open(store_options(dir), tiny_vocabulary(), {});
    check(rec.ok(), "seed: open");
    auto& db = rec->database;
    auto& store = rec->store;
    auto add = [&](std::uint32_t k) {
      check(db.add_keyframe(place_frame(k, kFeatures), core::Pose2(0.5 * k, 0, 0.1)).ok(), "seed: add_keyframe");
      (void)db.query_detailed(place_frame(50 + k, kFeatures));
      check(store.append(db).ok(), "seed: append");
    };
    add(1);
    add(2);
    check(store.compact(db).ok(), "seed: compact");
    add(3);
    check(store.sequence() == 2, "seed: unexpected sequence");
    s1 = read_all(store.snapshot_path(1));
    j1 = read_all(store.journal_path(1));
    s2 = read_all(store.snapshot_path(2));
    j2 = read_all(store.journal_path(2));
  }
  check(!s1.empty() && !j1.empty() && !s2.empty() && !j2.empty(), "seed: missing store files");
  Seeds out;
  // Sequences (1, 2) in slots (a, b).
  // The newest snapshot and its journal: recovery continues the journal.
  out.emplace_back("snapshot_journal", encode_folder(kFixChecksums, {{2, s2}, {3, j2}}));
  // The journal's last record torn in the middle (a crash during the write): the tail is truncated.
  out.emplace_back("torn_tail", encode_folder(0, {{2, s2}, {3, j2.substr(0, j2.size() - 37)}}));
  // The newest snapshot damaged (a flipped payload byte): fallback to snapshot 1 + journals 1 and 2 (the
  // first overlaps the damaged snapshot), then a compaction; plus a stale temporary of a compaction.
  std::string bad = s2;
  bad[bad.size() / 2] ^= 0x20;
  out.emplace_back("fallback", encode_folder(0, {{0, s1}, {1, j1}, {2, bad}, {3, j2}, {4, s2.substr(0, 100)}}));
  // Journals without any snapshot (the rest were lost).
  out.emplace_back("journals_only", encode_folder(kFixChecksums, {{1, j1}, {3, j2}}));
  return out;
}

}  // namespace detail
}  // namespace dvslam::fuzz
