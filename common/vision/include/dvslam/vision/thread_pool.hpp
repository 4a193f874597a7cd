#pragma once
/// A small fixed-size thread pool owned by the object that uses it (the dependency rule allows a library
/// only the threads it owns). parallel_for splits an index range into contiguous chunks.
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace dvslam::vision {

class ThreadPool {
 public:
  /// `threads` ≤ 1 creates no thread: parallel_for then runs inline on the caller's thread.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Number of threads that execute work (the caller counts as one).
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  /// Runs fn(begin_i, end_i) over a partition of [begin, end) into at most size() chunks and waits for
  /// all of them; the caller executes the first chunk. fn must not throw.
  void parallel_for(int begin, int end, const std::function<void(int, int)>& fn);

 private:
  void worker_loop(std::size_t index);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int, int)>* job_{nullptr};
  std::vector<std::pair<int, int>> chunks_;  // chunk i+1 goes to worker i
  std::size_t generation_{0};
  int pending_{0};
  bool stop_{false};
};

}  // namespace dvslam::vision
