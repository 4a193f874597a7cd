#pragma once
/// Localization in a saved map (issue 20): relocalization without an initial pose, tracking with the
/// map held fixed, and a tracking status a user can trust (initializing / tracking / lost /
/// relocalized, with the reason).
///
/// Relocalization (relocalize()): every stereo feature of the frame is matched by descriptor against
/// every landmark of the map (exact L2, Lowe's ratio test; vision::match_brute_force), and the pose
/// T_W_B is the stereo PnP of those 2D/3D correspondences: estimation::estimate_visual_motion with the
/// map frame W as its "previous" frame (RANSAC over rigid fits of 3 stereo pairs, scored by the
/// left-image reprojections, then Gauss–Newton on the reprojection errors with the landmarks'
/// covariances). Accepted when at least `min_inliers` correspondences and `min_inlier_ratio` of them
/// fit. Why direct matching and not the place database's bag of words first: for the maps of a room or
/// a floor (thousands of landmarks) matching against all of them costs a few tens of ms on one core, and
/// it needs no keyframe to have been seen from the same place; a place-database pre-selection is the
/// way for maps of 100k landmarks and more.
///
/// Tracking (Localizer::add_frame): a pose-only EKF on r = (x, y, θ) in W; the map's landmarks are
/// known points with their marginal covariance Σ_W. Prediction with the odometry increment of the
/// frame (its covariance Q); each stereo feature is associated with a landmark (its track's landmark,
/// else the nearest descriptor among the landmarks whose predicted position is within
/// `search_radius_m` of the feature's), and updates the pose with
///     z = q_B,  h(r) = R(θ)ᵀ (p_W − t),  S = H P Hᵀ + Σ_q + R(θ)ᵀ Σ_W R(θ),
/// gated by χ²(3) at `gate_chi2`. The map is never changed (mode `localize`: bounded cost, no growth).
/// Cost: the frame's features against the landmarks of a few grid cells, 3×3 algebra.
///
/// Covariance: the update treats the landmarks' errors as independent of each other and of the
/// previous frames', so the filter's P is the uncertainty of the pose relative to the map and shrinks
/// to millimetres with a hundred landmarks in view. In a map built by one filter the landmarks' errors
/// are strongly correlated (the map's common drift: they do not average out), so the covariance
/// reported (LocalizerStep::covariance) adds the map's own uncertainty where the robot is: the mean
/// (x, y) covariance of the landmarks that fitted this frame, times `map_error_correlation` (1: fully
/// correlated, the conservative default; 0: the relative covariance alone).
///
/// Status: `initializing` until the first relocalization; `relocalized` at the frame it succeeds;
/// `tracking` while at least `min_inliers_tracking` features fit; `lost` after `lost_after_frames`
/// consecutive frames below that (a kidnap — the robot carried elsewhere — or a view with nothing of
/// the map) — the pose is then dead-reckoned and relocalization tried on every frame.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/types.hpp"
#include "dvslam/estimation/visual_motion.hpp"
#include "dvslam/vision/matching.hpp"

namespace dvslam::localization {

/// One landmark of the map as localization uses it: a point in W with its marginal covariance and a
/// descriptor.
struct MapPoint {
  std::uint64_t id{0};
  Eigen::Vector3d p_W{Eigen::Vector3d::Zero()};
  Eigen::Matrix3d cov_W{Eigen::Matrix3d::Identity()};
  core::Descriptor descriptor{};
};

/// The map's points with a descriptor, indexed for matching (descriptor matrix) and for search by
/// position (a 2D grid over x, y).
class LocalizationMap {
 public:
  /// Point landmarks (3D points and inverse-depth ones converted, §4.2) that have a descriptor; the
  /// others cannot be matched and are left out. `cell_m`: the grid cell size.
  static LocalizationMap from_landmarks(const std::vector<estimation::LandmarkEstimate>& landmarks,
                                        const std::vector<std::pair<std::uint64_t, core::Descriptor>>& descriptors,
                                        double cell_m = 1.0);
  explicit LocalizationMap(std::vector<MapPoint> points, double cell_m = 1.0);

  const std::vector<MapPoint>& points() const { return points_; }
  std::size_t size() const { return points_.size(); }
  bool empty() const { return points_.empty(); }
  /// Index of a landmark id (nullopt if not in the map).
  std::optional<std::size_t> find(std::uint64_t id) const;
  /// Indices of the points whose x, y lie within `radius` of `xy` (m).
  std::vector<std::size_t> near(const Eigen::Vector2d& xy, double radius) const;
  /// The descriptors as a matcher's train set (keypoints carry no Laplacian sign: check_laplacian off).
  const vision::FeatureSet& train_set() const { return train_; }

 private:
  std::vector<MapPoint> points_;
  std::unordered_map<std::uint64_t, std::size_t> by_id_;
  double cell_m_{1.0};
  std::unordered_map<std::int64_t, std::vector<std::size_t>> grid_;
  vision::FeatureSet train_;
  std::int64_t key(std::int64_t cx, std::int64_t cy) const { return (cx << 32) ^ (cy & 0xffffffff); }
};

struct RelocalizerOptions {
  vision::MatchOptions match = default_match();
  std::size_t min_inliers{12};      ///< PnP inliers needed
  double min_inlier_ratio{0.25};    ///< of the descriptor matches
  int planar_ransac_iterations{500};  ///< the PnP's start: planar 2-pair hypotheses on the 3D points
  /// The stereo PnP (estimate_visual_motion with W as the previous frame): no range limit (W's origin
  /// is anywhere), more RANSAC hypotheses than frame-to-frame motion needs (the inlier ratio of
  /// whole-map matching is lower), covariance as the fit says (rendered or rectified images).
  estimation::VisualMotionOptions pnp = default_pnp();
  static vision::MatchOptions default_match() {
    vision::MatchOptions m;
    m.ratio = 0.8;
    m.check_laplacian = false;  // the map keeps no Laplacian sign
    return m;
  }
  static estimation::VisualMotionOptions default_pnp() {
    estimation::VisualMotionOptions p;
    p.max_range_m = 1e9;
    p.ransac_iterations = 400;
    p.ransac_px = 8.0;
    p.covariance_scale = 1.0;
    p.min_points = 12;
    return p;
  }
};

struct Relocalization {
  core::Pose2 pose;                                    ///< T_W_B, planar part
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};  ///< of (x, y, θ)
  std::size_t matches{0}, inliers{0};
  /// Track id → landmark id of the correspondences that fit the pose (χ²(3) on the 3D points).
  std::vector<std::pair<std::uint64_t, std::uint64_t>> associations;
};

/// Errors: "no_map", "too_few_matches" (fewer than min_inliers descriptor matches), "not_verified" (the
/// PnP found no pose with enough inliers; the figures in the detail).
core::Result<Relocalization> relocalize(const core::FeatureFrame& frame, const LocalizationMap& map,
                                        const RelocalizerOptions& options = {});

/// A planar odometry increment (Δx, Δy, Δθ in the earlier robot frame) and its covariance.
struct OdometryIncrement {
  core::Pose2 delta;
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
};
/// The increment between two dead-reckoned odometry poses a → b with covariances P_a, P_b (the
/// covariance of a dead-reckoned pose grows as P_b = F P_a Fᵀ + G Q Gᵀ, F the composition's Jacobian,
/// G = diag(R(θ_a), 1), so Q = G⁻¹ (P_b − F P_a Fᵀ) G⁻ᵀ), made positive definite.
OdometryIncrement odometry_increment(const core::Pose2& a, const Eigen::Matrix3d& P_a, const core::Pose2& b, const Eigen::Matrix3d& P_b);

enum class TrackingState { kInitializing, kTracking, kLost, kRelocalized };
const char* to_string(TrackingState s);

struct LocalizerOptions {
  RelocalizerOptions relocalizer;
  double gate_chi2{11.34};              ///< χ²(3) 99 %
  double search_radius_m{0.75};         ///< new tracks: landmarks predicted within this of the feature
  double max_descriptor_distance{0.45};  ///< new tracks: L2 gate of the nearest descriptor
  double descriptor_ratio{0.9};         ///< new tracks: nearest < ratio · second nearest (among the candidates)
  std::size_t min_inliers_tracking{12};  ///< features fitting the map for a frame to count as tracked
  int lost_after_frames{4};             ///< consecutive frames below that: lost (0.4 s at 10 Hz)
  int max_track_misses{2};              ///< a track whose landmark failed the gate this often is re-associated
  /// The relocalized pose's covariance is multiplied by this (the PnP's covariance counts the map as
  /// exact in its fit).
  double relocalization_inflation{4.0};
  /// The share of the landmarks' (x, y) covariance that is common to the landmarks in view (see the
  /// covariance note above): added to the reported covariance.
  double map_error_correlation{1.0};
};

/// The map landmark a stereo feature sees from `pose` (r = T_W_B): among the landmarks whose (x, y) is
/// within search_radius_m of the feature's (and z too), the nearest descriptor if it is within
/// max_descriptor_distance and below descriptor_ratio × the second nearest. Index into map.points().
std::optional<std::size_t> associate(const LocalizationMap& map, const core::Feature& feature, const core::Pose2& pose,
                                     const LocalizerOptions& options);

/// What one frame did.
struct LocalizerStep {
  TrackingState state{TrackingState::kInitializing};
  std::string reason;  ///< why this state (e.g. "4 frames with 3 of 12 features fitting")
  bool has_pose{false};
  core::Pose2 pose;
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
  std::size_t associated{0}, inliers{0};
  double nis_mean{0};  ///< mean NIS of the accepted updates
  bool relocalized{false};  ///< this frame relocalized (state kRelocalized)
  std::optional<Relocalization> relocalization;
};

class Localizer {
 public:
  Localizer(std::shared_ptr<const LocalizationMap> map, LocalizerOptions options = {});
  /// The odometry increment since the previous frame in the previous robot frame (Δx, Δy, Δθ) and its
  /// covariance; then the frame. Without an increment (the first frame) there is no prediction.
  LocalizerStep add_frame(const core::FeatureFrame& frame, const std::optional<core::Pose2>& increment,
                          const Eigen::Matrix3d& increment_covariance);
  TrackingState state() const { return state_; }
  const core::Pose2& pose() const { return pose_; }
  /// The pose's covariance as reported: relative to the map plus the map's own error where it is.
  Eigen::Matrix3d covariance() const { return P_ + map_floor_; }

 private:
  void predict(const core::Pose2& d, const Eigen::Matrix3d& Q);
  LocalizerStep try_relocalize(const core::FeatureFrame& frame, const std::string& why);
  LocalizerStep track(const core::FeatureFrame& frame);

  std::shared_ptr<const LocalizationMap> map_;
  LocalizerOptions opt_;
  TrackingState state_{TrackingState::kInitializing};
  core::Pose2 pose_;
  Eigen::Matrix3d P_{Eigen::Matrix3d::Zero()};                 ///< relative to the map
  Eigen::Matrix3d map_floor_{Eigen::Matrix3d::Zero()};         ///< the map's own error where the robot is
  int bad_frames_{0};
  struct TrackLink {
    std::size_t point;
    int misses{0};
  };
  std::unordered_map<std::uint64_t, TrackLink> tracks_;  ///< track id → map point
};

}  // namespace dvslam::localization
