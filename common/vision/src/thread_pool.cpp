#include "dvslam/vision/thread_pool.hpp"

#include <algorithm>

namespace dvslam::vision {

ThreadPool::ThreadPool(int threads) {
  const int extra = std::max(0, threads - 1);
  workers_.reserve(static_cast<std::size_t>(extra));
  for (int i = 0; i < extra; ++i) workers_.emplace_back([this, i] { worker_loop(static_cast<std::size_t>(i)); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::parallel_for(int begin, int end, const std::function<void(int, int)>& fn) {
  const int n = end - begin;
  if (n <= 0) return;
  const int parts = std::min(size(), n);
  if (parts == 1) {
    fn(begin, end);
    return;
  }
  std::vector<std::pair<int, int>> chunks;
  for (int p = 0; p < parts; ++p) chunks.emplace_back(begin + n * p / parts, begin + n * (p + 1) / parts);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    chunks_.assign(workers_.size(), {0, 0});
    for (int p = 1; p < parts; ++p) chunks_[static_cast<std::size_t>(p - 1)] = chunks[static_cast<std::size_t>(p)];
    pending_ = static_cast<int>(workers_.size());
    ++generation_;
  }
  wake_.notify_all();
  fn(chunks[0].first, chunks[0].second);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_ == 0; });
  job_ = nullptr;
}

void ThreadPool::worker_loop(std::size_t index) {
  std::size_t seen = 0;
  for (;;) {
    std::pair<int, int> chunk;
    const std::function<void(int, int)>* job = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      chunk = chunks_[index];
      job = job_;
    }
    if (chunk.second > chunk.first) (*job)(chunk.first, chunk.second);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }
}

}  // namespace dvslam::vision
