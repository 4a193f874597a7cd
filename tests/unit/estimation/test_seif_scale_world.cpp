// The benchmark world of dvslam-bench-estimators (bench/estimators): its spatial-grid sensor must
// see exactly what a brute-force scan sees, about the requested number of landmarks per step, and its
// mapping pass must cover the whole map. Also runs the tool itself on a tiny problem.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "scale_world.hpp"
#include "test_support.hpp"

using dvslam::tools::ScaleWorld;
using dvslam::tools::ScaleWorldOptions;

TEST(SeifScaleWorld, GridSensorMatchesBruteForceAndCoversTheMap) {
  ScaleWorldOptions o;
  o.landmarks = 400;
  o.seed = 3;
  ScaleWorld w(o);
  const double half_fov = 0.5 * o.fov_deg * M_PI / 180.0;
  std::set<std::uint64_t> seen;
  double total_obs = 0;
  const std::size_t steps = w.mapping_steps();
  ASSERT_GT(steps, 100u);
  for (std::size_t k = 0; k < steps; ++k) {
    const auto st = w.step();
    total_obs += static_cast<double>(st.obs.size());
    // Brute force over every landmark (recovered from the observations' ids and the world's truth).
    std::set<std::uint64_t> grid_ids;
    for (const auto& ob : st.obs) grid_ids.insert(ob.landmark_id);
    std::set<std::uint64_t> brute;
    for (std::uint32_t i = 0; i < 400; ++i) {
      const Eigen::Vector3d& m = w.landmark(i);
      const double dx = m.x() - st.truth.x, dy = m.y() - st.truth.y, d = std::hypot(dx, dy);
      const double c = std::cos(st.truth.theta), s = std::sin(st.truth.theta);
      if (d > w.sensor_range() || d < 0.3) continue;
      if (std::abs(std::atan2(-s * dx + c * dy, c * dx + s * dy)) > half_fov) continue;
      brute.insert(i + 1);
    }
    ASSERT_EQ(grid_ids, brute) << "step " << k;
    seen.insert(grid_ids.begin(), grid_ids.end());
    for (const auto& ob : st.obs) {
      ASSERT_EQ(ob.z.size(), 3);
      ASSERT_EQ(ob.R.rows(), 3);
    }
  }
  EXPECT_GE(seen.size(), 380u);  // the lawnmower pass maps (nearly) everything
  const double mean_obs = total_obs / static_cast<double>(steps);
  EXPECT_GT(mean_obs, 10.0);  // ~15 requested; fewer near the borders
  EXPECT_LT(mean_obs, 18.0);
  EXPECT_NEAR(w.side(), std::sqrt(400 / o.density), 1e-9);
}

TEST(SeifScaleWorld, BenchmarkToolWritesRowsAndSkipsAboveBounds) {
  const std::string dir = dvslam::test::scratch_dir("bench-estimators");
  const std::string out = dir + "/scale.json";
  const std::string cmd = dvslam::test::bin("dvslam-bench-estimators") +
                          " --landmarks 60,120 --filters seif,eif,seif:max_active=5 --steps 20 --max-landmarks eif=100"
                          " --out " +
                          out + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(out);
  const auto rows = nlohmann::json::parse(in);
  ASSERT_EQ(rows.size(), 6u);
  int skipped = 0;
  for (const auto& r : rows) {
    ASSERT_TRUE(r.contains("filter") && r.contains("landmarks"));
    if (r.value("skipped", false)) {
      ++skipped;
      EXPECT_EQ(r["filter"], "eif");
      EXPECT_EQ(r["landmarks"], 120);
      continue;
    }
    for (const char* k : {"step_us_median", "step_us_p99", "rss_mb", "rmse_position"}) {
      ASSERT_TRUE(r.contains(k) && r[k].is_number()) << k;
      EXPECT_GT(r[k].get<double>(), 0.0) << k;
    }
    EXPECT_EQ(r["steps_timed"], 20);
    EXPECT_LT(r["rmse_position"].get<double>(), 1.0);
    EXPECT_GT(r["landmarks_in_state"].get<int>(), 40);
    if (r["filter"] == "seif:max_active=5") {
      EXPECT_EQ(r["seif"]["max_active"], 5);
    }
  }
  EXPECT_EQ(skipped, 1);
  // Bad arguments are reported, not crashed on.
  EXPECT_NE(
      std::system(
          (dvslam::test::bin("dvslam-bench-estimators") + " --filters nope --out " + out + " 2>/dev/null").c_str()),
      0);
  EXPECT_NE(std::system((dvslam::test::bin("dvslam-bench-estimators") + " --filters seif:max_active=0 --out " + out +
                         " 2>/dev/null")
                            .c_str()),
            0);
}
