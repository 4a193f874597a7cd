// dvslam-world end to end: `render --format euroc|kitti` output is read back by the project's
// readers with the same poses, odometry and images; `preview`, `list` and error handling.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "dvslam/datasets/euroc.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/renderer.hpp"
#include "test_support.hpp"

using namespace dvslam;
namespace fs = std::filesystem;

namespace {

int run(const std::string& args, const std::string& log) {
  const std::string cmd = test::bin("dvslam-world") + " " + args + " > " + log + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST(WorldTool, RenderEurocIsReadBackWithTheSamePoses) {
  const std::string dir = test::scratch_dir("tool-euroc");
  ASSERT_EQ(run("render --world office_loop --seconds 3 --start 10 --rate 4 --format euroc --depth --out " + dir + "/seq", dir + "/log.txt"), 0)
      << slurp(dir + "/log.txt");
  auto seq = datasets::EurocSequence::open(dir + "/seq");
  ASSERT_TRUE(seq) << seq.error().detail;
  const auto world = sim::World::load("office_loop");
  // 10.0, 10.25, …, 13.0 s.
  ASSERT_EQ(seq->stereo_frames().size(), 13u);
  EXPECT_EQ(seq->missing_images(), 0u);
  EXPECT_EQ(seq->stereo_frames().front().t_ns, core::from_seconds(10.0));
  EXPECT_EQ(seq->stereo_frames().back().t_ns, core::from_seconds(13.0));
  // The rig survives the round trip and is recognised as rectified.
  auto rig = seq->rectified_rig();
  ASSERT_TRUE(rig) << rig.error().detail;
  EXPECT_DOUBLE_EQ(rig->left.fx, world->rig().left.fx);
  EXPECT_NEAR(rig->baseline, world->rig().baseline, 1e-12);
  EXPECT_TRUE(rig->T_B_C.isApprox(world->rig().T_B_C, 1e-12));
  EXPECT_DOUBLE_EQ(seq->cam0().rate_hz, 4.0);
  // Ground truth at every image stamp equals the trajectory; images equal a fresh render.
  ASSERT_TRUE(seq->has_ground_truth());
  sim::StereoRenderer renderer(world);
  for (std::size_t i = 0; i < seq->stereo_frames().size(); ++i) {
    const core::TimeNs t = seq->stereo_frames()[i].t_ns;
    const auto T = seq->ground_truth_at(t, 0);
    ASSERT_TRUE(T) << i;
    EXPECT_TRUE(T->isApprox(world->T_W_B(t), 1e-8)) << i;
    if (i % 6 == 0) {
      auto img = seq->load_stereo(i);
      ASSERT_TRUE(img);
      const auto f = renderer.render(t);
      EXPECT_EQ(cv::norm(img->first, f.left, cv::NORM_INF), 0.0);
      EXPECT_EQ(cv::norm(img->second, f.right, cv::NORM_INF), 0.0);
    }
  }
  // Odometry at 100 Hz over [10, 13] s with the world's noise model and seed; planar ground truth
  // at the union of odometry and image stamps (images are on the 10 ms grid here).
  ASSERT_EQ(seq->odometry().size(), 301u);
  sim::OdometrySimulator odo(world->trajectory(), world->odometry_options(), core::from_seconds(10.0), core::from_seconds(13.0));
  const auto expected = odo.generate_all();
  ASSERT_EQ(expected.size(), seq->odometry().size());
  for (std::size_t k = 0; k < expected.size(); k += 37) {
    EXPECT_EQ(seq->odometry()[k].t_ns, expected[k].t_ns);
    EXPECT_NEAR(seq->odometry()[k].v, expected[k].v, 1e-9);
    EXPECT_NEAR(seq->odometry()[k].w, expected[k].w, 1e-9);
  }
  ASSERT_EQ(seq->ground_truth_2d().size(), 301u);
  for (const auto& g : seq->ground_truth_2d()) {
    const auto st = world->trajectory().state(g.t_ns);
    EXPECT_NEAR(g.pose.x, st.pose.x, 1e-9);
    EXPECT_NEAR(g.pose.theta, st.pose.theta, 1e-9);
    EXPECT_NEAR(g.w, st.w, 1e-9);
  }
  // Depth maps (16-bit mm) beside the images.
  const cv::Mat depth = cv::imread(dir + "/seq/mav0/depth0/data/" + std::to_string(core::from_seconds(10.0)) + ".png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  EXPECT_GT(cv::countNonZero(depth), 640 * 480 * 99 / 100);
  EXPECT_TRUE(fs::exists(dir + "/seq/world.yaml"));
  EXPECT_TRUE(fs::exists(dir + "/seq/render.json"));
  fs::remove_all(dir);
}

TEST(WorldTool, RenderKittiIsReadBackWithTheSamePoses) {
  const std::string dir = test::scratch_dir("tool-kitti");
  ASSERT_EQ(run("render --world office_loop --seconds 2 --start 20 --rate 2 --format kitti --no-moving-objects --out " + dir + "/00",
                dir + "/log.txt"),
            0)
      << slurp(dir + "/log.txt");
  auto seq = datasets::KittiSequence::open(dir + "/00");
  ASSERT_TRUE(seq) << seq.error().detail;
  ASSERT_EQ(seq->size(), 5u);
  ASSERT_TRUE(seq->has_poses());
  sim::WorldOverrides ov;
  ov.moving_objects = false;
  const auto world = sim::World::load("office_loop", ov);
  sim::StereoRenderer renderer(world);
  const core::Isometry3 T_W_C0 = renderer.T_W_C(world->trajectory().pose(core::from_seconds(20.0)), sim::Eye::kLeft);
  EXPECT_NEAR(seq->calib().baseline, 0.12, 1e-9);
  EXPECT_DOUBLE_EQ(seq->calib().camera.fx, world->rig().left.fx);
  EXPECT_TRUE(seq->calib().rig().T_B_C.isApprox(world->rig().T_B_C, 1e-9));
  for (std::size_t i = 0; i < seq->size(); ++i) {
    const core::TimeNs t = core::from_seconds(20.0 + 0.5 * i);
    EXPECT_EQ(seq->time(i), t);
    // KITTI poses are relative to the first camera: T_W_C0(first) · pose(i) = T_W_C(t_i).
    const core::Isometry3 T = T_W_C0 * seq->pose(i);
    EXPECT_TRUE(T.isApprox(renderer.T_W_C(world->trajectory().pose(t), sim::Eye::kLeft), 1e-9)) << i;
  }
  auto img = seq->load_stereo(4);
  ASSERT_TRUE(img);
  EXPECT_EQ(cv::norm(img->first, renderer.render(core::from_seconds(22.0)).left, cv::NORM_INF), 0.0);
  EXPECT_EQ(seq->odometry().size(), 201u);
  fs::remove_all(dir);
}

TEST(WorldTool, PreviewListAndErrors) {
  const std::string dir = test::scratch_dir("tool-misc");
  ASSERT_EQ(run("preview --world twin_loops --out " + dir + "/p.png", dir + "/log.txt"), 0) << slurp(dir + "/log.txt");
  const cv::Mat p = cv::imread(dir + "/p.png");
  EXPECT_GT(p.cols, 28 * 50);
  ASSERT_EQ(run("list", dir + "/list.txt"), 0);
  EXPECT_NE(slurp(dir + "/list.txt").find("office_loop"), std::string::npos);
  EXPECT_NE(slurp(dir + "/list.txt").find("twin_loops"), std::string::npos);
  ASSERT_EQ(run("--help", dir + "/help.txt"), 0);
  EXPECT_NE(slurp(dir + "/help.txt").find("render"), std::string::npos);
  // A bad user world: exit code 2, the message names the file and the key.
  std::ofstream(dir + "/bad.yaml") << "name: bad\nboundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\nheight: -1\n";
  EXPECT_EQ(run("preview --world " + dir + "/bad.yaml --out " + dir + "/x.png", dir + "/err.txt"), 2);
  EXPECT_NE(slurp(dir + "/err.txt").find(dir + "/bad.yaml: key 'height'"), std::string::npos) << slurp(dir + "/err.txt");
  EXPECT_NE(run("render --format tiff --out " + dir + "/y", dir + "/err2.txt"), 0);
  fs::remove_all(dir);
}
