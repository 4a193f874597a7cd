// Reports of an offline run: the paper scenario's files (common/eval) plus per-frame tables.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "dvslam/core/stats.hpp"
#include "dvslam/eval/figures.hpp"
#include "dvslam/eval/plot.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/offline/offline_run.hpp"

namespace dvslam::offline {
namespace {

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

eval::FilterRun as_filter_run(const FilterOutcome& o) { return eval::FilterRun{o.filter, o.run, o.errors, o.metrics}; }

/// Mean over the last n values.
double tail_mean(const std::vector<double>& v, std::size_t n) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  n = std::min(n, v.size());
  double s = 0;
  for (std::size_t i = v.size() - n; i < v.size(); ++i) s += v[i];
  return s / static_cast<double>(n);
}

}  // namespace

std::vector<eval::FilterSummary> summaries(const OfflineResult& res) {
  std::vector<double> fe_ms, render_ms, features, points, dynamic;
  for (const auto& f : res.frontend) {
    fe_ms.push_back(f.frontend_ms);
    render_ms.push_back(f.render_ms);
    features.push_back(static_cast<double>(f.features));
    points.push_back(static_cast<double>(f.points));
    dynamic.push_back(static_cast<double>(f.dynamic));
  }
  std::vector<eval::FilterSummary> rows;
  for (const auto& o : res.filters) {
    eval::MonteCarlo mc;
    mc.add(o.metrics, o.errors);
    eval::FilterSummary s = mc.summary(res.scenario, o.filter);
    std::vector<double> ms, trace;
    std::size_t loops = 0, converted_total = 0;
    for (const auto& r : o.frames) {
      ms.push_back(r.filter_ms);
      trace.push_back(r.pose_covariance_trace);
      loops += r.loop_observations;
    }
    (void)converted_total;
    s.extra["source"] = res.source;
    s.extra["mono"] = res.mono;
    s.extra["frames"] = o.frames.size();
    s.extra["landmarks"] = o.final_map.size();
    s.extra["landmarks_on_moving_objects"] = o.landmarks_on_moving_objects;
    s.extra["map_landmarks_matched"] = o.metrics.map_landmarks;
    s.extra["filter_ms_median"] = num(ms.empty() ? NAN : core::median(ms));
    s.extra["filter_ms_p90"] = num(ms.empty() ? NAN : core::percentile(ms, 0.9));
    s.extra["filter_ms_last_50_frames"] = num(tail_mean(ms, 50));
    s.extra["pose_covariance_trace_final"] = num(trace.empty() ? NAN : trace.back());
    s.extra["frontend_ms_median"] = num(fe_ms.empty() ? NAN : core::median(fe_ms));
    s.extra["render_ms_median"] = num(render_ms.empty() ? NAN : core::median(render_ms));
    s.extra["features_median"] = num(features.empty() ? NAN : core::median(features));
    s.extra["stereo_points_median"] = num(points.empty() ? NAN : core::median(points));
    s.extra["dynamic_median"] = num(dynamic.empty() ? NAN : core::median(dynamic));
    s.extra["place_matches"] = res.place_matches;
    s.extra["loop_observations"] = loops;
    s.extra["final_position_error"] =
        num(o.errors.epos.empty() ? NAN : o.errors.epos.back());
    s.extra["odometry"] = res.odometry;
    // The measurement consistency: mean NIS per update (χ² of dim z: 3 for stereo points, 2 for pixels).
    double nis = 0;
    std::size_t upd = 0;
    for (const auto& st : o.run.steps) {
      nis += st.nis_sum;
      upd += static_cast<std::size_t>(st.updates);
    }
    s.extra["anis"] = num(upd > 0 && nis > 0 ? nis / static_cast<double>(upd) : NAN);  // 0: no NIS computed
    s.extra["anis_expected"] = res.mono ? 2 : 3;
    s.extra["map_reactivated"] = o.counters.reactivated;
    s.extra["map_restarted"] = o.counters.restarted;
    std::vector<double> mn;
    for (const auto& r : o.frames)
      if (std::isfinite(r.motion_nees)) mn.push_back(r.motion_nees);
    if (!mn.empty()) {
      // The visual motion prior's own consistency (3 dof: 3 expected; 95 % of the frames below 7.81).
      double sum = 0;
      std::size_t in95 = 0;
      for (double x : mn) {
        sum += x;
        in95 += x <= 7.815;
      }
      s.extra["visual_motion_anees"] = num(sum / static_cast<double>(mn.size()));
      s.extra["visual_motion_nees_in_95"] = num(static_cast<double>(in95) / static_cast<double>(mn.size()));
    }
    std::size_t visual = 0, cv = 0, failed = 0;
    for (const auto& r : o.frames) {
      visual += r.motion == "visual";
      cv += r.motion == "constant_velocity";
    }
    failed = o.counters.visual_motion_failed;
    s.extra["frames_visual_motion"] = visual;
    s.extra["frames_constant_velocity"] = cv;
    s.extra["visual_motion_failed"] = failed;
    s.extra["visual_fallback"] = o.counters.visual_fallback;
    if (res.kitti) {
      // Time per frame: the front-end plus this filter (one core each, in this process).
      std::vector<double> per_frame;
      for (std::size_t i = 0; i < o.frames.size() && i < res.frontend.size(); ++i)
        per_frame.push_back(res.frontend[i].frontend_ms + o.frames[i].filter_ms);
      s.extra["ms_per_frame_p50"] = num(per_frame.empty() ? NAN : core::median(per_frame));
      s.extra["input_frames"] = res.input_frames;
      s.extra["frames_skipped"] = res.frames_skipped;
      s.extra["extrinsics"] = res.extrinsics;
      if (o.trajectory) {
        const auto& t = *o.trajectory;
        s.extra["ate_rmse_m"] = num(t.ate_rmse_m);
        s.extra["ate_se3_rmse_m"] = num(t.ate_se3_rmse_m);
        s.extra["rpe_trans_pct"] = num(t.rpe_trans_pct);
        s.extra["rpe_rot_deg_m"] = num(t.rpe_rot_deg_m);
        s.extra["rpe_segments"] = t.rpe_segments;
        s.extra["final_err_pct"] = num(t.final_err_pct);
        s.extra["final_err_m"] = num(t.final_err_m);
        s.extra["path_length_m"] = num(t.path_length_m);
      }
    }
    rows.push_back(std::move(s));
  }
  return rows;
}

namespace {

/// KITTI's trajectory format: one line per frame, 12 numbers (row-major 3×4 T_C0_Ck).
core::Status write_kitti_trajectory(const std::string& path, const std::vector<core::Isometry3>& poses) {
  std::ofstream f(path);
  if (!f) return core::make_error("io", "cannot write '" + path + "'");
  char buf[40];
  for (const auto& T : poses) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        std::snprintf(buf, sizeof buf, "%s%.9e", (r == 0 && c == 0) ? "" : " ", T.matrix()(r, c));
        f << buf;
      }
    f << "\n";
  }
  return f ? core::Status(core::Ok{}) : core::make_error("io", "write failed: '" + path + "'");
}

/// Top view (x right, z forward of the first camera) against the truth, and the error over distance.
core::Status plot_kitti(const OfflineResult& res, const std::string& dir, const std::string& title) {
  eval::Axes top;
  top.title = title + ": top view (first camera: x right, z forward)";
  top.xlabel = "x (m)";
  top.ylabel = "z (m)";
  top.equal_aspect = true;
  eval::Axes err;
  err.title = "position error over distance";
  err.xlabel = "distance along the ground truth (m)";
  err.ylabel = "error (m)";
  if (!res.truth_camera.empty()) {
    eval::Series g;
    g.label = "ground truth";
    g.thickness = 2;
    for (const auto& T : res.truth_camera) {
      g.x.push_back(T.translation().x());
      g.y.push_back(T.translation().z());
    }
    top.series.push_back(g);
  }
  for (const auto& o : res.filters) {
    eval::Series e;
    e.label = o.filter;
    e.color = eval::filter_color(o.filter);
    for (const auto& T : o.camera_poses) {
      e.x.push_back(T.translation().x());
      e.y.push_back(T.translation().z());
    }
    top.series.push_back(e);
    if (o.trajectory) {
      eval::Series d;
      d.label = o.filter;
      d.color = e.color;
      d.x = o.trajectory->distance_m;
      d.y = o.trajectory->error_m;
      err.series.push_back(d);
    }
  }
  if (auto st = eval::save_png(dir + "/kitti_top.png", eval::render_axes(top, cv::Size(900, 900))); !st) return st;
  if (!err.series.empty())
    if (auto st = eval::save_png(dir + "/kitti_error.png", eval::render_axes(err, cv::Size(900, 500))); !st) return st;
  return core::Ok{};
}

}  // namespace

core::Status write_report(const OfflineResult& res, const std::string& dir, const ReportOptions& opt) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return core::make_error("io", "cannot create '" + dir + "': " + ec.message());
  const auto rows = summaries(res);
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : rows) j.push_back(eval::to_json(r));
  if (auto st = eval::write_json(dir + "/metrics.json", j); !st) return st;
  const std::string title = opt.title.empty() ? res.scenario + " (" + res.source + ")" : opt.title;
  if (auto st = eval::write_text(dir + "/comparison.md", eval::comparison_markdown(rows, title)); !st) return st;
  std::vector<eval::FilterRun> runs;
  for (const auto& o : res.filters) runs.push_back(as_filter_run(o));
  if (auto st = eval::write_trajectory_csv(dir + "/trajectory.csv", res.truth, runs); !st) return st;
  {
    std::ofstream f(dir + "/frames.csv");
    if (!f) return core::make_error("io", "cannot write '" + dir + "/frames.csv'");
    f << "filter,t_ns,frame_index,truth_x,truth_y,truth_theta,x,y,theta,position_error,pose_covariance_trace,filter_ms,"
         "landmarks,updates,new_landmarks,rejected,candidates,loop_observations,map_rmse\n";
    char buf[512];
    for (const auto& o : res.filters)
      for (const auto& r : o.frames) {
        std::snprintf(buf, sizeof buf, "%s,%lld,%llu,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6g,%.4f,%zu,%d,%d,%d,%zu,%zu,%.6g\n",
                      o.filter.c_str(), static_cast<long long>(r.t_ns), static_cast<unsigned long long>(r.frame_index),
                      r.truth.x, r.truth.y, r.truth.theta, r.estimate.x, r.estimate.y, r.estimate.theta,
                      std::hypot(r.estimate.x - r.truth.x, r.estimate.y - r.truth.y), r.pose_covariance_trace, r.filter_ms,
                      r.landmarks, r.updates, r.new_landmarks, r.rejected, r.candidates, r.loop_observations, r.map_rmse);
        f << buf;
      }
  }
  {
    std::ofstream f(dir + "/frontend.csv");
    if (!f) return core::make_error("io", "cannot write '" + dir + "/frontend.csv'");
    f << "t_ns,render_ms,frontend_ms,extract_ms,stereo_ms,tracking_ms,features,points,tracked,dynamic,place_match\n";
    char buf[256];
    for (const auto& r : res.frontend) {
      std::snprintf(buf, sizeof buf, "%lld,%.3f,%.3f,%.3f,%.3f,%.3f,%zu,%zu,%zu,%zu,%d\n", static_cast<long long>(r.t_ns),
                    r.render_ms, r.frontend_ms, r.timings.extract_ms, r.timings.stereo_ms, r.timings.tracking_ms,
                    r.features, r.points, r.tracked, r.dynamic, r.place_match ? 1 : 0);
      f << buf;
    }
  }
  if (res.kitti) {
    for (const auto& o : res.filters)
      if (auto st = write_kitti_trajectory(dir + "/trajectory_" + o.filter + ".txt", o.camera_poses); !st) return st;
    if (!res.truth_camera.empty())
      if (auto st = write_kitti_trajectory(dir + "/trajectory_groundtruth.txt", res.truth_camera); !st) return st;
    if (opt.plots)
      if (auto st = plot_kitti(res, dir, title); !st) return st;
  }
  if (opt.plots) {
    std::vector<eval::FilterMonteCarlo> mcs;
    for (std::size_t i = 0; i < res.filters.size(); ++i) {
      eval::MonteCarlo mc;
      mc.add(res.filters[i].metrics, res.filters[i].errors);
      mcs.push_back({res.filters[i].filter, mc.over_time(), rows[i]});
    }
    if (auto st = eval::plot_trajectories(dir + "/trajectory.png", res.truth, runs, title); !st) return st;
    if (auto st = eval::plot_rmse_over_time(dir + "/rmse.png", mcs, title); !st) return st;
  }
  return core::Ok{};
}

}  // namespace dvslam::offline
