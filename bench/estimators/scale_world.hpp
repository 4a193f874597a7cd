#pragma once
// The large synthetic world of dvslam-bench-estimators: N landmarks spread uniformly over a square
// whose side grows with N (constant density), a lawnmower route covering it, and a forward-looking
// sensor that sees ~15 landmarks per step. Visibility queries use a spatial grid: O(landmarks nearby)
// per step, never a scan of the N landmarks.
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <unordered_map>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::tools {

struct ScaleWorldOptions {
  int landmarks{1000};
  double density{0.25};        ///< landmarks per m²
  double obs_per_step{15.0};   ///< expected visible landmarks (sets the sensor range)
  double fov_deg{120.0};       ///< horizontal field of view, centred on the robot's x axis
  double speed{2.0};           ///< m/s
  double dt{0.1};              ///< s per step
  double max_turn_rate{1.0};   ///< rad/s
  bool stereo{true};           ///< 3D points (§3.1) or planar range-bearing (§3.3)
  double sigma_v{0.05};        ///< odometry noise std (m/s)
  double sigma_w{0.02};        ///< (rad/s)
  double sigma_z{0.05};        ///< stereo: point noise std per axis at 1 m (m); grows linearly with range
  double sigma_range{0.05};    ///< range-bearing: (m)
  double sigma_bearing{0.01};  ///< (rad)
  std::uint64_t seed{1};
};

/// One step of the route: the noisy control, the true pose after it and what the sensor saw there.
struct ScaleStep {
  estimation::Control u;
  core::Pose2 truth;
  std::vector<estimation::Observation> obs;
};

class ScaleWorld {
 public:
  explicit ScaleWorld(const ScaleWorldOptions& o);

  double side() const { return side_; }
  double sensor_range() const { return range_; }
  /// True landmark i (id i + 1) in W (m).
  const Eigen::Vector3d& landmark(std::size_t i) const { return landmarks_[i]; }
  const core::Pose2& start() const { return start_; }
  /// The true pose after the last step().
  const core::Pose2& truth() const { return truth_; }
  /// Steps of one full lawnmower pass (the mapping phase).
  std::size_t mapping_steps() const { return mapping_steps_; }

  /// Advances the true robot by one step (following the route, which repeats in reverse after the
  /// first pass) and returns the noisy control and the observations at the new pose.
  ScaleStep step();

 private:
  /// Moves the true robot one step along the route; returns the true control.
  estimation::Control step_route_only();
  void observe(const core::Pose2& r, std::vector<estimation::Observation>& out);
  std::int64_t cell_key(long ix, long iy) const { return (static_cast<std::int64_t>(ix) << 32) ^ (iy & 0xffffffffLL); }

  ScaleWorldOptions opt_;
  double side_{0}, range_{0}, half_fov_{0};
  std::vector<Eigen::Vector3d> landmarks_;
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> grid_;
  std::vector<Eigen::Vector2d> waypoints_;
  std::size_t next_wp_{1};
  int direction_{1};
  std::size_t mapping_steps_{0};
  core::Pose2 start_, truth_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n01_{0.0, 1.0};
};

}  // namespace dvslam::tools
