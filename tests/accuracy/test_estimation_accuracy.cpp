// Accuracy of the covariance-form filters on the paper's simulation (a few seeds) and on MRCLAM
// dataset 6 (all robots). The thresholds pin the results measured when this test was written (see
// the comments) with a margin, so a regression in any filter fails here.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "dvslam/datasets/mrclam_sequence.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/sim/paper_scenario.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {

const std::vector<std::string> kFilters = {"odometry", "ekf", "svsf", "asvsf"};

/// Mean position RMSE (and ANEES) per filter over seeds 1..n of a scenario.
std::map<std::string, eval::FilterSummary> monte_carlo(const std::string& scenario, int n) {
  std::map<std::string, eval::MonteCarlo> mc;
  auto model = std::make_shared<estimation::StereoPointModel>();
  for (int s = 1; s <= n; ++s) {
    const auto run = sim::generate_paper_run(sim::PaperScenarioOptions::named(scenario), static_cast<std::uint64_t>(s));
    for (const auto& k : kFilters) {
      auto f = estimation::make_filter(k, model);
      estimation::RunOptions ro;
      ro.keep_diagnostics = false;
      const auto fr = eval::run_and_evaluate(*f, run.sequence, {}, ro);
      mc[k].add(fr.metrics, fr.errors);
    }
  }
  std::map<std::string, eval::FilterSummary> out;
  for (auto& [k, m] : mc) out[k] = m.summary(scenario, k);
  return out;
}

}  // namespace

TEST(EstimationAccuracy, PaperScenario) {
  const auto r = monte_carlo("paper", 4);
  const double odo = r.at("odometry").rmse_position;
  for (const auto& [k, s] : r) std::printf("paper %-8s rmse_position %.4f  ratio %.3f  anees %.2f\n", k.c_str(), s.rmse_position, s.rmse_position / odo, s.anees);
  // Measured (seeds 1-4): odometry ≈ 1.1 m; EKF ≈ 0.06 m; ASVSF ≈ 0.2 m; SVSF ≈ 0.25 m.
  EXPECT_GT(odo, 0.6);
  EXPECT_LT(r.at("ekf").rmse_position, 0.10);
  EXPECT_LT(r.at("ekf").rmse_position, 0.12 * odo);
  EXPECT_LT(r.at("asvsf").rmse_position, 0.25 * odo);
  EXPECT_LT(r.at("svsf").rmse_position, 0.30 * odo);
  EXPECT_LT(r.at("ekf").rmse_map, 0.12);
  // The EKF is consistent on the matched-noise scenario over two laps (ANEES per dof near 1).
  EXPECT_GT(r.at("ekf").anees, 0.4);
  EXPECT_LT(r.at("ekf").anees, 1.6);
}

TEST(EstimationAccuracy, PaperMismatchScenario) {
  const auto r = monte_carlo("paper-mismatch", 4);
  for (const auto& [k, s] : r) std::printf("paper-mismatch %-8s rmse_position %.4f anees %.2f\n", k.c_str(), s.rmse_position, s.anees);
  const double odo = r.at("odometry").rmse_position;
  // Measured (seeds 1-4): odometry ≈ 4.5 m, EKF ≈ 0.22 m, ASVSF ≈ 0.9 m, SVSF ≈ 3-4 m.
  EXPECT_LT(r.at("ekf").rmse_position, 0.4);
  EXPECT_LT(r.at("asvsf").rmse_position, 0.5 * odo);
  // With noise it does not model, the EKF becomes overconfident.
  EXPECT_GT(r.at("ekf").anees, 3.0);
}

TEST(EstimationAccuracy, MrclamDataset6EveryFilterBeatsDeadReckoning) {
  const auto ds = datasets::read_mrclam_dataset(test::data_path("mrclam/MRCLAM_Dataset6"));
  ASSERT_TRUE(ds.ok()) << ds.error().detail;
  const datasets::MrclamSequenceOptions noise;
  auto model = std::make_shared<estimation::RangeBearingModel>(1e-3, noise.max_init_range);
  estimation::FilterOptions common;
  common.gate_known_ids = true;
  // Measured with the defaults (position RMSE vs Vicon, m): EKF 0.30 0.37 0.21 0.45 0.44 (before
  // first-estimate Jacobians and the odometry noise floors of issue 18: 0.47 0.31 0.17 0.88 0.51).
  const double ekf_max[] = {0.65, 0.45, 0.30, 1.15, 0.70};
  for (int robot = 1; robot <= 5; ++robot) {
    const auto rd = datasets::read_mrclam_robot(*ds, robot);
    ASSERT_TRUE(rd.ok());
    const auto seq = datasets::mrclam_sequence(*ds, *rd, noise);
    ASSERT_TRUE(seq.ok());
    std::map<std::string, double> rmse, anees;
    for (const auto& k : kFilters) {
      auto f = estimation::make_filter(k, model, common);
      estimation::RunOptions ro;
      ro.keep_diagnostics = false;
      ro.map_error_every = 0;
      const auto fr = eval::run_and_evaluate(*f, *seq, {}, ro);
      eval::MonteCarlo mc;
      mc.add(fr.metrics, fr.errors);
      rmse[k] = fr.metrics.rmse_position;
      anees[k] = 3.0 * mc.summary("mrclam", k).anees;  // pose NEES, 3 dof
      std::printf("mrclam robot %d %-8s rmse_position %.3f anees_pose %.2f\n", robot, k.c_str(), rmse[k], anees[k]);
    }
    for (const auto& k : {"ekf", "svsf", "asvsf"}) EXPECT_LT(rmse[k], 0.6 * rmse["odometry"]) << "robot " << robot << " " << k;
    EXPECT_LT(rmse["ekf"], ekf_max[robot - 1]) << "robot " << robot;
    // Issue 18: the EKF's pose NEES within [0.5, 6] on every robot (measured 2.2 2.4 1.5 3.0 2.1; with
    // the former odometry noise 4.6 5.0 2.9 8.9 4.6, and 7.7 6.0 3.0 38.4 12.7 without FEJ).
    EXPECT_GE(anees["ekf"], 0.5) << "robot " << robot;
    EXPECT_LE(anees["ekf"], 6.0) << "robot " << robot;
  }
}

TEST(EstimationAccuracy, DvslamSimWritesTheSpecifiedOutputs) {
  const auto out = test::scratch_dir("dvslam-sim");
  const std::string cmd = test::bin("dvslam-sim") + " --scenario paper --runs 2 --seed 5 --out " + out + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  for (const char* f : {"metrics.json", "comparison.md", "trajectory.csv", "trajectory.png", "rmse.png", "psi.png", "nees.png"})
    EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
  const auto j = nlohmann::json::parse(std::ifstream(out + "/metrics.json"));
  ASSERT_TRUE(j.is_array());
  // The default --filter all: odometry and every registered filter kind.
  ASSERT_EQ(j.size(), estimation::builtin_filters().kinds().size());
  for (const auto& row : j) {
    for (const char* k : {"scenario", "filter", "runs", "rmse_x", "rmse_y", "rmse_theta", "rmse_position", "rmse_map", "anees",
                          "step_time_us_median", "anees_pose", "nees_in_95", "anis"})
      EXPECT_TRUE(row.contains(k)) << k;
    EXPECT_EQ(row["runs"], 2);
    EXPECT_EQ(row["scenario"], "paper");
  }
  // Export → --from runs on identical input: the same EKF result as the in-memory run of seed 5.
  const auto exp = out + "/export";
  ASSERT_EQ(std::system((test::bin("dvslam-sim") + " --scenario paper --seed 5 --export " + exp + " 2>/dev/null").c_str()), 0);
  const auto from = out + "/from";
  ASSERT_EQ(std::system((test::bin("dvslam-sim") + " --from " + exp + " --filter ekf --no-plots --out " + from + " 2>/dev/null").c_str()), 0);
  const auto one = out + "/one";
  ASSERT_EQ(std::system((test::bin("dvslam-sim") + " --scenario paper --seed 5 --runs 1 --filter ekf --no-plots --out " + one + " 2>/dev/null").c_str()), 0);
  const auto a = nlohmann::json::parse(std::ifstream(from + "/metrics.json"));
  const auto b = nlohmann::json::parse(std::ifstream(one + "/metrics.json"));
  EXPECT_DOUBLE_EQ(a[0]["rmse_position"].get<double>(), b[0]["rmse_position"].get<double>());
  // Bad arguments are reported, not crashed on.
  EXPECT_NE(std::system((test::bin("dvslam-sim") + " --filter nope --out " + out + "/x > /dev/null 2>&1").c_str()), 0);
  EXPECT_NE(std::system((test::bin("dvslam-sim") + " --from /nonexistent --out " + out + "/x > /dev/null 2>&1").c_str()), 0);
}
