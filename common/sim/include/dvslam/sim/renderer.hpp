#pragma once
/// Stereo renderer of a sim::World: rectified left/right 8-bit grayscale images at any pose, with
/// exact ground truth (depth, object ids, the 3D point behind any pixel).
///
/// Method: per-plane projective rendering. Every surface is a convex planar polygon; for each view
/// the polygons are clipped to the near plane, projected and scan-converted into a z-buffer of
/// inverse depth (1/Z is affine in the pixel coordinates of a plane), then every pixel is shaded by
/// inverse-mapping it through its plane's homography into the surface texture, with trilinear
/// mipmap filtering whose level comes from the pixel's footprint (so far textures do not alias and
/// left/right views stay consistent). Pixel (u, v) samples the ray through its centre, the OpenCV
/// convention: a point p_C projects to u = fx·X/Z + cx, v = fy·Y/Z + cy in both the image and the
/// ground truth. Optional pixel noise and motion blur are deterministic for a seed. Single-threaded;
/// one renderer per thread (it keeps scratch buffers); the World is shared.
///
/// Usage:
///   auto world = sim::World::load("office_loop");
///   sim::StereoRenderer renderer(world);
///   sim::RenderOptions opt;  opt.depth = true;
///   sim::StereoFrame f = renderer.render(t_ns, opt);   // f.left, f.right, f.depth_left, f.T_W_B
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/sim/world.hpp"

namespace dvslam::sim {

enum class Eye : std::uint8_t { kLeft = 0, kRight = 1 };

struct RenderOptions {
  bool left{true};           ///< render the left image
  bool right{true};          ///< render the right image
  bool depth{false};         ///< depth maps (CV_32FC1, camera-frame Z in metres, 0 where no surface)
  bool object_ids{false};    ///< object-id maps (CV_16UC1: 0 static world, k + 1 for moving object k)
  bool surface_ids{false};   ///< surface-id maps (CV_32SC1: static surface id, or kObjectSurfaceBase·(k+1) + local id; −1 none)
  double noise_sigma{0.0};   ///< additive pixel noise (gray levels, 1σ; 0 = off)
  double exposure_s{0.0};    ///< motion-blur exposure time (s; 0 = off), centred on the frame time
  int blur_samples{8};       ///< maximum taps along a motion streak
  std::optional<bool> moving_objects;  ///< override World::moving_objects_enabled() for this render
  std::uint64_t noise_seed{0};         ///< mixed with the world seed, the time stamp and the eye
};

constexpr std::int32_t kObjectSurfaceBase = 1'000'000;

namespace detail {
/// A surface prepared for one view (camera-frame plane and texture mapping as functions of pixels).
struct PreparedSurface {
  // 1/Z = a·x + b·y + c (1/m), texel coordinates S = (sa·x + sb·y + sc)/(1/Z), T likewise.
  float a, b, c, sa, sb, sc, ta, tb, tc;
  const Texture* texture;
  float gain;
  std::uint16_t object_id;    // 0 static, k + 1
  std::int32_t surface_code;  // see RenderOptions::surface_ids
  std::vector<Eigen::Vector3d> polygon_C;  // camera-frame vertices (before near clipping)
};
}  // namespace detail

/// One rendered stereo frame and its ground truth.
struct StereoFrame {
  core::TimeNs t_ns{0};
  core::Pose2 pose;                  ///< robot pose in W
  double v{0}, w{0};                 ///< true forward speed (m/s) and yaw rate (rad/s)
  core::Isometry3 T_W_B{core::Isometry3::Identity()};
  core::Isometry3 T_W_CL{core::Isometry3::Identity()};  ///< left camera in W
  core::Isometry3 T_W_CR{core::Isometry3::Identity()};  ///< right camera in W
  cv::Mat left, right;               ///< CV_8UC1, rectified
  cv::Mat depth_left, depth_right;   ///< CV_32FC1 Z (m), when RenderOptions::depth
  cv::Mat objects_left, objects_right;    ///< CV_16UC1, when RenderOptions::object_ids
  cv::Mat surfaces_left, surfaces_right;  ///< CV_32SC1, when RenderOptions::surface_ids
};

/// One rendered view.
struct ViewImages {
  cv::Mat image, depth, object_ids, surface_ids;
};

class StereoRenderer {
 public:
  explicit StereoRenderer(std::shared_ptr<const World> world, RenderOptions defaults = {});

  /// The rig at the ground-truth pose at time t (moving objects at t; motion blur from the
  /// trajectory's motion around t).
  StereoFrame render(core::TimeNs t_ns) { return render(t_ns, defaults_); }
  StereoFrame render(core::TimeNs t_ns, const RenderOptions& options);
  /// The rig at an arbitrary robot pose (moving objects at time t_ns; no motion blur).
  StereoFrame render_at(const core::Pose2& pose, core::TimeNs t_ns, const RenderOptions& options);
  /// One camera with the rig's intrinsics at T_W_C. For motion blur pass the camera poses at the
  /// start and end of the exposure (and exposure_s > 0 in the options).
  ViewImages render_view(const core::Isometry3& T_W_C, core::TimeNs t_ns, const RenderOptions& options,
                         const core::Isometry3* T_W_C_open = nullptr, const core::Isometry3* T_W_C_close = nullptr);

  /// The exact surface point behind pixel (u, v) (any real coordinates) of one eye at the
  /// ground-truth pose at time t (ray cast, independent of the rasterizer). In the result,
  /// `point_W` is the 3D point in W, `distance` its camera-frame depth Z (m), `object` the moving
  /// object index (−1 static). Empty if the ray hits nothing.
  std::optional<SurfaceHit> surface_point(core::TimeNs t_ns, Eye eye, double u, double v,
                                          std::optional<bool> moving_objects = std::nullopt) const;
  /// Same for a camera at T_W_C.
  std::optional<SurfaceHit> surface_point(const core::Isometry3& T_W_C, core::TimeNs t_ns, double u, double v,
                                          std::optional<bool> moving_objects = std::nullopt) const;

  /// Left and right camera poses in W for a robot pose.
  core::Isometry3 T_W_C(const core::Pose2& pose, Eye eye) const;

  const World& world() const { return *world_; }
  const std::shared_ptr<const World>& world_ptr() const { return world_; }
  const RenderOptions& defaults() const { return defaults_; }

 private:
  void prepare(const core::Isometry3& T_W_C, core::TimeNs t_ns, bool objects);
  void rasterize();
  void shade(cv::Mat& image) const;

  std::shared_ptr<const World> world_;
  RenderOptions defaults_;
  core::StereoRig rig_;
  // Scratch, reused between views.
  std::vector<detail::PreparedSurface> prepared_;
  std::vector<float> zbuf_;          // inverse depth 1/Z (1/m); 0 = empty
  std::vector<std::uint16_t> idbuf_; // index into prepared_, 0xFFFF = empty
  std::vector<float> span_lo_, span_hi_;
  std::vector<Eigen::Isometry3d> object_poses_;
};

/// The W point of a depth-map pixel: T_W_C · (Z·((u − cx)/fx, (v − cy)/fy, 1)).
Eigen::Vector3d point_from_depth(const core::PinholeCamera& camera, const core::Isometry3& T_W_C, double u, double v, double Z);

}  // namespace dvslam::sim
