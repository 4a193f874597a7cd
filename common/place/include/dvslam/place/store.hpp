#pragma once
/// Crash-safe storage of a PlaceDatabase in a state folder (DESIGN.md "Persistence and restart"): a
/// rotated base snapshot plus an append-only journal of the keyframes added since, so a crash loses at
/// most the keyframe being written and a restart never starts empty while an older valid state exists.
///
/// Files in `dir` (seq = 12-digit, increasing sequence number; one writer per folder, held by flock on
/// `<prefix>.lock`):
///   <prefix>-<seq>.snapshot  the whole database (PlaceDatabase::save: persist envelope of kind
///                            "place-database", checksummed, written atomically: temp, fsync, rename)
///   <prefix>-<seq>.journal   the keyframes added after snapshot <seq>: "DVSLAMJ1", then records
///                            `u32 LE length | u32 LE CRC-32C(payload) | payload`; record 0 is a
///                            pb::PlaceJournalHeader (vocabulary fingerprint, direct-index level, seq,
///                            base keyframe count), each later one a pb::PlaceJournalRecord (entry
///                            position, keyframe, temporal-consistency state). Appended with one
///                            write() per record, fdatasync'd (sync_journal).
///
/// Recovery (open): remove stale `*.tmp.*` files of an interrupted write; load the newest snapshot that
/// passes every check (older ones are the fallback; the newer, failed ones are reported); then replay
/// the journals of sequence ≥ that snapshot's, in order: a record whose entry is already in the database
/// is skipped (a fallback snapshot's journal overlaps the newer snapshot's content), one whose entry is
/// the next position is applied, one beyond it is a gap (records lost: replay stops). Each journal's
/// replay stops at its first torn (short), corrupt (checksum, parse) or invalid record — its valid
/// prefix. Then, if the newest snapshot was loaded and its journal was intact up to a torn tail, the
/// tail is truncated and appending continues; otherwise (fallback, gap, missing journal, nothing on
/// disk) a compaction writes a fresh snapshot + journal above every existing sequence number.
///
/// Compaction (compact): snapshot seq+1 (atomic), then journal seq+1 (header written to a temp file,
/// fsync'd, renamed), then the files older than the newest `keep_snapshots` snapshots are deleted. A
/// crash at any point leaves a loadable state: before the snapshot's rename, snapshot + journal seq;
/// after it, snapshot seq+1 alone (its journal is re-created on open).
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
  int keep_snapshots{2};        ///< snapshots kept (≥ 1; 2 keeps a fallback for a corrupt newest one)
  bool sync_journal{true};      ///< fdatasync after every journal record (false: the OS decides; a power
                                ///< loss may then lose the last seconds, a process crash loses nothing)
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
  /// One line for the log, e.g. "snapshot place-000000000003.snapshot (200 keyframes) + 37 journal records".
  std::string summary() const;
};

struct StoreRecovery;

/// Owner of the state folder. Not thread-safe: the database's owner calls it after each add_keyframe.
class PlaceStore {
 public:
  /// Lock `opt.dir`, recover the database (see above) and leave the store ready to append. Errors:
  /// "io" (folder not creatable or writable, the initial compaction failed), "locked" (another process
  /// holds the folder), "invalid" (options).
  static core::Result<StoreRecovery> open(const PlaceStoreOptions& opt, std::shared_ptr<const Vocabulary> vocabulary,
                                          const PlaceDatabaseOptions& db_options);

  PlaceStore(PlaceStore&& o) noexcept;
  PlaceStore& operator=(PlaceStore&& o) noexcept;
  PlaceStore(const PlaceStore&) = delete;
  PlaceStore& operator=(const PlaceStore&) = delete;
  ~PlaceStore();

  /// Journal every keyframe of `db` not yet stored (normally the one just added), with the current
  /// temporal-consistency state. On a write error the journal is truncated back to its last complete
  /// record (or, if that fails, the next call compacts instead) and "io" is returned; the keyframes
  /// stay pending and are stored by the next successful append or compact.
  core::Status append(const PlaceDatabase& db);
  /// New snapshot + journal of `db`, then prune. Errors: "io" (the previous files stay in use).
  core::Status compact(const PlaceDatabase& db);

  std::uint64_t sequence() const { return sequence_; }             ///< of the current snapshot / journal
  std::size_t stored_keyframes() const { return stored_; }         ///< keyframes on disk
  std::size_t journal_records() const { return journal_records_; }  ///< records in the current journal
  std::string snapshot_path(std::uint64_t seq) const;
  std::string journal_path(std::uint64_t seq) const;
  const PlaceStoreOptions& options() const { return opt_; }

  static constexpr const char* kJournalKind = "place-journal";
  static constexpr std::uint32_t kJournalVersion = 1;
  static constexpr std::uint32_t kMaxRecordBytes = 256u << 20;  ///< a longer length field is corruption

 private:
  PlaceStore() = default;
  core::Status start_journal(std::uint64_t seq, const PlaceDatabase& db);
  void close_journal();
  void prune();

  PlaceStoreOptions opt_;
  int lock_fd_{-1};
  int journal_fd_{-1};
  std::uint64_t sequence_{0};
  std::uint64_t journal_size_{0};  ///< bytes of complete records in the current journal
  std::size_t stored_{0};
  std::size_t journal_records_{0};
  bool broken_{false};             ///< the journal could not be repaired after a failed write: compact next
};

/// open()'s result: the recovered database, the store that continues it, and the report.
struct StoreRecovery {
  PlaceDatabase database;
  PlaceStore store;
  RecoveryReport report;
};

}  // namespace dvslam::place
