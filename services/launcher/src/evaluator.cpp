#include "dvslam/launcher/evaluator.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "dvslam/core/stats.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/trajectory_metrics.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::launcher {
namespace tp = transport::topics;

namespace {
using StampPairs = std::vector<std::pair<core::TimeNs, core::TimeNs>>;

/// Sorted by stamp, the first value received per stamp (what std::map::emplace kept).
StampPairs first_per_stamp(StampPairs v) {
  std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  v.erase(std::unique(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first == b.first; }), v.end());
  return v;
}

const core::TimeNs* find_stamp(const StampPairs& sorted, core::TimeNs t) {
  auto it = std::lower_bound(sorted.begin(), sorted.end(), t, [](const auto& a, core::TimeNs s) { return a.first < s; });
  return it != sorted.end() && it->first == t ? &it->second : nullptr;
}

PoseRecord record_of(const core::PoseWithCovarianceStamped& m, core::TimeNs rx_wall_ns) {
  const core::Pose2 p = m.pose2();
  const Eigen::Matrix3d P = m.covariance2();
  return PoseRecord{m.header.stamp_ns, p.x, p.y, p.theta, P(0, 0), P(1, 1), P(2, 2), rx_wall_ns, P(0, 1), P(0, 2), P(1, 2)};
}

/// (stamp, reception wall time) of the first pose received per stamp, sorted by stamp.
StampPairs pose_rx_wall(const std::vector<PoseRecord>& poses) {
  StampPairs v;
  v.reserve(poses.size());
  for (const auto& p : poses) v.emplace_back(p.stamp_ns, p.rx_wall_ns);
  return first_per_stamp(std::move(v));
}
}  // namespace

Evaluator::Evaluator(transport::Participant& participant, std::vector<std::string> estimators, std::string camera_service,
                     std::string frontend_service)
    : names_(std::move(estimators)), camera_service_(std::move(camera_service)), frontend_service_(std::move(frontend_service)) {
  transport::SubscriberOptions so;
  so.check_stamp_order = false;  // a restarted estimator may legitimately re-publish a stamp
  gt_sub_ = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
      participant, tp::kGroundTruth, tp::qos::kGroundTruth, nullptr,
      [this](core::PoseWithCovarianceStamped&& m, const transport::SampleMeta& meta) {
        std::lock_guard<std::mutex> lock(mutex_);
        gt_[m.header.stamp_ns] = record_of(m, meta.received_wall_ns);
        gt3_[m.header.stamp_ns] = core::make_isometry(m.position, m.orientation);
      },
      so);
  extrinsics_sub_ = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
      participant, tp::kCameraExtrinsics, tp::qos::kCameraInfo, nullptr,
      [this](core::PoseWithCovarianceStamped&& m, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        T_B_C_ = core::make_isometry(m.position, m.orientation);
      },
      so);
  status_sub_ = std::make_unique<transport::Subscriber<core::ServiceStatus>>(
      participant, tp::kStatus, tp::qos::kStatus, nullptr,
      [this](core::ServiceStatus&& m, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        status_[m.service] = std::move(m);
      },
      so);
  for (const auto& name : names_) {
    auto f = std::make_unique<PerFilter>();
    PerFilter* fp = f.get();
    f->pose_sub = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
        participant, tp::estimator_pose(name), tp::qos::kPose, nullptr,
        [this, fp](core::PoseWithCovarianceStamped&& m, const transport::SampleMeta& meta) {
          std::lock_guard<std::mutex> lock(mutex_);
          fp->poses.push_back(record_of(m, meta.received_wall_ns));
        },
        so);
    f->diag_sub = std::make_unique<transport::Subscriber<core::EstimatorDiagnostics>>(
        participant, tp::estimator_diagnostics(name), tp::qos::kDiagnostics, nullptr,
        [this, fp](core::EstimatorDiagnostics&& m, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(mutex_);
          if (m.capture_wall_ns > 0) fp->capture_wall.emplace_back(m.header.stamp_ns, m.capture_wall_ns);
          if (!fp->first_diagnostics) fp->first_diagnostics = m.header.stamp_ns;
          if (m.tracking_state == "relocalized") fp->relocalized.push_back(m.header.stamp_ns);
          if (m.tracking_state == "lost" && fp->last_state != "lost") ++fp->lost;
          fp->last_state = m.tracking_state;
          if (m.updates > 0 && std::isfinite(m.nis)) {
            fp->nis_sum += m.nis * m.updates;
            fp->updates += m.updates;
          }
          // The front-end hop from the estimators' diagnostics, not from the feature frames: a
          // subscription to those would pull every frame across the robot's uplink once more.
          if (m.capture_wall_ns > 0 && m.features_wall_ns > 0)
            frame_wall_.push_back({m.header.stamp_ns, m.capture_wall_ns, m.features_wall_ns});
        },
        so);
    f->map_sub = std::make_unique<transport::Subscriber<core::LandmarkArray>>(
        participant, tp::estimator_map(name), tp::qos::kMap, nullptr,
        [this, fp](core::LandmarkArray&& m, const transport::SampleMeta&) {
          std::vector<MapRecord> map;
          map.reserve(m.landmarks.size());
          for (const auto& l : m.landmarks) map.push_back({l.id, l.position, l.covariance.diagonal(), l.observations});
          std::lock_guard<std::mutex> lock(mutex_);
          fp->map = std::move(map);
        },
        so);
    filters_[name] = std::move(f);
  }
}

Eigen::Matrix3d PoseRecord::covariance() const {
  Eigen::Matrix3d P;
  P << var_x, cov_xy, cov_xtheta, cov_xy, var_y, cov_ytheta, cov_xtheta, cov_ytheta, var_theta;
  return P;
}

EstimatorResult Evaluator::evaluate(const std::string& name, const PerFilter& f) const {
  EstimatorResult r;
  r.filter = name;
  r.poses = f.poses.size();
  r.landmarks = f.map.size();
  const eval::Interval in95 = eval::anees_interval(3, 1);  // χ²(3)'s two-sided 95 % interval
  double se_pos = 0, se_th = 0, nees_sum = 0;
  std::size_t nees_n = 0, nees_in = 0;
  std::map<core::TimeNs, const PoseRecord*> latest;  // last pose per stamp
  for (const auto& p : f.poses) latest[p.stamp_ns] = &p;
  for (const auto& [stamp, p] : latest) {
    auto it = gt_.find(stamp);
    if (it == gt_.end()) continue;
    const PoseRecord& g = it->second;
    se_pos += (p->x - g.x) * (p->x - g.x) + (p->y - g.y) * (p->y - g.y);
    const double dth = core::wrap_angle(p->theta - g.theta);
    se_th += dth * dth;
    ++r.matched;
    r.final_error_m = std::hypot(p->x - g.x, p->y - g.y);
    const double nees = eval::pose_nees(Eigen::Vector3d(p->x - g.x, p->y - g.y, dth), p->covariance());
    if (std::isfinite(nees)) {
      nees_sum += nees;
      ++nees_n;
      nees_in += nees >= in95.lo && nees <= in95.hi;
    }
  }
  const double nan = std::nan("");
  r.relocalizations = f.relocalized.size();
  r.lost = f.lost;
  r.time_to_relocalize_s = r.error_at_relocalization_m = nan;
  if (!f.relocalized.empty() && f.first_diagnostics) {
    const core::TimeNs t = f.relocalized.front();
    r.time_to_relocalize_s = core::to_seconds(t - *f.first_diagnostics);
    const auto p = latest.find(t);
    const auto g = gt_.find(t);
    if (p != latest.end() && g != gt_.end()) r.error_at_relocalization_m = std::hypot(p->second->x - g->second.x, p->second->y - g->second.y);
  }
  r.anees_pose = nees_n ? nees_sum / static_cast<double>(nees_n) : nan;
  r.nees_in_95 = nees_n ? static_cast<double>(nees_in) / static_cast<double>(nees_n) : nan;
  r.anis = f.updates && f.nis_sum > 0 ? f.nis_sum / static_cast<double>(f.updates) : nan;  // 0: no NIS computed
  if (r.matched > 0) {
    r.rmse_position = std::sqrt(se_pos / static_cast<double>(r.matched));
    r.rmse_theta = std::sqrt(se_th / static_cast<double>(r.matched));
  } else {
    r.rmse_position = r.rmse_theta = std::nan("");
  }
  if (T_B_C_ && gt3_.size() >= 2 && !latest.empty()) {
    const auto m = eval::trajectory_metrics(camera_trajectory(""), camera_trajectory(name));
    r.has_trajectory_metrics = true;
    r.ate_rmse_m = m.ate_rmse_m;
    r.ate_se3_rmse_m = m.ate_se3_rmse_m;
    r.rpe_trans_pct = m.rpe_trans_pct;
    r.rpe_rot_deg_m = m.rpe_rot_deg_m;
    r.final_err_pct = m.final_err_pct;
  }
  std::vector<double> lat;
  const StampPairs capture = first_per_stamp(f.capture_wall);
  for (const auto& [stamp, rx] : pose_rx_wall(f.poses))
    if (const core::TimeNs* c = find_stamp(capture, stamp)) lat.push_back(static_cast<double>(rx - *c) * 1e-6);
  r.latency_ms_p50 = core::percentile(lat, 0.5);
  r.latency_ms_p99 = core::percentile(lat, 0.99);
  return r;
}

RunSummary Evaluator::summarize() const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunSummary s;
  s.ground_truth_poses = gt_.size();
  std::vector<double> all_lat, fe, es;
  StampPairs published, hop;  // per stamp (each estimator reports every frame it got): publish wall time, hop
  for (const auto& w : frame_wall_) {
    published.emplace_back(w.stamp_ns, w.published_wall_ns);
    hop.emplace_back(w.stamp_ns, w.published_wall_ns - w.capture_wall_ns);
  }
  published = first_per_stamp(std::move(published));
  for (const auto& [stamp, ns] : first_per_stamp(std::move(hop))) fe.push_back(static_cast<double>(ns) * 1e-6);
  for (const auto& name : names_) {
    const auto& f = *filters_.at(name);
    s.estimators.push_back(evaluate(name, f));
    const StampPairs capture = first_per_stamp(f.capture_wall);
    for (const auto& [stamp, rx] : pose_rx_wall(f.poses)) {
      if (const core::TimeNs* c = find_stamp(capture, stamp)) all_lat.push_back(static_cast<double>(rx - *c) * 1e-6);
      if (const core::TimeNs* p = find_stamp(published, stamp)) es.push_back(static_cast<double>(rx - *p) * 1e-6);
    }
  }
  s.latency_ms_p50 = core::percentile(all_lat, 0.5);
  s.latency_ms_p99 = core::percentile(all_lat, 0.99);
  s.frontend_hop_ms_p50 = core::percentile(fe, 0.5);
  s.frontend_hop_ms_p99 = core::percentile(fe, 0.99);
  s.estimator_hop_ms_p50 = core::percentile(es, 0.5);
  s.estimator_hop_ms_p99 = core::percentile(es, 0.99);
  s.statuses = status_;
  if (auto it = status_.find(camera_service_); it != status_.end()) s.frames_published = it->second.processed;
  if (auto it = status_.find(frontend_service_); it != status_.end()) s.frames_processed = it->second.processed;
  return s;
}

std::string Evaluator::progress() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::ostringstream ss;
  ss << std::fixed << std::setprecision(3) << "gt " << gt_.size();
  for (const auto& name : names_) {
    const auto r = evaluate(name, *filters_.at(name));
    ss << " | " << name << " " << r.poses << " poses";
    if (r.matched) ss << ", rmse " << r.rmse_position << " m";
  }
  return ss.str();
}

void Evaluator::write_csvs(const std::string& dir) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::filesystem::create_directories(dir);
  std::ofstream gt(dir + "/groundtruth.csv");
  gt << "t_ns,x,y,theta\n" << std::setprecision(10);
  for (const auto& [t, p] : gt_) gt << t << "," << p.x << "," << p.y << "," << p.theta << "\n";
  for (const auto& name : names_) {
    const auto& f = *filters_.at(name);
    std::ofstream ps(dir + "/poses_" + name + ".csv");
    // rx_wall_ns: when the evaluator received the pose; capture_wall_ns: when the camera captured the
    // frame (from the estimator's diagnostics; empty if not received). Wall clock, ns since the epoch.
    ps << "t_ns,x,y,theta,var_x,var_y,var_theta,rx_wall_ns,capture_wall_ns\n" << std::setprecision(10);
    const StampPairs rx = pose_rx_wall(f.poses), capture = first_per_stamp(f.capture_wall);
    for (const auto& p : f.poses) {
      ps << p.stamp_ns << "," << p.x << "," << p.y << "," << p.theta << "," << p.var_x << "," << p.var_y << "," << p.var_theta << ",";
      if (const core::TimeNs* w = find_stamp(rx, p.stamp_ns)) ps << *w;
      ps << ",";
      if (const core::TimeNs* c = find_stamp(capture, p.stamp_ns)) ps << *c;
      ps << "\n";
    }
    std::ofstream ms(dir + "/map_" + name + ".csv");
    ms << "id,x,y,z,var_x,var_y,var_z,observations\n" << std::setprecision(10);
    for (const auto& l : f.map)
      ms << l.id << "," << l.position.x() << "," << l.position.y() << "," << l.position.z() << "," << l.variance.x() << ","
         << l.variance.y() << "," << l.variance.z() << "," << l.observations << "\n";
  }
}

std::vector<core::Isometry3> Evaluator::camera_trajectory(const std::string& name) const {
  std::vector<core::Isometry3> out;
  if (!T_B_C_ || gt3_.empty()) return out;
  const core::Isometry3 T_C0_W = (gt3_.begin()->second * *T_B_C_).inverse();
  if (name.empty()) {
    for (const auto& [t, T_W_B] : gt3_) out.push_back(T_C0_W * T_W_B * *T_B_C_);
    return out;
  }
  std::map<core::TimeNs, core::Pose2> est;  // last pose per stamp
  for (const auto& p : filters_.at(name)->poses) est[p.stamp_ns] = core::Pose2(p.x, p.y, p.theta);
  if (est.empty()) return out;
  core::Pose2 held = est.begin()->second;
  auto it = est.begin();
  for (const auto& [t, T_W_B] : gt3_) {
    while (it != est.end() && it->first <= t) held = (it++)->second;
    out.push_back(T_C0_W * core::to_isometry(held) * *T_B_C_);
  }
  return out;
}

std::vector<std::pair<std::string, std::vector<core::Isometry3>>> Evaluator::camera_trajectories() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::pair<std::string, std::vector<core::Isometry3>>> out;
  if (!T_B_C_ || gt3_.empty()) return out;
  out.emplace_back("groundtruth", camera_trajectory(""));
  for (const auto& name : names_) out.emplace_back(name, camera_trajectory(name));
  return out;
}

std::vector<PoseRecord> Evaluator::ground_truth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<PoseRecord> out;
  out.reserve(gt_.size());
  for (const auto& [t, p] : gt_) out.push_back(p);
  return out;
}

std::vector<PoseRecord> Evaluator::poses(const std::string& filter) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return filters_.at(filter)->poses;
}

std::vector<MapRecord> Evaluator::map(const std::string& filter) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return filters_.at(filter)->map;
}

std::map<std::string, core::ServiceStatus> Evaluator::statuses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

}  // namespace dvslam::launcher
