#include "dvslam/runtime/estimator_session.hpp"

#include "dvslam/runtime/map_extension.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "dvslam/checkpoint/writer.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"

namespace dvslam::runtime {

namespace {
/// The status counters that mirror the pipeline's: the map policy (window, fused duplicates, culled
/// one-off landmarks) and the motion source of the frames.
std::array<std::pair<const char*, std::uint64_t>, 10> pipeline_counts(const estimation::PipelineCounters& pc) {
  return {{{"map.archived", pc.archived},
           {"map.reactivated", pc.reactivated},
           {"map.restarted", pc.restarted},
           {"map.merged", pc.merged},
           {"map.culled", pc.culled},
           {"map.aliases_expired", pc.aliases_expired},
           {"motion.visual", pc.visual_motion},
           {"motion.visual_failed", pc.visual_motion_failed},
           {"motion.visual_fallback", pc.visual_fallback},
           {"motion.constant_velocity", pc.constant_velocity}}};
}
}  // namespace

PipelineCounterMirror::PipelineCounterMirror(const estimation::PipelineCounters& start) {
  const auto now = pipeline_counts(start);
  static_assert(std::tuple_size_v<decltype(now)> == std::tuple_size_v<decltype(seen_)>);
  for (std::size_t i = 0; i < now.size(); ++i) seen_[i] = now[i].second;
}

void PipelineCounterMirror::mirror(const estimation::PipelineCounters& pc, core::ServiceCounters& counters) {
  const auto now = pipeline_counts(pc);
  for (std::size_t i = 0; i < now.size(); ++i) {
    if (now[i].second > seen_[i]) counters.count(now[i].first, now[i].second - seen_[i]);
    seen_[i] = now[i].second;
  }
}

bool ResumeGuard::stale(core::TimeNs odometry_stamp_ns, core::TimeNs now_ns) {
  if (!active_) return false;
  if (odometry_stamp_ns + tolerance_ >= cursor_) {  // the stream continues where the checkpoint stopped
    active_ = false;
    return false;
  }
  if (behind_++ == 0) first_behind_ns_ = now_ns;
  if (behind_ >= limit_ && now_ns - first_behind_ns_ >= window_) {
    active_ = false;
    return true;
  }
  return false;
}

std::optional<std::size_t> GroundTruthStart::anchor(const std::deque<core::Odometry>& odometry) const {
  for (std::size_t i = 0; i < odometry.size(); ++i)
    if (at(odometry[i].header.stamp_ns)) return i;
  return std::nullopt;
}

core::EstimatorDiagnostics diagnostics_message(const estimation::FrameResult& r, const std::string& instance, std::size_t landmarks) {
  core::EstimatorDiagnostics d;
  d.header = {r.stamp_ns, "map"};
  d.filter = instance;
  d.frame_index = r.frame_index;
  d.updates = static_cast<std::uint32_t>(r.report.updates);
  d.rejected = static_cast<std::uint32_t>(r.report.rejected);
  d.new_landmarks = static_cast<std::uint32_t>(r.report.new_landmarks);
  d.nis = r.report.updates > 0 ? r.report.nis_sum / r.report.updates : 0.0;
  d.landmarks = static_cast<std::uint32_t>(landmarks);
  d.step_time_us = r.step_time_us;
  d.pose_covariance_trace = r.P_rr.trace();
  for (const auto& psi : r.report.psi_diagonal)
    for (int i = 0; i < 3; ++i)
      if (std::isfinite(psi(i))) d.psi_diagonal.push_back(psi(i));  // 2-D observations (mono) pad with NaN
  for (const auto& e : r.report.posterior_errors)
    for (int i = 0; i < e.size(); ++i) d.posterior_errors.push_back(e(i));
  d.capture_wall_ns = r.capture_wall_ns;
  d.features_wall_ns = r.features_wall_ns;
  return d;
}

EstimatorSession::EstimatorSession(SessionOptions opt, PipelineFactory make, core::ServiceCounters& counters,
                                   std::shared_ptr<spdlog::logger> log, core::TimeNs now_ns)
    : opt_(std::move(opt)), make_(std::move(make)), counters_(counters), log_(std::move(log)), pipeline_(make_()),
      last_checkpoint_ns_(now_ns) {}

void EstimatorSession::start_fresh() {
  if (opt_.extend)
    log_->info("map mode extend: relocalizing in the map ({} landmarks) before starting", opt_.extend->landmarks());
  else if (!opt_.initial_pose_from_ground_truth)
    pipeline_->initialize(opt_.initial_pose, opt_.initial_covariance);
  else
    log_->info("waiting for the first ground-truth pose to initialize");
}

bool EstimatorSession::start(const std::string& checkpoint_dir) {
  if (!checkpoint_dir.empty()) {
    auto r = checkpoint::resume(checkpoint_dir, opt_.instance, *pipeline_);
    const auto& skipped = r ? r->skipped : std::vector<checkpoint::SkippedFile>{};
    for (const auto& sk : skipped) {
      log_->warn("checkpoint {} skipped ({}: {})", sk.path, sk.error.kind, sk.error.detail);
      counters_.count("checkpoint.skipped." + sk.error.kind);
    }
    if (r) {
      const auto& c = r->checkpoint;
      odometry_received_ = c.last_odometry_sequence;
      start_stamp_ = c.stamp_ns == estimation::SlamPipeline::kNoFrame ? 0 : c.stamp_ns;
      guard_ = ResumeGuard(c.last_odometry_stamp_ns);
      resumed_ = true;
      counters_.count("checkpoint.resumed");
      const auto& f = pipeline_->filter();
      log_->info("resumed from {}: frame {}, t = {:.3f} s, pose ({:.3f}, {:.3f}, {:.3f}), {} landmarks in the filter + {} archived",
                 r->path, c.pipeline.frames, core::to_seconds(c.stamp_ns), f.pose().x, f.pose().y, f.pose().theta,
                 f.num_landmarks(), pipeline_->archived_landmarks());
    } else if (r.error().detail.rfind("no checkpoint", 0) == 0) {
      log_->info("no checkpoint in {}: starting fresh", checkpoint_dir);
    } else {
      log_->error("{}; starting fresh", r.error().detail);
      counters_.count("checkpoint.none_usable");
      pipeline_ = make_();  // the refused files may have left a partial filter behind
    }
  }
  odometry_received_at_resume_ = odometry_received_;
  frames_at_checkpoint_ = frames_;
  if (!resumed_) start_fresh();
  // Pipeline counters already mirrored (from the resumed state's values: the status counts this
  // process's work).
  map_counts_.emplace(pipeline_->counters());
  return resumed_;
}

bool EstimatorSession::accept(const core::FeatureFrame& frame) {
  // The front-end numbers its frames 0, 1, 2, ...: a gap is frames that never reached this estimator
  // (a link outage longer than the writer's history, or samples replaced in a full queue).
  const std::uint64_t idx = frame.frame_index;
  if (last_frame_index_ && idx > *last_frame_index_ + 1) counters_.dropped("lost_in_transit", idx - *last_frame_index_ - 1);
  last_frame_index_ = idx;
  // A frame this estimator cannot use: counted, logged (the first and every 100th), not processed.
  if (const auto no = estimation::refuse_frame(opt_.observation, opt_.camera, frame)) {
    if (refused_++ % 100 == 0) log_->error("frame {} refused ({} so far): {}", idx, refused_, no->why);
    counters_.rejected(no->counter);
    return false;
  }
  return true;
}

void EstimatorSession::start_at_ground_truth(std::deque<core::Odometry>& odo, const core::FeatureFrame* fr) {
  // Before the start: keep the odometry (bounded) until the ground truth covers one of its stamps.
  for (auto& o : odo) pre_start_.push_back(std::move(o));
  odo.clear();
  while (pre_start_.size() > 5000) pre_start_.pop_front();
  if (auto i = ground_truth_.anchor(pre_start_)) {
    const auto r0 = *ground_truth_.at(pre_start_[*i].header.stamp_ns);
    pipeline_->initialize(r0, opt_.initial_covariance);
    start_stamp_ = pre_start_[*i].header.stamp_ns;
    log_->info(
        "initialized at the ground-truth pose ({:.3f}, {:.3f}, {:.3f}) at t = {:.3f} s (first odometry sample it covers; "
        "odometry held from t = {:.3f} s, ground truth from t = {:.3f} s)",
        r0.x, r0.y, r0.theta, core::to_seconds(start_stamp_), core::to_seconds(pre_start_.front().header.stamp_ns),
        core::to_seconds(ground_truth_.first_stamp()));
    odo.assign(pre_start_.begin() + static_cast<std::ptrdiff_t>(*i), pre_start_.end());
    pre_start_.clear();
    return;
  }
  if (fr && pipeline_->options().odometry != estimation::SlamPipelineOptions::OdometrySource::kWheel) {
    // No wheel odometry to anchor on: start at the ground truth of the first frame it covers.
    if (auto r0 = ground_truth_.at(fr->header.stamp_ns)) {
      pipeline_->initialize(*r0, opt_.initial_covariance);
      start_stamp_ = fr->header.stamp_ns;
      log_->info("initialized at the ground-truth pose ({:.3f}, {:.3f}, {:.3f}) of the first frame (t = {:.3f} s)", r0->x, r0->y,
                 r0->theta, core::to_seconds(start_stamp_));
    }
  }
}

bool EstimatorSession::abandon_if_stale(std::deque<core::Odometry>& odo, core::TimeNs now_ns) {
  bool stale = false;
  for (const auto& o : odo) stale = stale || guard_.stale(o.header.stamp_ns, now_ns);
  if (!stale) return false;
  // The odometry stream restarted behind the checkpoint (another run's state directory): the resumed
  // state cannot be continued. Start over; the checkpoint files stay for inspection.
  log_->error(
      "odometry is stamped before the resumed checkpoint (t = {:.3f} s vs {:.3f} s): the stream restarted; abandoning the "
      "checkpoint and starting fresh",
      core::to_seconds(odo.back().header.stamp_ns), core::to_seconds(pipeline_->last_odometry_stamp()));
  counters_.count("checkpoint.stale");
  pipeline_ = make_();
  map_counts_.emplace(pipeline_->counters());
  dropped_no_odometry_ = 0;
  start_stamp_ = 0;
  start_fresh();
  for (auto& o : odo) pre_start_.push_back(std::move(o));
  return true;
}

void EstimatorSession::hold_before_start(core::FeatureFrame frame) {
  // The writer's history is 15 s (150 frames): a ground truth later than that is a start later than
  // the frames; what falls out is counted.
  constexpr std::size_t kMaxHeld = 150;
  held_.push_back(std::move(frame));
  while (held_.size() > kMaxHeld) {
    held_.pop_front();
    counters_.dropped("before_start");
  }
}

std::deque<core::FeatureFrame> EstimatorSession::frames_to_process(std::optional<core::FeatureFrame> fr) {
  std::deque<core::FeatureFrame> frames;
  frames.swap(held_);
  if (fr) frames.push_back(std::move(*fr));
  std::deque<core::FeatureFrame> keep;
  for (auto& f : frames) {
    if (resumed_ && f.header.stamp_ns <= start_stamp_) {  // replayed, processed before the crash
      counters_.count("replay.already_processed");
    } else if (f.header.stamp_ns < start_stamp_) {  // before the start: nothing to predict from
      counters_.dropped("before_start");
    } else {
      keep.push_back(std::move(f));
    }
  }
  return keep;
}

bool EstimatorSession::start_in_map(std::deque<core::Odometry>& odo, const std::optional<core::FeatureFrame>& fr) {
  for (auto& o : odo) pre_start_.push_back(std::move(o));
  odo.clear();
  while (pre_start_.size() > 5000) pre_start_.pop_front();
  if (!fr) return false;
  const auto r = opt_.extend->relocalize(*fr);
  if (!r) {
    if (relocalize_failures_++ % 50 == 0)
      log_->info("extend: frame {} not relocalized yet ({}: {})", fr->frame_index, r.error().kind, r.error().detail);
    counters_.dropped("before_start");
    return false;
  }
  pipeline_->initialize(r->pose, r->covariance * opt_.extend_inflation);
  opt_.extend->install(*pipeline_);
  start_stamp_ = fr->header.stamp_ns;
  // The odometry from the last sample at or before the frame: its cursor starts there.
  std::size_t i = 0;
  while (i + 1 < pre_start_.size() && pre_start_[i + 1].header.stamp_ns <= start_stamp_) ++i;
  odo.assign(pre_start_.begin() + static_cast<std::ptrdiff_t>(std::min(i, pre_start_.size())), pre_start_.end());
  pre_start_.clear();
  counters_.count("tracking.relocalized");
  relocalized_reason_ = "relocalized in the map: " + std::to_string(r->inliers) + " of " + std::to_string(r->matches) + " matches fit";
  log_->info("extend: relocalized at frame {} ({:.3f}, {:.3f}, {:.3f}; {} of {} matches fit): mapping on from there in the map",
             fr->frame_index, r->pose.x, r->pose.y, r->pose.theta, r->inliers, r->matches);
  return true;
}

SessionOutput EstimatorSession::step(std::optional<core::FeatureFrame> fr, core::TimeNs now) {
  SessionOutput out;
  if (fr && !accept(*fr)) fr.reset();
  std::deque<core::Odometry> odo;
  std::deque<core::PlaceMatch> pms;
  odo.swap(odometry_in_);
  pms.swap(matches_in_);
  if (!pipeline_->initialized() && opt_.extend) {
    if (!start_in_map(odo, fr)) return out;
  }
  if (!pipeline_->initialized()) start_at_ground_truth(odo, !held_.empty() ? &held_.front() : (fr ? &*fr : nullptr));
  if (!pipeline_->initialized()) {
    // Not started yet (the ground truth has not arrived): the frame waits for the start, so a late
    // ground truth costs no frame that its history covers.
    if (fr) hold_before_start(std::move(*fr));
    return out;
  }
  auto frames = frames_to_process(std::move(fr));
  if (abandon_if_stale(odo, now)) return out;
  if (resumed_ && odometry_received_at_resume_ == odometry_received_ && !odo.empty())
    log_->info("first odometry after the resume: t = {:.3f} s (checkpoint cursor {:.3f} s); {} samples",
               core::to_seconds(odo.front().header.stamp_ns), core::to_seconds(pipeline_->last_odometry_stamp()), odo.size());
  odometry_received_ += odo.size();
  for (const auto& o : odo) pipeline_->add_odometry(o);
  for (const auto& pm : pms) {
    const auto n = pipeline_->add_place_match(pm);
    counters_.count("place_matches");
    if (n > 0) log_->info("place match: {} tracks re-associated with old landmarks", n);
  }
  if (frames.empty()) {
    for (const auto& r : pipeline_->poll(now)) emit(r, out);
  } else {
    for (auto& f : frames) {
      if (opt_.extend) {  // the frame's tracks that see map landmarks update those, not new ones
        if (const auto pm = opt_.extend->associate(f, *pipeline_)) {
          pipeline_->add_place_match(*pm);
          counters_.count("extend.associations", pm->correspondences.size());
        }
      }
      for (const auto& r : pipeline_->add_frame(std::move(f), now)) emit(r, out);
    }
  }
  if (const auto d = pipeline_->counters().frames_dropped_no_odometry; d > dropped_no_odometry_) {
    counters_.dropped("no_odometry", d - dropped_no_odometry_);
    dropped_no_odometry_ = d;
  }
  map_counts_->mirror(pipeline_->counters(), counters_);
  if (opt_.checkpoint_every_s > 0 && frames_ > frames_at_checkpoint_ &&
      now - last_checkpoint_ns_ >= static_cast<core::TimeNs>(opt_.checkpoint_every_s * 1e9)) {
    out.checkpoint = checkpoint();
    last_checkpoint_ns_ = now;
    frames_at_checkpoint_ = frames_;
  }
  return out;
}

SessionOutput EstimatorSession::finish() {
  SessionOutput out;
  if (!held_.empty()) {  // the stream ended before the start
    counters_.dropped("before_start", held_.size());
    held_.clear();
  }
  for (const auto& r : pipeline_->flush()) emit(r, out);
  return out;
}

checkpoint::Checkpoint EstimatorSession::checkpoint() const {
  auto c = checkpoint::capture(*pipeline_);
  c.instance = opt_.instance;
  c.last_odometry_sequence = odometry_received_;
  return c;
}

core::LandmarkArray EstimatorSession::map_message(const core::Header& h) const {
  core::LandmarkArray map;
  map.header = h;
  map.filter = opt_.instance;
  for (const auto& l : pipeline_->map()) {  // the filter's landmarks and the archived ones
    core::Landmark out;
    const auto xyz = estimation::landmark_xyz(l, &out.covariance);  // inverse depth converted (§4.2)
    if (!xyz) continue;
    out.id = l.id;
    out.position = *xyz;
    if (const auto* d = pipeline_->descriptors().find(l.id)) out.descriptor = *d;
    out.observations = l.observations;
    out.active = l.active;
    map.landmarks.push_back(out);
  }
  return map;
}

void EstimatorSession::track_status(const estimation::FrameResult& r, core::EstimatorDiagnostics& d) {
  // Mapping: a frame that neither updates nor adds a landmark leaves the pose to the odometry alone; a
  // run of them (a covered or blind camera, a front-end that lost everything) is `lost`. A kidnap while
  // mapping looks like a new place and is not detected here (the localize mode detects it).
  constexpr int kLostAfter = 5;
  const bool blind = r.report.updates == 0 && r.report.new_landmarks == 0;
  blind_frames_ = blind ? blind_frames_ + 1 : 0;
  const bool lost = blind_frames_ >= kLostAfter;
  d.tracking_state = lost ? "lost" : "tracking";
  d.tracking_reason = lost ? std::to_string(blind_frames_) + " frames without a usable observation (odometry alone)"
                           : std::to_string(r.report.updates) + " updates, " + std::to_string(r.report.new_landmarks) + " new landmarks";
  if (!relocalized_reason_.empty() && !lost) {  // extend: the first frame after the start in the map
    d.tracking_state = "relocalized";
    d.tracking_reason = std::move(relocalized_reason_);
    relocalized_reason_.clear();
  }
  if (lost != was_lost_) {
    counters_.count(lost ? "tracking.lost" : "tracking.recovered");
    if (lost) log_->warn("tracking lost: {}", d.tracking_reason);
    else log_->info("tracking again after {} frames without observations", blind_run_);
  }
  blind_run_ = blind_frames_ > 0 ? blind_frames_ : blind_run_;
  was_lost_ = lost;
}

void EstimatorSession::emit(const estimation::FrameResult& r, SessionOutput& out) {
  const core::Header h{r.stamp_ns, "map"};
  out.poses.push_back(core::PoseWithCovarianceStamped::from_pose2(h, r.pose, r.P_rr));
  out.diagnostics.push_back(diagnostics_message(r, opt_.instance, pipeline_->filter().num_landmarks()));
  track_status(r, out.diagnostics.back());
  ++frames_;
  counters_.processed();
  if (r.extrapolated) counters_.count("extrapolated");
  if (opt_.map_every > 0 && frames_ % static_cast<std::uint64_t>(opt_.map_every) == 0) out.maps.push_back(map_message(h));
  if (frames_ % 100 == 0)
    log_->info("{} frames: pose ({:.2f}, {:.2f}, {:.2f}), {} landmarks, {:.0f} µs/frame", frames_, r.pose.x, r.pose.y, r.pose.theta,
               pipeline_->filter().num_landmarks(), r.step_time_us);
}

void EstimatorSession::log_summary() const {
  const auto& pc = pipeline_->counters();
  log_->info(
      "{} frames processed; {} landmarks in the filter, {} archived ({} archivings, {} reactivations); odometry: {} samples, {} "
      "out of order, {} gaps; {} frames extrapolated, {} out of order",
      frames_, pipeline_->filter().num_landmarks(), pipeline_->archived_landmarks(), pc.archived, pc.reactivated, pc.odometry,
      pc.odometry_out_of_order, pc.odometry_gaps, pc.extrapolated, pc.frames_out_of_order);
}

}  // namespace dvslam::runtime
