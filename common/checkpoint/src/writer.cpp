#include "dvslam/checkpoint/writer.hpp"

#include <chrono>
#include <filesystem>
#include <stdexcept>

namespace dvslam::checkpoint {

AsyncWriter::AsyncWriter(std::string dir, std::string prefix, int keep, Callback on_written)
    : dir_(std::move(dir)), prefix_(std::move(prefix)), keep_(std::max(keep, 1)), on_written_(std::move(on_written)) {
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec || !std::filesystem::is_directory(dir_)) throw std::runtime_error("checkpoint directory '" + dir_ + "' cannot be created: " + ec.message());
  const auto existing = list_checkpoints(dir_, prefix_);
  if (!existing.empty()) next_sequence_ = existing.front().sequence + 1;
  thread_ = std::thread([this] { loop(); });
}

AsyncWriter::~AsyncWriter() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void AsyncWriter::submit(Checkpoint checkpoint) {
  {
    std::lock_guard<std::mutex> lock(m_);
    checkpoint.sequence = next_sequence_++;
    if (waiting_) ++superseded_;
    waiting_ = std::move(checkpoint);
  }
  cv_.notify_all();
}

WriteResult AsyncWriter::write_now(Checkpoint checkpoint) {
  {
    std::lock_guard<std::mutex> lock(m_);
    checkpoint.sequence = next_sequence_++;
    if (waiting_) {  // the newer state supersedes the one still waiting
      ++superseded_;
      waiting_.reset();
    }
  }
  return write(checkpoint);
}

std::uint64_t AsyncWriter::superseded() const {
  std::lock_guard<std::mutex> lock(m_);
  return superseded_;
}

void AsyncWriter::loop() {
  for (;;) {
    std::optional<Checkpoint> job;
    {
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait(lock, [&] { return stop_ || waiting_.has_value(); });
      if (!waiting_ && stop_) return;
      job = std::move(waiting_);
      waiting_.reset();
    }
    write(*job);
  }
}

WriteResult AsyncWriter::write(Checkpoint& checkpoint) {
  std::lock_guard<std::mutex> lock(write_m_);
  const auto t0 = std::chrono::steady_clock::now();
  WriteResult r;
  r.sequence = checkpoint.sequence;
  auto written = save_rotating(dir_, prefix_, checkpoint, keep_);
  r.write_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (written) {
    r.path = *written;
  } else {
    r.error = written.error();
  }
  if (on_written_) on_written_(r);
  return r;
}

core::Result<Resumed> resume(const std::string& dir, const std::string& prefix, estimation::SlamPipeline& pipeline) {
  Resumed out;
  const auto files = list_checkpoints(dir, prefix);
  for (const auto& f : files) {
    auto c = load_checkpoint(f.path);
    if (!c) {
      out.skipped.push_back({f.path, c.error()});
      continue;
    }
    if (auto st = restore(*c, pipeline); !st) {
      out.skipped.push_back({f.path, st.error()});
      continue;
    }
    out.checkpoint = std::move(*c);
    out.path = f.path;
    return out;
  }
  std::string detail = files.empty() ? "no checkpoint '" + prefix + "-<seq>.ckpt' in '" + dir + "'"
                                     : "no usable checkpoint among " + std::to_string(files.size()) + " in '" + dir + "':";
  for (const auto& s : out.skipped) detail += " " + s.path + " (" + s.error.kind + ": " + s.error.detail + ");";
  return core::make_error("not_found", detail);
}

}  // namespace dvslam::checkpoint
