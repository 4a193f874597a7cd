#pragma once
/// The stereo visual front-end (ALGORITHMS.md §3.2, §6, §7, §8): rectify → SURF on both images →
/// stereo matching → triangulation with covariance → tracking (+ moving-object labels) →
/// core::FeatureFrame. A service wraps it; tests and offline tools call it in-process.
#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/stereo.hpp"
#include "dvslam/vision/surf.hpp"
#include "dvslam/vision/tracking.hpp"

namespace dvslam::vision {

/// The front-end's SURF defaults: SurfOptions' defaults except fine_layer = false and the paper's
/// descriptor with rounded sampling (descriptor = kBay, subpixel_descriptor = false), i.e. the detector
/// and descriptor the front-end was validated with. With SurfOptions' defaults (fine layer, sub-pixel
/// M-SURF: better KITTI stereo inlier ratio) the §8 moving-object test (test_world_frontend) labelled
/// 232/248 = 0.935 of the moving tracks dynamic instead of 240/249 = 0.964 (bound 0.95), so the switch
/// waits for that to be understood; select them with `surf: {fine_layer: true, descriptor: msurf,
/// subpixel_descriptor: true}`. Detection runs on the image itself (upsample = 1): the 1.5× detection
/// of the library default costs about 2.4× per image, and the front-end's per-frame budget is for both
/// images.
inline SurfOptions frontend_surf_defaults() {
  SurfOptions o;
  o.upsample = 1.0;
  o.fine_layer = false;
  o.descriptor = SurfOptions::Layout::kBay;
  o.subpixel_descriptor = false;
  return o;
}

struct StereoFrontendOptions {
  SurfOptions surf{frontend_surf_defaults()};
  StereoMatchOptions stereo;
  TriangulationOptions triangulation;
  TrackerOptions tracker;
  RectifyOptions rectify;
  bool keep_unmatched{true};  ///< publish left features without a stereo point (bearing only)
  /// process_predicted before a motion is known: search radii × this, any refined motion accepted.
  double bootstrap_search_scale{6.0};
  bool track{true};
  std::string camera_id{"stereo"};

  /// Keys: surf, stereo, triangulation, tracker, rectify (mappings of the options above),
  /// keep_unmatched, track, camera_id.
  void load(core::ConfigNode& n);
  /// Reads a YAML file (whole file = this struct) and rejects unknown keys; throws core::ConfigError.
  static StereoFrontendOptions from_file(const std::string& path);
};

/// Wall-clock cost of the last process() call (ms).
struct FrontendTimings {
  double rectify_ms{0}, extract_ms{0}, stereo_ms{0}, tracking_ms{0}, total_ms{0};
};

class StereoFrontend {
 public:
  /// Throws std::invalid_argument / core::ConfigError for an unusable calibration or options.
  StereoFrontend(StereoFrontendOptions options, const StereoCalibration& calibration);

  /// One stereo frame (raw images of the calibration's size, 8-bit). T_prev_curr: pose of this frame's
  /// robot frame in the previous frame's (odometry; identity when unknown). Errors: "bad_image",
  /// "size_mismatch", "bad_motion". The frame's header.stamp_ns = stamp_ns, frame_id "base_link";
  /// capture_wall_ns / processed_wall_ns are left to the caller (the service knows them).
  core::Result<core::FeatureFrame> process(const cv::Mat& left, const cv::Mat& right, core::TimeNs stamp_ns,
                                           const core::Isometry3& T_prev_curr = core::Isometry3::Identity());

  /// As process(), with the front-end's own motion prior instead of odometry's (a camera without
  /// wheel odometry, or while it has dropped out): constant velocity of the last ego-motion the
  /// tracker refined (§8 consensus), scaled to this frame's interval. Until a motion is known (the
  /// first frames, or after the consensus failed) the tracker searches `bootstrap_search_scale` times
  /// wider and accepts any refined motion.
  core::Result<core::FeatureFrame> process_predicted(const cv::Mat& left, const cv::Mat& right, core::TimeNs stamp_ns);

  /// The motion of the last frame: the tracker's refined ego-motion T_prev_curr (robot frame, m) when
  /// the consensus succeeded; nullopt otherwise.
  struct Motion {
    core::Isometry3 T_prev_curr{core::Isometry3::Identity()};
    double dt_s{0};          ///< interval to the previous frame
    std::size_t inliers{0};  ///< consensus inliers
    double rms_px{0};
  };
  const std::optional<Motion>& last_motion() const { return motion_; }
  /// What the tracker did in the last frame.
  const TrackStats& last_track_stats() const { return track_stats_; }

  /// Monocular mode (§4.2): the left image only. Features carry their rectified pixel and ray_B but no
  /// point (has_point = false, baseline 0 in the frame); tracking predicts each track as a bearing at
  /// infinite depth rotated by T_prev_curr (search_radius_ray_px), without the §8 labels (they need
  /// stereo points). Errors as process().
  core::Result<core::FeatureFrame> process_mono(const cv::Mat& left, core::TimeNs stamp_ns,
                                                const core::Isometry3& T_prev_curr = core::Isometry3::Identity());

  const core::StereoRig& rig() const { return rectifier_.rig(); }
  const StereoRectifier& rectifier() const { return rectifier_; }
  /// The tracker (its tracks and their §8 votes) after the last frame.
  const Tracker& tracker() const { return tracker_; }
  const FrontendTimings& last_timings() const { return timings_; }
  const StereoFrontendOptions& options() const { return options_; }
  /// Intermediate results of the last frame (for tools and diagnostics).
  const FeatureSet& last_left() const { return left_; }
  const FeatureSet& last_right() const { return right_; }
  const std::vector<StereoMatch>& last_matches() const { return matches_; }
  const cv::Mat& last_left_rectified() const { return left_rect_; }
  const cv::Mat& last_right_rectified() const { return right_rect_; }
  void reset();

 private:
  StereoFrontendOptions options_;
  StereoRectifier rectifier_;
  Surf surf_left_, surf_right_;
  Tracker tracker_;
  std::uint64_t frame_index_{0};
  FrontendTimings timings_;
  FeatureSet left_, right_;
  std::vector<StereoMatch> matches_;
  cv::Mat left_rect_, right_rect_;
  TrackStats track_stats_;
  std::optional<Motion> motion_;            ///< of the last frame
  std::optional<Motion> velocity_;          ///< the last refined motion (the constant-velocity prior)
  std::optional<core::TimeNs> last_stamp_;
  core::FeatureFrame make_frame(core::TimeNs stamp_ns, bool mono);
  /// Tracks the frame's features under T_prev_curr (wide search when `bootstrap`) and keeps its motion.
  void track(core::FeatureFrame& frame, const core::Isometry3& T_prev_curr, bool bootstrap);
  core::Result<core::FeatureFrame> process_impl(const cv::Mat& left, const cv::Mat& right, core::TimeNs stamp_ns,
                                                const core::Isometry3& T_prev_curr, bool bootstrap);
};

}  // namespace dvslam::vision
