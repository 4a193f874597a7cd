#pragma once
// Rendered frames of a synthetic world for dvslam-place (train --world, eval --world, bench --world):
// sim::StereoRenderer at the ground-truth poses, optionally through vision::StereoFrontend (rectified
// rig → SURF → stereo points with covariances → tracks) with the world's simulated wheel odometry as the
// tracker's motion prior. The same odometry samples are handed out with the frames, so `eval` can feed
// estimation::SlamPipeline exactly as the estimator service is fed (odometry messages, then frames).
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/frontend.hpp"

namespace dvslam::place::tool {

struct WorldFrameOptions {
  std::string world{"office_loop"};  ///< built-in name or YAML path
  double rate_hz{0};                 ///< frames per second (0: the world's camera rate)
  std::optional<int> laps;           ///< override the world's laps
  std::optional<bool> moving_objects;
  bool frontend{true};      ///< run the stereo front-end (false: left images only, e.g. for training)
  bool keep_images{false};  ///< keep the rendered left image in WorldFrame::left
  double noise_sigma{1.0};  ///< render pixel noise (gray levels, 1σ)
  vision::StereoFrontendOptions frontend_options;
  int max_frames{0};  ///< stop after this many (0: the whole trajectory)
  /// Wheel-odometry model (default: the world's). Its samples drive the tracker's motion prior and are
  /// handed to the caller with each frame (WorldFrame::odometry_samples).
  std::optional<sim::OdometryOptions> odometry;
};

struct WorldFrame {
  std::size_t index{0};
  core::TimeNs t_ns{0};
  core::Pose2 truth;     ///< ground-truth T_W_B
  core::Pose2 odometry;  ///< dead-reckoned simulated wheel odometry at t (starts at the true start pose)
  int lap{0};
  /// Odometry samples not handed out before, up to and including the first one at or after t_ns
  /// (so a SlamPipeline fed with them can process this frame at once).
  std::vector<sim::OdometrySample> odometry_samples;
  core::FeatureFrame frame;  ///< front-end output (when WorldFrameOptions::frontend)
  cv::Mat left;              ///< rectified left image (when keep_images or !frontend)
  double render_ms{0}, frontend_ms{0};
};

/// The rectified StereoCalibration of a world's rig (no distortion, right = left + baseline along x).
vision::StereoCalibration calibration_of(const core::StereoRig& rig);

/// Frame stamps of the run (world camera rate or `rate_hz`, over the whole trajectory).
std::vector<core::TimeNs> world_frame_times(const sim::World& world, double rate_hz);

/// Render (and process) every frame in time order, calling `on_frame`; it returns false to stop.
/// Errors: "config" for a bad world or options, "frontend" when the front-end rejects a frame.
core::Status for_each_world_frame(const WorldFrameOptions& o, const std::function<bool(WorldFrame&)>& on_frame,
                                  std::shared_ptr<const sim::World>* world_out = nullptr);

}  // namespace dvslam::place::tool
