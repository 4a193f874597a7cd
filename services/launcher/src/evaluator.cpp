#include "dvslam/launcher/evaluator.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "dvslam/core/stats.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::launcher {
namespace tp = transport::topics;

Evaluator::Evaluator(transport::Participant& participant, std::vector<std::string> estimators, std::string camera_service,
                     std::string frontend_service)
    : names_(std::move(estimators)), camera_service_(std::move(camera_service)), frontend_service_(std::move(frontend_service)) {
  transport::SubscriberOptions so;
  so.check_stamp_order = false;  // a restarted estimator may legitimately re-publish a stamp
  gt_sub_ = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
      participant, tp::kGroundTruth, tp::qos::kGroundTruth, nullptr,
      [this](core::PoseWithCovarianceStamped&& m, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        gt_[m.header.stamp_ns] = std::move(m);
      },
      so);
  status_sub_ = std::make_unique<transport::Subscriber<core::ServiceStatus>>(
      participant, tp::kStatus, tp::qos::kStatus, nullptr,
      [this](core::ServiceStatus&& m, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        status_[m.service] = std::move(m);
      },
      so);
  features_sub_ = std::make_unique<transport::Subscriber<core::FeatureFrame>>(
      participant, tp::kFeatures, tp::qos::kFeatures, nullptr,
      [this](core::FeatureFrame&& m, const transport::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (m.capture_wall_ns > 0 && m.processed_wall_ns > 0) frame_wall_[m.header.stamp_ns] = {m.capture_wall_ns, m.processed_wall_ns};
      },
      so);
  for (const auto& name : names_) {
    auto f = std::make_unique<PerFilter>();
    PerFilter* fp = f.get();
    f->pose_sub = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
        participant, tp::estimator_pose(name), tp::qos::kPose, nullptr,
        [this, fp](core::PoseWithCovarianceStamped&& m, const transport::SampleMeta& meta) {
          std::lock_guard<std::mutex> lock(mutex_);
          fp->pose_rx_wall.emplace(m.header.stamp_ns, meta.received_wall_ns);
          fp->poses.push_back(std::move(m));
        },
        so);
    f->diag_sub = std::make_unique<transport::Subscriber<core::EstimatorDiagnostics>>(
        participant, tp::estimator_diagnostics(name), tp::qos::kDiagnostics, nullptr,
        [this, fp](core::EstimatorDiagnostics&& m, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(mutex_);
          if (m.capture_wall_ns > 0) fp->capture_wall.emplace(m.header.stamp_ns, m.capture_wall_ns);
        },
        so);
    f->map_sub = std::make_unique<transport::Subscriber<core::LandmarkArray>>(
        participant, tp::estimator_map(name), tp::qos::kMap, nullptr,
        [this, fp](core::LandmarkArray&& m, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(mutex_);
          fp->map = std::move(m);
        },
        so);
    filters_[name] = std::move(f);
  }
}

EstimatorResult Evaluator::evaluate(const std::string& name, const PerFilter& f) const {
  EstimatorResult r;
  r.filter = name;
  r.poses = f.poses.size();
  r.landmarks = f.map.landmarks.size();
  double se_pos = 0, se_th = 0;
  std::map<core::TimeNs, const core::PoseWithCovarianceStamped*> latest;  // last pose per stamp
  for (const auto& p : f.poses) latest[p.header.stamp_ns] = &p;
  for (const auto& [stamp, p] : latest) {
    auto it = gt_.find(stamp);
    if (it == gt_.end()) continue;
    const core::Pose2 e = p->pose2(), g = it->second.pose2();
    se_pos += (e.x - g.x) * (e.x - g.x) + (e.y - g.y) * (e.y - g.y);
    const double dth = core::wrap_angle(e.theta - g.theta);
    se_th += dth * dth;
    ++r.matched;
    r.final_error_m = std::hypot(e.x - g.x, e.y - g.y);
  }
  if (r.matched > 0) {
    r.rmse_position = std::sqrt(se_pos / static_cast<double>(r.matched));
    r.rmse_theta = std::sqrt(se_th / static_cast<double>(r.matched));
  } else {
    r.rmse_position = r.rmse_theta = std::nan("");
  }
  std::vector<double> lat;
  for (const auto& [stamp, rx] : f.pose_rx_wall) {
    auto it = f.capture_wall.find(stamp);
    if (it != f.capture_wall.end()) lat.push_back(static_cast<double>(rx - it->second) * 1e-6);
  }
  r.latency_ms_p50 = core::percentile(lat, 0.5);
  r.latency_ms_p99 = core::percentile(lat, 0.99);
  return r;
}

RunSummary Evaluator::summarize() const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunSummary s;
  s.ground_truth_poses = gt_.size();
  std::vector<double> all_lat;
  for (const auto& name : names_) {
    const auto& f = *filters_.at(name);
    s.estimators.push_back(evaluate(name, f));
    for (const auto& [stamp, rx] : f.pose_rx_wall) {
      auto it = f.capture_wall.find(stamp);
      if (it != f.capture_wall.end()) all_lat.push_back(static_cast<double>(rx - it->second) * 1e-6);
    }
  }
  s.latency_ms_p50 = core::percentile(all_lat, 0.5);
  s.latency_ms_p99 = core::percentile(all_lat, 0.99);
  std::vector<double> fe, es;
  for (const auto& [stamp, w] : frame_wall_) fe.push_back(static_cast<double>(w.second - w.first) * 1e-6);
  for (const auto& name : names_)
    for (const auto& [stamp, rx] : filters_.at(name)->pose_rx_wall)
      if (auto it = frame_wall_.find(stamp); it != frame_wall_.end()) es.push_back(static_cast<double>(rx - it->second.second) * 1e-6);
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
  for (const auto& [t, p] : gt_) {
    const auto r = p.pose2();
    gt << t << "," << r.x << "," << r.y << "," << r.theta << "\n";
  }
  for (const auto& name : names_) {
    const auto& f = *filters_.at(name);
    std::ofstream ps(dir + "/poses_" + name + ".csv");
    // rx_wall_ns: when the evaluator received the pose; capture_wall_ns: when the camera captured the
    // frame (from the estimator's diagnostics; empty if not received). Wall clock, ns since the epoch.
    ps << "t_ns,x,y,theta,var_x,var_y,var_theta,rx_wall_ns,capture_wall_ns\n" << std::setprecision(10);
    for (const auto& p : f.poses) {
      const auto r = p.pose2();
      const auto P = p.covariance2();
      ps << p.header.stamp_ns << "," << r.x << "," << r.y << "," << r.theta << "," << P(0, 0) << "," << P(1, 1) << "," << P(2, 2) << ",";
      if (auto it = f.pose_rx_wall.find(p.header.stamp_ns); it != f.pose_rx_wall.end()) ps << it->second;
      ps << ",";
      if (auto it = f.capture_wall.find(p.header.stamp_ns); it != f.capture_wall.end()) ps << it->second;
      ps << "\n";
    }
    std::ofstream ms(dir + "/map_" + name + ".csv");
    ms << "id,x,y,z,var_x,var_y,var_z,observations\n" << std::setprecision(10);
    for (const auto& l : f.map.landmarks)
      ms << l.id << "," << l.position.x() << "," << l.position.y() << "," << l.position.z() << "," << l.covariance(0, 0) << ","
         << l.covariance(1, 1) << "," << l.covariance(2, 2) << "," << l.observations << "\n";
  }
}

std::vector<core::PoseWithCovarianceStamped> Evaluator::ground_truth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<core::PoseWithCovarianceStamped> out;
  for (const auto& [t, p] : gt_) out.push_back(p);
  return out;
}

std::vector<core::PoseWithCovarianceStamped> Evaluator::poses(const std::string& filter) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return filters_.at(filter)->poses;
}

std::vector<core::Landmark> Evaluator::map(const std::string& filter) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return filters_.at(filter)->map.landmarks;
}

std::map<std::string, core::ServiceStatus> Evaluator::statuses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

}  // namespace dvslam::launcher
