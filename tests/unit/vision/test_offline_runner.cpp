// The offline runner (tools/offline, issue #6): renderer → front-end → SlamPipeline per filter →
// metrics, on the first seconds of the default world; the PlaceSource hook and the frame observer.
#include <gtest/gtest.h>

#include <string>

#include "dvslam/estimation/types.hpp"
#include "dvslam/offline/offline_run.hpp"

using namespace dvslam;

TEST(OfflineRunner, StereoRunFeedsEveryFilterTheSameFramesAndCallsThePlaceSource) {
  offline::OfflineOptions o;
  o.filters = {"odometry", "ekf"};
  o.seconds = 3.0;
  offline::OfflineRunner runner(o);
  std::size_t place_calls = 0, observed = 0;
  runner.set_place_source([&](const core::FeatureFrame& f, const estimation::FrameResult&) {
    ++place_calls;
    EXPECT_FALSE(f.features.empty());
    return std::optional<core::PlaceMatch>{};
  });
  runner.set_frame_observer([&](const offline::FrameContext& c) {
    ++observed;
    EXPECT_EQ(c.results.size(), 2u);
    EXPECT_NE(c.images, nullptr);
  });
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 2u);
  const std::size_t n = res->frontend.size();
  EXPECT_GE(n, 25u);
  EXPECT_EQ(place_calls, n);
  EXPECT_EQ(observed, n);
  for (const auto& f : res->filters) EXPECT_EQ(f.frames.size(), n) << f.filter;
  const auto& ekf = res->filters[1];
  EXPECT_EQ(ekf.filter, "ekf");
  EXPECT_GT(ekf.final_map.size(), 50u);
  EXPECT_LT(ekf.metrics.rmse_position, 0.05);
  EXPECT_TRUE(runner.options().filter.gate_known_ids);  // the visual default
  const auto rows = offline::summaries(*res);
  EXPECT_EQ(rows.size(), 2u);
}

TEST(OfflineRunner, MonocularRunBuildsInverseDepthLandmarks) {
  offline::OfflineOptions o;
  o.filters = {"ekf"};
  o.mono = true;
  o.seconds = 3.0;
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 1u);
  std::size_t inverse_depth = 0;
  for (const auto& l : res->filters[0].final_map) inverse_depth += l.kind == estimation::LandmarkKind::kInverseDepth;
  EXPECT_GT(res->filters[0].final_map.size(), 20u);
  EXPECT_GT(inverse_depth, 0u);
  EXPECT_LT(res->filters[0].metrics.rmse_position, 0.1);
}

TEST(OfflineRunner, RejectsAnUnknownWorld) {
  offline::OfflineOptions o;
  o.world = "no_such_world";
  // Either the construction throws (documented) or the run reports the error; never a crash.
  try {
    offline::OfflineRunner runner(o);
    EXPECT_FALSE(runner.run().ok());
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_world"), std::string::npos) << e.what();
  }
}
