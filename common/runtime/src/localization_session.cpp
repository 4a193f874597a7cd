#include "dvslam/runtime/localization_session.hpp"

#include <algorithm>
#include <cmath>

namespace dvslam::runtime {

using localization::TrackingState;

LocalizationSession::LocalizationSession(LocalizationSessionOptions options, std::shared_ptr<const localization::LocalizationMap> map,
                                         core::ServiceCounters& counters, std::shared_ptr<spdlog::logger> log)
    : opt_(std::move(options)), map_(std::move(map)), counters_(counters), log_(std::move(log)), localizer_(map_, opt_.localizer) {}

void LocalizationSession::add_odometry(const core::Odometry& o) {
  // Not newer than the newest: ignored (the subscriber orders; a replay repeats).
  if (!odometry_.add(o.header.stamp_ns, o.pose2())) return;
  Eigen::Matrix3d P;
  constexpr int idx[3] = {0, 1, 5};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) P(i, j) = o.pose_covariance(idx[i], idx[j]);
  covariances_.emplace_back(o.header.stamp_ns, P);
  while (covariances_.size() > odometry_.size()) covariances_.pop_front();
}

std::optional<LocalizationSession::OdometrySample> LocalizationSession::odometry_at(core::TimeNs t) const {
  const auto pose = odometry_.at(t);
  if (!pose) return std::nullopt;
  const auto it = std::lower_bound(covariances_.begin(), covariances_.end(), t, [](const auto& c, core::TimeNs x) { return c.first < x; });
  return OdometrySample{*pose, it == covariances_.end() ? covariances_.back().second : it->second};
}

core::LandmarkArray LocalizationSession::map_message(const core::Header& h) const {
  core::LandmarkArray m;
  m.header = h;
  m.filter = opt_.instance;
  for (const auto& p : map_->points()) {
    core::Landmark l;
    l.id = p.id;
    l.position = p.p_W;
    l.covariance = p.cov_W;
    l.descriptor = p.descriptor;
    m.landmarks.push_back(l);
  }
  return m;
}

void LocalizationSession::process(const core::FeatureFrame& frame, LocalizationOutput& out) {
  const auto odo = odometry_at(frame.header.stamp_ns);
  std::optional<core::Pose2> inc;
  Eigen::Matrix3d Q = Eigen::Matrix3d::Zero();
  if (last_stamp_) {
    if (odo && last_odometry_) {
      const auto d = localization::odometry_increment(last_odometry_->pose, last_odometry_->P, odo->pose, odo->P);
      inc = d.delta;
      Q = d.covariance;
    } else {
      inc = core::Pose2{};
      Q = opt_.no_odometry_sigma.cwiseProduct(opt_.no_odometry_sigma).asDiagonal();
      counters_.count("localize.no_odometry");
    }
  }
  last_odometry_ = odo;
  last_stamp_ = frame.header.stamp_ns;
  const auto step = localizer_.add_frame(frame, inc, Q);
  ++frames_;
  counters_.processed();
  const core::Header h{frame.header.stamp_ns, opt_.frame_id};
  if (step.has_pose) out.poses.push_back(core::PoseWithCovarianceStamped::from_pose2(h, step.pose, step.covariance));
  core::EstimatorDiagnostics d;
  d.header = h;
  d.filter = opt_.instance;
  d.frame_index = frame.frame_index;
  d.updates = static_cast<std::uint32_t>(step.inliers);
  d.rejected = static_cast<std::uint32_t>(step.associated > step.inliers ? step.associated - step.inliers : 0);
  d.nis = step.nis_mean;
  d.landmarks = static_cast<std::uint32_t>(map_->size());
  d.pose_covariance_trace = step.has_pose ? step.covariance.trace() : 0.0;
  d.capture_wall_ns = frame.capture_wall_ns;
  d.features_wall_ns = frame.processed_wall_ns;
  d.tracking_state = localization::to_string(step.state);
  d.tracking_reason = step.reason;
  out.diagnostics.push_back(d);
  if (step.state != last_state_) {
    if (step.state == TrackingState::kRelocalized) {
      counters_.count("tracking.relocalized");
      log_->info("frame {}: relocalized at ({:.2f}, {:.2f}, {:.2f}): {}", frame.frame_index, step.pose.x, step.pose.y, step.pose.theta,
                 step.reason);
    } else if (step.state == TrackingState::kLost) {
      counters_.count("tracking.lost");
      log_->warn("frame {}: lost: {}", frame.frame_index, step.reason);
    }
    last_state_ = step.state;
  }
  if (opt_.map_every > 0 && frames_ % static_cast<std::uint64_t>(opt_.map_every) == 0) out.maps.push_back(map_message(h));
}

LocalizationOutput LocalizationSession::step(std::optional<core::FeatureFrame> frame, core::TimeNs now) {
  LocalizationOutput out;
  if (frame) {
    if (last_stamp_ && frame->header.stamp_ns <= *last_stamp_) {
      counters_.rejected("out_of_order");  // a replayed or late frame: the pose has moved on
    } else {
      queue_.push_back({std::move(*frame), now});
    }
  }
  while (!queue_.empty()) {
    const auto& q = queue_.front();
    const bool covered = odometry_.newest() && *odometry_.newest() >= q.frame.header.stamp_ns;
    if (!covered && now - q.arrived < opt_.odometry_wait_ns) break;
    process(q.frame, out);
    queue_.pop_front();
  }
  return out;
}

LocalizationOutput LocalizationSession::finish() {
  LocalizationOutput out;
  for (const auto& q : queue_) process(q.frame, out);
  queue_.clear();
  return out;
}

}  // namespace dvslam::runtime
