#include <gtest/gtest.h>

#include "dvslam/sim/renderer.hpp"

using namespace dvslam;

namespace {
bool identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}
}  // namespace

TEST(Determinism, SameSeedGivesBitIdenticalImages) {
  // Two independently loaded worlds and renderers.
  const auto w1 = sim::World::load("office_loop");
  const auto w2 = sim::World::load("office_loop");
  ASSERT_EQ(w1->textures().size(), w2->textures().size());
  for (std::size_t k = 0; k < w1->textures().size(); ++k) ASSERT_TRUE(identical(w1->textures()[k].level(0), w2->textures()[k].level(0)));
  sim::StereoRenderer r1(w1), r2(w2);
  sim::RenderOptions o;
  o.noise_sigma = 2.0;
  o.exposure_s = 0.01;
  o.depth = true;
  for (double t : {0.0, 12.3, 40.0, 77.7}) {
    const auto a = r1.render(core::from_seconds(t), o);
    // Render something else in between: the renderer keeps no state that leaks into the next frame.
    (void)r2.render(core::from_seconds(t + 5.0));
    const auto b = r2.render(core::from_seconds(t), o);
    EXPECT_TRUE(identical(a.left, b.left)) << t;
    EXPECT_TRUE(identical(a.right, b.right)) << t;
    EXPECT_TRUE(identical(a.depth_left, b.depth_left)) << t;
  }
}

TEST(Determinism, DifferentSeedsGiveDifferentWorldsAndNoise) {
  const auto w1 = sim::World::load("office_loop");
  sim::WorldOverrides ov;
  ov.seed = w1->seed() + 1;
  const auto w2 = sim::World::load("office_loop", ov);
  sim::StereoRenderer r1(w1), r2(w2);
  const core::TimeNs t = core::from_seconds(20.0);
  EXPECT_FALSE(identical(r1.render(t).left, r2.render(t).left));
  // Same geometry though: the depth maps agree.
  sim::RenderOptions d;
  d.depth = true;
  EXPECT_TRUE(identical(r1.render(t, d).depth_left, r2.render(t, d).depth_left));
  // The noise seed changes only the noise.
  sim::RenderOptions n1, n2;
  n1.noise_sigma = n2.noise_sigma = 2.0;
  n2.noise_seed = 5;
  const auto a = r1.render(t, n1), b = r1.render(t, n2), c = r1.render(t, n1);
  EXPECT_FALSE(identical(a.left, b.left));
  EXPECT_TRUE(identical(a.left, c.left));
  EXPECT_FALSE(identical(a.left, a.right));
}
