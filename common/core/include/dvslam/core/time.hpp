#pragma once
/// Time stamps: int64 nanoseconds everywhere (ALGORITHMS.md §1).
#include <chrono>
#include <cstdint>

namespace dvslam::core {

/// Nanoseconds since an epoch (wall clock, or the start of a recorded/simulated sequence).
using TimeNs = std::int64_t;

constexpr TimeNs kNsPerSec = 1'000'000'000;

constexpr double to_seconds(TimeNs t_ns) { return static_cast<double>(t_ns) * 1e-9; }
constexpr TimeNs from_seconds(double t_s) { return static_cast<TimeNs>(t_s * 1e9 + (t_s >= 0 ? 0.5 : -0.5)); }

/// Wall clock (system_clock) in ns; used for latency accounting across processes on one host.
inline TimeNs wall_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Monotonic clock in ns; used for durations inside one process.
inline TimeNs steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace dvslam::core
