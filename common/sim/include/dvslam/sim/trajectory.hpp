#pragma once
/// Ground-truth trajectory of a planar robot (ALGORITHMS.md §1-§2): a closed, curvature-continuous
/// path (periodic cubic spline through waypoints) driven for a number of laps with a smooth speed
/// profile (rest → cruise → rest). Pose, v and ω are exact and mutually consistent: θ is the path
/// tangent, v = ds/dt, ω = dθ/dt = κ v, so integrating (v, ω) reproduces the pose.
#include <Eigen/Core>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::sim {

struct TrajectoryOptions {
  int laps{2};             ///< number of laps of the closed path (≥ 1)
  double speed{0.6};       ///< cruise speed (m/s)
  double ramp_s{2.0};      ///< duration of the smooth start and stop (s); 0 = start at cruise speed
  double start_offset{0};  ///< where on the path the robot starts (m of arc length from waypoint 0)
};

/// The robot's true state at one instant.
struct TrajectoryState {
  core::TimeNs t_ns{0};
  core::Pose2 pose;      ///< W frame (m, rad)
  double v{0};           ///< forward speed (m/s)
  double w{0};           ///< yaw rate (rad/s), positive anticlockwise
  double distance{0};    ///< arc length travelled since t = 0 (m)
  double curvature{0};   ///< path curvature (1/m)
  int lap{0};            ///< 0-based lap index, in [0, laps() − 1]
};

class Trajectory {
 public:
  /// `waypoints`: the closed path's knots in W (m), in driving order (the last connects back to the
  /// first; do not repeat the first). Throws std::invalid_argument for < 3 points, repeated
  /// consecutive points or bad options.
  Trajectory(std::vector<Eigen::Vector2d> waypoints, TrajectoryOptions options);

  /// Waypoints for a rounded polygon: straight edges between `corners` with each corner replaced by
  /// a smooth turn of about `radius` (m). The first knot is the middle of the first edge.
  static std::vector<Eigen::Vector2d> rounded_polygon(const std::vector<Eigen::Vector2d>& corners, double radius);

  /// State at time t (clamped to [0, duration]: at rest before and after).
  TrajectoryState state(core::TimeNs t_ns) const;
  core::Pose2 pose(core::TimeNs t_ns) const { return state(t_ns).pose; }

  core::TimeNs duration_ns() const { return core::from_seconds(duration_s_); }
  double duration_s() const { return duration_s_; }
  int laps() const { return options_.laps; }
  double lap_length() const { return length_; }          ///< m, one loop of the path
  double lap_duration_s() const { return length_ / options_.speed; }  ///< at cruise speed
  double total_distance() const { return length_ * options_.laps; }   ///< m
  const TrajectoryOptions& options() const { return options_; }
  const std::vector<Eigen::Vector2d>& waypoints() const { return knots_; }

  /// Point, unit tangent and curvature at arc length s (m, taken modulo the lap length).
  Eigen::Vector2d point_at(double s) const;
  double heading_at(double s) const;
  double curvature_at(double s) const;
  /// One lap sampled every `step` metres (closed: the first point is not repeated).
  std::vector<Eigen::Vector2d> polyline(double step = 0.05) const;
  /// Signed area enclosed by one lap (m², > 0 for an anticlockwise loop; a figure-eight mixes signs).
  double signed_area() const;

 private:
  struct Eval {
    Eigen::Vector2d p, d1, d2;
  };
  Eval eval(int seg, double tau) const;            // tau in [0, h_seg]
  double speed_at_param(int seg, double tau) const { return eval(seg, tau).d1.norm(); }
  double arc_length(int seg, double a, double b) const;  // ∫_a^b |r'| dτ (Gauss–Legendre)
  void locate(double s, int& seg, double& tau) const;    // arc length → (segment, parameter)
  double distance_at(double t_s) const;                  // speed profile: distance travelled at t

  std::vector<Eigen::Vector2d> knots_;
  std::vector<double> h_;                 // parameter length of each segment (chord length)
  std::vector<Eigen::Vector2d> M_;        // second derivatives at the knots
  static constexpr int kSub = 16;         // arc-length table resolution per segment
  std::vector<double> s_table_;           // cumulative arc length at (seg, sub) nodes, size n*kSub+1
  double length_{0};
  TrajectoryOptions options_;
  double duration_s_{0};
  double cruise_s_{0};
};

/// Stamps t_k = begin + round(k·1e9/rate_hz) ns for t_k ≤ end: the camera frame times used by
/// `dvslam-world render` (computed from the index, so long sequences do not drift).
std::vector<core::TimeNs> frame_times(core::TimeNs begin_ns, core::TimeNs end_ns, double rate_hz);

}  // namespace dvslam::sim
