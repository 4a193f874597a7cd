#pragma once
/// Counters of one service, shared by its subscribers, its logic and its StatusReporter. Plain C++
/// (no DDS): the services' logic in common/runtime counts on them; transport reports them.
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/stats.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::core {

class ServiceCounters {
 public:
  struct Snapshot {
    std::uint64_t received{0}, processed{0}, dropped{0}, rejected{0};
    double rate_in_hz{0}, rate_out_hz{0};
    double latency_ms_p50{0}, latency_ms_p99{0};
    std::vector<std::pair<std::string, std::uint64_t>> counters;  ///< "rejected.nan", "dropped.gap", ...
  };

  /// A sample arrived (before validation).
  void received(std::uint64_t n = 1);
  /// A sample was rejected at the boundary; `kind` is the Error kind ("nan", "size_mismatch", ...).
  void rejected(const std::string& kind, std::uint64_t n = 1);
  /// A sample was lost or skipped: `kind` says why ("queue_full", "gap", "overload", ...).
  void dropped(const std::string& kind, std::uint64_t n = 1);
  /// A sample was fully processed (an output was produced or the state updated).
  void processed(std::uint64_t n = 1);
  /// Any other named counter.
  void count(const std::string& name, std::uint64_t n = 1);
  /// One end-to-end latency measurement (ms).
  void latency_ms(double ms);

  std::uint64_t get(const std::string& name) const;
  Snapshot snapshot() const;

 private:
  mutable std::mutex mutex_;
  std::uint64_t received_{0}, processed_{0}, dropped_{0}, rejected_{0};
  std::map<std::string, std::uint64_t> named_;
  mutable core::RateMeter in_, out_;
  core::SampleWindow latency_{2000};
};

}  // namespace dvslam::core
