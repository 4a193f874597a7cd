#include "loop_closure.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>

#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/plot.hpp"

namespace dvslam::place::tool {
namespace {

estimation::OdometryIntegratorOptions integrator_options(const LoopClosureOptions& o, const sim::OdometryOptions& odo) {
  estimation::OdometryIntegratorOptions io;
  io.sigma_v = o.sigma_v > 0 ? o.sigma_v : std::max(1e-4, odo.sigma_v);
  io.sigma_w = o.sigma_w > 0 ? o.sigma_w : std::max(1e-4, odo.sigma_w);
  return io;
}

double position_error(const SlamRecord& r) { return std::hypot(r.estimate.x - r.truth.x, r.estimate.y - r.truth.y); }

double rmse(const std::vector<SlamRecord>& rs, int lap) {
  double s = 0;
  std::size_t n = 0;
  for (const auto& r : rs)
    if (lap < 0 || r.lap == lap) {
      const double e = position_error(r);
      s += e * e;
      ++n;
    }
  return n ? std::sqrt(s / static_cast<double>(n)) : 0.0;
}

/// Mean 3-dof pose NEES of the records and the fraction inside χ²(3)'s 95 % interval.
std::pair<double, double> pose_nees(const std::vector<SlamRecord>& rs) {
  const eval::Interval in95 = eval::anees_interval(3, 1);
  double sum = 0;
  std::size_t n = 0, in = 0;
  for (const auto& r : rs) {
    const Eigen::Vector3d e(r.estimate.x - r.truth.x, r.estimate.y - r.truth.y, core::wrap_angle(r.estimate.theta - r.truth.theta));
    const double q = eval::pose_nees(e, r.P_rr);
    if (!std::isfinite(q)) continue;
    sum += q;
    ++n;
    in += q >= in95.lo && q <= in95.hi;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  return n ? std::make_pair(sum / static_cast<double>(n), static_cast<double>(in) / static_cast<double>(n)) : std::make_pair(nan, nan);
}

}  // namespace

LoopClosureComparison::LoopClosureComparison(LoopClosureOptions options, const sim::OdometryOptions& odometry)
    : opt_(std::move(options)), integrator_(integrator_options(opt_, odometry)) {
  if (opt_.filters.empty()) throw std::invalid_argument("loop closure: no filter");
  const auto reg = estimation::builtin_filters();
  auto model = std::make_shared<estimation::StereoPointModel>();
  core::ConfigNode filter_options = core::ConfigNode::empty();
  if (!opt_.estimator_config.empty()) {
    core::ConfigNode root = core::ConfigNode::load_file(opt_.estimator_config);
    core::ConfigNode est = root.child("estimator");
    core::ConfigNode common = est.child("common");
    estimation::load_filter_options(common, opt_.filter);
    core::ConfigNode pipeline = est.child("pipeline");
    opt_.pipeline.load(pipeline);
    filter_options = est.child("filter_options");
  }
  for (const auto& kind : opt_.filters) {
    if (!reg.contains(kind)) {
      std::string known;
      for (const auto& k : reg.kinds()) known += " " + k;
      throw std::invalid_argument("unknown filter '" + kind + "' (known:" + known + ")");
    }
    for (bool lc : {true, false}) {
      Run r;
      r.filter = kind;
      r.loop_closure = lc;
      r.pipeline = std::make_unique<estimation::SlamPipeline>(
          reg.create(kind, model, opt_.filter, opt_.estimator_config.empty() ? nullptr : &filter_options), opt_.pipeline);
      runs_.push_back(std::move(r));
    }
  }
}

LoopClosureComparison::~LoopClosureComparison() = default;

const estimation::SlamPipeline& LoopClosureComparison::reference() const { return *runs_.front().pipeline; }

core::Status LoopClosureComparison::on_frame(const std::vector<sim::OdometrySample>& samples,
                                             const core::FeatureFrame& frame, const core::Pose2& truth, int lap) {
  for (const auto& s : samples) {
    const core::Odometry m = integrator_.add(s.t_ns, s.v, s.w);
    for (auto& r : runs_) {
      // The runs start at the true pose of the frame; odometry before it only anchors the odometry frame.
      if (!initialized_ && s.t_ns >= frame.header.stamp_ns) r.pipeline->initialize(truth, opt_.P0);
      if (r.pipeline->initialized()) r.pipeline->add_odometry(m);
    }
    if (!initialized_ && s.t_ns >= frame.header.stamp_ns) initialized_ = true;
  }
  if (!initialized_) {
    // No sample reached the first frame yet: start here, with the last sample as the anchor.
    for (auto& r : runs_) r.pipeline->initialize(truth, opt_.P0);
    initialized_ = true;
    return core::Ok{};
  }
  for (auto& r : runs_) {
    auto out = r.pipeline->add_frame(frame, frame.header.stamp_ns);
    if (out.empty()) out = r.pipeline->flush();
    if (out.empty() && frame.header.stamp_ns <= 0) {
      ++skipped_;  // SlamPipeline only takes frames stamped after 0 (the world's first frame is at 0)
      continue;
    }
    if (out.empty())
      return core::make_error("pipeline", r.filter + ": frame " + std::to_string(frame.frame_index) + " not processed");
    const auto& res = out.back();
    SlamRecord rec;
    rec.t_s = core::to_seconds(res.stamp_ns);
    rec.lap = lap;
    rec.truth = truth;
    rec.estimate = res.pose;
    rec.P_rr = res.P_rr;
    rec.landmarks = r.pipeline->filter().num_landmarks();
    rec.archived = r.pipeline->archived_landmarks();
    rec.loop_observations = res.loop_observations;
    r.records.push_back(rec);
  }
  return core::Ok{};
}

void LoopClosureComparison::on_place_match(const core::PlaceMatch& match) {
  for (auto& r : runs_) {
    if (!r.loop_closure) continue;
    r.aliases += r.pipeline->add_place_match(match);
    ++r.matches;
    if (!r.records.empty()) r.records.back().place_match = true;
  }
}

nlohmann::json LoopClosureComparison::summary() const {
  nlohmann::json runs = nlohmann::json::array();
  nlohmann::json comparison = nlohmann::json::object();
  for (const auto& r : runs_) {
    nlohmann::json j;
    j["filter"] = r.filter;
    j["loop_closure"] = r.loop_closure;
    j["frames"] = r.records.size();
    if (r.records.empty()) {
      runs.push_back(j);
      continue;
    }
    const SlamRecord& last = r.records.back();
    j["position_rmse_m"] = rmse(r.records, -1);
    const auto [anees, in95] = pose_nees(r.records);
    j["anees_pose"] = std::isfinite(anees) ? nlohmann::json(anees) : nlohmann::json(nullptr);
    j["nees_in_95"] = std::isfinite(in95) ? nlohmann::json(in95) : nlohmann::json(nullptr);
    nlohmann::json laps = nlohmann::json::array();
    for (int lap = 0; lap <= last.lap; ++lap) laps.push_back(rmse(r.records, lap));
    j["position_rmse_per_lap_m"] = laps;
    j["final_position_error_m"] = position_error(last);
    j["final_yaw_error_deg"] = std::abs(core::wrap_angle(last.estimate.theta - last.truth.theta)) * 180 / M_PI;
    j["final_pose_covariance_trace"] = last.P_rr.trace();
    j["final_position_covariance_trace_m2"] = last.P_rr.topLeftCorner<2, 2>().trace();
    double max_trace = 0;
    for (const auto& x : r.records) max_trace = std::max(max_trace, x.P_rr.trace());
    j["max_pose_covariance_trace"] = max_trace;
    j["final_landmarks_active"] = last.landmarks;
    j["final_landmarks_archived"] = last.archived;
    std::size_t loop_obs = 0;
    for (const auto& x : r.records) loop_obs += x.loop_observations;
    j["loop_observations"] = loop_obs;
    j["place_matches"] = r.matches;
    j["aliases"] = r.aliases;
    const auto& c = r.pipeline->counters();
    j["reactivated_landmarks"] = c.reactivated;
    j["archived_landmarks_total"] = c.archived;
    j["merged_landmarks"] = c.merged;
    j["culled_landmarks"] = c.culled;
    {
      std::map<std::string, std::size_t> hist;  // final map by observation count
      for (const auto& l : r.pipeline->map())
        hist[l.observations <= 1 ? "1" : l.observations == 2 ? "2" : l.observations <= 5 ? "3-5" : l.observations <= 20 ? "6-20" : ">20"]++;
      j["map_observations_histogram"] = hist;
      j["map_size"] = r.pipeline->map().size();
    }
    j["aliases_expired"] = c.aliases_expired;
    j["alias_table_final"] = r.pipeline->state().aliases.size();
    // The covariance at the first closure: the trace just before the first frame whose update used
    // re-associated landmarks, and its minimum over the next 2 s.
    if (r.loop_closure) {
      for (std::size_t i = 1; i < r.records.size(); ++i) {
        if (r.records[i].loop_observations == 0) continue;
        double after = r.records[i].P_rr.trace();
        for (std::size_t k = i; k < r.records.size() && r.records[k].t_s <= r.records[i].t_s + 2.0; ++k)
          after = std::min(after, r.records[k].P_rr.trace());
        j["first_closure"] = {{"t_s", r.records[i].t_s},
                              {"pose_covariance_trace_before", r.records[i - 1].P_rr.trace()},
                              {"pose_covariance_trace_min_2s_after", after},
                              {"ratio", after / r.records[i - 1].P_rr.trace()}};
        break;
      }
    }
    runs.push_back(j);
  }
  for (const auto& kind : opt_.filters) {
    const nlohmann::json *with = nullptr, *without = nullptr;
    for (const auto& j : runs)
      if (j["filter"] == kind && j.contains("position_rmse_m")) (j["loop_closure"].get<bool>() ? with : without) = &j;
    if (!with || !without) continue;
    auto ratio = [&](const char* key) {
      const double b = (*without)[key].get<double>();
      return b > 0 ? (*with)[key].get<double>() / b : 0.0;
    };
    comparison[kind] = {{"position_rmse_m_with", (*with)["position_rmse_m"]},
                        {"position_rmse_m_without", (*without)["position_rmse_m"]},
                        {"position_rmse_ratio", ratio("position_rmse_m")},
                        {"final_position_error_ratio", ratio("final_position_error_m")},
                        {"final_pose_covariance_trace_with", (*with)["final_pose_covariance_trace"]},
                        {"final_pose_covariance_trace_without", (*without)["final_pose_covariance_trace"]},
                        {"final_pose_covariance_trace_ratio", ratio("final_pose_covariance_trace")},
                        {"loop_closure_lowers_rmse", ratio("position_rmse_m") < 1.0},
                        {"loop_closure_lowers_final_covariance", ratio("final_pose_covariance_trace") < 1.0}};
  }
  return {{"runs", runs},
          {"estimator_config", opt_.estimator_config},
          {"pipeline",
           {{"max_active_landmarks", opt_.pipeline.max_active_landmarks},
            {"max_observations", opt_.pipeline.max_observations},
            {"max_new_landmarks", opt_.pipeline.max_new_landmarks},
            {"merge_radius_m", opt_.pipeline.merge_radius_m}}},
          {"frames_not_processed", skipped_ / std::max<std::size_t>(1, runs_.size())},
          {"with_vs_without", comparison},
          {"note",
           "position RMSE over every processed frame (m, planar); covariance trace = tr(P_rr) of the robot pose "
           "(m², m², rad²); with loop closure = verified place matches alias new tracks to old landmarks"}};
}

core::Status LoopClosureComparison::plot(const std::string& path, const std::string& title) const {
  std::vector<eval::Axes> panels;
  for (const auto& kind : opt_.filters) {
    eval::Axes cov, err;
    cov.title = kind + ": pose covariance trace tr(P_rr)";
    cov.xlabel = "t (s)";
    cov.ylabel = "tr(P_rr)";
    cov.log_y = true;
    err.title = kind + ": position error |p - p_true|";
    err.xlabel = "t (s)";
    err.ylabel = "m";
    eval::Series closures{"loop-closure updates", {}, {}, cv::Scalar(0, 160, 0), 1, eval::Series::Style::kMarkers,
                          cv::MARKER_TRIANGLE_UP, 3};
    for (const auto& r : runs_) {
      if (r.filter != kind) continue;
      const cv::Scalar color = r.loop_closure ? cv::Scalar(200, 90, 0) : cv::Scalar(0, 0, 210);
      eval::Series c{r.loop_closure ? "with loop closure" : "without loop closure", {}, {}, color, 2};
      eval::Series e = c;
      for (const auto& x : r.records) {
        c.x.push_back(x.t_s);
        c.y.push_back(x.P_rr.trace());
        e.x.push_back(x.t_s);
        e.y.push_back(position_error(x));
        if (r.loop_closure && x.loop_observations > 0) {
          closures.x.push_back(x.t_s);
          closures.y.push_back(x.P_rr.trace());
        }
      }
      cov.series.push_back(c);
      err.series.push_back(e);
    }
    if (!closures.x.empty()) cov.series.push_back(closures);
    panels.push_back(cov);
    panels.push_back(err);
  }
  return eval::save_png(path, eval::render_grid(panels, 2, cv::Size(800, 500), title));
}

core::Status LoopClosureComparison::write_csv(const std::string& path) const {
  std::ofstream f(path);
  if (!f) return core::make_error("io", "cannot write " + path);
  f << "filter,loop_closure,t_s,lap,x_true,y_true,theta_true,x,y,theta,position_error_m,P_trace,P_xy_trace,"
       "landmarks,archived,loop_observations,place_match\n";
  for (const auto& r : runs_)
    for (const auto& x : r.records)
      f << r.filter << ',' << r.loop_closure << ',' << x.t_s << ',' << x.lap << ',' << x.truth.x << ',' << x.truth.y
        << ',' << x.truth.theta << ',' << x.estimate.x << ',' << x.estimate.y << ',' << x.estimate.theta << ','
        << position_error(x) << ',' << x.P_rr.trace() << ',' << x.P_rr.topLeftCorner<2, 2>().trace() << ','
        << x.landmarks << ',' << x.archived << ',' << x.loop_observations << ',' << x.place_match << '\n';
  if (!f) return core::make_error("io", "cannot write " + path);
  return core::Ok{};
}

}  // namespace dvslam::place::tool
