// dvslam-mrpt-peer: runs MRPT's EKF-SLAM (mrpt::slam::CRangeBearingKFSLAM2D, Debian libmrpt-slam-dev)
// on the MRCLAM robots with exactly the input our filters get (the same reader, the same odometry
// integration between measurement frames, the same start pose), and puts its RMSE against Vicon beside
// ours, evaluated at the same instants (the measurement frames, where MRPT produces an estimate).
//
// MRPT runs twice: with its default options, and "tuned" with the measurement and odometry noise our
// filters assume. Built only when MRPT is installed (optional dependency, see bench/CMakeLists.txt).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CActionRobotMovement2D.h>
#include <mrpt/obs/CObservationBearingRange.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/poses/CPosePDFGaussian.h>
#include <mrpt/slam/CRangeBearingKFSLAM2D.h>
#include <mrpt/system/datetime.h>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/mrclam_sequence.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/report.hpp"

using namespace dvslam;

namespace {

struct MrptConfig {
  std::string name;
  bool tuned{false};
  /// Diagnostic: MRPT skips the prediction while its map is empty, so any motion before the first
  /// landmark reading is lost; start it at the dead-reckoned pose of the first frame instead.
  bool dead_reckon_to_first_frame{false};
  /// Diagnostic (uses the truth, never for our filters): drop readings whose bearing is more than
  /// 0.5 rad off the surveyed landmark as seen from Vicon (false ids / reflections), since MRPT does
  /// not gate readings that carry an id.
  bool drop_outliers_with_truth{false};
};

/// Integrates the held controls over (t_from, t_to] with the Euler unicycle model (§2), as the filters do;
/// returns the increment in the frame of the pose at t_from. `ic`/`current` carry the control state.
core::Pose2 integrate(const estimation::Sequence& seq, std::size_t& ic, estimation::ControlSample& current, bool& have,
                      core::TimeNs t_from, core::TimeNs t_to) {
  double x = 0, y = 0, th = 0;
  core::TimeNs t = t_from;
  auto step = [&](core::TimeNs until) {
    if (have && until > t) {
      const double dt = core::to_seconds(until - t);
      x += dt * current.v * std::cos(th);
      y += dt * current.v * std::sin(th);
      th += dt * current.w;
    }
    if (until > t) t = until;
  };
  while (ic < seq.controls.size() && seq.controls[ic].t_ns <= t_to) {
    step(seq.controls[ic].t_ns);
    current = seq.controls[ic++];
    have = true;
  }
  step(t_to);
  return {x, y, th};
}

estimation::RunResult run_mrpt(const estimation::Sequence& seq, const MrptConfig& cfg, const datasets::MrclamSequenceOptions& noise) {
  mrpt::slam::CRangeBearingKFSLAM2D slam;
  slam.setVerbosityLevel(mrpt::system::LVL_ERROR);
  mrpt::obs::CActionRobotMovement2D::TMotionModelOptions motion;
  motion.modelSelection = mrpt::obs::CActionRobotMovement2D::mmGaussian;
  if (cfg.tuned) {
    // Our noise: a range σ at a typical 4 m reading (MRPT takes one σ for all readings), our bearing σ;
    // odometry σ per increment from our per-second densities (increments last ~0.25 s).
    slam.options.std_sensor_range = static_cast<float>(noise.sigma_range + noise.sigma_range_per_m * 4.0);
    slam.options.std_sensor_yaw = static_cast<float>(noise.sigma_bearing);
    motion.gaussianModel.a1 = noise.sigma_v_per_v;
    motion.gaussianModel.a2 = 0.0;
    motion.gaussianModel.a3 = noise.sigma_w_per_v;
    motion.gaussianModel.a4 = noise.sigma_w_per_w;
    motion.gaussianModel.minStdXY = noise.sigma_v * std::sqrt(0.25);
    motion.gaussianModel.minStdPHI = noise.sigma_w * std::sqrt(0.25);
  }
  estimation::RunResult out;
  out.filter = cfg.name;
  core::Pose2 start = seq.start_pose;
  std::size_t ic = 0;
  estimation::ControlSample current;
  bool have = false;
  core::TimeNs t = seq.t0_ns;
  integrate(seq, ic, current, have, t, t);  // controls at t0 set the velocities
  bool first = true;
  for (const auto& fr : seq.frames) {
    if (fr.t_ns < seq.t0_ns) continue;
    const core::Pose2 inc = integrate(seq, ic, current, have, t, fr.t_ns);
    t = fr.t_ns;
    if (first && cfg.dead_reckon_to_first_frame) start = start * inc;
    const bool skip_motion = first && cfg.dead_reckon_to_first_frame;
    first = false;
    auto act = std::make_shared<mrpt::obs::CActionRobotMovement2D>();
    act->computeFromOdometry(skip_motion ? mrpt::poses::CPose2D(0, 0, 0) : mrpt::poses::CPose2D(inc.x, inc.y, inc.theta), motion);
    act->timestamp = mrpt::Clock::fromDouble(core::to_seconds(fr.t_ns));
    auto actions = std::make_shared<mrpt::obs::CActionCollection>();
    actions->insert(*act);
    auto obs = std::make_shared<mrpt::obs::CObservationBearingRange>();
    obs->timestamp = act->timestamp;
    obs->fieldOfView_yaw = static_cast<float>(2.0 * M_PI);
    const auto gt = eval::interpolate_pose(seq.ground_truth, fr.t_ns, 0.5);
    for (const auto& o : fr.observations) {
      if (cfg.drop_outliers_with_truth && gt) {
        const auto lm = std::find_if(seq.landmarks.begin(), seq.landmarks.end(), [&](const auto& l) { return l.id == o.landmark_id; });
        if (lm != seq.landmarks.end()) {
          const double b = std::atan2(lm->position.y() - gt->y, lm->position.x() - gt->x) - gt->theta;
          if (std::abs(core::wrap_angle(o.z(1) - b)) > 0.5) continue;
        }
      }
      mrpt::obs::CObservationBearingRange::TMeasurement m;
      m.range = static_cast<float>(o.z(0));
      m.yaw = static_cast<float>(o.z(1));
      m.pitch = 0.0f;
      m.landmarkID = static_cast<int32_t>(o.landmark_id);
      obs->sensedData.push_back(m);
    }
    auto sf = std::make_shared<mrpt::obs::CSensoryFrame>();
    sf->insert(obs);
    const auto t0 = core::steady_now_ns();
    slam.processActionObservation(actions, sf);
    estimation::RunStep st;
    st.step_ns = core::steady_now_ns() - t0;
    mrpt::poses::CPosePDFGaussian p;
    slam.getCurrentRobotPose(p);
    // MRPT starts at (0, 0, 0): express its estimate in W through the (true) start pose.
    st.t_ns = fr.t_ns;
    st.had_frame = true;
    st.pose = start * core::Pose2(p.mean.x(), p.mean.y(), p.mean.phi());
    Eigen::Matrix3d P;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) P(i, j) = p.cov(i, j);
    Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
    T.topLeftCorner<2, 2>() = start.rotation();
    st.P = T * P * T.transpose();
    st.map_rmse = std::nan("");
    out.steps.push_back(std::move(st));
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dataset = "mrclam:../shared/data/mrclam/MRCLAM_Dataset6", out = "out/mrpt_peer";
  std::vector<std::string> robots{"all"};
  CLI::App app{
      "dvslam-mrpt-peer: MRPT's CRangeBearingKFSLAM2D (default and tuned options) beside our EKF/SVSF/ASVSF and dead\n"
      "reckoning on identical MRCLAM input; position RMSE against Vicon at the measurement instants.",
      "dvslam-mrpt-peer"};
  app.add_option("--dataset", dataset, "mrclam:PATH");
  app.add_option("--robot", robots, "robots 1..5 or all")->delimiter(',');
  app.add_option("--out", out, "output directory (mrpt_peer.json, mrpt_peer.md)");
  CLI11_PARSE(app, argc, argv);
  if (dataset.rfind("mrclam:", 0) != 0) {
    std::fprintf(stderr, "dvslam-mrpt-peer: --dataset must be mrclam:PATH\n");
    return 2;
  }
  const std::string path = dataset.substr(7);
  auto ds = datasets::read_mrclam_dataset(path);
  if (!ds.ok()) {
    std::fprintf(stderr, "dvslam-mrpt-peer: %s\n", ds.error().detail.c_str());
    return 2;
  }
  std::vector<int> ids;
  for (const auto& r : robots) {
    if (r == "all") {
      for (int i = 1; i <= 5; ++i) ids.push_back(i);
    } else {
      const int v = std::atoi(r.c_str());
      if (v < 1 || v > 5) {
        std::fprintf(stderr, "dvslam-mrpt-peer: --robot must be 1..5 or all\n");
        return 2;
      }
      ids.push_back(v);
    }
  }
  const datasets::MrclamSequenceOptions noise;  // the defaults our filters use
  estimation::FilterOptions common;
  common.gate_known_ids = true;
  auto model = std::make_shared<estimation::RangeBearingModel>(1e-3, noise.max_init_range);
  nlohmann::json rows = nlohmann::json::array();
  std::vector<eval::FilterSummary> md;
  eval::ErrorOptions frames;
  frames.frames_only = true;
  for (int robot : ids) {
    auto rd = datasets::read_mrclam_robot(*ds, robot);
    if (!rd.ok()) {
      std::fprintf(stderr, "dvslam-mrpt-peer: %s\n", rd.error().detail.c_str());
      return 2;
    }
    auto seq = datasets::mrclam_sequence(*ds, *rd, noise);
    if (!seq.ok()) {
      std::fprintf(stderr, "dvslam-mrpt-peer: %s\n", seq.error().detail.c_str());
      return 2;
    }
    auto add = [&](const std::string& name, const estimation::RunResult& res, double all_steps_rmse) {
      const auto es = eval::error_series(*seq, res, frames);
      const auto m = eval::run_metrics(*seq, res, es);
      eval::FilterSummary s;
      s.scenario = "mrclam";
      s.filter = name;
      s.runs = 1;
      s.rmse_x = m.rmse_x, s.rmse_y = m.rmse_y, s.rmse_theta = m.rmse_theta, s.rmse_position = m.rmse_position;
      s.rmse_map = m.rmse_map;
      s.anees = m.mean_nees / 3.0;
      s.ate_position_rmse = m.ate_position_rmse;
      s.step_time_us_median = m.step_time_us_median;
      s.dataset = "mrclam:" + std::filesystem::path(path).filename().string();
      s.robot = robot;
      s.extra["evaluated_at"] = "measurement frames";
      s.extra["samples"] = m.samples;
      if (std::isfinite(all_steps_rmse)) s.extra["rmse_position_all_steps"] = all_steps_rmse;
      std::fprintf(stderr, "robot %d %-18s rmse_position %.3f m  ate %.3f m  anees %.2f\n", robot, name.c_str(), m.rmse_position,
                   m.ate_position_rmse, s.anees);
      rows.push_back(eval::to_json(s));
      md.push_back(s);
    };
    for (const std::string kind : {"odometry", "ekf", "svsf", "asvsf"}) {
      auto f = estimation::make_filter(kind, model, common);
      const auto fr = eval::run_and_evaluate(*f, *seq);
      add(kind, fr.result, fr.metrics.rmse_position);
    }
    for (const MrptConfig& c : {MrptConfig{"mrpt-ekf-default", false, false, false}, MrptConfig{"mrpt-ekf-tuned", true, false, false},
                                MrptConfig{"mrpt-tuned+dr-start", true, true, false},
                                MrptConfig{"mrpt-tuned+dr-start+oracle-outlier-removal", true, true, true}})
      add(c.name, run_mrpt(*seq, c, noise), std::nan(""));
  }
  std::filesystem::create_directories(out);
  if (!eval::write_json(out + "/mrpt_peer.json", rows).ok() ||
      !eval::write_text(out + "/mrpt_peer.md", eval::comparison_markdown(md, "MRPT CRangeBearingKFSLAM2D vs dvslam on MRCLAM")).ok()) {
    std::fprintf(stderr, "dvslam-mrpt-peer: cannot write to %s\n", out.c_str());
    return 2;
  }
  std::fprintf(stderr, "[dvslam-mrpt-peer] wrote %s/mrpt_peer.json and mrpt_peer.md\n", out.c_str());
  return 0;
}
