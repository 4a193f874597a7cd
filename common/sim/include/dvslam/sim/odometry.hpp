#pragma once
/// Simulated wheel odometry (ALGORITHMS.md §2): samples u = (v, ω) of a differential-drive robot at a
/// fixed rate, derived from the true trajectory, with configurable noise, bias, scale error and wheel
/// slip. Deterministic for a seed. With all error terms zero the samples are the true (v, ω), and
/// dead reckoning them reproduces the ground truth to the integration error of the chosen scheme.
#include <cstdint>
#include <optional>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/sim/random.hpp"
#include "dvslam/sim/trajectory.hpp"

namespace dvslam::sim {

struct OdometryOptions {
  double rate_hz{100.0};      ///< sample rate (Hz)
  double sigma_v{0.01};       ///< white noise on v (m/s, 1σ)
  double sigma_w{0.005};      ///< white noise on ω (rad/s, 1σ)
  double sigma_v_rel{0.0};    ///< additional noise proportional to |v| (fraction, 1σ)
  double sigma_w_rel{0.0};    ///< additional noise proportional to |ω| (fraction, 1σ)
  double bias_v{0.0};         ///< constant bias on v (m/s)
  double bias_w{0.0};         ///< constant bias on ω (rad/s)
  double bias_walk_v{0.0};    ///< random walk of the v bias (m/s/√s)
  double bias_walk_w{0.0};    ///< random walk of the ω bias (rad/s/√s)
  double scale_v{0.0};        ///< scale-factor error on v (fraction: measured = (1+scale)·true)
  double scale_w{0.0};        ///< scale-factor error on ω (fraction)
  double track_width{0.4};    ///< wheel separation used by the slip model (m)
  double slip_rate_hz{0.0};   ///< mean rate of slip events (events/s, Poisson); 0 = no slip
  double slip_duration_s{0.3};  ///< duration of one slip event (s)
  double slip_factor{0.3};    ///< during a slip, one (random) wheel's measured speed is ×(1 + factor)
  bool only_when_moving{false};  ///< no noise while the true v and ω are both zero (robot at rest)
  std::uint64_t seed{1};

  /// Every error term zero: the samples are the true velocities.
  static OdometryOptions noise_free(double rate_hz = 100.0);
  /// Read from YAML (keys as the member names); ConfigError names file and key on bad values.
  void load(core::ConfigNode& n);
  /// Throws std::invalid_argument for unusable values (rate ≤ 0, negative sigmas, ...).
  void validate() const;
};

/// One odometry sample: the measured control and (for evaluation) the true one.
struct OdometrySample {
  core::TimeNs t_ns{0};
  double v{0};       ///< measured forward speed (m/s)
  double w{0};       ///< measured yaw rate (rad/s)
  double v_true{0};  ///< true forward speed (m/s)
  double w_true{0};  ///< true yaw rate (rad/s)
  bool slipping{false};
};

/// Streams samples t_k = t0 + k / rate_hz for t_k ≤ end (the trajectory's duration by default).
class OdometrySimulator {
 public:
  OdometrySimulator(const Trajectory& trajectory, OdometryOptions options, core::TimeNs t0_ns = 0,
                    std::optional<core::TimeNs> end_ns = std::nullopt);
  /// The next sample, or empty after the end.
  std::optional<OdometrySample> next();
  /// Every remaining sample.
  std::vector<OdometrySample> generate_all();
  const OdometryOptions& options() const { return options_; }
  core::TimeNs period_ns() const { return period_ns_; }

 private:
  const Trajectory& trajectory_;
  OdometryOptions options_;
  Rng rng_;
  core::TimeNs t0_ns_, end_ns_, period_ns_;
  std::int64_t k_{0};
  double walk_v_{0}, walk_w_{0};
  core::TimeNs slip_until_ns_{-1};
  int slip_wheel_{0};  // -1 left, +1 right
};

/// Dead reckoning of odometry samples with the Euler motion model of §2 (paper eq. 8): each sample's
/// (v, ω) is applied over the interval to the next sample. `midpoint` uses θ + Tω/2 for the position
/// step instead (second order). Returns the pose at every sample stamp, starting from `start`.
std::vector<core::Pose2> dead_reckon(const std::vector<OdometrySample>& samples, const core::Pose2& start,
                                     bool midpoint = false, bool use_true = false);

}  // namespace dvslam::sim
