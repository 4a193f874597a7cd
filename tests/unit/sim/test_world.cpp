#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "dvslam/core/config.hpp"
#include "dvslam/sim/world.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {

/// A small valid world; tests replace one line to provoke one error.
const char* kSmall = R"(name: small
seed: 3
height: 2.5
boundary: [[0, 0], [8, 0], [8, 6], [0, 6]]
blocks:
  - {name: b, polygon: [[2.5, 2.5], [5.5, 2.5], [5.5, 3.5], [2.5, 3.5]]}
pillars:
  - {at: [4, 0.3], shape: cylinder, radius: 0.2}
posters:
  spacing: 3.0
textures:
  wall: {texels_per_metre: 60}
  floor: {texels_per_metre: 40}
  ceiling: {texels_per_metre: 20}
  pillar: {texels_per_metre: 60}
  object: {texels_per_metre: 60}
moving_objects:
  enabled: true
  objects:
    - {name: box, shape: box, size: [0.4, 0.4, 1.0], path: [[1, 5.4], [7, 5.4]], speed: 0.5}
trajectory:
  corners: [[1.2, 1.2], [6.8, 1.2], [6.8, 4.8], [1.2, 4.8]]
  corner_radius: 0.8
  laps: 1
  speed: 0.5
camera: {rate_hz: 5}
)";

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  return text.replace(p, from.size(), to);
}

/// The ConfigError message for a YAML text ("" if it loads).
std::string load_error(const std::string& yaml, const std::string& source = "test_world.yaml") {
  try {
    sim::World::from_yaml(yaml, source);
  } catch (const core::ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(World, BuiltinsAreEmbeddedAndLoad) {
  const auto names = sim::World::builtin_names();
  ASSERT_GE(names.size(), 2u);
  EXPECT_NE(std::find(names.begin(), names.end(), "office_loop"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "twin_loops"), names.end());
  EXPECT_EQ(sim::World::default_name(), "office_loop");
  // Loads from any working directory: the YAML is inside the library.
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(std::filesystem::temp_directory_path());
  const auto w = sim::World::load("office_loop");
  std::filesystem::current_path(cwd);
  EXPECT_EQ(w->source(), "builtin:office_loop");
  EXPECT_EQ(w->yaml_text(), *sim::World::builtin_yaml("office_loop"));
}

TEST(World, DefaultWorldMatchesTheBrief) {
  const auto w = sim::World::load("office_loop");
  EXPECT_NEAR(w->bounds().max.x() - w->bounds().min.x(), 16.0, 1e-9);
  EXPECT_NEAR(w->bounds().max.y() - w->bounds().min.y(), 14.0, 1e-9);
  EXPECT_GE(w->posters().size(), 20u);
  EXPECT_GE(w->landmarks().size(), 100u);
  EXPECT_GE(w->moving_objects().size(), 1u);
  EXPECT_TRUE(w->moving_objects_enabled());
  std::size_t pillars = 0;
  for (const auto& s : w->surfaces()) pillars += s.kind == sim::SurfaceKind::kPillar;
  EXPECT_GT(pillars, 0u);
  // Rig: 640×480, baseline 0.12 m, forward-looking at 0.4-0.6 m, right camera at +b along C's x.
  const auto& rig = w->rig();
  EXPECT_EQ(rig.left.width, 640);
  EXPECT_EQ(rig.left.height, 480);
  EXPECT_DOUBLE_EQ(rig.baseline, 0.12);
  EXPECT_TRUE(rig.T_B_C.linear().isApprox(core::R_B_C_forward(), 1e-12));
  EXPECT_GE(rig.T_B_C.translation().z(), 0.4);
  EXPECT_LE(rig.T_B_C.translation().z(), 0.6);
  const Eigen::Vector3d right_in_left = rig.T_B_C.inverse() * w->T_B_C_right().translation();
  EXPECT_TRUE(right_in_left.isApprox(Eigen::Vector3d(0.12, 0, 0), 1e-12));
  EXPECT_DOUBLE_EQ(w->camera_rate_hz(), 10.0);
  EXPECT_DOUBLE_EQ(w->odometry_options().rate_hz, 100.0);
  for (const auto& s : w->surfaces()) {
    if (s.kind == sim::SurfaceKind::kFloor) {
      EXPECT_GT(s.normal.z(), 0.99);
    }
    if (s.kind == sim::SurfaceKind::kCeiling) {
      EXPECT_LT(s.normal.z(), -0.99);
    }
    EXPECT_NEAR(s.normal.norm(), 1.0, 1e-12);
  }
}

TEST(World, RayCastHitsTheExpectedWall) {
  const auto w = sim::World::load("office_loop");
  // From the start of the route, looking along +x at camera height: the east outer wall (x = 16).
  const auto hit = w->ray_cast({8.1, 1.56, 0.5}, {1, 0, 0}, 0, false);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->point_W.x(), 16.0, 1e-9);
  EXPECT_NEAR(hit->distance, 7.9, 1e-9);
  EXPECT_EQ(hit->object, -1);
  EXPECT_EQ(w->surfaces()[hit->surface].kind, sim::SurfaceKind::kWall);
  // Straight down: the floor; straight up: the ceiling.
  EXPECT_NEAR(w->ray_cast({8, 1.5, 0.5}, {0, 0, -1}, 0)->distance, 0.5, 1e-12);
  EXPECT_NEAR(w->ray_cast({8, 1.5, 0.5}, {0, 0, 1}, 0)->distance, 2.3, 1e-12);
  // Clearance of the route's start: 1.5 m to the south wall.
  EXPECT_NEAR(w->clearance({8.0, 1.5}), 1.5 - 0.4, 1e-9);  // a 0.4 m pillar stands at (8, 0.2)
}

TEST(World, MovingObjectsFollowTheirPathsAndCanBeDisabled) {
  const auto w = sim::World::from_yaml(kSmall, "small.yaml");
  ASSERT_EQ(w->moving_objects().size(), 1u);
  const auto& o = w->moving_objects()[0];
  EXPECT_NEAR(o.path_length(), 6.0, 1e-12);
  const core::Pose2 p0 = o.pose(0), p4 = o.pose(core::from_seconds(4.0)), p14 = o.pose(core::from_seconds(14.0));
  EXPECT_NEAR(p0.x, 1.0, 1e-12);
  EXPECT_NEAR(p4.x, 3.0, 1e-12);  // 0.5 m/s
  EXPECT_NEAR(p4.theta, 0.0, 1e-12);
  EXPECT_NEAR(p14.x, 6.0, 1e-12);  // 7 m covered: at the end (x = 7) at 12 s, then 1 m back
  EXPECT_NEAR(std::abs(p14.theta), M_PI, 1e-12);
  // The object is hit by a ray through it.
  const auto hit = w->ray_cast({3.0, 4.0, 0.5}, {0, 1, 0}, core::from_seconds(4.0));
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 0);
  EXPECT_NEAR(hit->point_W.y(), 5.2, 1e-9);
  EXPECT_EQ(w->ray_cast({3.0, 4.0, 0.5}, {0, 1, 0}, core::from_seconds(4.0), false)->object, -1);
  sim::WorldOverrides ov;
  ov.moving_objects = false;
  EXPECT_FALSE(sim::World::from_yaml(kSmall, "small.yaml", ov)->moving_objects_enabled());
  EXPECT_EQ(sim::World::from_yaml(kSmall, "small.yaml", ov)->ray_cast({3.0, 4.0, 0.5}, {0, 1, 0}, core::from_seconds(4.0))->object, -1);
}

TEST(World, LoadsAUserYamlFileByPath) {
  const std::string dir = test::scratch_dir("world-yaml");
  const std::string path = dir + "/my_world.yaml";
  std::ofstream(path) << kSmall;
  sim::WorldOverrides ov;
  ov.laps = 3;
  ov.seed = 99;
  const auto w = sim::World::load(path, ov);
  EXPECT_EQ(w->name(), "small");
  EXPECT_EQ(w->source(), path);
  EXPECT_EQ(w->trajectory().laps(), 3);
  EXPECT_EQ(w->seed(), 99u);
  EXPECT_DOUBLE_EQ(w->camera_rate_hz(), 5.0);
  std::filesystem::remove_all(dir);
}

TEST(World, CameraMountFollowsTheYaml) {
  const auto w = sim::World::from_yaml(replace(kSmall, "camera: {rate_hz: 5}",
                                               "camera: {rate_hz: 5, pitch_deg: 10, yaw_deg: 20, mount_height: 0.6, mount_lateral: 0.05, baseline: 0.2}"),
                                       "cam.yaml");
  const auto& T = w->rig().T_B_C;
  const double p = 10 * M_PI / 180, y = 20 * M_PI / 180;
  // Optical axis (C's z) in B: yawed left by 20°, pitched up by 10°.
  EXPECT_TRUE(T.linear().col(2).isApprox(Eigen::Vector3d(std::cos(p) * std::cos(y), std::cos(p) * std::sin(y), std::sin(p)), 1e-12));
  // C's x stays horizontal (no roll): the baseline is level.
  EXPECT_NEAR(T.linear().col(0).z(), 0.0, 1e-12);
  // The rig is centred at (0.1, 0.05, 0.6): left camera b/2 to the left of it, right b/2 to the right.
  const Eigen::Vector3d centre = 0.5 * (T.translation() + w->T_B_C_right().translation());
  EXPECT_TRUE(centre.isApprox(Eigen::Vector3d(0.1, 0.05, 0.6), 1e-12));
  EXPECT_NEAR((w->T_B_C_right().translation() - T.translation()).norm(), 0.2, 1e-12);
}

TEST(World, ErrorsNameTheFileAndTheKey) {
  EXPECT_EQ(load_error(kSmall), "");
  // Unknown keys, at the top, in a mapping and inside a list element.
  EXPECT_EQ(load_error(replace(kSmall, "seed: 3", "seed: 3\ncolour: red")), "test_world.yaml: key 'colour': unknown key");
  EXPECT_EQ(load_error(replace(kSmall, "camera: {rate_hz: 5}", "camera: {rate_hz: 5, zoom: 2}")),
            "test_world.yaml: key 'camera.zoom': unknown key");
  EXPECT_EQ(load_error(replace(kSmall, "speed: 0.5}", "speed: 0.5, colour: red}")),
            "test_world.yaml: key 'moving_objects.objects[0].colour': unknown key");
  // Bad values: wrong type, out of range, bad choice, malformed point.
  EXPECT_NE(load_error(replace(kSmall, "height: 2.5", "height: tall")).find("key 'height': wrong type"), std::string::npos);
  EXPECT_NE(load_error(replace(kSmall, "speed: 0.5\ncamera", "speed: -0.5\ncamera")).find("key 'trajectory.speed': value -0.5 out of range"),
            std::string::npos);
  EXPECT_NE(load_error(replace(kSmall, "shape: cylinder", "shape: cone")).find("key 'pillars[0].shape': invalid value 'cone'"),
            std::string::npos);
  EXPECT_NE(load_error(replace(kSmall, "at: [4, 0.3]", "at: [4]")).find("key 'pillars[0].at'"), std::string::npos);
  EXPECT_NE(load_error(replace(kSmall, "{texels_per_metre: 40}", "{texels_per_metre: 1}")).find("key 'textures.floor.texels_per_metre'"),
            std::string::npos);
  // Missing required key.
  EXPECT_NE(load_error(replace(kSmall, "name: small\n", "")).find("key 'name': missing required key"), std::string::npos);
  // A route that scrapes a wall is rejected, naming the trajectory key.
  const std::string scrape = load_error(replace(kSmall, "[[1.2, 1.2], [6.8, 1.2], [6.8, 4.8], [1.2, 4.8]]", "[[0.3, 1.2], [6.8, 1.2], [6.8, 4.8], [0.3, 4.8]]"));
  EXPECT_NE(scrape.find("test_world.yaml: key 'trajectory.corners'"), std::string::npos) << scrape;
  EXPECT_NE(scrape.find("min_clearance"), std::string::npos) << scrape;
  // YAML syntax errors and unknown names.
  EXPECT_NE(load_error("name: [unclosed").find("test_world.yaml: key '<file>': YAML parse error"), std::string::npos);
  try {
    sim::World::load("no_such_world");
    FAIL();
  } catch (const core::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("office_loop"), std::string::npos) << e.what();
  }
}

TEST(World, PostersAreOnWallsAndLandmarksOnSurfaces) {
  const auto w = sim::World::load("office_loop");
  for (const auto& p : w->posters()) {
    const auto& s = w->surfaces()[p.surface];
    EXPECT_EQ(s.kind, sim::SurfaceKind::kWall);
    for (const auto& c : p.corners_W) EXPECT_NEAR((c - s.origin).dot(s.normal), 0.0, 1e-9);
    EXPECT_GT(p.corners_W[2].z(), p.corners_W[0].z());
  }
  for (const auto& l : w->landmarks()) {
    const auto& s = w->surfaces()[l.surface];
    EXPECT_NEAR((l.position_W - s.origin).dot(s.normal), 0.0, 1e-9) << l.kind;
  }
}
