#include "dvslam/place/store.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <utility>

#include "dvslam/core/time.hpp"
#include "dvslam/persist/file.hpp"
#include "place.pb.h"

namespace dvslam::place {
namespace fs = std::filesystem;
namespace {

constexpr char kSnapshotMagic[8] = {'D', 'V', 'S', 'L', 'A', 'M', 'S', '1'};
constexpr char kJournalMagic[8] = {'D', 'V', 'S', 'L', 'A', 'M', 'J', '1'};
constexpr const char* kSnapshotExt = ".snapshot";
constexpr const char* kJournalExt = ".journal";
/// The largest sequence number parse_name reads back (18 digits): a compaction must not go beyond it.
constexpr std::uint64_t kMaxSequence = 999'999'999'999'999'999ull;

core::Error io_error(const std::string& what, const std::string& path) {
  return core::make_error("io", what + " '" + path + "': " + std::strerror(errno));
}

void put_u32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
std::uint32_t get_u32(const char* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}
/// The snapshot trailer's CRC: CRC-32C chained over each record's CRC (little-endian).
std::uint32_t chain_crc(std::uint32_t chain, std::uint32_t record_crc) {
  std::string b;
  put_u32(b, record_crc);
  return persist::crc32c(b.data(), b.size(), chain);
}

/// `u32 length | u32 CRC-32C | payload`; `crc` receives the payload's CRC.
core::Result<std::string> frame_record(const pb::PlaceStoreRecord& r, std::uint32_t* crc = nullptr) {
  std::string payload;
  if (!r.SerializeToString(&payload)) return core::make_error("serialize", "cannot serialize a place store record");
  if (payload.size() > PlaceStore::kMaxRecordBytes)
    return core::make_error("invalid", "place store record of " + std::to_string(payload.size()) + " bytes is too large");
  const std::uint32_t c = persist::crc32c(payload.data(), payload.size());
  if (crc) *crc = c;
  std::string out;
  out.reserve(8 + payload.size());
  put_u32(out, static_cast<std::uint32_t>(payload.size()));
  put_u32(out, c);
  out += payload;
  return out;
}

bool write_all(int fd, const std::string& bytes) {
  std::size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    off += static_cast<std::size_t>(n);
  }
  return true;
}

void fsync_dir(const std::string& dir) {
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

std::string seq_name(const std::string& prefix, std::uint64_t seq, const char* ext) {
  std::string digits = std::to_string(seq);
  if (digits.size() < 12) digits.insert(0, 12 - digits.size(), '0');
  return prefix + "-" + digits + ext;
}

/// `<prefix>-<digits><ext>` → seq; anything else (other prefixes, temporaries, .rejected) → nullopt.
std::optional<std::uint64_t> parse_name(const std::string& name, const std::string& prefix, const std::string& ext) {
  const std::string head = prefix + "-";
  if (name.size() <= head.size() + ext.size() || name.compare(0, head.size(), head) != 0 ||
      name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
    return std::nullopt;
  const std::string digits = name.substr(head.size(), name.size() - head.size() - ext.size());
  if (digits.empty() || digits.size() > 18 ||
      !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  return std::stoull(digits);
}

struct SeqFile {
  std::uint64_t seq{0};
  std::string path;
};

/// Files of one kind, ascending by sequence.
std::vector<SeqFile> list_seq(const std::string& dir, const std::string& prefix, const std::string& ext) {
  std::vector<SeqFile> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::error_code ec2;
    if (!e.is_regular_file(ec2)) continue;
    if (auto seq = parse_name(e.path().filename().string(), prefix, ext)) out.push_back({*seq, e.path().string()});
  }
  std::sort(out.begin(), out.end(), [](const SeqFile& a, const SeqFile& b) { return a.seq < b.seq; });
  return out;
}

/// Reads a record log (snapshot or journal) one record at a time.
class LogReader {
 public:
  enum class Next { kRecord, kEnd, kBad };

  LogReader(const std::string& path, const char (&magic)[8]) : path_(path) {
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    in_.open(path, std::ios::binary);
    if (!in_) {
      error_ = io_error("cannot open", path);
      return;
    }
    char m[8];
    if (!in_.read(m, sizeof(m)) || std::memcmp(m, magic, sizeof(m)) != 0) {
      error_ = core::make_error("bad_magic", path + ": not a place " +
                                                 std::string(magic[6] == 'S' ? "snapshot" : "journal") + " (bad magic)");
      return;
    }
    offset_ = sizeof(m);
  }
  const std::optional<core::Error>& open_error() const { return error_; }

  /// The next record; kBad sets bad() (kind "truncated", "checksum" or "parse" + where).
  Next next(pb::PlaceStoreRecord& rec) {
    char head[8];
    in_.read(head, sizeof(head));
    const auto got = in_.gcount();
    if (got == 0) return Next::kEnd;
    if (got < 8) return fail("truncated", "short record header");
    const std::uint32_t len = get_u32(head), crc = get_u32(head + 4);
    if (len > PlaceStore::kMaxRecordBytes || offset_ + 8 + len > size_)
      return fail("truncated", "record of length " + std::to_string(len) + " runs past the end of the file (" +
                                   std::to_string(size_) + " bytes)");
    buf_.resize(len);
    if (len > 0 && !in_.read(buf_.data(), len)) return fail("truncated", "short record");
    if (persist::crc32c(buf_.data(), buf_.size()) != crc) return fail("checksum", "checksum mismatch");
    if (!rec.ParseFromString(buf_)) return fail("parse", "cannot parse the record");
    offset_ += 8 + len;
    last_crc_ = crc;
    return Next::kRecord;
  }
  const core::Error& bad() const { return bad_; }
  std::uint64_t offset() const { return offset_; }  ///< end of the last good record
  std::uint64_t size() const { return size_; }
  std::uint32_t last_crc() const { return last_crc_; }

 private:
  Next fail(const char* kind, const std::string& why) {
    bad_ = core::make_error(kind, path_ + ": " + why + " at byte " + std::to_string(offset_));
    return Next::kBad;
  }
  std::string path_;
  std::ifstream in_;
  std::uint64_t size_{0}, offset_{0};
  std::uint32_t last_crc_{0};
  std::string buf_;
  std::optional<core::Error> error_;
  core::Error bad_;
};

/// Checks a log's header record. `seq`: expected sequence (from the file name), if known.
std::optional<core::Error> check_header(const pb::PlaceStoreRecord& r, const std::string& kind,
                                        std::optional<std::uint64_t> seq, const Vocabulary& vocabulary,
                                        const std::string& path) {
  if (!r.has_header()) return core::make_error("invalid", path + ": the first record is not a header");
  const auto& h = r.header();
  if (h.kind() != kind) return core::make_error("wrong_kind", path + ": holds '" + h.kind() + "', expected '" + kind + "'");
  if (h.schema_version() > PlaceStore::kSchemaVersion)
    return core::make_error("version", path + ": schema version " + std::to_string(h.schema_version()) +
                                           " is newer than supported " + std::to_string(PlaceStore::kSchemaVersion));
  if (h.vocabulary_fingerprint() != vocabulary.fingerprint())
    return core::make_error("vocabulary_mismatch", path + ": written with another vocabulary (fingerprint " +
                                                       std::to_string(h.vocabulary_fingerprint()) + ", given " +
                                                       std::to_string(vocabulary.fingerprint()) + ")");
  if (seq && h.sequence() != *seq)
    return core::make_error("invalid", path + ": header sequence " + std::to_string(h.sequence()) +
                                           " does not match the file name");
  return std::nullopt;
}

pb::PlaceStoreRecord header_record(const char* kind, const PlaceDatabase& db, std::uint32_t level, std::uint64_t seq,
                                   std::uint64_t base) {
  pb::PlaceStoreRecord r;
  auto* h = r.mutable_header();
  h->set_kind(kind);
  h->set_schema_version(PlaceStore::kSchemaVersion);
  h->set_vocabulary_fingerprint(db.vocabulary().fingerprint());
  h->set_direct_index_level(level);
  h->set_sequence(seq);
  h->set_base_keyframes(base);
  h->set_written_wall_ns(core::wall_now_ns());
  return r;
}

bool is_refusal(const core::Error& e) { return e.kind == "vocabulary_mismatch" || e.kind == "version"; }

// Another vocabulary or a newer schema is a configuration / version mismatch, not corruption: refuse
// to start rather than start over and bury a valid map.
core::Error refusal(const core::Error& e, const std::string& dir) {
  return core::make_error(e.kind, e.detail + "; refusing to start over in " + dir +
                                      " (configure the matching vocabulary or another state folder)");
}

/// open()'s arguments: an error when the options or the vocabulary are unusable.
std::optional<core::Error> check_open_arguments(const PlaceStoreOptions& opt, const Vocabulary* vocabulary) {
  if (opt.dir.empty()) return core::make_error("invalid", "place store: no state folder given");
  if (opt.prefix.empty() || opt.prefix.find('/') != std::string::npos || opt.prefix.find('-') != std::string::npos)
    return core::make_error("invalid", "place store: bad file prefix '" + opt.prefix + "' (no '/' or '-')");
  if (opt.keep_snapshots < 1) return core::make_error("invalid", "place store: keep_snapshots must be ≥ 1");
  if (opt.compact_every < 0 || !(opt.compact_growth >= 0))
    return core::make_error("invalid", "place store: compact_every and compact_growth must be ≥ 0");
  if (!vocabulary) return core::make_error("invalid", "place store: no vocabulary");
  return std::nullopt;
}

/// Removes the temporaries of an interrupted snapshot or journal creation; returns how many.
std::size_t remove_stale_temporaries(const PlaceStoreOptions& opt) {
  std::size_t removed = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(opt.dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(opt.prefix + "-", 0) == 0 && name.find(".tmp.") != std::string::npos) {
      std::error_code ec2;
      if (fs::remove(e.path(), ec2)) ++removed;
    }
  }
  return removed;
}

/// The last journal read by open().
struct JournalTail {
  std::uint64_t seq{0};
  std::uint64_t valid_bytes{0};
  std::size_t records{0};
  bool usable{false};  // header ok, replay not stopped by a gap or an invalid record
  bool present{false};
};

}  // namespace

/// open()'s recovery of the database from the state folder, step by step (a member of PlaceStore, so
/// that it may replay journal records into the database).
struct PlaceStore::Recovery {
  Recovery(const PlaceStoreOptions& o, std::shared_ptr<const Vocabulary> v, const PlaceDatabaseOptions& d)
      : opt(o), vocabulary(std::move(v)), db_options(d) {}

  const PlaceStoreOptions& opt;
  std::shared_ptr<const Vocabulary> vocabulary;
  const PlaceDatabaseOptions& db_options;
  RecoveryReport report;
  std::optional<PlaceDatabase> db;
  JournalTail last;  // the last journal read (a plain struct: std::optional here trips g++'s maybe-uninitialized)

  /// 1. The newest snapshot that loads (an empty database without one). Error: a refusal.
  std::optional<core::Error> load_newest_snapshot(const std::vector<SeqFile>& snapshots) {
    for (auto it = snapshots.rbegin(); it != snapshots.rend(); ++it) {
      auto loaded = load_snapshot(it->path, vocabulary, db_options);
      if (loaded) {
        db.emplace(std::move(loaded).value());
        report.snapshot = it->path;
        report.snapshot_sequence = it->seq;
        report.snapshot_keyframes = db->size();
        break;
      }
      if (is_refusal(loaded.error())) return refusal(loaded.error(), opt.dir);
      report.skipped_snapshots.push_back({it->path, loaded.error()});
    }
    if (!db) db.emplace(vocabulary, db_options);
    return std::nullopt;
  }

  /// 2. Replay the journals from the snapshot's sequence on (all of them without a snapshot). Error: a refusal.
  std::optional<core::Error> replay_journals(const std::vector<SeqFile>& journals) {
    for (const auto& j : journals) {
      if (report.gap) break;
      if (!report.snapshot.empty() && j.seq < report.snapshot_sequence) continue;
      LogReader in(j.path, kJournalMagic);
      pb::PlaceStoreRecord r;
      std::optional<core::Error> header_error = in.open_error();
      if (!header_error) {
        const auto n = in.next(r);
        if (n != LogReader::Next::kRecord)
          header_error = n == LogReader::Next::kBad ? in.bad() : core::make_error("truncated", j.path + ": no header");
        else
          header_error = check_header(r, kJournalKind, j.seq, *vocabulary, j.path);
      }
      if (header_error && is_refusal(*header_error)) return refusal(*header_error, opt.dir);
      if (header_error) {
        report.skipped_journals.push_back({j.path, *header_error});
        last = JournalTail{};
        continue;
      }
      ++report.journals_read;
      replay_records(in, j, r);
    }
    return std::nullopt;
  }

  /// The keyframe records of journal `j`, read by `in` after its header (in `r`, reused for the records).
  void replay_records(LogReader& in, const SeqFile& j, pb::PlaceStoreRecord& r) {
    const std::uint32_t level = r.header().direct_index_level();
    const std::uint64_t base = r.header().base_keyframes();
    std::uint64_t valid = in.offset();
    std::size_t records = 0;
    bool stopped = false, torn = false;
    for (;;) {
      const auto n = in.next(r);
      if (n == LogReader::Next::kEnd) break;
      if (n == LogReader::Next::kBad) {
        torn = true;
        break;
      }
      if (!r.has_keyframe()) {  // a header or trailer inside a journal: corrupt
        torn = true;
        break;
      }
      const auto& k = r.keyframe();
      if (k.entry() > db->size()) {
        report.gap = true;
        stopped = true;
        break;
      }
      if (k.entry() < db->size()) {
        ++report.duplicates;
      } else {
        if (!db->insert_from_pb(k.keyframe(), level, j.path + ": record " + std::to_string(records))) {
          ++report.rejected;
          stopped = true;
          break;
        }
        // An inconsistent consistency state only forgets the temporal-consistency history.
        if (!db->consistency_from_pb(k.consistency(), k.queries(), j.path)) db->reset_consistency();
        ++report.replayed;
      }
      ++records;
      valid = in.offset();
    }
    if (records == 0 && !stopped && !torn && base > db->size()) {
      report.gap = true;  // an empty journal that continues beyond what we have
      stopped = true;
    }
    if (torn || stopped) report.discarded_bytes += in.size() - valid;
    if (torn) ++report.torn;
    last = JournalTail{j.seq, valid, records, !stopped, true};
  }

  /// 3. Continue the newest journal, or start afresh above every sequence number on disk.
  core::Status continue_or_compact(PlaceStore& store, const std::vector<SeqFile>& journals, std::uint64_t max_seq) {
    const bool newest_loaded = !report.snapshot.empty() && report.skipped_snapshots.empty() &&
                               report.snapshot_sequence == max_seq && report.skipped_journals.empty();
    store.snapshot_keyframes_ = report.snapshot_keyframes;
    if (newest_loaded && last.present && last.usable && last.seq == max_seq && !report.gap && report.rejected == 0) {
      const std::string path = store.journal_path(last.seq);
      store.journal_fd_ = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
      if (store.journal_fd_ < 0) return io_error("cannot open", path);
      std::error_code ec2;
      if (fs::file_size(path, ec2) != last.valid_bytes) {  // drop the torn tail before appending
        if (::ftruncate(store.journal_fd_, static_cast<off_t>(last.valid_bytes)) != 0 ||
            ::fsync(store.journal_fd_) != 0)
          return io_error("cannot truncate", path);
      }
      if (::lseek(store.journal_fd_, 0, SEEK_END) < 0) return io_error("cannot seek", path);
      store.sequence_ = last.seq;
      store.journal_size_ = last.valid_bytes;
      store.stored_ = db->size();
      store.journal_records_ = last.records;
    } else if (newest_loaded && std::none_of(journals.begin(), journals.end(), [&](const SeqFile& j) {
                 return j.seq >= report.snapshot_sequence;
               })) {
      // Killed between a compaction's snapshot and its journal: the snapshot holds everything; add the journal.
      if (auto st = store.start_journal(report.snapshot_sequence, *db); !st) return st.error();
    } else {
      // Set aside the files we moved past, so that rotation never keeps a broken one as the fallback.
      for (const auto& f : report.skipped_snapshots) {
        std::error_code ec2;
        fs::rename(f.path, f.path + ".rejected", ec2);
      }
      for (const auto& f : report.skipped_journals) {
        std::error_code ec2;
        fs::rename(f.path, f.path + ".rejected", ec2);
      }
      store.sequence_ = max_seq;
      if (auto st = store.compact(*db); !st) return st.error();
      report.compacted = true;
    }
    return core::Ok{};
  }
};

std::string RecoveryReport::summary() const {
  std::string out = snapshot.empty() ? std::string("no snapshot")
                                     : "snapshot " + fs::path(snapshot).filename().string() + " (" +
                                           std::to_string(snapshot_keyframes) + " keyframes)";
  out += " + " + std::to_string(replayed) + " journal records from " + std::to_string(journals_read) + " journals";
  out += " = " + std::to_string(keyframes) + " keyframes";
  if (duplicates) out += "; " + std::to_string(duplicates) + " records already in the snapshot";
  if (torn) out += "; " + std::to_string(torn) + " torn journal tails (" + std::to_string(discarded_bytes) + " bytes dropped)";
  if (rejected) out += "; " + std::to_string(rejected) + " invalid records";
  if (gap) out += "; a journal gap (records lost)";
  for (const auto& f : skipped_snapshots) out += "; skipped " + f.path + " (" + f.error.kind + ": " + f.error.detail + ")";
  for (const auto& f : skipped_journals) out += "; skipped " + f.path + " (" + f.error.kind + ": " + f.error.detail + ")";
  if (stale_temporaries) out += "; removed " + std::to_string(stale_temporaries) + " stale temporary files";
  if (compacted) out += "; compacted";
  return out;
}

std::string PlaceStore::snapshot_path(std::uint64_t seq) const {
  return (fs::path(opt_.dir) / seq_name(opt_.prefix, seq, kSnapshotExt)).string();
}
std::string PlaceStore::journal_path(std::uint64_t seq) const {
  return (fs::path(opt_.dir) / seq_name(opt_.prefix, seq, kJournalExt)).string();
}

PlaceStore::PlaceStore(PlaceStore&& o) noexcept { *this = std::move(o); }

PlaceStore& PlaceStore::operator=(PlaceStore&& o) noexcept {
  if (this != &o) {
    abort_compaction();
    close_journal();
    if (lock_fd_ >= 0) ::close(lock_fd_);
    opt_ = std::move(o.opt_);
    lock_fd_ = std::exchange(o.lock_fd_, -1);
    journal_fd_ = std::exchange(o.journal_fd_, -1);
    sequence_ = o.sequence_;
    journal_size_ = o.journal_size_;
    stored_ = o.stored_;
    snapshot_keyframes_ = o.snapshot_keyframes_;
    journal_records_ = o.journal_records_;
    broken_ = o.broken_;
    snap_fd_ = std::exchange(o.snap_fd_, -1);
    snap_tmp_ = std::move(o.snap_tmp_);
    snap_written_ = o.snap_written_;
    snap_crc_ = o.snap_crc_;
  }
  return *this;
}

PlaceStore::~PlaceStore() {
  abort_compaction();
  close_journal();
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
}

void PlaceStore::close_journal() {
  if (journal_fd_ >= 0) ::close(journal_fd_);
  journal_fd_ = -1;
}

core::Result<PlaceDatabase> PlaceStore::load_snapshot(const std::string& path, std::shared_ptr<const Vocabulary> vocabulary,
                                                      const PlaceDatabaseOptions& db_options) {
  if (!vocabulary) return core::make_error("invalid", "no vocabulary given to load " + path);
  LogReader in(path, kSnapshotMagic);
  if (in.open_error()) return *in.open_error();
  pb::PlaceStoreRecord r;
  auto bad_or = [&](LogReader::Next n, const std::string& what) -> core::Error {
    return n == LogReader::Next::kBad ? in.bad() : core::make_error("truncated", path + ": " + what);
  };
  auto n = in.next(r);
  if (n != LogReader::Next::kRecord) return bad_or(n, "no header record");
  const auto& fname = fs::path(path).filename().string();
  std::optional<std::uint64_t> seq;
  const std::string stem = fname.substr(0, fname.rfind('-') == std::string::npos ? 0 : fname.rfind('-'));
  if (!stem.empty()) seq = parse_name(fname, stem, kSnapshotExt);
  if (auto e = check_header(r, kSnapshotKind, seq, *vocabulary, path)) return *e;
  const std::uint32_t level = r.header().direct_index_level();
  PlaceDatabase db(vocabulary, db_options);
  std::uint32_t chain = chain_crc(0, in.last_crc());
  for (;;) {
    n = in.next(r);
    if (n != LogReader::Next::kRecord) return bad_or(n, "no trailer (an incomplete snapshot)");
    if (r.has_keyframe()) {
      const auto& k = r.keyframe();
      if (k.entry() != db.size())
        return core::make_error("invalid", path + ": keyframe record " + std::to_string(k.entry()) + " where " +
                                               std::to_string(db.size()) + " was expected");
      if (auto st = db.insert_from_pb(k.keyframe(), level, path + ": keyframe " + std::to_string(k.entry())); !st)
        return st.error();
      chain = chain_crc(chain, in.last_crc());
      continue;
    }
    if (!r.has_trailer()) return core::make_error("invalid", path + ": a second header record");
    const auto& t = r.trailer();
    if (t.keyframes() != db.size())
      return core::make_error("invalid", path + ": the trailer counts " + std::to_string(t.keyframes()) +
                                             " keyframes, the file holds " + std::to_string(db.size()));
    if (t.records_crc() != chain) return core::make_error("checksum", path + ": the trailer's record checksum differs");
    if (auto st = db.consistency_from_pb(t.consistency(), t.queries(), path); !st) return st.error();
    if (in.next(r) != LogReader::Next::kEnd) return core::make_error("invalid", path + ": data after the trailer");
    return db;
  }
}

core::Result<StoreRecovery> PlaceStore::open(const PlaceStoreOptions& opt, std::shared_ptr<const Vocabulary> vocabulary,
                                             const PlaceDatabaseOptions& db_options) {
  if (auto e = check_open_arguments(opt, vocabulary.get())) return *e;
  PlaceStore store;
  store.opt_ = opt;
  std::error_code ec;
  fs::create_directories(opt.dir, ec);
  if (ec) return core::make_error("io", "cannot create the state folder '" + opt.dir + "': " + ec.message());
  const std::string lock_path = (fs::path(opt.dir) / (opt.prefix + ".lock")).string();
  store.lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (store.lock_fd_ < 0) return io_error("cannot create", lock_path);
  if (::flock(store.lock_fd_, LOCK_EX | LOCK_NB) != 0)
    return core::make_error("locked", opt.dir + ": another process holds " + lock_path);

  Recovery rec(opt, vocabulary, db_options);
  // Temporaries of an interrupted snapshot or journal creation (we hold the lock: nobody is writing them).
  rec.report.stale_temporaries = remove_stale_temporaries(opt);
  const auto snapshots = list_seq(opt.dir, opt.prefix, kSnapshotExt);
  const auto journals = list_seq(opt.dir, opt.prefix, kJournalExt);
  std::uint64_t max_seq = 0;
  for (const auto& f : snapshots) max_seq = std::max(max_seq, f.seq);
  for (const auto& f : journals) max_seq = std::max(max_seq, f.seq);

  if (auto e = rec.load_newest_snapshot(snapshots)) return *e;
  if (auto e = rec.replay_journals(journals)) return *e;
  rec.report.keyframes = rec.db->size();
  if (auto st = rec.continue_or_compact(store, journals, max_seq); !st) return st.error();
  store.prune();
  return StoreRecovery{std::move(*rec.db), std::move(store), std::move(rec.report)};
}

core::Status PlaceStore::start_journal(std::uint64_t seq, const PlaceDatabase& db) {
  auto head = frame_record(header_record(kJournalKind, db, static_cast<std::uint32_t>(db.index_level_), seq, db.size()));
  if (!head) return head.error();
  const std::string bytes = std::string(kJournalMagic, sizeof(kJournalMagic)) + *head;
  const std::string path = journal_path(seq);
  if (auto st = persist::write_bytes_atomic(path, bytes); !st) return st.error();
  const int jfd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (jfd < 0) return io_error("cannot open", path);
  close_journal();
  journal_fd_ = jfd;
  sequence_ = seq;
  journal_size_ = bytes.size();
  stored_ = db.size();
  journal_records_ = 0;
  broken_ = false;
  return core::Ok{};
}

core::Status PlaceStore::append(const PlaceDatabase& db) {
  if (broken_ || journal_fd_ < 0) return compact(db);
  if (db.size() < stored_)
    return core::make_error("invalid", "place store: the database has fewer keyframes than stored");
  const std::string path = journal_path(sequence_);
  while (stored_ < db.size()) {
    pb::PlaceStoreRecord r;
    auto* k = r.mutable_keyframe();
    k->set_entry(stored_);
    db.entry_to_pb(stored_, *k->mutable_keyframe());
    db.consistency_to_pb(*k->mutable_consistency());
    k->set_queries(db.queries_);
    auto bytes = frame_record(r);
    if (!bytes) return bytes.error();
    const bool ok = write_all(journal_fd_, *bytes) && (!opt_.sync_journal || ::fdatasync(journal_fd_) == 0);
    if (!ok) {
      auto e = io_error("cannot append to the journal", path);
      // Never leave a torn record in the middle: later records would be unreachable on replay.
      if (::ftruncate(journal_fd_, static_cast<off_t>(journal_size_)) != 0) broken_ = true;
      return e;
    }
    journal_size_ += bytes->size();
    ++stored_;
    ++journal_records_;
  }
  return core::Ok{};
}

bool PlaceStore::wants_compaction() const {
  if (compacting()) return false;
  if (broken_ || journal_fd_ < 0) return true;
  if (opt_.compact_every <= 0) return false;
  const double need = std::max(static_cast<double>(opt_.compact_every),
                               std::ceil(opt_.compact_growth * static_cast<double>(snapshot_keyframes_)));
  return static_cast<double>(journal_records_) >= need;
}

core::Status PlaceStore::begin_compaction(const PlaceDatabase& db) {
  if (compacting()) return core::Ok{};
  if (sequence_ >= kMaxSequence)  // snapshot seq+1 would be a file that open() never reads: data loss
    return core::make_error("invalid", "place store: sequence numbers exhausted in " + opt_.dir + " (a file numbered " +
                                           std::to_string(sequence_) + ")");
  const std::uint64_t seq = sequence_ + 1;
  snap_tmp_ = snapshot_path(seq) + ".tmp." + std::to_string(::getpid());
  snap_fd_ = ::open(snap_tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (snap_fd_ < 0) return io_error("cannot create", snap_tmp_);
  std::uint32_t crc = 0;
  auto head = frame_record(header_record(kSnapshotKind, db, static_cast<std::uint32_t>(db.index_level_), seq, 0), &crc);
  if (!head || !write_all(snap_fd_, std::string(kSnapshotMagic, sizeof(kSnapshotMagic)) + *head)) {
    auto e = head ? io_error("cannot write", snap_tmp_) : head.error();
    abort_compaction();
    return e;
  }
  snap_written_ = 0;
  snap_crc_ = chain_crc(0, crc);
  return core::Ok{};
}

void PlaceStore::abort_compaction() {
  if (snap_fd_ < 0) return;
  ::close(snap_fd_);
  ::unlink(snap_tmp_.c_str());
  snap_fd_ = -1;
  snap_tmp_.clear();
}

core::Result<bool> PlaceStore::compaction_step(const PlaceDatabase& db, std::size_t max_records) {
  if (!compacting()) return false;
  for (std::size_t n = 0; n < max_records && snap_written_ < db.size(); ++n) {
    pb::PlaceStoreRecord r;
    auto* k = r.mutable_keyframe();
    k->set_entry(snap_written_);
    db.entry_to_pb(snap_written_, *k->mutable_keyframe());
    std::uint32_t crc = 0;
    auto bytes = frame_record(r, &crc);
    if (!bytes || !write_all(snap_fd_, *bytes)) {
      auto e = bytes ? io_error("cannot write", snap_tmp_) : bytes.error();
      abort_compaction();
      return e;
    }
    snap_crc_ = chain_crc(snap_crc_, crc);
    ++snap_written_;
  }
  if (snap_written_ < db.size()) return false;
  if (auto st = finish_compaction(db); !st) return st.error();
  return true;
}

core::Status PlaceStore::finish_compaction(const PlaceDatabase& db) {
  const std::uint64_t seq = sequence_ + 1;
  pb::PlaceStoreRecord r;
  auto* t = r.mutable_trailer();
  t->set_keyframes(snap_written_);
  db.consistency_to_pb(*t->mutable_consistency());
  t->set_queries(db.queries_);
  t->set_records_crc(snap_crc_);
  auto bytes = frame_record(r);
  const std::string path = snapshot_path(seq);
  if (!bytes || !write_all(snap_fd_, *bytes) || ::fsync(snap_fd_) != 0) {
    auto e = bytes ? io_error("cannot write", snap_tmp_) : bytes.error();
    abort_compaction();
    return e;
  }
  ::close(snap_fd_);
  snap_fd_ = -1;
  if (::rename(snap_tmp_.c_str(), path.c_str()) != 0) {
    auto e = io_error("cannot rename to", path);
    ::unlink(snap_tmp_.c_str());
    snap_tmp_.clear();
    return e;
  }
  snap_tmp_.clear();
  fsync_dir(opt_.dir);
  // From here on snapshot seq is the newest state: the old journal must not be appended to any more.
  close_journal();
  sequence_ = seq;
  stored_ = db.size();
  snapshot_keyframes_ = db.size();
  journal_records_ = 0;
  if (auto st = start_journal(seq, db); !st) {
    broken_ = true;  // the next append retries with a new compaction
    return st.error();
  }
  prune();
  return core::Ok{};
}

core::Status PlaceStore::compact(const PlaceDatabase& db) {
  // Journal the pending keyframes first, so that journal seq reaches snapshot seq+1's content: if the
  // new snapshot turns out damaged, the old snapshot + both journals still recover everything.
  if (!broken_ && journal_fd_ >= 0 && stored_ < db.size()) (void)append(db);
  if (auto st = begin_compaction(db); !st) return st;
  for (;;) {
    auto done = compaction_step(db, static_cast<std::size_t>(-1));
    if (!done) return done.error();
    if (*done) return core::Ok{};
  }
}

void PlaceStore::prune() {
  auto snapshots = list_seq(opt_.dir, opt_.prefix, kSnapshotExt);
  if (snapshots.size() <= static_cast<std::size_t>(opt_.keep_snapshots)) return;
  const std::size_t drop = snapshots.size() - static_cast<std::size_t>(opt_.keep_snapshots);
  const std::uint64_t oldest_kept = snapshots[drop].seq;
  std::error_code ec;
  for (std::size_t i = 0; i < drop; ++i) fs::remove(snapshots[i].path, ec);
  for (const auto& j : list_seq(opt_.dir, opt_.prefix, kJournalExt))
    if (j.seq < oldest_kept) fs::remove(j.path, ec);
}

}  // namespace dvslam::place
