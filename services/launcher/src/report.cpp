#include "dvslam/launcher/report.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "dvslam/eval/figures.hpp"
#include "dvslam/eval/plot.hpp"

namespace dvslam::launcher {

namespace {
nlohmann::json num(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
}  // namespace

std::string summary_json(const RunSummary& s, const std::vector<ServiceReport>& services) {
  nlohmann::json j;
  j["estimators"] = nlohmann::json::array();
  for (const auto& e : s.estimators) {
    j["estimators"].push_back({{"filter", e.filter},
                               {"rmse_position", num(e.rmse_position)},
                               {"rmse_theta", num(e.rmse_theta)},
                               {"poses", e.poses},
                               {"poses_matched", e.matched},
                               {"final_error_m", num(e.final_error_m)},
                               {"landmarks", e.landmarks},
                               {"latency_ms_p50", num(e.latency_ms_p50)},
                               {"latency_ms_p99", num(e.latency_ms_p99)},
                               {"anees_pose", num(e.anees_pose)},
                               {"nees_in_95", num(e.nees_in_95)},
                               {"anis", num(e.anis)},
                               {"tracking",
                                {{"relocalizations", e.relocalizations},
                                 {"lost", e.lost},
                                 {"time_to_relocalize_s", num(e.time_to_relocalize_s)},
                                 {"error_at_relocalization_m", num(e.error_at_relocalization_m)}}}});
    if (e.has_trajectory_metrics) {
      // The camera trajectory's metrics under the offline runner's names (metrics.json of dvslam-sim);
      // ms_per_frame_p50 is here the capture → pose latency (the estimator and front-end run in
      // separate processes).
      auto& r = j["estimators"].back();
      r["ate_rmse_m"] = num(e.ate_rmse_m);
      r["ate_se3_rmse_m"] = num(e.ate_se3_rmse_m);
      r["rpe_trans_pct"] = num(e.rpe_trans_pct);
      r["rpe_rot_deg_m"] = num(e.rpe_rot_deg_m);
      r["final_err_pct"] = num(e.final_err_pct);
      r["ms_per_frame_p50"] = num(e.latency_ms_p50);
    }
  }
  j["frames_published"] = s.frames_published;
  j["frames_processed"] = s.frames_processed;
  j["ground_truth_poses"] = s.ground_truth_poses;
  j["latency_ms_p50"] = num(s.latency_ms_p50);
  j["latency_ms_p99"] = num(s.latency_ms_p99);
  j["hops"] = {{"capture_to_features_ms_p50", num(s.frontend_hop_ms_p50)},
               {"capture_to_features_ms_p99", num(s.frontend_hop_ms_p99)},
               {"features_to_pose_ms_p50", num(s.estimator_hop_ms_p50)},
               {"features_to_pose_ms_p99", num(s.estimator_hop_ms_p99)}};
  j["status"] = nlohmann::json::object();
  for (const auto& [name, st] : s.statuses) {
    nlohmann::json c = nlohmann::json::object();
    for (const auto& [k, v] : st.counters) c[k] = v;
    j["status"][name] = {{"received", st.received}, {"processed", st.processed}, {"dropped", st.dropped}, {"rejected", st.rejected},
                         {"counters", c}};
  }
  j["services"] = nlohmann::json::array();
  for (const auto& r : services) {
    j["services"].push_back({{"name", r.name},
                             {"pid", r.pid},
                             {"cpu_s", r.cpu_s},
                             {"max_rss_mb", r.max_rss_mb},
                             {"restarts", r.restarts},
                             {"exit_code", r.last_exit_code}});
  }
  return j.dump(2);
}

core::Status write_trajectory_plot(const std::string& path, const Evaluator& evaluator, const std::vector<std::string>& filters) {
  // Left: top view of the ground truth, each estimator's trajectory and its map; right: position
  // error over time per estimator (matched by stamp, as the RMSE is computed).
  eval::Axes top;
  top.title = "trajectories and maps (top view)";
  top.xlabel = "x [m]";
  top.ylabel = "y [m]";
  top.equal_aspect = true;
  eval::Axes err;
  err.title = "position error";
  err.xlabel = "t [s]";
  err.ylabel = "error [m]";
  const auto gt = evaluator.ground_truth();
  std::map<core::TimeNs, Eigen::Vector2d> gt_at;
  eval::Series g;
  g.label = "ground truth";
  for (const auto& p : gt) {
    g.x.push_back(p.x);
    g.y.push_back(p.y);
    gt_at[p.stamp_ns] = Eigen::Vector2d(p.x, p.y);
  }
  const core::TimeNs t0 = gt.empty() ? 0 : gt.front().stamp_ns;
  int colour = 1;
  for (const auto& f : filters) {
    eval::Series lm;
    lm.style = eval::Series::Style::kMarkers;
    lm.label = f + " map";
    for (const auto& l : evaluator.map(f)) {
      lm.x.push_back(l.position.x());
      lm.y.push_back(l.position.y());
    }
    lm.color = eval::palette(colour);
    lm.marker_size = 3;
    eval::Series tr, e;
    tr.label = f;
    e.label = f;
    tr.color = e.color = eval::palette(colour);
    for (const auto& p : evaluator.poses(f)) {
      tr.x.push_back(p.x);
      tr.y.push_back(p.y);
      if (auto it = gt_at.find(p.stamp_ns); it != gt_at.end()) {
        e.x.push_back(core::to_seconds(p.stamp_ns - t0));
        e.y.push_back((Eigen::Vector2d(p.x, p.y) - it->second).norm());
      }
    }
    if (!lm.x.empty()) top.series.push_back(std::move(lm));
    top.series.push_back(std::move(tr));
    err.series.push_back(std::move(e));
    ++colour;
  }
  g.color = eval::palette(0);
  top.series.push_back(std::move(g));
  return eval::save_png(path, eval::render_grid({top, err}, 2, cv::Size(800, 700), "dvslam: estimators against the ground truth"));
}

core::Status write_consistency_plot(const std::string& path, const Evaluator& evaluator, const std::vector<std::string>& filters) {
  std::map<core::TimeNs, PoseRecord> gt;
  for (const auto& p : evaluator.ground_truth()) gt[p.stamp_ns] = p;
  if (gt.empty()) return core::make_error("plot", "no ground truth");
  const core::TimeNs t0 = gt.begin()->first;
  std::vector<eval::ErrorEnvelope> env;
  for (const auto& f : filters) {
    eval::ErrorEnvelope e;
    e.name = f;
    std::map<core::TimeNs, PoseRecord> latest;  // the last pose per stamp, as the metrics use
    for (const auto& p : evaluator.poses(f)) latest[p.stamp_ns] = p;
    for (const auto& [stamp, p] : latest) {
      const auto it = gt.find(stamp);
      if (it == gt.end()) continue;
      e.t_s.push_back(core::to_seconds(stamp - t0));
      e.ex.push_back(p.x - it->second.x);
      e.ey.push_back(p.y - it->second.y);
      e.etheta.push_back(core::wrap_angle(p.theta - it->second.theta));
      e.sx.push_back(std::sqrt(std::max(0.0, p.var_x)));
      e.sy.push_back(std::sqrt(std::max(0.0, p.var_y)));
      e.stheta.push_back(std::sqrt(std::max(0.0, p.var_theta)));
    }
    env.push_back(std::move(e));
  }
  return eval::plot_error_envelopes(path, env, "dvslam: each estimator's error inside its own +-3 sigma?");
}

void write_run_outputs(const std::string& dir, const RunSummary& s, const std::vector<ServiceReport>& services,
                       const Evaluator& evaluator) {
  std::ofstream(dir + "/summary.json") << summary_json(s, services) << "\n";
  evaluator.write_csvs(dir);
  for (const auto& [name, poses] : evaluator.camera_trajectories()) {  // KITTI's trajectory format
    std::ofstream f(dir + "/trajectory_" + name + ".txt");
    f << std::setprecision(9) << std::scientific;
    for (const auto& T : poses) {
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) f << (r == 0 && c == 0 ? "" : " ") << T.matrix()(r, c);
      f << "\n";
    }
  }
  std::vector<std::string> filters;
  for (const auto& e : s.estimators) filters.push_back(e.filter);
  if (!evaluator.ground_truth().empty()) {
    if (auto st = write_trajectory_plot(dir + "/trajectory.png", evaluator, filters); !st)
      std::fprintf(stderr, "[launcher] cannot write %s/trajectory.png: %s\n", dir.c_str(), st.error().detail.c_str());
    if (auto st = write_consistency_plot(dir + "/consistency.png", evaluator, filters); !st)
      std::fprintf(stderr, "[launcher] cannot write %s/consistency.png: %s\n", dir.c_str(), st.error().detail.c_str());
  }
}

std::string summary_table(const RunSummary& s, const std::vector<ServiceReport>& services) {
  std::ostringstream t;
  t << std::fixed;
  t << "\n  estimator   rmse_pos [m]  rmse_theta [rad]  poses  landmarks  latency p50/p99 [ms]  ANEES (3)  in 95 %\n";
  for (const auto& e : s.estimators) {
    t << "  " << std::left << std::setw(10) << e.filter << std::right << std::setprecision(3) << std::setw(14) << e.rmse_position
      << std::setw(18) << e.rmse_theta << std::setw(7) << e.poses << std::setw(11) << e.landmarks << std::setprecision(1)
      << std::setw(12) << e.latency_ms_p50 << " / " << e.latency_ms_p99 << std::setw(11) << e.anees_pose << std::setprecision(0)
      << std::setw(8) << 100.0 * e.nees_in_95 << " %\n";
  }
  bool camera_metrics = false;
  for (const auto& e : s.estimators) camera_metrics = camera_metrics || e.has_trajectory_metrics;
  if (camera_metrics) {
    t << "\n  camera trajectory  ATE [m]  ATE SE(3) [m]  RPE [%]  RPE [deg/m]  final [%]\n";
    for (const auto& e : s.estimators) {
      if (!e.has_trajectory_metrics) continue;
      t << "  " << std::left << std::setw(16) << e.filter << std::right << std::setprecision(3) << std::setw(9) << e.ate_rmse_m
        << std::setw(15) << e.ate_se3_rmse_m << std::setprecision(2) << std::setw(9) << e.rpe_trans_pct << std::setprecision(4)
        << std::setw(13) << e.rpe_rot_deg_m << std::setprecision(2) << std::setw(11) << e.final_err_pct << "\n";
    }
  }
  t << "\n  frames published " << s.frames_published << ", processed " << s.frames_processed << "; capture -> pose latency p50 "
    << std::setprecision(1) << s.latency_ms_p50 << " ms, p99 " << s.latency_ms_p99 << " ms\n"
    << "  per hop p50/p99: capture -> features " << s.frontend_hop_ms_p50 << " / " << s.frontend_hop_ms_p99
    << " ms, features -> pose " << s.estimator_hop_ms_p50 << " / " << s.estimator_hop_ms_p99 << " ms\n\n";
  t << "  service              pid    cpu [s]  max rss [MB]  restarts  exit\n";
  for (const auto& r : services) {
    t << "  " << std::left << std::setw(18) << r.name << std::right << std::setw(7) << r.pid << std::setprecision(1) << std::setw(11)
      << r.cpu_s << std::setw(14) << r.max_rss_mb << std::setw(10) << r.restarts << std::setw(6) << r.last_exit_code << "\n";
  }
  return t.str();
}

}  // namespace dvslam::launcher
