#include "dvslam/estimator/estimator.hpp"

#include <cstdlib>
#include <deque>
#include <mutex>

#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/checkpoint/writer.hpp"
#include "dvslam/estimation/filter_factory.hpp"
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

void MapSaveOptions::load_options(core::ConfigNode& n) {
  n.get("save_on_exit", save_on_exit);
  n.get("file", file);
  n.get("frame_id", frame_id);
  if (frame_id.empty()) n.fail("frame_id", "must not be empty");
  n.get("load", load);
  n.get("mode", mode, std::set<std::string>{"localize", "extend"});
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
  auto mp = n.child("map");
  map.load_options(mp);
  if (initial_pose.size() != 3) n.fail("initial_pose", "expected [x, y, theta]");
  if (initial_sigma.size() != 3) n.fail("initial_sigma", "expected [sigma_x, sigma_y, sigma_theta]");
  for (char ch : instance)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'))
      n.fail("instance", "use letters, digits and '_' (it is a topic name part)");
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
  make_pipeline(probe_camera);  // refuses options the filter or the observation kind cannot serve
  checkpoint_dir_ = opt_.checkpoint.dir.empty()
                        ? std::string(std::getenv("DVSLAM_STATE_DIR") ? std::getenv("DVSLAM_STATE_DIR") : "")
                        : ctx.resolve(opt_.checkpoint.dir);
  ctx.log->info("filter {} ({}) publishing as rt/dvslam/{}/...; checkpoints: {}", opt_.filter,
                is_mono(opt_.pipeline) ? "monocular: inverse-depth landmarks, the camera of the first frame" : "stereo points",
                opt_.instance,
                checkpoint_dir_.empty() ? std::string("off") : checkpoint_dir_ + "/" + opt_.instance + "-<seq>.ckpt");
}

bool Estimator::wait_for_camera(service::Context& ctx) {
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
      make_pipeline(camera_);  // a camera the model cannot use is refused here, not by the session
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

runtime::SessionOptions Estimator::session_options() const {
  runtime::SessionOptions so;
  so.instance = opt_.instance;
  so.initial_pose = {opt_.initial_pose[0], opt_.initial_pose[1], opt_.initial_pose[2]};
  so.initial_covariance = Eigen::Vector3d(opt_.initial_sigma[0] * opt_.initial_sigma[0], opt_.initial_sigma[1] * opt_.initial_sigma[1],
                                          opt_.initial_sigma[2] * opt_.initial_sigma[2])
                              .asDiagonal();
  so.initial_pose_from_ground_truth = opt_.initial_pose_from_ground_truth;
  so.map_every = opt_.map_every;
  so.checkpoint_every_s = checkpoint_dir_.empty() ? 0.0 : opt_.checkpoint.every_s;
  so.observation = opt_.pipeline.observation;
  so.camera = camera_;
  return so;
}

std::optional<checkpoint::SlamMap> Estimator::load_map(service::Context& ctx) const {
  if (opt_.map.load.empty()) return std::nullopt;
  const std::string path = ctx.resolve(opt_.map.load);
  auto m = checkpoint::load_map(path);
  if (!m) {
    ctx.counters->count("map.load_failed." + m.error().kind);
    ctx.log->error("map.load {}: {} ({}): mapping from scratch instead", path, m.error().kind, m.error().detail);
    return std::nullopt;
  }
  if (is_mono(opt_.pipeline)) {
    ctx.counters->count("map.load_failed.mono");
    ctx.log->error("map.load {}: starting in a map needs stereo features (pipeline.observation: stereo_point): mapping from scratch instead",
                   path);
    return std::nullopt;
  }
  if (m->descriptors.empty()) {
    ctx.counters->count("map.load_failed.empty");
    ctx.log->error("map.load {}: no landmark with a descriptor to relocalize against: mapping from scratch instead", path);
    return std::nullopt;
  }
  ctx.counters->count("map.loaded");
  ctx.log->info("map.load {}: {} landmarks ({} with descriptors) in frame '{}', built by {} ({}); mode {}", path, m->landmarks.size(),
                m->descriptors.size(), m->frame_id, m->source_filter, m->source_instance, opt_.map.mode);
  return std::move(*m);
}

int Estimator::run_localize(service::Context& ctx, std::shared_ptr<const localization::LocalizationMap> map) {
  runtime::LocalizationSessionOptions lo;
  lo.instance = opt_.instance;
  lo.frame_id = opt_.map.frame_id;
  lo.map_every = opt_.map_every;
  runtime::LocalizationSession session(lo, std::move(map), *ctx.counters, ctx.log);
  std::mutex m;
  std::deque<core::Odometry> odom_in;
  std::unique_ptr<transport::Subscriber<core::Odometry>> odom;
  if (opt_.pipeline.odometry == estimation::SlamPipelineOptions::OdometrySource::kWheel)
    odom = std::make_unique<transport::Subscriber<core::Odometry>>(ctx.participant, tp::kOdometry, tp::qos::kOdometry, ctx.counters,
                                                                   [&](core::Odometry&& o, const transport::SampleMeta&) {
                                                                     std::lock_guard<std::mutex> lock(m);
                                                                     odom_in.push_back(std::move(o));
                                                                   });
  transport::Subscriber<core::FeatureFrame> features(ctx.participant, opt_.features_topic, tp::qos::kFeatures, ctx.counters);
  transport::Publisher<core::PoseWithCovarianceStamped> pose_pub(ctx.participant, tp::estimator_pose(opt_.instance), tp::qos::kPose);
  transport::Publisher<core::LandmarkArray> map_pub(ctx.participant, tp::estimator_map(opt_.instance), tp::qos::kMap);
  transport::Publisher<core::EstimatorDiagnostics> diag_pub(ctx.participant, tp::estimator_diagnostics(opt_.instance),
                                                            tp::qos::kDiagnostics);
  auto state = localization::TrackingState::kInitializing;
  ctx.status.set_state(core::ServiceStatus::State::kRunning, "localize: initializing (no pose yet)");
  auto publish = [&](runtime::LocalizationOutput&& out) {
    for (const auto& p : out.poses) pose_pub.publish(p);
    for (const auto& d : out.diagnostics) diag_pub.publish(d);
    for (const auto& mp : out.maps) map_pub.publish(mp);
    if (session.state() != state) {
      state = session.state();
      const auto& d = out.diagnostics.back();
      ctx.status.set_state(state == localization::TrackingState::kLost ? core::ServiceStatus::State::kDegraded
                                                                        : core::ServiceStatus::State::kRunning,
                           "localize: " + d.tracking_state + ": " + d.tracking_reason);
    }
  };
  while (!ctx.stop.stop_requested()) {
    auto fr = features.wait_take(std::chrono::milliseconds(20));
    {
      std::lock_guard<std::mutex> lock(m);
      for (const auto& o : odom_in) session.add_odometry(o);
      odom_in.clear();
    }
    publish(session.step(fr ? std::optional<core::FeatureFrame>(std::move(fr->msg)) : std::nullopt, core::steady_now_ns()));
  }
  publish(session.finish());
  ctx.log->info("localize: {} frames, final state {}", session.frames(), localization::to_string(session.state()));
  return 0;
}

int Estimator::run(service::Context& ctx) {
  std::shared_ptr<runtime::MapExtension> extend;
  if (auto map = load_map(ctx)) {
    if (opt_.map.mode == "localize") {
      auto loc = std::make_shared<const localization::LocalizationMap>(localization::LocalizationMap::from_landmarks(map->landmarks, map->descriptors));
      if (!loc->empty()) return run_localize(ctx, std::move(loc));
      ctx.counters->count("map.load_failed.empty");
      ctx.log->error("map.load: no point landmark with a descriptor: mapping from scratch instead");
    } else if (auto x = runtime::MapExtension::create(*map); x) {
      extend = std::move(*x);
    } else {
      ctx.counters->count("map.load_failed." + x.error().kind);
      ctx.log->error("map.load: {}: mapping from scratch instead", x.error().detail);
    }
  }
  if (is_mono(opt_.pipeline) && !camera_ && !wait_for_camera(ctx)) return 0;
  auto session_opt = session_options();
  session_opt.extend = extend;
  runtime::EstimatorSession session(session_opt, [this] { return make_pipeline(camera_); }, *ctx.counters, ctx.log, core::steady_now_ns());
  const bool resumed = session.start(opt_.checkpoint.resume ? checkpoint_dir_ : std::string());
  // The subscribers' callbacks queue; the loop below hands the queues to the session.
  std::mutex m;
  std::deque<core::Odometry> odom_in;
  std::deque<core::PlaceMatch> matches_in;
  std::deque<core::PoseWithCovarianceStamped> gt_in;
  auto queue_into = [&m](auto& q) {
    return [&m, &q](auto&& msg, const transport::SampleMeta&) {
      std::lock_guard<std::mutex> lock(m);
      q.push_back(std::move(msg));
    };
  };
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
                                                                   queue_into(odom_in));
  transport::Subscriber<core::FeatureFrame> features(ctx.participant, opt_.features_topic, tp::qos::kFeaturesReplay, ctx.counters);
  if (resumed) ctx.log->info("subscribed with the replay profiles: the odometry and features since the checkpoint are delivered again");
  std::unique_ptr<transport::Subscriber<core::PlaceMatch>> places;
  if (opt_.use_place_matches)
    places = std::make_unique<transport::Subscriber<core::PlaceMatch>>(ctx.participant, tp::kPlaceMatch, tp::qos::kPlaceMatch,
                                                                       ctx.counters, queue_into(matches_in));
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> gt;
  if (opt_.initial_pose_from_ground_truth) {
    transport::SubscriberOptions so;
    so.check_stamp_order = false;
    gt = std::make_unique<transport::Subscriber<core::PoseWithCovarianceStamped>>(ctx.participant, tp::kGroundTruth, tp::qos::kGroundTruth,
                                                                                  nullptr, queue_into(gt_in), so);
  }
  transport::Publisher<core::PoseWithCovarianceStamped> pose_pub(ctx.participant, tp::estimator_pose(opt_.instance), tp::qos::kPose);
  transport::Publisher<core::LandmarkArray> map_pub(ctx.participant, tp::estimator_map(opt_.instance), tp::qos::kMap);
  transport::Publisher<core::EstimatorDiagnostics> diag_pub(ctx.participant, tp::estimator_diagnostics(opt_.instance),
                                                            tp::qos::kDiagnostics);
  auto writer = checkpoint_writer(ctx);
  auto publish = [&](runtime::SessionOutput&& out) {
    for (std::size_t i = 0; i < out.poses.size(); ++i) {
      pose_pub.publish(out.poses[i]);
      diag_pub.publish(out.diagnostics[i]);
    }
    for (const auto& map : out.maps) map_pub.publish(map);
    if (writer && out.checkpoint) writer->submit(std::move(*out.checkpoint));
  };
  std::uint64_t save_requests = ctx.stop.user_requests();
  while (!ctx.stop.stop_requested()) {
    if (const auto r = ctx.stop.user_requests(); r != save_requests) {  // SIGUSR2: the map now
      save_requests = r;
      save_map(session.pipeline(), ctx, "on request");
    }
    auto fr = features.wait_take(std::chrono::milliseconds(20));
    {
      std::lock_guard<std::mutex> lock(m);
      for (const auto& p : gt_in) session.add_ground_truth(p.header.stamp_ns, p.pose2());
      for (auto& o : odom_in) session.add_odometry(std::move(o));
      for (auto& pm : matches_in) session.add_place_match(std::move(pm));
      gt_in.clear();
      odom_in.clear();
      matches_in.clear();
    }
    publish(session.step(fr ? std::optional<core::FeatureFrame>(std::move(fr->msg)) : std::nullopt, core::steady_now_ns()));
  }
  publish(session.finish());
  if (writer && session.pipeline().initialized()) {
    const auto w = writer->write_now(session.checkpoint());
    if (!w.error) ctx.log->info("final checkpoint {} ({:.1f} ms)", w.path, w.write_ms);
    if (writer->superseded() > 0) ctx.log->info("{} background checkpoints superseded by newer ones (slow disk)", writer->superseded());
  }
  if (opt_.map.save_on_exit) save_map(session.pipeline(), ctx, "at shutdown");
  session.log_summary();
  return 0;
}

void Estimator::save_map(const estimation::SlamPipeline& pipeline, service::Context& ctx, const char* when) const {
  const std::string path = !opt_.map.file.empty()          ? ctx.resolve(opt_.map.file)
                           : !checkpoint_dir_.empty()      ? checkpoint_dir_ + "/" + opt_.instance + ".map"
                                                           : std::string();
  if (path.empty()) {
    ctx.log->warn("map {}: no map.file and no checkpoint folder ($DVSLAM_STATE_DIR): the map is not written", when);
    ctx.counters->count("map.failed.no_path");
    return;
  }
  if (!pipeline.initialized()) {
    ctx.log->info("map {}: the estimator has not started: no map written", when);
    return;
  }
  auto map = checkpoint::map_of(pipeline, opt_.map.frame_id);
  map.source_instance = opt_.instance;
  if (auto ok = checkpoint::save_map(path, map); !ok) {
    ctx.counters->count("map.failed." + ok.error().kind);
    ctx.log->error("map {} not written ({}: {})", path, ok.error().kind, ok.error().detail);
    return;
  }
  ctx.counters->count("map.written");
  ctx.log->info("map {} {}: {} landmarks, {} with descriptors (frame '{}')", when, path, map.landmarks.size(), map.descriptors.size(),
                opt_.map.frame_id);
}

std::unique_ptr<checkpoint::AsyncWriter> Estimator::checkpoint_writer(service::Context& ctx) const {
  if (checkpoint_dir_.empty()) return nullptr;
  return std::make_unique<checkpoint::AsyncWriter>(checkpoint_dir_, opt_.instance, opt_.checkpoint.keep, [&ctx](const checkpoint::WriteResult& w) {
    if (w.error) {
      ctx.counters->count("checkpoint.failed." + w.error->kind);
      ctx.log->error("checkpoint {} not written ({}: {})", w.sequence, w.error->kind, w.error->detail);
    } else {
      ctx.counters->count("checkpoint.written");
      ctx.log->debug("checkpoint {} written in {:.1f} ms", w.path, w.write_ms);
    }
  });
}

}  // namespace dvslam::estimator
