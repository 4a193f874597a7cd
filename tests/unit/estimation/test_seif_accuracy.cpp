// Accuracy of the information-form filters (label: accuracy): on the paper's simulation the EIF equals
// the EKF and the SEIF stays within 1.3 × the EKF's position RMSE; on MRCLAM dataset 6 the SEIF (with
// and without sparsification at work) beats dead reckoning on every robot. The issue-4 figures come from
// the 50-run dvslam-sim evaluation; this test runs a few seeds with the same code path.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <string>

#include "dvslam/datasets/mrclam_sequence.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/sim/paper_scenario.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(SeifAccuracy, PaperScenarioSeifWithinBoundOfEkfAndEifEqualsEkf) {
  auto model = std::make_shared<estimation::StereoPointModel>();
  std::map<std::string, eval::MonteCarlo> mc;
  for (int s = 1; s <= 4; ++s) {
    const auto run = sim::generate_paper_run(sim::PaperScenarioOptions::named("paper"), static_cast<std::uint64_t>(s));
    for (const char* k : {"ekf", "eif", "seif"}) {
      // The EIF is the information form of the standard EKF (Jacobians at the latest estimate; the
      // covariance filters' first-estimate Jacobians are not in the information forms).
      estimation::FilterOptions common;
      common.first_estimate_jacobians = false;
      auto f = estimation::make_filter(k, model, common);
      estimation::RunOptions ro;
      ro.keep_diagnostics = false;
      const auto fr = eval::run_and_evaluate(*f, run.sequence, {}, ro);
      mc[k].add(fr.metrics, fr.errors);
    }
  }
  std::map<std::string, eval::FilterSummary> r;
  for (auto& [k, m] : mc) {
    r[k] = m.summary("paper", k);
    std::printf("paper %-5s rmse_position %.4f rmse_map %.4f anees %.2f\n", k.c_str(), r[k].rmse_position,
                r[k].rmse_map, r[k].anees);
  }
  EXPECT_NEAR(r["eif"].rmse_position, r["ekf"].rmse_position, 1e-9);
  EXPECT_NEAR(r["eif"].rmse_map, r["ekf"].rmse_map, 1e-9);
  // Over the 50 runs of `dvslam-sim --scenario paper --filter all --runs 50`: EKF 0.069 m, SEIF with
  // the defaults (PR's sparsification, max_active 30) 0.068 m (0.99 ×); the ESEIF at max_active 20
  // 0.076 m (1.11 ×); PR at max_active 15 0.072 m.
  EXPECT_LT(r["seif"].rmse_position, 1.3 * r["ekf"].rmse_position);
  EXPECT_LT(r["seif"].rmse_map, 1.5 * r["ekf"].rmse_map);
  // PR's sparsification (table 12.4) at max_active 15 made the SEIF overconfident: ANEES per dof 4.2
  // over 50 runs (3.4 on seeds 1-4), against 0.9 for the EKF. At 30 (the default) it is 0.96; the
  // ESEIF (marginalize the pose, relocalize it) 1.01 at 20 (issue 18: ≤ 2).
  EXPECT_GT(r["seif"].anees, 0.3);
  EXPECT_LT(r["seif"].anees, 2.0);
}

TEST(SeifAccuracy, MrclamDataset6SeifBeatsDeadReckoningOnEveryRobot) {
  const auto ds = datasets::read_mrclam_dataset(test::data_path("mrclam/MRCLAM_Dataset6"));
  ASSERT_TRUE(ds.ok()) << ds.error().detail;
  const datasets::MrclamSequenceOptions noise;
  auto model = std::make_shared<estimation::RangeBearingModel>(1e-3, noise.max_init_range);
  estimation::FilterOptions common;
  common.gate_known_ids = true;  // as dvslam-sim does on MRCLAM
  for (int robot = 1; robot <= 5; ++robot) {
    const auto rd = datasets::read_mrclam_robot(*ds, robot);
    ASSERT_TRUE(rd.ok());
    const auto seq = datasets::mrclam_sequence(*ds, *rd, noise);
    ASSERT_TRUE(seq.ok());
    std::map<std::string, double> rmse;
    // "seif" (A = 30 ≥ the 15 landmarks: no sparsification) and A = 5 with PR's sparsification (at
    // work every step; the ESEIF relocalizes every step there and is worse than dead reckoning on
    // robot 4: see SeifOptions::relocation_landmarks).
    for (const std::string k : {"odometry", "seif", "seif-a5"}) {
      auto node = core::ConfigNode::from_string(k == "seif-a5" ? "{max_active: 5, sparsification: pr}\n" : "{}");
      auto f = estimation::make_filter(k == "seif-a5" ? "seif" : k, model, common, &node);
      estimation::RunOptions ro;
      ro.keep_diagnostics = false;
      ro.map_error_every = 0;
      rmse[k] = eval::run_and_evaluate(*f, *seq, {}, ro).metrics.rmse_position;
      std::printf("mrclam robot %d %-8s rmse_position %.3f\n", robot, k.c_str(), rmse[k]);
    }
    // Measured (position RMSE vs Vicon, m, robots 1-5, issue 18's noise floors): odometry 2.63 2.97 4.17
    // 1.83 1.77; seif 0.34 0.29 0.23 0.84 0.77; seif A = 5: 0.25 0.75 0.19 0.53 0.74.
    EXPECT_LT(rmse["seif"], 0.8 * rmse["odometry"]) << "robot " << robot;
    EXPECT_LT(rmse["seif-a5"], 0.8 * rmse["odometry"]) << "robot " << robot;
  }
}
