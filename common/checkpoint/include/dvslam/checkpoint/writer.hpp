#pragma once
/// Checkpointing a live estimator (DESIGN.md "Persistence and restart"): resume from the newest usable
/// checkpoint on start, write new ones in the background while running, one last one on shutdown.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "dvslam/checkpoint/checkpoint.hpp"

namespace dvslam::checkpoint {

/// What one write did (reported to the writer's callback, on the writer thread).
struct WriteResult {
  std::uint64_t sequence{0};
  std::string path;       ///< the file written (empty on failure)
  double write_ms{0};     ///< encode + write + fsync + rename + rotation, ms
  std::optional<core::Error> error;
};

/// Writes checkpoints `<dir>/<prefix>-<seq>.ckpt` on its own thread with save_rotating(keep).
/// submit() never blocks on the disk: latest wins — a checkpoint submitted while the previous one is
/// still being written replaces the one waiting (counted in superseded()), so a slow disk costs
/// checkpoint frequency, never memory or estimator latency. Sequence numbers continue after the
/// highest one already in `dir` (a restarted estimator never overwrites the file it resumed from).
/// The destructor writes what is waiting, then joins.
class AsyncWriter {
 public:
  using Callback = std::function<void(const WriteResult&)>;
  /// Creates `dir` if needed (throws std::runtime_error if it cannot).
  AsyncWriter(std::string dir, std::string prefix, int keep, Callback on_written = {});
  ~AsyncWriter();
  AsyncWriter(const AsyncWriter&) = delete;
  AsyncWriter& operator=(const AsyncWriter&) = delete;

  /// Hand over a checkpoint (its sequence number is assigned here).
  void submit(Checkpoint checkpoint);
  /// Write now on the caller's thread, after any write in progress (shutdown).
  WriteResult write_now(Checkpoint checkpoint);
  std::uint64_t superseded() const;
  const std::string& dir() const { return dir_; }
  const std::string& prefix() const { return prefix_; }

 private:
  void loop();
  WriteResult write(Checkpoint& checkpoint);

  std::string dir_, prefix_;
  int keep_;
  Callback on_written_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::mutex write_m_;  ///< one write at a time (background or write_now)
  std::optional<Checkpoint> waiting_;
  std::uint64_t next_sequence_{1};
  std::uint64_t superseded_{0};
  bool stop_{false};
  std::thread thread_;
};

/// The result of resume().
struct Resumed {
  Checkpoint checkpoint;  ///< as loaded (descriptors included)
  std::string path;
  std::vector<SkippedFile> skipped;  ///< newer files that were not usable, newest first, and why
};

/// Restores `pipeline` from the newest checkpoint of `prefix` in `dir` that loads, validates AND that
/// the pipeline accepts (a checkpoint of another filter kind, e.g. after a config change, is skipped
/// like a corrupt one). Errors: "not_found" (no usable file; the detail lists each file and why). On
/// error the pipeline may hold a partly restored filter from a refused file: rebuild it before use.
core::Result<Resumed> resume(const std::string& dir, const std::string& prefix, estimation::SlamPipeline& pipeline);

}  // namespace dvslam::checkpoint
