#pragma once
/// A synthetic indoor world with exact ground truth (issue #5): textured planar surfaces (walls,
/// floor, ceiling, pillars), posters, moving objects, a ground-truth robot trajectory, a stereo rig
/// and default odometry options — all described by one YAML file.
///
/// Frames (ALGORITHMS.md §1): world W z-up with the floor at z = 0; robot B x-forward, y-left, z-up
/// on the ground; camera C z-forward, x-right, y-down, mounted at T_B_C (the left camera of the rig;
/// the right camera sits at +baseline along C's x).
///
/// Usage:
///   auto world = sim::World::load("office_loop");       // a built-in name or a path to a YAML file
///   const core::StereoRig& rig = world->rig();
///   core::Pose2 r = world->trajectory().pose(t_ns);
///   sim::StereoRenderer renderer(world);                 // renderer.hpp
///
/// Built-in worlds (embedded at build time from common/sim/worlds/*.yaml, so binaries work from any
/// directory): "office_loop" (default: 16 m × 14 m floor, 3 m corridor loop around a central block,
/// pillars, posters, two moving objects, two anticlockwise laps of ≈ 75 s) and "twin_loops" (a
/// 28 m × 10 m building with two blocks, driven as a figure-eight). A world is immutable after
/// loading and can be shared between threads; moving objects can be disabled per load
/// (WorldOverrides::moving_objects) or per render (RenderOptions::moving_objects).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/texture.hpp"
#include "dvslam/sim/trajectory.hpp"

namespace dvslam::sim {

enum class SurfaceKind : std::uint8_t { kFloor, kCeiling, kWall, kPillar, kObject };
const char* to_string(SurfaceKind k);

/// A textured convex planar polygon. Points are P(s, t) = origin + s·e_s + t·e_t (metres), visible
/// from the side of normal = e_s × e_t (back faces are never drawn). Static surfaces are in W; a
/// moving object's surfaces are in the object frame O (origin on the ground at the footprint centre,
/// x along the direction of motion, z up). Texture lookup: texel coordinates
/// ((s + tex_s0)·tpm, (t + tex_t0)·tpm) of textures()[texture].
struct Surface {
  std::uint32_t id{0};    ///< index in World::surfaces(), or in MovingObject::surfaces
  SurfaceKind kind{SurfaceKind::kWall};
  int object{-1};         ///< moving object index, −1 for the static world
  Eigen::Vector3d origin{Eigen::Vector3d::Zero()};  ///< m
  Eigen::Vector3d e_s{Eigen::Vector3d::UnitX()};     ///< unit
  Eigen::Vector3d e_t{Eigen::Vector3d::UnitY()};     ///< unit, ⟂ e_s
  Eigen::Vector3d normal{Eigen::Vector3d::UnitZ()};  ///< e_s × e_t
  std::vector<Eigen::Vector2d> polygon;  ///< convex, anticlockwise in (s, t) (m)
  int texture{0};
  double tex_s0{0}, tex_t0{0};  ///< m
  float gain{1.0f};             ///< constant shading factor of the surface

  Eigen::Vector3d point(double s, double t) const { return origin + s * e_s + t * e_t; }
};

/// A box or cylinder that moves along a polyline path at constant speed (back and forth, or around a
/// closed loop), heading along its direction of motion.
struct MovingObject {
  std::string name;
  std::string shape;   ///< "box" | "cylinder"
  Eigen::Vector3d size{0.5, 0.5, 1.5};  ///< m: box (length x, width y, height z); cylinder (2r, 2r, h)
  std::vector<Eigen::Vector2d> path;    ///< W (m), ≥ 2 points
  bool closed{false};                   ///< true: loop around the path; false: back and forth
  double speed{0.5};                    ///< m/s
  double phase{0.0};                    ///< m of path already covered at t = 0
  std::vector<Surface> surfaces;        ///< in the object frame O

  /// T_W_O at time t as a planar pose (x, y, heading).
  core::Pose2 pose(core::TimeNs t_ns) const;
  double path_length() const;
};

/// A salient 3D point of the world (poster corners and centres, vertical edges of walls and pillars)
/// for previews and for tests that need known surface points.
struct WorldLandmark {
  std::uint32_t id{0};
  Eigen::Vector3d position_W{Eigen::Vector3d::Zero()};  ///< m
  std::string kind;   ///< "poster_corner" | "poster_centre" | "edge"
  std::uint32_t surface{0};  ///< a static surface the point lies on
};

/// A poster painted onto a wall: its corners in W (bottom-left, bottom-right, top-right, top-left as
/// seen facing the wall).
struct Poster {
  std::uint32_t surface{0};
  std::string style;
  std::array<Eigen::Vector3d, 4> corners_W;
  Eigen::Vector3d centre_W{Eigen::Vector3d::Zero()};
};

/// The result of a ray cast into the world.
struct SurfaceHit {
  Eigen::Vector3d point_W{Eigen::Vector3d::Zero()};  ///< m
  double distance{0};          ///< along the ray (m, in units of |direction|)
  std::uint32_t surface{0};    ///< surface index (static) or index into the object's surfaces
  int object{-1};              ///< moving object index, −1 for static
  double s{0}, t{0};           ///< surface coordinates of the hit (m)
};

/// Per-load overrides of the YAML (tools: --no-moving-objects, --seed, --laps, --rate).
struct WorldOverrides {
  std::optional<bool> moving_objects;
  std::optional<std::uint64_t> seed;
  std::optional<int> laps;
  std::optional<double> camera_rate_hz;
};

/// An axis-aligned rectangle in the xy plane (m).
struct Bounds2 {
  Eigen::Vector2d min{Eigen::Vector2d::Zero()}, max{Eigen::Vector2d::Zero()};
};

class World {
 public:
  /// A built-in world by name, or a YAML file by path. Throws core::ConfigError naming the file and
  /// the key for unknown keys, wrong types and bad values, and for an unknown name (listing the
  /// built-in names).
  static std::shared_ptr<const World> load(const std::string& name_or_path, const WorldOverrides& overrides = {});
  /// From YAML text; `source` names it in errors.
  static std::shared_ptr<const World> from_yaml(const std::string& yaml_text, const std::string& source,
                                                const WorldOverrides& overrides = {});
  static std::vector<std::string> builtin_names();
  static std::string default_name() { return "office_loop"; }
  /// The embedded YAML of a built-in world.
  static std::optional<std::string> builtin_yaml(const std::string& name);

  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  const std::string& source() const { return source_; }     ///< "builtin:<name>" or the file path
  const std::string& yaml_text() const { return yaml_; }    ///< the YAML it was loaded from
  std::uint64_t seed() const { return seed_; }
  double ceiling_height() const { return height_; }         ///< m

  /// The stereo rig: rectified left intrinsics, baseline, T_B_C of the left camera.
  const core::StereoRig& rig() const { return rig_; }
  /// T_B_C of the right camera (left one translated by +baseline along C's x).
  core::Isometry3 T_B_C_right() const;
  double camera_rate_hz() const { return camera_rate_hz_; }
  const Trajectory& trajectory() const { return *trajectory_; }
  /// The world's default odometry model (YAML `odometry:`).
  const OdometryOptions& odometry_options() const { return odometry_; }

  const std::vector<Surface>& surfaces() const { return surfaces_; }
  const std::vector<Texture>& textures() const { return textures_; }
  const std::vector<MovingObject>& moving_objects() const { return objects_; }
  bool moving_objects_enabled() const { return objects_enabled_; }
  const std::vector<WorldLandmark>& landmarks() const { return landmarks_; }
  const std::vector<Poster>& posters() const { return posters_; }
  /// Wall footprints (boundary, blocks and pillars) as 2D segments in W, for previews and clearance.
  const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& wall_segments() const { return segments_; }
  Bounds2 bounds() const { return bounds_; }

  /// Nearest intersection of the ray o + λ·d (λ > 0) with a front-facing surface, with the moving
  /// objects at time t if `with_objects` (default: moving_objects_enabled()).
  std::optional<SurfaceHit> ray_cast(const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, core::TimeNs t_ns,
                                     std::optional<bool> with_objects = std::nullopt) const;
  /// Distance (m) from a point on the floor to the nearest static wall or pillar face.
  double clearance(const Eigen::Vector2d& p_W) const;
  /// Minimum clearance along one lap of the trajectory (m).
  double trajectory_clearance() const;

  /// T_W_O of moving object k at time t (3D, z = 0).
  core::Isometry3 object_pose(std::size_t k, core::TimeNs t_ns) const;
  /// Ground-truth T_W_B at t.
  core::Isometry3 T_W_B(core::TimeNs t_ns) const { return core::to_isometry(trajectory_->pose(t_ns)); }

  World(const World&) = delete;
  World& operator=(const World&) = delete;
  World() = default;  // use load() / from_yaml()

 private:
  friend class WorldBuilder;
  std::string name_, description_, source_, yaml_;
  std::uint64_t seed_{1};
  double height_{2.8};
  core::StereoRig rig_;
  double camera_rate_hz_{10};
  std::unique_ptr<Trajectory> trajectory_;
  OdometryOptions odometry_;
  std::vector<Surface> surfaces_;
  std::vector<Texture> textures_;
  std::vector<MovingObject> objects_;
  bool objects_enabled_{true};
  std::vector<WorldLandmark> landmarks_;
  std::vector<Poster> posters_;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments_;
  Bounds2 bounds_;
};

/// The embedded YAML text of the built-in worlds (generated at build time).
const std::vector<std::pair<std::string, std::string>>& embedded_worlds();

}  // namespace dvslam::sim
