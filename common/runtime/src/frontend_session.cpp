#include "dvslam/runtime/frontend_session.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "dvslam/vision/image.hpp"

namespace dvslam::runtime {

core::PoseHistoryOptions odometry_history_options(double keep_s) {
  core::PoseHistoryOptions o;
  o.keep_s = keep_s;
  o.hold_ahead_s = 0.2;
  return o;
}

PriorChoice choose_prior(MotionPrior mode, bool covered, bool first) {
  if (mode == MotionPrior::kVisual) return PriorChoice::kPredicted;
  if (covered) return PriorChoice::kOdometry;
  if (mode == MotionPrior::kAuto && !first) return PriorChoice::kPredicted;
  return PriorChoice::kIdentity;
}

bool waits_for_odometry(MotionPrior mode, std::optional<core::TimeNs> newest, core::TimeNs pair_stamp, double dropout_s) {
  if (mode == MotionPrior::kVisual) return false;
  if (mode == MotionPrior::kOdometry) return true;
  return newest && core::to_seconds(pair_stamp - *newest) <= dropout_s;
}

bool pair_ready(std::size_t complete_pairs, int queue_depth, core::TimeNs pair_stamp, core::TimeNs arrived_ns,
                std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns, double max_wait_s) {
  if (complete_pairs > static_cast<std::size_t>(queue_depth)) return true;
  if (newest_odometry && *newest_odometry >= pair_stamp) return true;
  return core::to_seconds(now_ns - arrived_ns) >= max_wait_s;
}

std::uint64_t StreamGapCounter::missing(core::TimeNs stamp_ns) {
  if (!has_last_) {
    has_last_ = true;
    last_ = stamp_ns;
    return 0;
  }
  if (stamp_ns <= last_) return 0;
  const core::TimeNs dt = stamp_ns - last_;
  last_ = stamp_ns;
  if (period_ == 0 || dt < period_) period_ = dt;
  const double n = static_cast<double>(dt) / static_cast<double>(period_);
  return n > 1.5 ? static_cast<std::uint64_t>(std::llround(n)) - 1 : 0;
}

std::uint64_t StereoPairer::add(bool left, ArrivedImage image) {
  const core::TimeNs stamp = image.image.header.stamp_ns;
  const std::uint64_t lost = left ? left_gaps_.missing(stamp) : 0;
  if (policy_.mono && left) {  // no partner needed: an empty placeholder completes the pair
    ArrivedImage none;
    none.capture_wall_ns = image.capture_wall_ns;
    none.arrived_ns = image.arrived_ns;
    rights_[stamp] = std::move(none);
  }
  (left ? lefts_ : rights_)[stamp] = std::move(image);
  return lost;
}

bool StereoPairer::ready(std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns) const {
  std::size_t complete = 0;
  std::optional<core::TimeNs> oldest;
  for (const auto& kv : lefts_)
    if (rights_.count(kv.first)) {
      if (!oldest) oldest = kv.first;
      ++complete;
    }
  if (!oldest) return false;
  const double wait_s = waits_for_odometry(policy_.motion_prior, newest_odometry, *oldest) ? policy_.max_odometry_wait_s : 0.0;
  return pair_ready(complete, policy_.queue_depth, *oldest, std::max(lefts_.at(*oldest).arrived_ns, rights_.at(*oldest).arrived_ns),
                    newest_odometry, now_ns, wait_s);
}

std::uint64_t StereoPairer::drop_unpaired(core::TimeNs now_ns) {
  std::uint64_t dropped = 0;
  for (auto* side : {&lefts_, &rights_}) {
    const auto* other = side == &lefts_ ? &rights_ : &lefts_;
    for (auto it = side->begin(); it != side->end();) {
      if (!other->count(it->first) && core::to_seconds(now_ns - it->second.arrived_ns) > policy_.pair_timeout_s) {
        ++dropped;
        it = side->erase(it);
      } else {
        ++it;
      }
    }
  }
  return dropped;
}

StereoPairer::Taken StereoPairer::take(std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns) {
  Taken out;
  std::vector<core::TimeNs> complete;
  for (const auto& [t, p] : lefts_)
    if (rights_.count(t)) complete.push_back(t);
  if (complete.empty() || !ready(newest_odometry, now_ns)) return out;
  while (complete.size() > static_cast<std::size_t>(policy_.queue_depth)) {
    lefts_.erase(complete.front());
    rights_.erase(complete.front());
    complete.erase(complete.begin());
    ++out.overload;
  }
  const core::TimeNs t = complete.front();
  out.pair.emplace(std::move(lefts_[t]), std::move(rights_[t]));
  lefts_.erase(t);
  rights_.erase(t);
  // Anything older than this pair can never be completed now.
  lefts_.erase(lefts_.begin(), lefts_.lower_bound(t));
  rights_.erase(rights_.begin(), rights_.lower_bound(t));
  return out;
}

core::Result<core::FeatureFrame> PairProcessor::process(const ArrivedImage& left, const ArrivedImage& right, const OdometryHistory& odom,
                                                        core::ServiceCounters& counters) {
  const core::TimeNs stamp = left.image.header.stamp_ns;
  if (const auto newest = odom.newest(); newest && *newest < stamp) counters.count("odometry_late");
  auto lm = vision::to_gray_mat(left.image);
  auto rm = mono_ ? core::Result<cv::Mat>(cv::Mat()) : vision::to_gray_mat(right.image);
  if (!lm || !rm) {
    const auto& e = lm ? rm.error() : lm.error();
    counters.rejected(e.kind);
    return e;
  }
  return process(*lm, *rm, stamp, left.capture_wall_ns, odom, counters);
}

core::Result<core::FeatureFrame> PairProcessor::process(const cv::Mat& lm, const cv::Mat& rm, core::TimeNs stamp, core::TimeNs capture_wall_ns,
                                                        const OdometryHistory& odom, core::ServiceCounters& counters) {
  if (prev_stamp_ && stamp <= *prev_stamp_) {
    counters.rejected("out_of_order");
    return core::make_error("out_of_order", "pair stamped " + std::to_string(stamp) + " ns is not after the last one");
  }
  const auto cur_pose = odom.at(stamp);
  const auto prev_pose = prev_stamp_ ? odom.at(*prev_stamp_) : std::nullopt;
  const PriorChoice prior = choose_prior(motion_prior_, prev_pose && cur_pose, !prev_stamp_);
  core::Isometry3 T_prev_curr = core::Isometry3::Identity();
  if (prior == PriorChoice::kOdometry) T_prev_curr = core::to_isometry(core::Pose2::between(*prev_pose, *cur_pose));
  else if (prior == PriorChoice::kIdentity && prev_stamp_) counters.count("no_odometry_prediction");
  core::Result<core::FeatureFrame> frame = core::make_error("internal", "not processed");
  if (mono_) {  // monocular: the odometry's prediction or none
    if (prior == PriorChoice::kPredicted && prev_stamp_) counters.count("no_odometry_prediction");
    frame = frontend_.process_mono(lm, stamp, T_prev_curr);
  } else if (prior == PriorChoice::kPredicted) {
    counters.count("visual_prior");
    frame = frontend_.process_predicted(lm, rm, stamp);
  } else {
    frame = frontend_.process(lm, rm, stamp, T_prev_curr);
  }
  if (!frame) {
    counters.rejected(frame.error().kind);
    return frame;
  }
  prev_stamp_ = stamp;
  for (auto& f : frame->features)
    if (f.track_id != 0) f.track_id += id_base_;
  frame->capture_wall_ns = capture_wall_ns;
  frame->processed_wall_ns = core::wall_now_ns();
  return frame;
}

}  // namespace dvslam::runtime
