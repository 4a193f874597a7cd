#include "dvslam/estimator/estimator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <mutex>
#include <unordered_map>

#include "dvslam/checkpoint/writer.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::estimator {
namespace tp = transport::topics;

void CheckpointOptions::load(core::ConfigNode& n) {
  n.get("dir", dir);
  n.get("every_s", every_s, core::Range{0.05, 86400.0});
  n.get("keep", keep, core::Range{1, 1000});
  n.get("resume", resume);
}

void Options::load(core::ConfigNode& n) {
  const auto kinds = estimation::builtin_filters().kinds();
  n.get("filter", filter, std::set<std::string>(kinds.begin(), kinds.end()));
  n.get("instance", instance);
  if (instance.empty()) instance = filter;
  n.get("initial_pose", initial_pose);
  n.get("initial_sigma", initial_sigma);
  n.get("initial_pose_from_ground_truth", initial_pose_from_ground_truth);
  n.get("map_every", map_every, core::Range{0, 1000000});
  n.get("use_place_matches", use_place_matches);
  n.get("features_topic", features_topic);
  if (auto why = transport::topics::check_name(features_topic); !why.empty()) n.fail("features_topic", why);
  auto c = n.child("common");
  estimation::load_filter_options(c, common);
  auto p = n.child("pipeline");
  pipeline.load(p);
  auto ck = n.child("checkpoint");
  checkpoint.load(ck);
  if (initial_pose.size() != 3) n.fail("initial_pose", "expected [x, y, theta]");
  if (initial_sigma.size() != 3) n.fail("initial_sigma", "expected [sigma_x, sigma_y, sigma_theta]");
  for (char ch : instance)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'))
      n.fail("instance", "use letters, digits and '_' (it is a topic name part)");
}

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
  for (std::size_t i = 0; i < now.size(); ++i) seen_[i] = now[i].second;
}

void PipelineCounterMirror::mirror(const estimation::PipelineCounters& pc, transport::ServiceCounters& counters) {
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

void GroundTruthStart::add_ground_truth(core::TimeNs stamp_ns, const core::Pose2& pose) {
  if (!history_.empty() && stamp_ns <= history_.back().first) return;  // out of order: ignored
  history_.emplace_back(stamp_ns, pose);
  while (history_.size() > 600) history_.pop_front();
}

std::optional<core::Pose2> GroundTruthStart::at(core::TimeNs t, core::TimeNs tolerance_ns) const {
  if (history_.empty()) return std::nullopt;
  auto it =
      std::lower_bound(history_.begin(), history_.end(), t, [](const auto& a, core::TimeNs x) { return a.first < x; });
  if (it != history_.end() && it->first == t) return it->second;
  if (it != history_.end() && it != history_.begin()) {
    const auto& [t0, p0] = *(it - 1);
    const auto& [t1, p1] = *it;
    const double a = static_cast<double>(t - t0) / static_cast<double>(t1 - t0);
    return core::Pose2{p0.x + a * (p1.x - p0.x), p0.y + a * (p1.y - p0.y),
                       core::wrap_angle(p0.theta + a * core::wrap_angle(p1.theta - p0.theta))};
  }
  const auto& nearest = it == history_.end() ? history_.back() : history_.front();
  if (std::llabs(nearest.first - t) <= tolerance_ns) return nearest.second;
  return std::nullopt;
}

std::optional<std::size_t> GroundTruthStart::anchor(const std::deque<core::Odometry>& odometry) const {
  for (std::size_t i = 0; i < odometry.size(); ++i)
    if (at(odometry[i].header.stamp_ns)) return i;
  return std::nullopt;
}

namespace {
bool is_mono(const estimation::SlamPipelineOptions& p) {
  return p.observation == estimation::SlamPipelineOptions::ObservationKind::kMonoPixel;
}
}  // namespace

std::unique_ptr<estimation::SlamPipeline> Estimator::make_pipeline(const std::optional<estimation::MonoCamera>& camera) const {
  auto section = core::ConfigNode::from_string(filter_yaml_, "estimator.filter_options");
  estimation::PipelineSpec spec;
  spec.filter = opt_.filter;
  spec.pipeline = opt_.pipeline;
  spec.common = opt_.common;
  spec.filter_section = &section;
  spec.camera = camera;
  auto p = estimation::assemble_pipeline(spec);
  if (!p) throw core::ConfigError("estimator", is_mono(opt_.pipeline) ? "pipeline.observation" : "filter", p.error().detail);
  section.finish();  // keys no option read
  return std::move(*p);
}

Estimator::Estimator(const Options& opt, core::ConfigNode& filter_section, service::Context& ctx) : opt_(opt) {
  // The filter's options are read (and checked) here, from the section; the pipelines are built again
  // from its text (a monocular one once the first frame brings the camera).
  filter_yaml_ = YAML::Dump(filter_section.yaml());
  for (const auto& k : filter_section.keys()) filter_section.consume(k);
  // A placeholder camera for the monocular check of the options: the real one comes with the frames.
  const std::optional<estimation::MonoCamera> probe_camera =
      is_mono(opt_.pipeline) ? std::optional<estimation::MonoCamera>(estimation::MonoCamera{}) : std::nullopt;
  pipeline_ = make_pipeline(probe_camera);
  if (is_mono(opt_.pipeline)) pipeline_.reset();  // built by build_mono_pipelines()
  checkpoint_dir_ = opt_.checkpoint.dir.empty()
                        ? std::string(std::getenv("DVSLAM_STATE_DIR") ? std::getenv("DVSLAM_STATE_DIR") : "")
                        : ctx.resolve(opt_.checkpoint.dir);
  if (!checkpoint_dir_.empty() && pipeline_) spare_ = make_pipeline(std::nullopt);
  ctx.log->info("filter {} ({}) publishing as rt/dvslam/{}/...; checkpoints: {}", opt_.filter,
                is_mono(opt_.pipeline) ? "monocular: inverse-depth landmarks, the camera of the first frame" : "stereo points",
                opt_.instance,
                checkpoint_dir_.empty() ? std::string("off") : checkpoint_dir_ + "/" + opt_.instance + "-<seq>.ckpt");
}

bool Estimator::build_mono_pipelines(service::Context& ctx) {
  // The frames carry the front-end's rectified left camera and its mounting; the history of the
  // features writer (TRANSIENT_LOCAL) delivers this first frame to the main reader again.
  transport::Subscriber<core::FeatureFrame> probe(ctx.participant, opt_.features_topic, transport::topics::qos::kFeaturesReplay,
                                                  nullptr);
  ctx.log->info("monocular: waiting for the first feature frame (its camera)");
  while (!ctx.stop.stop_requested()) {
    auto fr = probe.wait_take(std::chrono::milliseconds(100));
    if (!fr) continue;
    if (auto why = estimation::observation_kind_mismatch(opt_.pipeline.observation, fr->msg); !why.empty()) {
      ctx.counters->rejected("observation_kind");
      ctx.log->error("frame {} refused: {}", fr->msg.frame_index, why);
      continue;
    }
    camera_ = estimation::camera_of(fr->msg);
    try {
      pipeline_ = make_pipeline(camera_);
      if (!checkpoint_dir_.empty()) spare_ = make_pipeline(camera_);
    } catch (const core::ConfigError& e) {
      ctx.counters->rejected("camera");
      ctx.log->error("frame {}: unusable camera: {}", fr->msg.frame_index, e.what());
      camera_.reset();
      continue;
    }
    ctx.log->info("monocular: camera {}x{}, fx {:.1f}, fy {:.1f}, cx {:.1f}, cy {:.1f} from frame {}", camera_->camera.width,
                  camera_->camera.height, camera_->camera.fx, camera_->camera.fy, camera_->camera.cx, camera_->camera.cy,
                  fr->msg.frame_index);
    return true;
  }
  return false;
}

int Estimator::run(service::Context& ctx) {
  if (!pipeline_ && !build_mono_pipelines(ctx)) return 0;
  std::mutex m;
  std::deque<core::Odometry> odom_in;
  std::deque<core::PlaceMatch> matches_in;
  GroundTruthStart gt_start;
  const Eigen::Matrix3d P0 =
      Eigen::Vector3d(opt_.initial_sigma[0] * opt_.initial_sigma[0], opt_.initial_sigma[1] * opt_.initial_sigma[1],
                      opt_.initial_sigma[2] * opt_.initial_sigma[2])
          .asDiagonal();
  std::unordered_map<std::uint64_t, core::Descriptor> descriptors;  // landmark id → a descriptor
  std::uint64_t frames = 0;
  std::uint64_t odometry_received = 0;
  core::TimeNs start_stamp = 0;
  ResumeGuard guard;
  auto start_fresh = [&] {
    if (!opt_.initial_pose_from_ground_truth) {
      pipeline_->initialize({opt_.initial_pose[0], opt_.initial_pose[1], opt_.initial_pose[2]}, P0);
    } else {
      ctx.log->info("waiting for the first ground-truth pose to initialize");
    }
  };
  bool resumed = false;
  if (!checkpoint_dir_.empty() && opt_.checkpoint.resume) {
    auto r = checkpoint::resume(checkpoint_dir_, opt_.instance, *pipeline_);
    const auto& skipped = r ? r->skipped : std::vector<checkpoint::SkippedFile>{};
    for (const auto& sk : skipped) {
      ctx.log->warn("checkpoint {} skipped ({}: {})", sk.path, sk.error.kind, sk.error.detail);
      ctx.counters->count("checkpoint.skipped." + sk.error.kind);
    }
    if (r) {
      const auto& c = r->checkpoint;
      for (const auto& d : c.descriptors)
        if (!d.views.empty()) descriptors.emplace(d.landmark_id, d.views.front());
      odometry_received = c.last_odometry_sequence;
      start_stamp = c.stamp_ns == estimation::SlamPipeline::kNoFrame ? 0 : c.stamp_ns;
      guard = ResumeGuard(c.last_odometry_stamp_ns);
      resumed = true;
      ctx.counters->count("checkpoint.resumed");
      ctx.log->info(
          "resumed from {}: frame {}, t = {:.3f} s, pose ({:.3f}, {:.3f}, {:.3f}), {} landmarks in the filter + {} "
          "archived",
          r->path, c.pipeline.frames, static_cast<double>(c.stamp_ns) * 1e-9, pipeline_->filter().pose().x,
          pipeline_->filter().pose().y, pipeline_->filter().pose().theta, pipeline_->filter().num_landmarks(),
          pipeline_->archived_landmarks());
    } else if (r.error().detail.rfind("no checkpoint", 0) == 0) {
      ctx.log->info("no checkpoint in {}: starting fresh", checkpoint_dir_);
    } else {
      ctx.log->error("{}; starting fresh", r.error().detail);
      ctx.counters->count("checkpoint.none_usable");
      std::swap(pipeline_, spare_);  // the refused files may have left a partial filter behind
    }
  }
  if (!resumed) start_fresh();
  // Odometry and features are read TRANSIENT_LOCAL (odometry_reader, features_replay_reader): the
  // writers' histories bring a resumed estimator what it missed between its checkpoint and now (what
  // it already processed is older than its cursor and is skipped by the pipeline), and one that
  // matched the drivers or the front-end late (discovery across a lossy link took > 3 s in
  // system.faults netem) the samples since the start.
  // Without wheel odometry (pipeline.odometry: visual | none) the stream is not read at all (a reader
  // without writer is a deployment fault on the status topic: transport.no_writer).
  std::unique_ptr<transport::Subscriber<core::Odometry>> odom;
  if (opt_.pipeline.odometry == estimation::SlamPipelineOptions::OdometrySource::kWheel)
    odom = std::make_unique<transport::Subscriber<core::Odometry>>(ctx.participant, tp::kOdometry, tp::qos::kOdometry, ctx.counters,
                                                                   [&](core::Odometry&& o, const transport::SampleMeta&) {
                                                                     std::lock_guard<std::mutex> lock(m);
                                                                     odom_in.push_back(std::move(o));
                                                                   });
  auto features = std::make_unique<transport::Subscriber<core::FeatureFrame>>(
      ctx.participant, opt_.features_topic, tp::qos::kFeaturesReplay, ctx.counters);
  if (resumed)
    ctx.log->info(
        "subscribed with the replay profiles: the odometry and features since the checkpoint are delivered again");
  std::unique_ptr<transport::Subscriber<core::PlaceMatch>> places;
  if (opt_.use_place_matches) {
    places = std::make_unique<transport::Subscriber<core::PlaceMatch>>(
        ctx.participant, tp::kPlaceMatch, tp::qos::kPlaceMatch, ctx.counters,
        [&](core::PlaceMatch&& pm, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(m);
          matches_in.push_back(std::move(pm));
        });
  }
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> gt;
  if (opt_.initial_pose_from_ground_truth) {
    transport::SubscriberOptions so;
    so.check_stamp_order = false;
    gt = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(
        ctx.participant, tp::kGroundTruth, tp::qos::kGroundTruth, nullptr,
        [&](core::PoseWithCovarianceStamped&& p, const transport::SampleMeta&) {
          std::lock_guard<std::mutex> lock(m);
          gt_start.add_ground_truth(p.header.stamp_ns, p.pose2());
        },
        so);
  }
  transport::Publisher<core::PoseWithCovarianceStamped> pose_pub(ctx.participant, tp::estimator_pose(opt_.instance),
                                                                 tp::qos::kPose);
  transport::Publisher<core::LandmarkArray> map_pub(ctx.participant, tp::estimator_map(opt_.instance), tp::qos::kMap);
  transport::Publisher<core::EstimatorDiagnostics> diag_pub(ctx.participant, tp::estimator_diagnostics(opt_.instance),
                                                            tp::qos::kDiagnostics);

  std::unique_ptr<checkpoint::AsyncWriter> writer;
  if (!checkpoint_dir_.empty()) {
    writer = std::make_unique<checkpoint::AsyncWriter>(
        checkpoint_dir_, opt_.instance, opt_.checkpoint.keep, [&](const checkpoint::WriteResult& w) {
          if (w.error) {
            ctx.counters->count("checkpoint.failed." + w.error->kind);
            ctx.log->error("checkpoint {} not written ({}: {})", w.sequence, w.error->kind, w.error->detail);
          } else {
            ctx.counters->count("checkpoint.written");
            ctx.log->debug("checkpoint {} written in {:.1f} ms", w.path, w.write_ms);
          }
        });
  }
  auto make_checkpoint = [&] {
    auto c = checkpoint::capture(*pipeline_);
    c.instance = opt_.instance;
    c.last_odometry_sequence = odometry_received;
    c.has_descriptors = true;
    c.descriptors.reserve(descriptors.size());
    for (const auto& [id, d] : descriptors) c.descriptors.push_back({id, {d}, 1});
    return c;
  };
  const std::uint64_t odometry_received_at_resume = odometry_received;
  core::TimeNs last_checkpoint_ns = core::steady_now_ns();
  std::uint64_t frames_at_checkpoint = frames;
  std::uint64_t dropped_no_odometry = 0;
  // Pipeline counters already mirrored (from the resumed state's values: the status counts this
  // process's work).
  PipelineCounterMirror map_counts(pipeline_->counters());

  auto publish = [&](const estimation::FrameResult& r, const core::FeatureFrame* frame) {
    const core::Header h{r.stamp_ns, "map"};
    pose_pub.publish(core::PoseWithCovarianceStamped::from_pose2(h, r.pose, r.P_rr));
    core::EstimatorDiagnostics d;
    d.header = h;
    d.filter = opt_.instance;
    d.frame_index = r.frame_index;
    d.updates = static_cast<std::uint32_t>(r.report.updates);
    d.rejected = static_cast<std::uint32_t>(r.report.rejected);
    d.new_landmarks = static_cast<std::uint32_t>(r.report.new_landmarks);
    d.nis = r.report.updates > 0 ? r.report.nis_sum / r.report.updates : 0.0;
    d.landmarks = static_cast<std::uint32_t>(pipeline_->filter().num_landmarks());
    d.step_time_us = r.step_time_us;
    d.pose_covariance_trace = r.P_rr.trace();
    for (const auto& psi : r.report.psi_diagonal)
      for (int i = 0; i < 3; ++i)
        if (std::isfinite(psi(i))) d.psi_diagonal.push_back(psi(i));  // 2-D observations (mono) pad with NaN
    for (const auto& e : r.report.posterior_errors)
      for (int i = 0; i < e.size(); ++i) d.posterior_errors.push_back(e(i));
    d.capture_wall_ns = r.capture_wall_ns;
    d.features_wall_ns = r.features_wall_ns;
    diag_pub.publish(d);
    if (frame) {
      // Remember a descriptor of every landmark the frame updated or created (for the map output).
      for (std::size_t i = 0; i < frame->features.size(); ++i) {
        const auto id = pipeline_->landmark_of(frame->features[i].track_id);
        if (pipeline_->filter().has_landmark(id)) descriptors.try_emplace(id, frame->features[i].descriptor);
      }
    }
    ++frames;
    ctx.counters->processed();
    if (r.extrapolated) ctx.counters->count("extrapolated");
    if (opt_.map_every > 0 && frames % static_cast<std::uint64_t>(opt_.map_every) == 0) {
      core::LandmarkArray map;
      map.header = h;
      map.filter = opt_.instance;
      for (const auto& l : pipeline_->map()) {  // the filter's landmarks and the archived ones
        core::Landmark out;
        const auto xyz = estimation::landmark_xyz(l, &out.covariance);  // inverse depth converted (§4.2)
        if (!xyz) continue;
        out.id = l.id;
        out.position = *xyz;
        if (auto it = descriptors.find(l.id); it != descriptors.end()) out.descriptor = it->second;
        out.observations = l.observations;
        out.active = l.active;
        map.landmarks.push_back(out);
      }
      map_pub.publish(map);
    }
    if (frames % 100 == 0)
      ctx.log->info("{} frames: pose ({:.2f}, {:.2f}, {:.2f}), {} landmarks, {:.0f} µs/frame", frames, r.pose.x,
                    r.pose.y, r.pose.theta, pipeline_->filter().num_landmarks(), r.step_time_us);
  };

  std::uint64_t refused = 0;           // frames of the wrong observation kind or camera
  std::uint64_t last_frame_index = 0;  // of the last feature frame received
  bool have_frame_index = false;
  std::deque<core::Odometry> pre_start;           // odometry received before the ground-truth start
  std::deque<core::FeatureFrame> waiting_frames;  // frames kept until their results are published
  while (!ctx.stop.stop_requested()) {
    auto fr = features->wait_take(std::chrono::milliseconds(20));
    if (fr) {
      // The front-end numbers its frames 0, 1, 2, ...: a gap is frames that never reached this estimator
      // (a link outage longer than the writer's history, or samples replaced in a full queue).
      const std::uint64_t idx = fr->msg.frame_index;
      if (have_frame_index && idx > last_frame_index + 1)
        ctx.counters->dropped("lost_in_transit", idx - last_frame_index - 1);
      last_frame_index = idx;
      have_frame_index = true;
      // A frame this estimator cannot use: counted, logged (the first and every 100th), not processed.
      if (const auto no = estimation::refuse_frame(opt_.pipeline.observation, camera_, fr->msg)) {
        if (refused++ % 100 == 0) ctx.log->error("frame {} refused ({} so far): {}", idx, refused, no->why);
        ctx.counters->rejected(no->counter);
        fr.reset();
      }
    }
    std::deque<core::Odometry> odo;
    std::deque<core::PlaceMatch> pms;
    {
      std::lock_guard<std::mutex> lock(m);
      odo.swap(odom_in);
      pms.swap(matches_in);
      if (!pipeline_->initialized()) {
        // Before the start: keep the odometry (bounded) until the ground truth covers one of its stamps.
        for (auto& o : odo) pre_start.push_back(std::move(o));
        odo.clear();
        while (pre_start.size() > 5000) pre_start.pop_front();
        if (auto i = gt_start.anchor(pre_start)) {
          const auto r0 = *gt_start.at(pre_start[*i].header.stamp_ns);
          pipeline_->initialize(r0, P0);
          start_stamp = pre_start[*i].header.stamp_ns;
          ctx.log->info(
              "initialized at the ground-truth pose ({:.3f}, {:.3f}, {:.3f}) at t = {:.3f} s (first odometry sample it "
              "covers; odometry held from t = {:.3f} s, ground truth from t = {:.3f} s)",
              r0.x, r0.y, r0.theta, static_cast<double>(start_stamp) * 1e-9,
              static_cast<double>(pre_start.front().header.stamp_ns) * 1e-9,
              static_cast<double>(gt_start.first_stamp()) * 1e-9);
          odo.assign(pre_start.begin() + static_cast<std::ptrdiff_t>(*i), pre_start.end());
          pre_start.clear();
        }
      }
    }
    if (!pipeline_->initialized() && fr && opt_.pipeline.odometry != estimation::SlamPipelineOptions::OdometrySource::kWheel) {
      // No wheel odometry to anchor on: start at the ground truth of the first frame it covers.
      std::lock_guard<std::mutex> lock(m);
      if (auto r0 = gt_start.at(fr->msg.header.stamp_ns)) {
        pipeline_->initialize(*r0, P0);
        start_stamp = fr->msg.header.stamp_ns;
        ctx.log->info("initialized at the ground-truth pose ({:.3f}, {:.3f}, {:.3f}) of the first frame (t = {:.3f} s)", r0->x, r0->y,
                      r0->theta, core::to_seconds(start_stamp));
      }
    }
    if (!pipeline_->initialized()) continue;
    if (fr && resumed && fr->msg.header.stamp_ns <= start_stamp) {  // replayed, processed before the crash
      ctx.counters->count("replay.already_processed");
      fr.reset();
    } else if (fr && fr->msg.header.stamp_ns < start_stamp) {  // before the start: nothing to predict from
      ctx.counters->dropped("before_start");
      fr.reset();
    }
    bool stale = false;
    const core::TimeNs received_ns = core::steady_now_ns();
    for (const auto& o : odo) stale = stale || guard.stale(o.header.stamp_ns, received_ns);
    if (stale) {
      // The odometry stream restarted behind the checkpoint (another run's state directory): the
      // resumed state cannot be continued. Start over; the checkpoint files stay for inspection.
      ctx.log->error(
          "odometry is stamped before the resumed checkpoint (t = {:.3f} s vs {:.3f} s): the stream restarted; "
          "abandoning the checkpoint and starting fresh",
          static_cast<double>(odo.back().header.stamp_ns) * 1e-9,
          static_cast<double>(pipeline_->last_odometry_stamp()) * 1e-9);
      ctx.counters->count("checkpoint.stale");
      std::swap(pipeline_, spare_);
      dropped_no_odometry = 0;
      descriptors.clear();
      start_stamp = 0;
      waiting_frames.clear();
      start_fresh();
      std::lock_guard<std::mutex> lock(m);
      for (auto& o : odo) pre_start.push_back(std::move(o));
      continue;
    }
    if (resumed && odometry_received_at_resume == odometry_received && !odo.empty())
      ctx.log->info("first odometry after the resume: t = {:.3f} s (checkpoint cursor {:.3f} s); {} samples",
                    static_cast<double>(odo.front().header.stamp_ns) * 1e-9,
                    static_cast<double>(pipeline_->last_odometry_stamp()) * 1e-9, odo.size());
    odometry_received += odo.size();
    for (const auto& o : odo) pipeline_->add_odometry(o);
    for (const auto& pm : pms) {
      const auto n = pipeline_->add_place_match(pm);
      ctx.counters->count("place_matches");
      if (n > 0) ctx.log->info("place match: {} tracks re-associated with old landmarks", n);
    }
    std::vector<estimation::FrameResult> results;
    const core::TimeNs now = core::steady_now_ns();
    if (fr) {
      waiting_frames.push_back(fr->msg);
      results = pipeline_->add_frame(std::move(fr->msg), now);
    } else {
      results = pipeline_->poll(now);
    }
    for (const auto& r : results) {
      const core::FeatureFrame* frame = nullptr;
      while (!waiting_frames.empty() && waiting_frames.front().header.stamp_ns < r.stamp_ns) waiting_frames.pop_front();
      if (!waiting_frames.empty() && waiting_frames.front().header.stamp_ns == r.stamp_ns)
        frame = &waiting_frames.front();
      publish(r, frame);
      if (frame) waiting_frames.pop_front();
    }
    if (const auto d = pipeline_->counters().frames_dropped_no_odometry; d > dropped_no_odometry) {
      ctx.counters->dropped("no_odometry", d - dropped_no_odometry);
      dropped_no_odometry = d;
    }
    map_counts.mirror(pipeline_->counters(), *ctx.counters);
    if (writer && frames > frames_at_checkpoint &&
        now - last_checkpoint_ns >= static_cast<core::TimeNs>(opt_.checkpoint.every_s * 1e9)) {
      writer->submit(make_checkpoint());
      last_checkpoint_ns = now;
      frames_at_checkpoint = frames;
    }
  }
  for (const auto& r : pipeline_->flush()) publish(r, nullptr);
  if (writer && pipeline_->initialized()) {
    const auto w = writer->write_now(make_checkpoint());
    if (!w.error) ctx.log->info("final checkpoint {} ({:.1f} ms)", w.path, w.write_ms);
    if (writer->superseded() > 0)
      ctx.log->info("{} background checkpoints superseded by newer ones (slow disk)", writer->superseded());
  }
  const auto& pc = pipeline_->counters();
  ctx.log->info(
      "{} frames processed; {} landmarks in the filter, {} archived ({} archivings, {} reactivations); odometry: {} "
      "samples, "
      "{} out of order, {} gaps; {} frames extrapolated, {} out of order",
      frames, pipeline_->filter().num_landmarks(), pipeline_->archived_landmarks(), pc.archived, pc.reactivated,
      pc.odometry, pc.odometry_out_of_order, pc.odometry_gaps, pc.extrapolated, pc.frames_out_of_order);
  return 0;
}

}  // namespace dvslam::estimator
