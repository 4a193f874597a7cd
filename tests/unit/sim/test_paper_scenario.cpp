#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "dvslam/sim/paper_io.hpp"
#include "dvslam/sim/paper_scenario.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::sim;

TEST(PaperScenario, GeometryAndDeterminism) {
  const auto o = PaperScenarioOptions::paper();
  const PaperRun a = generate_paper_run(o, 7), b = generate_paper_run(o, 7), c = generate_paper_run(o, 8);
  const auto& s = a.sequence;
  ASSERT_EQ(s.landmarks.size(), 60u);
  for (const auto& l : s.landmarks) {
    EXPECT_GE(l.position.x(), 0.0);
    EXPECT_LE(l.position.x(), 16.0);
    EXPECT_GE(l.position.y(), 0.0);
    EXPECT_LE(l.position.y(), 14.0);
  }
  // Same seed, same run; another seed, another run.
  ASSERT_EQ(s.controls.size(), b.sequence.controls.size());
  for (std::size_t k = 0; k < s.controls.size(); ++k) EXPECT_EQ(s.controls[k].v, b.sequence.controls[k].v);
  EXPECT_NE(s.controls[5].v, c.sequence.controls[5].v);
  // Anticlockwise: the signed area swept by the true path is positive; it stays in the area.
  double area = 0.0;
  const Eigen::Vector2d ctr(8, 7);
  for (std::size_t k = 1; k < s.ground_truth.size(); ++k) {
    const Eigen::Vector2d p = s.ground_truth[k - 1].pose.translation() - ctr, q = s.ground_truth[k].pose.translation() - ctr;
    area += 0.5 * (p.x() * q.y() - p.y() * q.x());
    EXPECT_GT(s.ground_truth[k].pose.x, 0.0);
    EXPECT_LT(s.ground_truth[k].pose.x, 16.0);
  }
  EXPECT_GT(area, 2 * 20.0);  // two laps of more than 20 m²
  // Every observation is inside the sensor's range and field of view (noise aside).
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    const auto& gt = s.ground_truth[k + 1];
    ASSERT_EQ(s.frames[k].t_ns, gt.t_ns);
    for (const auto& obs : s.frames[k].observations) {
      const auto& lm = s.landmarks[obs.landmark_id - 1];
      const Eigen::Vector2d d = gt.pose.rotation().transpose() * (lm.position.head<2>() - gt.pose.translation());
      EXPECT_LE(d.norm(), o.max_range + 1e-9);
      EXPECT_LE(std::abs(std::atan2(d.y(), d.x())), 0.5 * o.fov_deg * M_PI / 180 + 1e-9);
      EXPECT_LT((Eigen::Vector3d(obs.z) - Eigen::Vector3d(d.x(), d.y(), lm.position.z())).norm(), 6 * 0.1 * std::sqrt(3.0));
      ++n;
    }
  }
  EXPECT_GT(n, 3 * s.frames.size());  // several landmarks in view on average
}

TEST(PaperScenario, MismatchDepartsFromTheModel) {
  auto o = PaperScenarioOptions::paper_mismatch();
  const PaperRun r = generate_paper_run(o, 3);
  // Measurement errors: heavier than the assumed σ (3× with t tails) and some gross outliers.
  double s2 = 0.0;
  int n = 0, gross = 0;
  const auto& s = r.sequence;
  for (std::size_t k = 0; k < s.frames.size(); ++k) {
    const auto& gt = s.ground_truth[k + 1];
    for (const auto& obs : s.frames[k].observations) {
      const auto& lm = s.landmarks[obs.landmark_id - 1];
      const Eigen::Vector2d d = gt.pose.rotation().transpose() * (lm.position.head<2>() - gt.pose.translation());
      const double e = obs.z(0) - d.x();
      if (std::abs(e) > 1.5) ++gross;
      else s2 += e * e, ++n;
    }
  }
  EXPECT_GT(std::sqrt(s2 / n), 2.0 * 0.1);
  EXPECT_GT(gross, 0);
  EXPECT_EQ(r.assumed_noise.sigma_z.x(), 0.1);  // the filters still assume the nominal σ
  EXPECT_THROW(PaperScenarioOptions::named("nope"), std::invalid_argument);
  auto node = core::ConfigNode::from_string("num_landmarks: 10\nnoise:\n  sigma_z: [0.1, 0.2]\n");
  PaperScenarioOptions p;
  EXPECT_THROW(p.load(node), core::ConfigError);
  // A relation between fields, read from a file: the error names the file and the key.
  auto rel = core::ConfigNode::from_string("landmark_z_min: 3\nlandmark_z_max: 1\n", "scenario.yaml");
  PaperScenarioOptions q;
  try {
    q.load(rel);
    ADD_FAILURE() << "landmark_z_max < landmark_z_min accepted";
  } catch (const core::ConfigError& e) {
    EXPECT_EQ(e.file(), "scenario.yaml");
    EXPECT_EQ(e.key(), "landmark_z_max");
  }
  PaperScenarioOptions built;
  built.min_range = 100.0;
  EXPECT_THROW(built.validate(), core::ConfigError);
}

TEST(PaperIo, RoundTripIsExact) {
  const PaperRun r = generate_paper_run(PaperScenarioOptions::paper(), 4);
  ExportedScenario e{r.sequence, r.assumed_noise, 0.1, "paper", 4};
  const auto dir = test::scratch_dir("paper-io");
  ASSERT_TRUE(export_scenario(dir, e).ok());
  const auto back = import_scenario(dir);
  ASSERT_TRUE(back.ok()) << back.error().detail;
  const auto& a = r.sequence;
  const auto& b = back->sequence;
  EXPECT_EQ(back->scenario, "paper");
  EXPECT_EQ(back->seed, 4u);
  ASSERT_EQ(a.controls.size(), b.controls.size());
  for (std::size_t k = 0; k < a.controls.size(); ++k) {
    EXPECT_EQ(a.controls[k].t_ns, b.controls[k].t_ns);
    EXPECT_EQ(a.controls[k].v, b.controls[k].v);
    EXPECT_EQ(a.controls[k].w, b.controls[k].w);
    EXPECT_NEAR((a.controls[k].M_density - b.controls[k].M_density).norm(), 0.0, 1e-18);
  }
  // Frames without observations are not written; all others come back identical.
  std::size_t j = 0;
  for (const auto& f : a.frames) {
    if (f.observations.empty()) continue;
    ASSERT_LT(j, b.frames.size());
    EXPECT_EQ(f.t_ns, b.frames[j].t_ns);
    ASSERT_EQ(f.observations.size(), b.frames[j].observations.size());
    for (std::size_t i = 0; i < f.observations.size(); ++i) {
      EXPECT_EQ(f.observations[i].landmark_id, b.frames[j].observations[i].landmark_id);
      EXPECT_EQ(Eigen::Vector3d(f.observations[i].z), Eigen::Vector3d(b.frames[j].observations[i].z));
      EXPECT_EQ(Eigen::Matrix3d(f.observations[i].R), Eigen::Matrix3d(b.frames[j].observations[i].R));
    }
    ++j;
  }
  EXPECT_EQ(j, b.frames.size());
  ASSERT_EQ(a.ground_truth.size(), b.ground_truth.size());
  EXPECT_EQ(a.ground_truth.back().pose.theta, b.ground_truth.back().pose.theta);
  ASSERT_EQ(a.landmarks.size(), b.landmarks.size());
  EXPECT_EQ(a.landmarks[7].position, b.landmarks[7].position);
  EXPECT_EQ(a.start_pose.x, b.start_pose.x);
  EXPECT_EQ(a.end_ns, b.end_ns);
}

TEST(PaperIo, CorruptFilesAreReportedWithFileAndLine) {
  const PaperRun r = generate_paper_run(PaperScenarioOptions::paper(), 4);
  ExportedScenario e{r.sequence, r.assumed_noise, 0.1, "paper", 4};
  const auto dir = test::scratch_dir("paper-io-corrupt");
  ASSERT_TRUE(export_scenario(dir, e).ok());
  auto corrupt = [&](const std::string& file, const std::string& text, bool append) {
    std::ofstream f(dir + "/" + file, append ? std::ios::app : std::ios::trunc);
    f << text;
  };
  // Each case on a fresh copy.
  struct Case {
    std::string file, text;
    bool append;
    std::string expect;
  };
  const Case cases[] = {
      {"controls.csv", "12,abc,0\n", true, "controls.csv:"},
      {"controls.csv", "1,0.5\n", true, "expected 3 fields"},
      {"controls.csv", "0,0.5,0.1\n", true, "increase"},
      {"observations.csv", "t,id,x,y,z\n", false, "header"},
      {"groundtruth.csv", "t_ns,x,y,theta\n", false, "no rows"},
      {"landmarks.csv", "id,x,y,z\n-3,1,2,3\n", false, "landmarks.csv:2"},
      {"noise.yaml", "sigma_v: [1\n", false, "noise.yaml"},
      {"noise.yaml", "sigma_v: -1\nsigma_w: 1\ncontrol_period_s: 0.1\nsigma_z: [1,1,1]\n", false, "> 0"},
  };
  for (const auto& c : cases) {
    ASSERT_TRUE(export_scenario(dir, e).ok());
    corrupt(c.file, c.text, c.append);
    const auto res = import_scenario(dir);
    ASSERT_FALSE(res.ok()) << c.file << " " << c.text;
    EXPECT_NE(res.error().detail.find(c.expect), std::string::npos) << res.error().detail;
  }
  std::filesystem::remove(dir + "/controls.csv");
  EXPECT_FALSE(import_scenario(dir).ok());
  EXPECT_FALSE(import_scenario("/nonexistent/dir").ok());
}
