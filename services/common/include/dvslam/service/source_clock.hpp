#pragma once
/// Paces a recorded or simulated source: sample time t (ns since the sequence start) is released at
/// wall time epoch + t / rate. The launcher passes a common epoch to every source of a deployment in
/// $DVSLAM_EPOCH_WALL_NS so that camera and odometry replay in step; otherwise the epoch is "now".
#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

#include "dvslam/core/time.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::service {

class SourceClock {
 public:
  /// rate: 1 = real time, 2 = twice as fast; rate ≤ 0 = no pacing (as fast as possible).
  explicit SourceClock(double rate, double start_delay_s = 0.0) : rate_(rate) {
    core::TimeNs epoch = core::wall_now_ns();
    if (const char* e = std::getenv("DVSLAM_EPOCH_WALL_NS")) {
      try {
        epoch = std::stoll(e);
      } catch (...) {
      }
    }
    epoch_ = epoch + static_cast<core::TimeNs>(start_delay_s * 1e9);
  }
  /// Block until sample time `t_rel_ns` is due; false if a stop was requested meanwhile.
  bool wait_until(core::TimeNs t_rel_ns, StopToken& stop) const {
    if (rate_ <= 0) return !stop.stop_requested();
    const core::TimeNs due = epoch_ + static_cast<core::TimeNs>(static_cast<double>(t_rel_ns) / rate_);
    for (;;) {
      const core::TimeNs now = core::wall_now_ns();
      if (now >= due) return !stop.stop_requested();
      if (stop.wait_for(std::chrono::nanoseconds(std::min<core::TimeNs>(due - now, 50'000'000)))) return false;
    }
  }
  core::TimeNs epoch_wall_ns() const { return epoch_; }
  double rate() const { return rate_; }

 private:
  double rate_;
  core::TimeNs epoch_{0};
};

}  // namespace dvslam::service
