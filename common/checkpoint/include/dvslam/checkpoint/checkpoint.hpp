#pragma once
/// Estimator checkpoints (DESIGN.md "Persistence and restart"): the complete state of one estimator —
/// the filter (estimation::FilterSnapshot), the pipeline's bookkeeping (estimation::SlamPipeline::State),
/// where it stood in the odometry stream, and optionally the landmark descriptors — in one versioned,
/// checksummed, atomically written file (persist::write_message, kind "estimator-checkpoint").
///
/// Rotation: an estimator writes `<dir>/<prefix>-<seq>.ckpt` with an increasing, zero-padded sequence
/// number and keeps the newest few; on start it resumes from newest_valid_checkpoint(), which skips
/// (and reports) files that are corrupt, truncated, of a newer schema or inconsistent.
///
/// Validation on load: every number finite; mean n = 3 + Σ landmark dimensions; a dense matrix is n×n;
/// triplets inside n×n; xi empty or n; posterior errors ≤ 6; landmark kinds known and ids unique;
/// archived landmarks' mean/covariance of their kind's size; descriptors 64 floats per view. A file
/// that fails any check is rejected with Error{"invalid", "<path>: <field>: <reason>"}, never
/// half-loaded.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::checkpoint {

inline constexpr const char* kFileKind = "estimator-checkpoint";
inline constexpr std::uint32_t kSchemaVersion = 1;
inline constexpr int kDescriptorDim = 64;

/// Descriptors of one landmark (several views, each 64 floats), for re-identification after restart.
struct LandmarkDescriptors {
  std::uint64_t landmark_id{0};
  std::vector<std::array<float, kDescriptorDim>> views;
  std::uint32_t observations{0};  ///< descriptors offered to this landmark so far
};

struct Checkpoint {
  std::uint64_t sequence{0};            ///< checkpoint number (rotation index)
  std::string filter;                   ///< filter kind; must equal filter_state.filter
  std::string instance;                 ///< estimator instance name (free text)
  core::TimeNs stamp_ns{0};             ///< data time of the state (last processed frame), ns
  std::uint64_t last_odometry_sequence{0};  ///< sequence number of the last odometry sample consumed
  core::TimeNs last_odometry_stamp_ns{0};   ///< its stamp, ns
  estimation::FilterSnapshot filter_state;
  estimation::SlamPipeline::State pipeline;
  bool has_descriptors{false};
  std::vector<LandmarkDescriptors> descriptors;  ///< only when has_descriptors
};

/// The checkpoint of a running pipeline (filter snapshot + pipeline state + its landmark descriptors;
/// filter = its kind; stamp = last frame stamp, last odometry stamp from the pipeline). Sequence,
/// instance and odometry sequence number are the caller's to fill.
Checkpoint capture(const estimation::SlamPipeline& pipeline);

/// Restores filter and pipeline state from a (validated) checkpoint. The pipeline's filter must be of
/// the checkpoint's kind. Errors: "wrong_filter", "invalid" (landmarks of another kind than the filter's
/// measurement model, or the filter refused the snapshot). Nothing is changed on "wrong_filter" or a kind
/// mismatch; on a refused snapshot
/// the pipeline may hold the restored filter but not the pipeline state: re-initialize it.
core::Status restore(const Checkpoint& checkpoint, estimation::SlamPipeline& pipeline);

/// Checks the consistency rules above; `what` prefixes the messages (e.g. the file path).
core::Status validate(const Checkpoint& checkpoint, const std::string& what = "checkpoint");

/// In-memory codec of the payload (checkpoint.proto, no envelope). decode validates.
core::Result<std::string> encode(const Checkpoint& checkpoint);
core::Result<Checkpoint> decode(const std::string& payload, const std::string& what = "checkpoint");

/// Writes atomically (temp + fsync + rename). Errors: "invalid" (refuses to write an invalid
/// checkpoint), "serialize", "io".
core::Status save_checkpoint(const std::string& path, const Checkpoint& checkpoint);
/// Reads, verifies and validates. Errors: those of persist::read_file_verified ("io", "bad_magic",
/// "truncated", "checksum", "parse", "wrong_kind", "version") and "parse"/"invalid" for the payload.
core::Result<Checkpoint> load_checkpoint(const std::string& path);

/// `<dir>/<prefix>-<seq, 12 digits>.ckpt`.
std::string checkpoint_path(const std::string& dir, const std::string& prefix, std::uint64_t sequence);
/// The rotated checkpoint files `<prefix>-<digits>.ckpt` in `dir` (exactly that pattern: other
/// prefixes, temporaries and other names are ignored), newest (highest sequence) first.
struct CheckpointFile {
  std::string path;
  std::uint64_t sequence{0};
};
std::vector<CheckpointFile> list_checkpoints(const std::string& dir, const std::string& prefix);

/// Saves `checkpoint` as checkpoint_path(dir, prefix, checkpoint.sequence), then deletes all but the
/// newest `keep` (≥ 1) rotated files of `prefix`. Returns the path written.
core::Result<std::string> save_rotating(const std::string& dir, const std::string& prefix, const Checkpoint& checkpoint,
                                        int keep);

struct SkippedFile {
  std::string path;
  core::Error error;
};
struct LoadedCheckpoint {
  Checkpoint checkpoint;
  std::string path;
  std::vector<SkippedFile> skipped;  ///< newer files that could not be loaded, newest first
};
/// The newest loadable checkpoint of `prefix` in `dir`, with the newer files that were skipped and why.
/// Errors: "not_found" (no rotated file at all, or none valid: the detail lists every file and why).
core::Result<LoadedCheckpoint> newest_valid_checkpoint(const std::string& dir, const std::string& prefix);

}  // namespace dvslam::checkpoint
