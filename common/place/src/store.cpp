#include "dvslam/place/store.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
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

constexpr char kJournalMagic[8] = {'D', 'V', 'S', 'L', 'A', 'M', 'J', '1'};
constexpr const char* kSnapshotExt = ".snapshot";
constexpr const char* kJournalExt = ".journal";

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

/// `u32 length | u32 CRC-32C | payload`.
std::string frame_record(const std::string& payload) {
  std::string out;
  out.reserve(8 + payload.size());
  put_u32(out, static_cast<std::uint32_t>(payload.size()));
  put_u32(out, persist::crc32c(payload.data(), payload.size()));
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

/// How one journal's scan ended.
struct JournalScan {
  std::optional<core::Error> header_error;  ///< the journal is unusable (magic, header record, kind, ...)
  pb::PlaceJournalHeader header;
  std::uint64_t valid_bytes{0};  ///< end of the last complete, verified record
  std::uint64_t file_size{0};
  std::size_t records{0};        ///< complete records read (after the header)
  std::optional<std::string> torn;  ///< why the valid prefix ended before the end of the file
};

enum class Step { kContinue, kStop };

/// Reads `path` record by record; `on_record` gets each verified PlaceJournalRecord and may stop the scan.
template <class OnRecord>
JournalScan scan_journal(const std::string& path, std::uint64_t expected_seq, const Vocabulary& vocabulary,
                         OnRecord&& on_record) {
  JournalScan s;
  std::error_code ec;
  s.file_size = fs::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    s.header_error = io_error("cannot open", path);
    return s;
  }
  char magic[sizeof(kJournalMagic)];
  if (!in.read(magic, sizeof(magic)) || std::memcmp(magic, kJournalMagic, sizeof(magic)) != 0) {
    s.header_error = core::make_error("bad_magic", path + ": not a place journal (bad magic)");
    return s;
  }
  std::uint64_t offset = sizeof(kJournalMagic);
  std::string payload;
  // The next record's payload: nullopt at a clean end of file, or sets s.torn.
  auto next = [&]() -> bool {
    char head[8];
    in.read(head, sizeof(head));
    const auto got = in.gcount();
    if (got == 0) return false;
    if (got < 8) {
      s.torn = "short record header at byte " + std::to_string(offset);
      return false;
    }
    const std::uint32_t len = get_u32(head), crc = get_u32(head + 4);
    if (len > PlaceStore::kMaxRecordBytes || offset + 8 + len > s.file_size) {
      s.torn = "record at byte " + std::to_string(offset) + " of length " + std::to_string(len) +
               " runs past the end of the file (" + std::to_string(s.file_size) + " bytes)";
      return false;
    }
    payload.resize(len);
    if (len > 0 && !in.read(payload.data(), len)) {
      s.torn = "short record at byte " + std::to_string(offset);
      return false;
    }
    if (persist::crc32c(payload.data(), payload.size()) != crc) {
      s.torn = "checksum mismatch in the record at byte " + std::to_string(offset);
      return false;
    }
    offset += 8 + len;
    return true;
  };
  if (!next()) {
    s.header_error = core::make_error(s.torn ? "truncated" : "invalid", path + ": no header record" +
                                                                           (s.torn ? " (" + *s.torn + ")" : ""));
    s.torn.reset();
    return s;
  }
  if (!s.header.ParseFromString(payload)) {
    s.header_error = core::make_error("parse", path + ": cannot parse the journal header");
    return s;
  }
  const auto& h = s.header;
  if (h.kind() != PlaceStore::kJournalKind) {
    s.header_error = core::make_error("wrong_kind", path + ": holds '" + h.kind() + "', expected '" +
                                                        PlaceStore::kJournalKind + "'");
    return s;
  }
  if (h.schema_version() > PlaceStore::kJournalVersion) {
    s.header_error = core::make_error("version", path + ": journal version " + std::to_string(h.schema_version()) +
                                                     " is newer than supported " +
                                                     std::to_string(PlaceStore::kJournalVersion));
    return s;
  }
  if (h.vocabulary_fingerprint() != vocabulary.fingerprint()) {
    s.header_error = core::make_error("vocabulary_mismatch", path + ": written with another vocabulary");
    return s;
  }
  if (h.sequence() != expected_seq) {
    s.header_error = core::make_error("invalid", path + ": header sequence " + std::to_string(h.sequence()) +
                                                     " does not match the file name");
    return s;
  }
  s.valid_bytes = offset;
  pb::PlaceJournalRecord rec;
  while (next()) {
    if (!rec.ParseFromString(payload)) {
      offset -= 8 + payload.size();
      s.torn = "cannot parse the record at byte " + std::to_string(offset);
      break;
    }
    const Step step = on_record(rec, s.header, "record " + std::to_string(s.records));
    if (step == Step::kStop) break;
    ++s.records;
    s.valid_bytes = offset;
  }
  return s;
}

}  // namespace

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
    close_journal();
    if (lock_fd_ >= 0) ::close(lock_fd_);
    opt_ = std::move(o.opt_);
    lock_fd_ = std::exchange(o.lock_fd_, -1);
    journal_fd_ = std::exchange(o.journal_fd_, -1);
    sequence_ = o.sequence_;
    journal_size_ = o.journal_size_;
    stored_ = o.stored_;
    journal_records_ = o.journal_records_;
    broken_ = o.broken_;
  }
  return *this;
}

PlaceStore::~PlaceStore() {
  close_journal();
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
}

void PlaceStore::close_journal() {
  if (journal_fd_ >= 0) ::close(journal_fd_);
  journal_fd_ = -1;
}

core::Result<StoreRecovery> PlaceStore::open(const PlaceStoreOptions& opt, std::shared_ptr<const Vocabulary> vocabulary,
                                             const PlaceDatabaseOptions& db_options) {
  if (opt.dir.empty()) return core::make_error("invalid", "place store: no state folder given");
  if (opt.prefix.empty() || opt.prefix.find('/') != std::string::npos)
    return core::make_error("invalid", "place store: bad file prefix '" + opt.prefix + "'");
  if (opt.keep_snapshots < 1) return core::make_error("invalid", "place store: keep_snapshots must be ≥ 1");
  if (!vocabulary) return core::make_error("invalid", "place store: no vocabulary");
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

  RecoveryReport report;
  // Temporaries of an interrupted snapshot or journal creation (we hold the lock: nobody is writing them).
  for (const auto& e : fs::directory_iterator(opt.dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(opt.prefix + "-", 0) == 0 && name.find(".tmp.") != std::string::npos) {
      std::error_code ec2;
      if (fs::remove(e.path(), ec2)) ++report.stale_temporaries;
    }
  }
  const auto snapshots = list_seq(opt.dir, opt.prefix, kSnapshotExt);
  const auto journals = list_seq(opt.dir, opt.prefix, kJournalExt);
  std::uint64_t max_seq = 0;
  for (const auto& f : snapshots) max_seq = std::max(max_seq, f.seq);
  for (const auto& f : journals) max_seq = std::max(max_seq, f.seq);

  // A file of another vocabulary or a newer schema is not corruption but a configuration / version
  // mismatch: refuse to start rather than start over and bury a valid map.
  auto refuse = [&](const core::Error& e) {
    return core::make_error(e.kind, e.detail + "; refusing to start over in " + opt.dir +
                                        " (configure the matching vocabulary or another state folder)");
  };
  // 1. The newest snapshot that loads.
  std::optional<PlaceDatabase> db;
  for (auto it = snapshots.rbegin(); it != snapshots.rend(); ++it) {
    auto loaded = PlaceDatabase::load(it->path, vocabulary, db_options);
    if (loaded) {
      db.emplace(std::move(loaded).value());
      report.snapshot = it->path;
      report.snapshot_sequence = it->seq;
      report.snapshot_keyframes = db->size();
      break;
    }
    if (loaded.error().kind == "vocabulary_mismatch" || loaded.error().kind == "version") return refuse(loaded.error());
    report.skipped_snapshots.push_back({it->path, loaded.error()});
  }
  if (!db) db.emplace(vocabulary, db_options);

  // 2. Replay the journals from the snapshot's sequence on (all of them without a snapshot).
  struct Tail {
    std::uint64_t seq{0};
    std::uint64_t valid_bytes{0};
    std::size_t records{0};
    bool usable{false};  // header ok, replay not stopped by a gap or an invalid record
    bool present{false};
  };
  Tail last;  // the last journal read (a plain struct: std::optional here trips g++'s maybe-uninitialized)
  for (const auto& j : journals) {
    if (report.gap) break;
    if (!report.snapshot.empty() && j.seq < report.snapshot_sequence) continue;
    bool stopped = false;
    const JournalScan s = scan_journal(
        j.path, j.seq, *vocabulary,
        [&](const pb::PlaceJournalRecord& r, const pb::PlaceJournalHeader& h, const std::string& what) {
          if (r.entry() < db->size()) {
            ++report.duplicates;
            return Step::kContinue;
          }
          if (r.entry() > db->size()) {
            report.gap = true;
            stopped = true;
            return Step::kStop;
          }
          if (auto st = db->insert_from_pb(r.keyframe(), h.direct_index_level(), j.path + ": " + what); !st) {
            ++report.rejected;
            stopped = true;
            return Step::kStop;
          }
          // An inconsistent consistency state only forgets the temporal-consistency history.
          if (!db->consistency_from_pb(r.consistency(), r.queries(), what)) db->reset_consistency();
          ++report.replayed;
          return Step::kContinue;
        });
    if (s.header_error && (s.header_error->kind == "vocabulary_mismatch" || s.header_error->kind == "version"))
      return refuse(*s.header_error);
    if (s.header_error) {
      report.skipped_journals.push_back({j.path, *s.header_error});
      last = Tail{};
      continue;
    }
    ++report.journals_read;
    if (s.header.base_keyframes() > db->size() && s.records == 0 && !stopped) {
      report.gap = true;  // an empty journal that continues beyond what we have
      stopped = true;
    }
    if (s.torn || stopped) report.discarded_bytes += s.file_size - s.valid_bytes;
    if (s.torn) ++report.torn;
    last = Tail{j.seq, s.valid_bytes, s.records, !stopped, true};
  }
  report.keyframes = db->size();

  // 3. Continue the newest journal, or start afresh above every sequence number on disk.
  const bool newest_loaded = !report.snapshot.empty() && report.skipped_snapshots.empty() &&
                             report.snapshot_sequence == max_seq && report.skipped_journals.empty();
  if (newest_loaded && last.present && last.usable && last.seq == max_seq && !report.gap && report.rejected == 0) {
    const std::string path = store.journal_path(last.seq);
    store.journal_fd_ = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (store.journal_fd_ < 0) return io_error("cannot open", path);
    std::error_code ec2;
    if (fs::file_size(path, ec2) != last.valid_bytes) {  // drop the torn tail before appending
      if (::ftruncate(store.journal_fd_, static_cast<off_t>(last.valid_bytes)) != 0 || ::fsync(store.journal_fd_) != 0)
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
    store.sequence_ = report.snapshot_sequence;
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
  store.prune();
  return StoreRecovery{std::move(*db), std::move(store), std::move(report)};
}

core::Status PlaceStore::start_journal(std::uint64_t seq, const PlaceDatabase& db) {
  pb::PlaceJournalHeader h;
  h.set_kind(kJournalKind);
  h.set_schema_version(kJournalVersion);
  h.set_vocabulary_fingerprint(db.vocabulary().fingerprint());
  h.set_direct_index_level(static_cast<std::uint32_t>(db.index_level_));
  h.set_sequence(seq);
  h.set_base_keyframes(db.size());
  h.set_written_wall_ns(core::wall_now_ns());
  std::string bytes(kJournalMagic, sizeof(kJournalMagic));
  bytes += frame_record(h.SerializeAsString());

  const std::string path = journal_path(seq);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return io_error("cannot create", tmp);
  if (!write_all(fd, bytes) || ::fsync(fd) != 0) {
    auto e = io_error("cannot write", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return e;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    auto e = io_error("cannot rename to", path);
    ::unlink(tmp.c_str());
    return e;
  }
  fsync_dir(opt_.dir);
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
    pb::PlaceJournalRecord r;
    r.set_entry(stored_);
    db.entry_to_pb(stored_, *r.mutable_keyframe());
    db.consistency_to_pb(*r.mutable_consistency());
    r.set_queries(db.queries_);
    std::string payload;
    if (!r.SerializeToString(&payload)) return core::make_error("serialize", "cannot serialize a journal record");
    if (payload.size() > kMaxRecordBytes)
      return core::make_error("invalid", "journal record of " + std::to_string(payload.size()) + " bytes is too large");
    const std::string bytes = frame_record(payload);
    const bool ok = write_all(journal_fd_, bytes) && (!opt_.sync_journal || ::fdatasync(journal_fd_) == 0);
    if (!ok) {
      auto e = io_error("cannot append to", path);
      // Never leave a torn record in the middle: later records would be unreachable on replay.
      if (::ftruncate(journal_fd_, static_cast<off_t>(journal_size_)) != 0) broken_ = true;
      return e;
    }
    journal_size_ += bytes.size();
    ++stored_;
    ++journal_records_;
  }
  return core::Ok{};
}

core::Status PlaceStore::compact(const PlaceDatabase& db) {
  // Journal the pending keyframes first, so that journal seq reaches snapshot seq+1's content: if the
  // new snapshot turns out corrupt, the old snapshot + both journals still recover everything.
  if (!broken_ && journal_fd_ >= 0 && stored_ < db.size()) (void)append(db);
  const std::uint64_t seq = sequence_ + 1;
  if (auto st = db.save(snapshot_path(seq)); !st) return st.error();
  // From here on snapshot seq is the newest state: the old journal must not be appended to any more.
  close_journal();
  sequence_ = seq;
  stored_ = db.size();
  if (auto st = start_journal(seq, db); !st) {
    broken_ = true;  // the next append retries with a new compaction
    return st.error();
  }
  prune();
  return core::Ok{};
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
