#pragma once
/// Frame-to-frame feature tracking (ALGORITHMS.md §6, §8): each new feature is associated with an
/// existing track by descriptor, searched around the position predicted from the track's last
/// observation and the robot motion since; unmatched features start new tracks.
///
/// Frames: B = robot frame at a frame's capture time; C = rectified left camera (core::StereoRig).
/// T_prev_curr = pose of the current robot frame B_k in the previous one B_{k−1} (m, from odometry;
/// identity when unknown), so a static point moves as p_Bk = T_prev_curr⁻¹ p_Bk−1.
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"

namespace dvslam::vision {

struct TrackerOptions {
  double search_radius_px{12.0};      ///< around the prediction of a track with a 3D point
  double search_radius_ray_px{24.0};  ///< tracks without a point (predicted at infinite depth)
  double ratio{0.8};                  ///< Lowe ratio among the candidates in the search disc
  double max_distance{0.5};           ///< descriptor L2 gate
  double max_scale_ratio{2.0};        ///< SURF scale change allowed between observations
  bool check_laplacian{true};
  int max_missed_frames{2};  ///< a track survives this many frames without an observation

  // Moving-object labelling (§8): the reprojection residual of a track with a 3D point, normalized by
  // its predicted covariance, is a χ²(2) variable for a static point; a track whose residual exceeds
  // the gate — or that is an outlier to the frame's RANSAC ego-motion — in at least
  // `dynamic_min_votes` of its last `dynamic_window` observations is dynamic.
  bool dynamic_enabled{true};
  double dynamic_chi2_gate{9.21};  ///< χ²(2) 99 %
  int dynamic_window{5};
  int dynamic_min_votes{3};
  /// Once labelled dynamic, a track stays dynamic [choice]: a point that has moved is no safe landmark,
  /// even if it looks static for a while (object stopped, or moving along the viewing ray).
  bool dynamic_hold{true};
  double pixel_sigma{0.7};         ///< px, observation noise in the residual covariance
  double motion_sigma_m{0.02};     ///< m, per-frame translation uncertainty of the odometry T_prev_curr
  double motion_sigma_rad{0.005};  ///< rad, per-frame rotation uncertainty of the odometry T_prev_curr

  // Ego-motion consensus: PnP + RANSAC of the associated 3D points (previous frame) against their
  // pixels (this frame) refines T_prev_curr; the residuals are then taken against the refined motion.
  bool ego_motion_ransac{true};
  double ego_ransac_px{2.0};  ///< RANSAC inlier threshold (px)
  int ego_min_inliers{15};
  double ego_max_deviation_m{0.5};  ///< refined vs odometry: beyond, the refinement is discarded
  double ego_max_deviation_rad{0.2};
  double refined_motion_sigma_m{0.005};    ///< m, uncertainty of the refined motion
  double refined_motion_sigma_rad{0.001};  ///< rad

  // Anchor test (§8, multi-frame): a point moving slowly, or along the viewing ray (e.g. an object
  // driving ahead of the robot at its speed), barely violates the frame-to-frame gate, but its
  // displacement from an older observation keeps growing. Each track keeps an anchor observation
  // (its first stereo point, renewed after `anchor_max_frames`); the anchor's point, moved by the
  // composed (refined) ego-motion, is predicted as (u, v, d) in the current rectified pair and
  // compared with the observation: χ²(3) with Σ = the anchor's D = diag(σ_uv², σ_uv², σ_d²) carried
  // through its point to the current camera + D of the current observation + the motion uncertainty
  // accumulated since the anchor. A violation counts as a vote like the 2D gate's.
  bool anchor_test{true};
  int anchor_min_frames{3};         ///< the test starts this many frames after the anchor
  int anchor_max_frames{25};        ///< the anchor is renewed after this many frames
  double anchor_pixel_sigma{1.0};   ///< px, σ_uv per observation (keypoint drift along the surface)
  double anchor_disparity_sigma{0.3};  ///< px, σ_d per observation (the patch-refined disparity)
  double anchor_chi2_gate{11.34};   ///< χ²(3) 99 %

  void load(core::ConfigNode& n);
};

/// What the tracker remembers of a track (the last observation, in that observation's frames).
struct TrackState {
  std::uint64_t id{0};
  std::uint32_t length{0};                      ///< observations so far
  int missed{0};                                ///< consecutive frames without an observation
  Eigen::Vector2d uv{Eigen::Vector2d::Zero()};  ///< px, last observation
  float scale{0};
  std::int8_t laplacian{1};
  core::Descriptor descriptor{};
  bool has_point{false};
  Eigen::Vector3d point_B{Eigen::Vector3d::Zero()};  ///< m, in the robot frame of the last observation
  Eigen::Matrix3d cov_B{Eigen::Matrix3d::Zero()};
  core::Isometry3 T_last_curr{core::Isometry3::Identity()};  ///< current robot frame in the last-observation frame
  int frames_since_last{0};                                  ///< frames composed into T_last_curr
  std::deque<std::uint8_t> votes;  ///< §8 gate violations of the recent observations (1 = violated)
  bool dynamic{false};
  // Anchor of the multi-frame test (see TrackerOptions::anchor_test).
  bool has_anchor{false};
  Eigen::Vector3d anchor_point_B{Eigen::Vector3d::Zero()};     ///< m, robot frame of the anchor observation
  core::Isometry3 T_anchor_curr{core::Isometry3::Identity()};  ///< current robot frame in the anchor's
  int anchor_frames{0};                                        ///< frames composed into T_anchor_curr
  double last_anchor_chi2{0};                                  ///< of the last observation (diagnostics)
};

struct TrackStats {
  std::size_t features{0};
  std::size_t continued{0};  ///< features associated with an existing track
  std::size_t started{0};    ///< new tracks
  std::size_t dropped{0};    ///< tracks removed after max_missed_frames
  std::size_t dynamic{0};    ///< features labelled dynamic
  bool ego_motion_refined{false};
  std::size_t ego_inliers{0};
  double ego_rms_px{0};
  /// The motion the residuals were taken against: the refined one, or the odometry's.
  core::Isometry3 T_prev_curr{core::Isometry3::Identity()};
};

/// Per-frame search settings: a prior that is not known yet (no odometry, the first frames) needs a
/// wider search and has no motion the consensus could be checked against.
struct TrackSearch {
  double radius_scale{1.0};  ///< multiplies search_radius_px and search_radius_ray_px
  bool any_motion{false};    ///< accept the refined ego-motion whatever its deviation from T_prev_curr
};

class Tracker {
 public:
  /// Predicted pixel of a track in the current image, or empty when it cannot be seen.
  using Predictor = std::function<std::optional<Eigen::Vector2d>(const TrackState&)>;

  explicit Tracker(TrackerOptions options, core::StereoRig rig);

  /// Associates `features` (rectified left pixels, descriptors, optional point_B) of the new frame;
  /// sets track_id, track_length and dynamic on each. Predictions from the rig and T_prev_curr.
  TrackStats update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr);
  /// Same with a caller-supplied prediction (T_prev_curr still composes the tracks' motion, e.g. for a
  /// later rig-based prediction; pass identity for pure image-space tracking).
  TrackStats update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr, const Predictor& predict);
  TrackStats update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr, const Predictor& predict,
                    const TrackSearch& search);

  /// The rig/motion prediction of a track (what update() uses by default).
  std::optional<Eigen::Vector2d> predict(const TrackState& t) const;
  /// Predicted pixel covariance (2×2, px²) of a track with a point: point + motion + pixel noise, the
  /// motion noise being σ_t (m) and σ_r (rad) per frame since the last observation.
  Eigen::Matrix2d predicted_covariance(const TrackState& t, double sigma_t, double sigma_r) const;
  Eigen::Matrix2d predicted_covariance(const TrackState& t) const {
    return predicted_covariance(t, options_.motion_sigma_m, options_.motion_sigma_rad);
  }
  /// The anchor test's normalized residual r ᵀ Σ⁻¹ r of observation (u, v, d) for track t (empty when
  /// the track has no anchor or its point is not in front of the camera); motion noise σ_t, σ_r per
  /// frame since the anchor.
  std::optional<double> anchor_chi2(const TrackState& t, double u, double v, double d, double sigma_t,
                                    double sigma_r) const;

  const std::vector<TrackState>& tracks() const { return tracks_; }
  void reset();
  const TrackerOptions& options() const { return options_; }

 private:
  TrackerOptions options_;
  core::StereoRig rig_;
  std::vector<TrackState> tracks_;
  std::uint64_t next_id_{1};
};

}  // namespace dvslam::vision
