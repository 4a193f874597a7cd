#include "dvslam/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "dvslam/core/config.hpp"
#include "dvslam/core/log.hpp"
#include "dvslam/sim/random.hpp"

namespace dvslam::sim {

const char* to_string(SurfaceKind k) {
  switch (k) {
    case SurfaceKind::kFloor: return "floor";
    case SurfaceKind::kCeiling: return "ceiling";
    case SurfaceKind::kWall: return "wall";
    case SurfaceKind::kPillar: return "pillar";
    case SurfaceKind::kObject: return "object";
  }
  return "?";
}

namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Polygon2 = std::vector<Vec2>;

double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

double signed_area(const Polygon2& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) a += cross2(p[i], p[(i + 1) % p.size()]);
  return 0.5 * a;
}

double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double L2 = ab.squaredNorm();
  const double u = L2 > 0 ? std::clamp((p - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
  return (a + u * ab - p).norm();
}

/// Simple shading: a constant gain per surface from its normal and a fixed light direction.
float shade(const Vec3& n) {
  static const Vec3 L = Vec3(0.45, 0.3, 0.84).normalized();
  return static_cast<float>(0.82 + 0.18 * (0.5 + 0.5 * n.dot(L)));
}

/// Read a list of 2D points; `min_points` enforced; every error names the key.
Polygon2 read_points(core::ConfigNode& n, const std::string& key, std::size_t min_points, bool required = true) {
  std::vector<std::vector<double>> raw;
  if (required) n.require(key, raw);
  else if (!n.get(key, raw)) return {};
  Polygon2 out;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    if (raw[i].size() != 2 || !std::isfinite(raw[i][0]) || !std::isfinite(raw[i][1]))
      n.fail(key, "point " + std::to_string(i) + " must be [x, y] with two finite numbers");
    out.emplace_back(raw[i][0], raw[i][1]);
  }
  if (out.size() < min_points) n.fail(key, "needs at least " + std::to_string(min_points) + " points (got " + std::to_string(out.size()) + ")");
  return out;
}

/// Read one 2D point [x, y].
Vec2 read_point(core::ConfigNode& n, const std::string& key) {
  std::vector<double> raw;
  n.require(key, raw);
  if (raw.size() != 2 || !std::isfinite(raw[0]) || !std::isfinite(raw[1])) n.fail(key, "must be [x, y] with two finite numbers");
  return {raw[0], raw[1]};
}

std::pair<double, double> read_range(core::ConfigNode& n, const std::string& key, std::pair<double, double> def, double lo,
                                     double hi) {
  std::vector<double> v;
  if (!n.get(key, v)) return def;
  if (v.size() != 2 || !(v[0] <= v[1]) || v[0] < lo || v[1] > hi)
    n.fail(key, "must be [min, max] with " + std::to_string(lo) + " ≤ min ≤ max ≤ " + std::to_string(hi));
  return {v[0], v[1]};
}

bool convex_polygon_contains(const std::vector<Vec2>& poly, const Vec2& p, double eps = 1e-9) {
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[(i + 1) % poly.size()];
    if (cross2(b - a, p - a) < -eps) return false;
  }
  return true;
}

struct PillarSpec {
  Vec2 at;
  std::string shape{"box"};
  Vec2 size{0.4, 0.4};
  double radius{0.25};
  double yaw_deg{0};
  int facets{16};
};

struct PosterSpec {
  Vec2 at;
  double width{0.7}, height{0.5}, bottom{0.6};
  std::string style{"random"};
  double dot_radius{0.05};
};

/// A strip of wall faces sharing one texture (the boundary, a block, a pillar).
struct Strip {
  std::vector<std::uint32_t> faces;
  double length{0};
  std::string style_key;  // "wall" | "pillar"
  bool posters{true};
};

using Blocks = std::vector<std::pair<std::string, Polygon2>>;  // named polygons

/// A polygon of at least 3 points with a non-zero area, made counter-clockwise.
Polygon2 read_ccw_polygon(core::ConfigNode& n, const std::string& key) {
  Polygon2 poly = read_points(n, key, 3);
  if (std::abs(signed_area(poly)) < 1e-6) n.fail(key, "polygon has zero area");
  if (signed_area(poly) < 0) std::reverse(poly.begin(), poly.end());
  return poly;
}

Blocks read_blocks(core::ConfigNode& root) {
  Blocks blocks;
  for (auto& bn : root.sequence("blocks")) {
    std::string bname = "block" + std::to_string(blocks.size());
    bn.get("name", bname);
    blocks.emplace_back(bname, read_ccw_polygon(bn, "polygon"));
  }
  return blocks;
}

std::vector<PillarSpec> read_pillars(core::ConfigNode& root) {
  std::vector<PillarSpec> pillars;
  for (auto& pn : root.sequence("pillars")) {
    PillarSpec p;
    p.at = read_point(pn, "at");
    pn.get("shape", p.shape, {"box", "cylinder"});
    if (p.shape == "box") {
      std::vector<double> sz{p.size.x(), p.size.y()};
      if (pn.get("size", sz) && (sz.size() != 2 || !(sz[0] > 0) || !(sz[1] > 0)))
        pn.fail("size", "must be [x, y] with positive lengths (m)");
      p.size = Vec2(sz[0], sz[1]);
      pn.get("yaw_deg", p.yaw_deg, core::Range{-360.0, 360.0});
    } else {
      pn.get("radius", p.radius, core::Range{0.01, 10.0});
      pn.get("facets", p.facets, core::Range{6, 64});
    }
    pillars.push_back(p);
  }
  return pillars;
}

/// The posters section: automatic placement along the walls (spacing, sizes, style) and an explicit list.
struct PosterConfig {
  double spacing{2.0}, min_face{1.0};
  std::pair<double, double> width, height, bottom;
  std::string auto_style{"random"};
  std::vector<PosterSpec> explicit_posters;
};

/// `ceiling`: the world's height (no poster may reach above it).
PosterConfig read_posters(core::ConfigNode& root, double ceiling) {
  // Posters (auto placement and an explicit list).
  core::ConfigNode pc = root.child("posters");
  PosterConfig c;
  pc.get("spacing", c.spacing, core::Range{0.0, 1000.0});
  pc.get("min_face", c.min_face, core::Range{0.0, 1000.0});
  c.width = read_range(pc, "width", {0.5, 0.9}, 0.05, 10.0);
  c.height = read_range(pc, "height", {0.4, 0.7}, 0.05, 10.0);
  c.bottom = read_range(pc, "bottom", {0.35, 0.8}, 0.0, 50.0);
  pc.get("style", c.auto_style, {"random", "dot"});
  for (auto& en : pc.sequence("list")) {
    PosterSpec p;
    p.at = read_point(en, "at");
    en.get("width", p.width, core::Range{0.02, 20.0});
    en.get("height", p.height, core::Range{0.02, 20.0});
    en.get("bottom", p.bottom, core::Range{0.0, 50.0});
    en.get("style", p.style, {"random", "dot"});
    en.get("dot_radius", p.dot_radius, core::Range{0.001, 10.0});
    if (p.bottom + p.height > ceiling) en.fail("height", "poster reaches above the ceiling");
    c.explicit_posters.push_back(p);
  }
  return c;
}

/// One entry of moving_objects.objects; `index` names it when it has no name.
MovingObject read_moving_object(core::ConfigNode& on, std::size_t index) {
  MovingObject obj;
  obj.name = "object" + std::to_string(index);
  on.get("name", obj.name);
  on.require("shape", obj.shape);
  if (obj.shape != "box" && obj.shape != "cylinder") on.fail("shape", "invalid value '" + obj.shape + "' (expected one of: box, cylinder)");
  if (obj.shape == "box") {
    std::vector<double> sz{0.5, 0.5, 1.5};
    if (on.get("size", sz) && (sz.size() != 3 || !(sz[0] > 0) || !(sz[1] > 0) || !(sz[2] > 0)))
      on.fail("size", "must be [length, width, height] with positive values (m)");
    obj.size = Vec3(sz[0], sz[1], sz[2]);
  } else {
    double r = 0.25, h = 1.7;
    on.get("radius", r, core::Range{0.01, 10.0});
    on.get("height", h, core::Range{0.01, 50.0});
    obj.size = Vec3(2 * r, 2 * r, h);
  }
  obj.path = read_points(on, "path", 2);
  on.get("closed", obj.closed);
  on.get("speed", obj.speed, core::Range{0.0, 20.0});
  on.get("phase", obj.phase, core::Range{0.0, 1e6});
  if (obj.path_length() <= 1e-6) on.fail("path", "path has zero length");
  return obj;
}

/// The key a route error is reported under: the trajectory's waypoints or corners.
const char* route_key(const core::ConfigNode& trn) { return trn.has("waypoints") ? "waypoints" : "corners"; }

}  // namespace

/// Parses the YAML description and builds the geometry, textures and trajectory of a World.
class WorldBuilder {
 public:
  static std::shared_ptr<const World> build(const std::string& text, const std::string& source, const WorldOverrides& ov) {
    auto world = std::make_shared<World>();
    WorldBuilder b(*world);
    b.parse(text, source, ov);
    return world;
  }

 private:
  explicit WorldBuilder(World& w) : w_(w) {}

  void parse(const std::string& text, const std::string& source, const WorldOverrides& ov) {
    core::ConfigNode root = core::ConfigNode::from_string(text, source);
    w_.source_ = source;
    w_.yaml_ = text;
    root.require("name", w_.name_);
    root.get("description", w_.description_);
    root.get("seed", w_.seed_);
    if (ov.seed) w_.seed_ = *ov.seed;
    root.get("height", w_.height_, core::Range{0.5, 50.0});

    const Polygon2 boundary = read_ccw_polygon(root, "boundary");
    const Blocks blocks = read_blocks(root);
    const std::vector<PillarSpec> pillars = read_pillars(root);
    const PosterConfig posters = read_posters(root, w_.height_);
    read_textures(root);
    read_moving_objects(root, ov);
    read_camera(root, ov);
    // Odometry defaults.
    core::ConfigNode odn = root.child("odometry");
    w_.odometry_.load(odn);
    core::ConfigNode trn = root.child("trajectory");
    const double min_clear = read_trajectory(trn, ov);
    root.finish();

    // ---- geometry ----
    build_static(boundary, blocks, pillars);
    place_posters(posters.spacing, posters.min_face, posters.width, posters.height, posters.bottom, posters.auto_style,
                  posters.explicit_posters);
    build_objects();
    build_textures();
    build_landmarks();
    check_route(trn, boundary, blocks, min_clear);
  }

  /// Textures: one style per surface kind (floor and ceiling with their own defaults).
  void read_textures(core::ConfigNode& root) {
    core::ConfigNode tn = root.child("textures");
    for (const char* k : {"wall", "floor", "ceiling", "pillar", "object"}) {
      TextureStyle st;
      if (std::string(k) == "floor") st.mean = 110, st.texels_per_metre = 100;
      if (std::string(k) == "ceiling") st.mean = 170, st.texels_per_metre = 64, st.contrast = 0.6;
      core::ConfigNode c = tn.child(k);
      st.load(c);
      styles_[k] = st;
    }
  }

  /// Moving objects (and whether they are enabled).
  void read_moving_objects(core::ConfigNode& root, const WorldOverrides& ov) {
    core::ConfigNode mo = root.child("moving_objects");
    mo.get("enabled", w_.objects_enabled_);
    if (ov.moving_objects) w_.objects_enabled_ = *ov.moving_objects;
    for (auto& on : mo.sequence("objects")) w_.objects_.push_back(read_moving_object(on, w_.objects_.size()));
  }

  /// Camera: intrinsics, stereo baseline, mounting on the robot and frame rate.
  void read_camera(core::ConfigNode& root, const WorldOverrides& ov) {
    core::ConfigNode cn = root.child("camera");
    core::PinholeCamera cam;
    cn.get("width", cam.width, core::Range{16, 8192});
    cn.get("height", cam.height, core::Range{16, 8192});
    cam.fx = 450;
    cn.get("fx", cam.fx, core::Range{1.0, 1e5});
    cam.fy = cam.fx;
    cn.get("fy", cam.fy, core::Range{1.0, 1e5});
    cam.cx = 0.5 * (cam.width - 1);
    cam.cy = 0.5 * (cam.height - 1);
    cn.get("cx", cam.cx, core::Range{-1e5, 1e5});
    cn.get("cy", cam.cy, core::Range{-1e5, 1e5});
    double baseline = 0.12, mount_h = 0.5, mount_fwd = 0.1, mount_lat = 0.0, pitch = 0.0, yaw = 0.0, roll = 0.0;
    cn.get("baseline", baseline, core::Range{0.0, 10.0, false, true});
    cn.get("mount_height", mount_h, core::Range{0.01, 50.0});
    cn.get("mount_forward", mount_fwd, core::Range{-10.0, 10.0});
    cn.get("mount_lateral", mount_lat, core::Range{-10.0, 10.0});
    cn.get("pitch_deg", pitch, core::Range{-89.0, 89.0});
    cn.get("yaw_deg", yaw, core::Range{-180.0, 180.0});
    cn.get("roll_deg", roll, core::Range{-180.0, 180.0});
    cn.get("rate_hz", w_.camera_rate_hz_, core::Range{0.0, 1000.0, false, true});
    if (ov.camera_rate_hz) w_.camera_rate_hz_ = *ov.camera_rate_hz;
    if (mount_h >= w_.height_) cn.fail("mount_height", "camera above the ceiling");
    w_.rig_.left = cam;
    w_.rig_.baseline = baseline;
    // The rig's centre is at (forward, lateral, height) in B; the left camera sits b/2 to its left.
    // Orientation: the forward-looking R_B_C, then yaw about B's z (positive: to the left), pitch
    // about B's y (positive: up, i.e. a rotation by −pitch), roll about the optical axis.
    const double d2r = std::numbers::pi / 180.0;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw * d2r, Vec3::UnitZ()).toRotationMatrix() *
                              Eigen::AngleAxisd(-pitch * d2r, Vec3::UnitY()).toRotationMatrix() * core::R_B_C_forward() *
                              Eigen::AngleAxisd(roll * d2r, Vec3::UnitZ()).toRotationMatrix();
    core::Isometry3 T = core::Isometry3::Identity();
    T.linear() = R;
    // Left camera = rig centre − (b/2) along C's x.
    T.translation() = Vec3(mount_fwd, mount_lat, mount_h) - R * Vec3(0.5 * baseline, 0, 0);
    w_.rig_.T_B_C = T;
    w_.rig_.validate();
  }

  /// Trajectory: waypoints, or corners rounded with corner_radius. Returns its min_clearance.
  double read_trajectory(core::ConfigNode& trn, const WorldOverrides& ov) {
    TrajectoryOptions to;
    trn.get("laps", to.laps, core::Range{1, 1000});
    if (ov.laps) to.laps = *ov.laps;
    trn.get("speed", to.speed, core::Range{0.0, 20.0, false, true});
    trn.get("ramp", to.ramp_s, core::Range{0.0, 60.0});
    trn.get("start_offset", to.start_offset, core::Range{0.0, 1e6});
    double min_clear = 0.5;
    trn.get("min_clearance", min_clear, core::Range{0.0, 100.0});
    std::vector<Vec2> knots;
    if (trn.has("corners") && trn.has("waypoints")) trn.fail("corners", "give either corners or waypoints, not both");
    if (trn.has("waypoints")) {
      knots = read_points(trn, "waypoints", 3);
    } else {
      const Polygon2 corners = read_points(trn, "corners", 3);
      double radius = 1.0;
      trn.get("corner_radius", radius, core::Range{0.0, 100.0});
      try {
        knots = Trajectory::rounded_polygon(corners, radius);
      } catch (const std::invalid_argument& e) {
        trn.fail("corners", e.what());
      }
    }
    try {
      w_.trajectory_ = std::make_unique<Trajectory>(knots, to);
    } catch (const std::invalid_argument& e) {
      trn.fail(route_key(trn), e.what());
    }
    return min_clear;
  }

  /// Route clearance (the robot must not scrape walls or pillars).
  void check_route(const core::ConfigNode& trn, const Polygon2& boundary, const Blocks& blocks,
                   double min_clear) const {
    const auto pts = w_.trajectory_->polyline(0.05);
    for (const auto& p : pts) {
      const double c = w_.clearance(p);
      if (c < min_clear) {
        std::ostringstream os;
        os.precision(3);
        os << "the route passes " << c << " m from a wall or pillar at (" << p.x() << ", " << p.y()
           << "); min_clearance is " << min_clear << " m";
        trn.fail(route_key(trn), os.str());
      }
      bool inside = convex_or_simple_contains(boundary, p);
      for (const auto& blk : blocks) inside = inside && !convex_or_simple_contains(blk.second, p);
      for (const auto& pil : pillar_polys_) inside = inside && !convex_or_simple_contains(pil, p);
      if (!inside) trn.fail(route_key(trn), "the route leaves the free space");
    }
  }

  static bool convex_or_simple_contains(const Polygon2& poly, const Vec2& p) {
    // Even–odd rule (works for any simple polygon).
    bool in = false;
    for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
      if (((poly[i].y() > p.y()) != (poly[j].y() > p.y())) &&
          (p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) / (poly[j].y() - poly[i].y()) + poly[i].x()))
        in = !in;
    }
    return in;
  }

  std::uint32_t add_surface(Surface s) {
    s.id = static_cast<std::uint32_t>(w_.surfaces_.size());
    s.normal = s.e_s.cross(s.e_t);
    s.gain = shade(s.normal);
    w_.surfaces_.push_back(std::move(s));
    return w_.surfaces_.back().id;
  }

  /// Vertical faces along a closed polygon. `inward`: the polygon is the boundary (faces look in).
  Strip add_walls(const Polygon2& poly, bool inward, SurfaceKind kind, const std::string& style_key, int texture) {
    Strip strip;
    strip.style_key = style_key;
    const std::size_t n = poly.size();
    double s_acc = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2 a = poly[i], b = poly[(i + 1) % n];
      const double len = (b - a).norm();
      if (len < 1e-9) continue;
      Surface s;
      s.kind = kind;
      const Vec2 from = inward ? b : a, to = inward ? a : b;
      const Vec2 d = (to - from) / len;
      s.origin = Vec3(from.x(), from.y(), 0.0);
      s.e_s = Vec3(d.x(), d.y(), 0.0);
      s.e_t = Vec3::UnitZ();
      s.polygon = {{0, 0}, {len, 0}, {len, w_.height_}, {0, w_.height_}};
      s.texture = texture;
      s.tex_s0 = s_acc;
      s_acc += len;
      strip.faces.push_back(add_surface(s));
      w_.segments_.emplace_back(a, b);
    }
    strip.length = s_acc;
    return strip;
  }

  void build_static(const Polygon2& boundary, const std::vector<std::pair<std::string, Polygon2>>& blocks,
                    const std::vector<PillarSpec>& pillars) {
    Vec2 lo = boundary.front(), hi = boundary.front();
    for (const auto& p : boundary) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    w_.bounds_ = Bounds2{lo, hi};
    const double Lx = hi.x() - lo.x(), Ly = hi.y() - lo.y();
    // Floor (normal +z) and ceiling (normal −z) over the bounding rectangle: the walls hide the rest.
    Surface floor;
    floor.kind = SurfaceKind::kFloor;
    floor.origin = Vec3(lo.x(), lo.y(), 0);
    floor.e_s = Vec3::UnitX();
    floor.e_t = Vec3::UnitY();
    floor.polygon = {{0, 0}, {Lx, 0}, {Lx, Ly}, {0, Ly}};
    floor.texture = new_texture("floor", Lx, Ly);
    add_surface(floor);
    Surface ceil;
    ceil.kind = SurfaceKind::kCeiling;
    ceil.origin = Vec3(lo.x(), lo.y(), w_.height_);
    ceil.e_s = Vec3::UnitY();
    ceil.e_t = Vec3::UnitX();
    ceil.polygon = {{0, 0}, {Ly, 0}, {Ly, Lx}, {0, Lx}};
    ceil.texture = new_texture("ceiling", Ly, Lx);
    add_surface(ceil);

    auto strip_texture = [&](const Polygon2& poly, const std::string& key) {
      double per = 0;
      for (std::size_t i = 0; i < poly.size(); ++i) per += (poly[(i + 1) % poly.size()] - poly[i]).norm();
      return new_texture(key, per, w_.height_);
    };
    strips_.push_back(add_walls(boundary, true, SurfaceKind::kWall, "wall", strip_texture(boundary, "wall")));
    for (const auto& blk : blocks)
      strips_.push_back(add_walls(blk.second, false, SurfaceKind::kWall, "wall", strip_texture(blk.second, "wall")));
    for (const auto& p : pillars) {
      Polygon2 poly;
      if (p.shape == "box") {
        const double c = std::cos(p.yaw_deg * std::numbers::pi / 180), s = std::sin(p.yaw_deg * std::numbers::pi / 180);
        const double hx = 0.5 * p.size.x(), hy = 0.5 * p.size.y();
        for (const auto& q : {Vec2(-hx, -hy), Vec2(hx, -hy), Vec2(hx, hy), Vec2(-hx, hy)})
          poly.push_back(p.at + Vec2(c * q.x() - s * q.y(), s * q.x() + c * q.y()));
      } else {
        for (int k = 0; k < p.facets; ++k) {
          const double a = 2.0 * std::numbers::pi * k / p.facets;
          poly.push_back(p.at + p.radius * Vec2(std::cos(a), std::sin(a)));
        }
      }
      Strip st = add_walls(poly, false, SurfaceKind::kPillar, "pillar", strip_texture(poly, "pillar"));
      st.posters = false;
      pillar_polys_.push_back(poly);
      strips_.push_back(st);
    }
  }

  int new_texture(const std::string& style_key, double w_m, double h_m) {
    const TextureStyle& st = styles_.at(style_key);
    const int W = std::max(2, static_cast<int>(std::ceil(w_m * st.texels_per_metre)) + 1);
    const int H = std::max(2, static_cast<int>(std::ceil(h_m * st.texels_per_metre)) + 1);
    const std::uint64_t seed = derive_seed(w_.seed_, 1000 + pending_.size());
    pending_.push_back(Pending{generate_texture(W, H, st, seed), st.texels_per_metre});
    return static_cast<int>(pending_.size() - 1);
  }

  void place_posters(double spacing, double min_face, std::pair<double, double> pw, std::pair<double, double> ph,
                     std::pair<double, double> pb, const std::string& auto_style, const std::vector<PosterSpec>& explicit_list) {
    Rng rng(derive_seed(w_.seed_, 0x9057));
    auto blocked_by_pillar = [&](const Surface& s, double s0, double s1) {
      const Vec2 a = (s.point(s0, 0)).head<2>(), b = (s.point(s1, 0)).head<2>();
      for (const auto& poly : pillar_polys_)
        for (const auto& q : poly)
          if (point_segment_distance(q, a, b) < 0.12) return true;
      return false;
    };
    auto paint = [&](std::uint32_t face, double s0, double w, double h, double bottom, const std::string& style, double dot_r) {
      const Surface& s = w_.surfaces_[face];
      Pending& tex = pending_[static_cast<std::size_t>(s.texture)];
      const std::uint64_t seed = derive_seed(w_.seed_, 50000 + w_.posters_.size());
      paint_poster(tex.image, tex.tpm, s.tex_s0 + s0, s.tex_t0 + bottom, w, h, style, dot_r, seed);
      Poster p;
      p.surface = face;
      p.style = style;
      p.corners_W = {s.point(s0, bottom), s.point(s0 + w, bottom), s.point(s0 + w, bottom + h), s.point(s0, bottom + h)};
      p.centre_W = s.point(s0 + 0.5 * w, bottom + 0.5 * h);
      w_.posters_.push_back(p);
    };
    if (spacing > 0) {
      for (const Strip& st : strips_) {
        if (!st.posters) continue;
        for (std::uint32_t f : st.faces) {
          const Surface& s = w_.surfaces_[f];
          const double len = s.polygon[1].x();
          if (len < min_face) continue;
          const int n = static_cast<int>(std::floor(len / spacing));
          for (int k = 0; k < n; ++k) {
            const double w = rng.uniform(pw.first, pw.second);
            const double h = rng.uniform(ph.first, ph.second);
            const double bottom = rng.uniform(pb.first, pb.second);
            const double slot = len / n;
            const double centre = slot * (k + 0.5) + rng.uniform(-0.2, 0.2) * slot;
            const double s0 = std::clamp(centre - 0.5 * w, 0.1, len - w - 0.1);
            if (w > len - 0.2 || bottom + h > w_.height_ - 0.05 || s0 < 0.1 - 1e-9) continue;
            if (blocked_by_pillar(s, s0, s0 + w)) continue;
            paint(f, s0, w, h, bottom, auto_style, 0.05);
          }
        }
      }
    }
    for (const PosterSpec& p : explicit_list) {
      // Snap to the nearest wall face (boundary or block).
      double best = 1e18;
      std::uint32_t face = 0;
      double s_at = 0;
      for (const Strip& st : strips_) {
        if (st.style_key != "wall") continue;
        for (std::uint32_t f : st.faces) {
          const Surface& s = w_.surfaces_[f];
          const Vec2 a = s.origin.head<2>(), b = s.point(s.polygon[1].x(), 0).head<2>();
          const double d = point_segment_distance(p.at, a, b);
          if (d < best) {
            best = d;
            face = f;
            s_at = std::clamp((p.at - a).dot(s.e_s.head<2>()), 0.0, s.polygon[1].x());
          }
        }
      }
      const Surface& s = w_.surfaces_[face];
      const double len = s.polygon[1].x();
      const double s0 = std::clamp(s_at - 0.5 * p.width, 0.0, std::max(0.0, len - p.width));
      paint(face, s0, p.width, p.height, p.bottom, p.style, p.dot_radius);
    }
  }

  void build_objects() {
    for (std::size_t k = 0; k < w_.objects_.size(); ++k) {
      MovingObject& obj = w_.objects_[k];
      const double H = obj.size.z();
      Polygon2 foot;
      if (obj.shape == "box") {
        const double hx = 0.5 * obj.size.x(), hy = 0.5 * obj.size.y();
        foot = {Vec2(-hx, -hy), Vec2(hx, -hy), Vec2(hx, hy), Vec2(-hx, hy)};
      } else {
        for (int i = 0; i < 16; ++i) {
          const double a = 2.0 * std::numbers::pi * i / 16;
          foot.push_back(0.5 * obj.size.x() * Vec2(std::cos(a), std::sin(a)));
        }
      }
      double per = 0;
      for (std::size_t i = 0; i < foot.size(); ++i) per += (foot[(i + 1) % foot.size()] - foot[i]).norm();
      const int side_tex = new_texture("object", per, H);
      const Vec2 lo = foot.front().cwiseMin(foot[foot.size() / 2]), hi = foot.front().cwiseMax(foot[foot.size() / 2]);
      Vec2 bl = lo, tr = hi;
      for (const auto& q : foot) {
        bl = bl.cwiseMin(q);
        tr = tr.cwiseMax(q);
      }
      const int top_tex = new_texture("object", tr.x() - bl.x(), tr.y() - bl.y());
      double s_acc = 0;
      for (std::size_t i = 0; i < foot.size(); ++i) {
        const Vec2 a = foot[i], b = foot[(i + 1) % foot.size()];
        const double len = (b - a).norm();
        Surface s;
        s.kind = SurfaceKind::kObject;
        s.object = static_cast<int>(k);
        s.origin = Vec3(a.x(), a.y(), 0);
        s.e_s = Vec3((b - a).x() / len, (b - a).y() / len, 0);
        s.e_t = Vec3::UnitZ();
        s.normal = s.e_s.cross(s.e_t);
        s.polygon = {{0, 0}, {len, 0}, {len, H}, {0, H}};
        s.texture = side_tex;
        s.tex_s0 = s_acc;
        s.gain = shade(s.normal);
        s_acc += len;
        s.id = static_cast<std::uint32_t>(obj.surfaces.size());
        obj.surfaces.push_back(s);
      }
      Surface top;
      top.kind = SurfaceKind::kObject;
      top.object = static_cast<int>(k);
      top.origin = Vec3(bl.x(), bl.y(), H);
      top.e_s = Vec3::UnitX();
      top.e_t = Vec3::UnitY();
      top.normal = Vec3::UnitZ();
      for (const auto& q : foot) top.polygon.push_back(q - bl);
      top.texture = top_tex;
      top.gain = shade(top.normal);
      top.id = static_cast<std::uint32_t>(obj.surfaces.size());
      obj.surfaces.push_back(top);
    }
  }

  void build_textures() {
    w_.textures_.reserve(pending_.size());
    std::size_t bytes = 0;
    for (auto& p : pending_) {
      w_.textures_.emplace_back(p.image, p.tpm);
      bytes += w_.textures_.back().bytes();
    }
    pending_.clear();
    core::logger("sim")->debug("world '{}': {} surfaces, {} textures ({:.1f} MB), {} posters, {} moving objects", w_.name_,
                               w_.surfaces_.size(), w_.textures_.size(), bytes / 1e6, w_.posters_.size(), w_.objects_.size());
  }

  void build_landmarks() {
    std::uint32_t id = 0;
    for (const Poster& p : w_.posters_) {
      for (const auto& c : p.corners_W) w_.landmarks_.push_back({id++, c, "poster_corner", p.surface});
      w_.landmarks_.push_back({id++, p.centre_W, "poster_centre", p.surface});
    }
    // Vertical edges of walls and box pillars (not cylinder facets), at two heights.
    for (const Strip& st : strips_) {
      if (st.faces.size() > 8) continue;
      for (std::uint32_t f : st.faces) {
        const Surface& s = w_.surfaces_[f];
        for (double z : {0.5, 1.5})
          if (z < w_.height_) w_.landmarks_.push_back({id++, s.point(0, z), "edge", f});
      }
    }
  }

  struct Pending {
    cv::Mat image;
    double tpm;
  };
  World& w_;
  std::map<std::string, TextureStyle> styles_;
  std::vector<Pending> pending_;
  std::vector<Strip> strips_;
  std::vector<Polygon2> pillar_polys_;
};

// ---------------------------------------------------------------------------------------------

double MovingObject::path_length() const {
  double L = 0;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) L += (path[i + 1] - path[i]).norm();
  if (closed && path.size() > 2) L += (path.front() - path.back()).norm();
  return L;
}

core::Pose2 MovingObject::pose(core::TimeNs t_ns) const {
  std::vector<Vec2> pts = path;
  if (closed && pts.size() > 2) pts.push_back(pts.front());
  const double L = path_length();
  double d = phase + speed * core::to_seconds(t_ns);
  bool reverse = false;
  if (closed) {
    d = std::fmod(d, L);
    if (d < 0) d += L;
  } else {
    d = std::fmod(d, 2 * L);
    if (d < 0) d += 2 * L;
    if (d > L) {
      d = 2 * L - d;
      reverse = true;
    }
  }
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Vec2 seg = pts[i + 1] - pts[i];
    const double len = seg.norm();
    if (d <= len || i + 2 == pts.size()) {
      const double u = len > 0 ? std::clamp(d / len, 0.0, 1.0) : 0.0;
      const Vec2 p = pts[i] + u * seg;
      double heading = std::atan2(seg.y(), seg.x());
      if (reverse) heading += std::numbers::pi;
      return {p.x(), p.y(), heading};
    }
    d -= len;
  }
  return {pts.front().x(), pts.front().y(), 0.0};
}

std::shared_ptr<const World> World::from_yaml(const std::string& yaml_text, const std::string& source,
                                              const WorldOverrides& overrides) {
  return WorldBuilder::build(yaml_text, source, overrides);
}

std::vector<std::string> World::builtin_names() {
  std::vector<std::string> out;
  for (const auto& [name, text] : embedded_worlds()) out.push_back(name);
  return out;
}

std::optional<std::string> World::builtin_yaml(const std::string& name) {
  for (const auto& [n, text] : embedded_worlds())
    if (n == name) return text;
  return std::nullopt;
}

std::shared_ptr<const World> World::load(const std::string& name_or_path, const WorldOverrides& overrides) {
  if (auto text = builtin_yaml(name_or_path)) return from_yaml(*text, "builtin:" + name_or_path, overrides);
  std::error_code ec;
  if (std::filesystem::is_regular_file(name_or_path, ec)) {
    std::ifstream in(name_or_path);
    if (!in) throw core::ConfigError(name_or_path, "<file>", "cannot open file");
    std::stringstream ss;
    ss << in.rdbuf();
    return from_yaml(ss.str(), name_or_path, overrides);
  }
  std::string names;
  for (const auto& n : builtin_names()) names += (names.empty() ? "" : ", ") + n;
  throw core::ConfigError(name_or_path, "<world>", "neither a built-in world (" + names + ") nor a readable YAML file");
}

core::Isometry3 World::T_B_C_right() const {
  core::Isometry3 T = rig_.T_B_C;
  T.translation() += T.linear() * Vec3(rig_.baseline, 0, 0);
  return T;
}

core::Isometry3 World::object_pose(std::size_t k, core::TimeNs t_ns) const { return core::to_isometry(objects_.at(k).pose(t_ns)); }

namespace {
bool intersect(const Surface& s, const Vec3& o, const Vec3& d, double& lambda, double& ss, double& tt) {
  const double dn = d.dot(s.normal);
  if (!(dn < -1e-12)) return false;  // back face or parallel
  const double l = (s.origin - o).dot(s.normal) / dn;
  if (!(l > 1e-9)) return false;
  const Vec3 p = o + l * d - s.origin;
  ss = p.dot(s.e_s);
  tt = p.dot(s.e_t);
  if (!convex_polygon_contains(s.polygon, Vec2(ss, tt), 1e-9)) return false;
  lambda = l;
  return true;
}
}  // namespace

std::optional<SurfaceHit> World::ray_cast(const Vec3& o_W, const Vec3& d_W, core::TimeNs t_ns,
                                          std::optional<bool> with_objects) const {
  std::optional<SurfaceHit> best;
  double l, s, t;
  for (const Surface& srf : surfaces_) {
    if (intersect(srf, o_W, d_W, l, s, t) && (!best || l < best->distance)) {
      best = SurfaceHit{o_W + l * d_W, l, srf.id, -1, s, t};
    }
  }
  if (with_objects.value_or(objects_enabled_)) {
    for (std::size_t k = 0; k < objects_.size(); ++k) {
      const core::Isometry3 T_W_O = object_pose(k, t_ns);
      const core::Isometry3 T_O_W = T_W_O.inverse();
      const Vec3 o = T_O_W * o_W, d = T_O_W.linear() * d_W;
      for (const Surface& srf : objects_[k].surfaces) {
        if (intersect(srf, o, d, l, s, t) && (!best || l < best->distance)) {
          best = SurfaceHit{o_W + l * d_W, l, srf.id, static_cast<int>(k), s, t};
        }
      }
    }
  }
  return best;
}

double World::clearance(const Vec2& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [a, b] : segments_) best = std::min(best, point_segment_distance(p, a, b));
  return best;
}

double World::trajectory_clearance() const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& p : trajectory_->polyline(0.05)) best = std::min(best, clearance(p));
  return best;
}

}  // namespace dvslam::sim
