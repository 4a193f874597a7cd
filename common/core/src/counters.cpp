#include "dvslam/core/counters.hpp"

namespace dvslam::core {

void ServiceCounters::received(std::uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  received_ += n;
  const auto now = steady_now_ns();
  for (std::uint64_t i = 0; i < n; ++i) in_.tick(now);
}

void ServiceCounters::rejected(const std::string& kind, std::uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  rejected_ += n;
  named_["rejected." + kind] += n;
}

void ServiceCounters::dropped(const std::string& kind, std::uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  dropped_ += n;
  named_["dropped." + kind] += n;
}

void ServiceCounters::processed(std::uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  processed_ += n;
  const auto now = steady_now_ns();
  for (std::uint64_t i = 0; i < n; ++i) out_.tick(now);
}

void ServiceCounters::count(const std::string& name, std::uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  named_[name] += n;
}

void ServiceCounters::latency_ms(double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  latency_.add(ms);
}

std::uint64_t ServiceCounters::get(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (name == "received") return received_;
  if (name == "processed") return processed_;
  if (name == "dropped") return dropped_;
  if (name == "rejected") return rejected_;
  auto it = named_.find(name);
  return it == named_.end() ? 0 : it->second;
}

ServiceCounters::Snapshot ServiceCounters::snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Snapshot s;
  s.received = received_;
  s.processed = processed_;
  s.dropped = dropped_;
  s.rejected = rejected_;
  const auto now = steady_now_ns();
  s.rate_in_hz = in_.rate_hz(now);
  s.rate_out_hz = out_.rate_hz(now);
  if (latency_.size() > 0) {
    s.latency_ms_p50 = latency_.percentile(0.5);
    s.latency_ms_p99 = latency_.percentile(0.99);
  }
  s.counters.assign(named_.begin(), named_.end());
  return s;
}

}  // namespace dvslam::core
