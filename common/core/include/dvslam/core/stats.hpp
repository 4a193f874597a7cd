#pragma once
/// Small statistics helpers: percentiles of samples, a windowed rate meter.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <vector>

namespace dvslam::core {

/// The q-quantile (0..1) of `v` by linear interpolation; NaN for an empty vector. Copies and sorts.
inline double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

inline double median(std::vector<double> v) { return percentile(std::move(v), 0.5); }

inline double mean(const std::vector<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

/// Events per second over a sliding window of wall time.
class RateMeter {
 public:
  explicit RateMeter(std::int64_t window_ns = 2'000'000'000) : window_ns_(window_ns) {}
  void tick(std::int64_t now_ns) {
    t_.push_back(now_ns);
    trim(now_ns);
  }
  double rate_hz(std::int64_t now_ns) {
    trim(now_ns);
    if (t_.size() < 2) return 0.0;
    return static_cast<double>(t_.size() - 1) / (static_cast<double>(t_.back() - t_.front()) * 1e-9 + 1e-12);
  }

 private:
  void trim(std::int64_t now_ns) {
    while (!t_.empty() && now_ns - t_.front() > window_ns_) t_.pop_front();
  }
  std::int64_t window_ns_;
  std::deque<std::int64_t> t_;
};

/// Keeps the last N samples for percentile reporting.
class SampleWindow {
 public:
  explicit SampleWindow(std::size_t n = 1000) : n_(n) {}
  void add(double x) {
    v_.push_back(x);
    if (v_.size() > n_) v_.pop_front();
  }
  double percentile(double q) const { return dvslam::core::percentile({v_.begin(), v_.end()}, q); }
  std::size_t size() const { return v_.size(); }

 private:
  std::size_t n_;
  std::deque<double> v_;
};

}  // namespace dvslam::core
