#pragma once
/// Crash-safe storage of a PlaceDatabase in a state folder (DESIGN.md "Persistence and restart"): a
/// rotated base snapshot plus an append-only journal of the keyframes added since, so a crash loses at
/// most the keyframe being written and a restart never starts empty while an older valid state exists.
///
/// Files in `dir` (seq = 12-digit, increasing sequence number; one writer per folder, held by flock on
/// `<prefix>.lock`). Both are logs of checksummed records (place.proto PlaceStoreRecord), written and
/// read one keyframe at a time, so memory stays flat however large the database (a 1000-keyframe
/// database is ≈ 360 MB: never materialized as one message):
///   <prefix>-<seq>.snapshot  "DVSLAMS1" | header | keyframe 0..n-1 | trailer (count, consistency state,
///                            CRC over every record's CRC). Written to `<name>.tmp.<pid>`, fsync'd,
///                            renamed, the folder fsync'd: it exists complete or not at all; a file
///                            without its trailer or with any bad record is invalid as a whole.
///   <prefix>-<seq>.journal   "DVSLAMJ1" | header (base = snapshot seq's keyframe count) | one record
///                            per keyframe added since snapshot <seq>, each appended with one write()
///                            and fdatasync'd (sync_journal). A torn or corrupt record ends its valid
///                            prefix.
///   record = u32 LE payload length | u32 LE CRC-32C(payload) | payload.
///
/// Recovery (open): remove stale `*.tmp.*` files of an interrupted write; load the newest snapshot that
/// passes every check (older ones are the fallback; the newer, failed ones are reported and renamed
/// `.rejected`); then replay the journals of sequence ≥ that snapshot's, in order: a record whose entry
/// is already in the database is skipped (a fallback snapshot's journal overlaps the newer snapshot's
/// content), the next entry is applied, one beyond it is a gap (records lost: replay stops). Each
/// journal's replay stops at its first torn (short), corrupt (checksum, parse) or invalid record. Then,
/// if the newest snapshot was loaded and its journal was intact up to a torn tail, the tail is truncated
/// and appending continues; otherwise (fallback, gap, damaged journal, nothing on disk) a compaction
/// writes a fresh snapshot + journal above every existing sequence number. A file of another vocabulary
/// or a newer schema is a configuration error, not corruption: open() refuses (no file is touched).
///
/// Compaction: snapshot seq+1 is written incrementally (compaction_step: a few keyframes at a time, so
/// the owner keeps serving between steps) while new keyframes still go to journal seq; once it has
/// caught up with the database it is finalized (trailer, fsync, rename), journal seq+1 is created
/// (header to a temp file, fsync, rename) and files older than the newest `keep_snapshots` snapshots
/// are deleted. A crash at any point leaves a loadable state: before the snapshot's rename, snapshot +
/// journal seq (complete); after it, snapshot seq+1 (its missing journal is created on open).
/// Policy (wants_compaction): when the journal holds ≥ max(compact_every, compact_growth × snapshot
/// keyframes) records, so the bytes rewritten stay proportional to the bytes added (geometric growth)
/// and a recovery replays at most about compact_growth × the snapshot.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::place {

struct PlaceStoreOptions {
  std::string dir;              ///< state folder (created if missing)
  std::string prefix{"place"};  ///< file name prefix
  int keep_snapshots{2};        ///< snapshots kept (≥ 1; 2 keeps a fallback for a damaged newest one)
  bool sync_journal{true};      ///< fdatasync after every journal record (false: the OS decides; a power
                                ///< loss may then lose the last seconds, a process crash loses nothing)
  int compact_every{200};       ///< journal records before a compaction is wanted (0: never)
  double compact_growth{1.0};   ///< ... and at least this fraction of the snapshot's keyframes
};

/// A file that recovery could not use, and why.
struct StoreSkippedFile {
  std::string path;
  core::Error error;
};

/// What open() found and did (the service turns it into log lines and status counters).
struct RecoveryReport {
  std::string snapshot;                 ///< snapshot loaded ("" none)
  std::uint64_t snapshot_sequence{0};
  std::size_t snapshot_keyframes{0};
  std::vector<StoreSkippedFile> skipped_snapshots;  ///< newer snapshots that failed to load, newest first
  std::vector<StoreSkippedFile> skipped_journals;   ///< journals with an unusable header
  std::size_t journals_read{0};
  std::size_t replayed{0};              ///< journal records applied
  std::size_t duplicates{0};            ///< records already contained in the snapshot (skipped)
  std::size_t torn{0};                  ///< journals whose valid prefix ended in a short / corrupt record
  std::size_t rejected{0};              ///< records that passed the checksum but not validation (ends the prefix)
  std::uint64_t discarded_bytes{0};     ///< bytes after the valid prefixes
  bool gap{false};                      ///< a journal continued beyond the recovered keyframes (records lost)
  std::size_t stale_temporaries{0};     ///< *.tmp.* files of an interrupted write, removed
  bool compacted{false};                ///< open() wrote a fresh snapshot + journal
  std::size_t keyframes{0};             ///< keyframes in the recovered database
  /// One line for the log, e.g. "snapshot place-000000000003.snapshot (200 keyframes) + 37 journal records
  /// from 1 journals = 237 keyframes".
  std::string summary() const;
};

struct StoreRecovery;

/// Owner of the state folder. Not thread-safe: the database's owner calls it after each add_keyframe.
class PlaceStore {
 public:
  /// Lock `opt.dir`, recover the database (see above) and leave the store ready to append. Errors:
  /// "io" (folder not creatable or writable, the initial compaction failed), "locked" (another process
  /// holds the folder), "invalid" (options), "vocabulary_mismatch" / "version" (refused, see above).
  static core::Result<StoreRecovery> open(const PlaceStoreOptions& opt, std::shared_ptr<const Vocabulary> vocabulary,
                                          const PlaceDatabaseOptions& db_options);

  /// Read and fully validate one snapshot file (streaming). Errors: "io", "bad_magic", "truncated"
  /// (short, or no trailer: incomplete), "checksum", "parse", "wrong_kind", "version",
  /// "vocabulary_mismatch", "invalid".
  static core::Result<PlaceDatabase> load_snapshot(const std::string& path, std::shared_ptr<const Vocabulary> vocabulary,
                                                   const PlaceDatabaseOptions& db_options);

  PlaceStore(PlaceStore&& o) noexcept;
  PlaceStore& operator=(PlaceStore&& o) noexcept;
  PlaceStore(const PlaceStore&) = delete;
  PlaceStore& operator=(const PlaceStore&) = delete;
  ~PlaceStore();  ///< an unfinished compaction's temporary is removed

  /// Journal every keyframe of `db` not yet journaled (normally the one just added), with the current
  /// temporal-consistency state. On a write error the journal is truncated back to its last complete
  /// record (if that fails too, the next call compacts instead) and "io" is returned; the keyframes stay
  /// pending and are stored by the next successful append or compaction.
  core::Status append(const PlaceDatabase& db);

  /// The journal is long enough for a compaction (policy above) and none is running.
  bool wants_compaction() const;
  bool compacting() const { return snap_fd_ >= 0; }
  /// Start writing snapshot seq+1 (header only). Errors: "io".
  core::Status begin_compaction(const PlaceDatabase& db);
  /// Write up to `max_records` more keyframes of `db` into the running compaction; finalize it when it
  /// has caught up. Returns true when finalized. On an error the compaction is abandoned (temporary
  /// removed, the current snapshot + journal stay in use) and the error returned.
  core::Result<bool> compaction_step(const PlaceDatabase& db, std::size_t max_records);
  /// A whole compaction at once (begin + steps until done); finishes a running one.
  core::Status compact(const PlaceDatabase& db);
  /// Give up a running compaction (its temporary is removed).
  void abort_compaction();

  std::uint64_t sequence() const { return sequence_; }              ///< of the current snapshot / journal
  std::size_t stored_keyframes() const { return stored_; }          ///< keyframes on disk
  std::size_t snapshot_keyframes() const { return snapshot_keyframes_; }
  std::size_t journal_records() const { return journal_records_; }  ///< records in the current journal
  std::string snapshot_path(std::uint64_t seq) const;
  std::string journal_path(std::uint64_t seq) const;
  const PlaceStoreOptions& options() const { return opt_; }

  static constexpr const char* kSnapshotKind = "place-snapshot";
  static constexpr const char* kJournalKind = "place-journal";
  static constexpr std::uint32_t kSchemaVersion = 1;
  static constexpr std::uint32_t kMaxRecordBytes = 256u << 20;  ///< a longer length field is corruption

 private:
  PlaceStore() = default;
  struct Recovery;  // open()'s steps (store.cpp)
  core::Status start_journal(std::uint64_t seq, const PlaceDatabase& db);
  core::Status finish_compaction(const PlaceDatabase& db);
  void close_journal();
  void prune();

  PlaceStoreOptions opt_;
  int lock_fd_{-1};
  int journal_fd_{-1};
  std::uint64_t sequence_{0};      ///< highest sequence number in use
  std::uint64_t journal_size_{0};  ///< bytes of complete records in the current journal
  std::size_t stored_{0};
  std::size_t snapshot_keyframes_{0};
  std::size_t journal_records_{0};
  bool broken_{false};             ///< the journal could not be repaired after a failed write: compact next
  // the running compaction
  int snap_fd_{-1};
  std::string snap_tmp_;
  std::size_t snap_written_{0};    ///< keyframes written into it
  std::uint32_t snap_crc_{0};      ///< CRC chained over its records' CRCs
};

/// open()'s result: the recovered database, the store that continues it, and the report.
struct StoreRecovery {
  PlaceDatabase database;
  PlaceStore store;
  RecoveryReport report;
};

}  // namespace dvslam::place
