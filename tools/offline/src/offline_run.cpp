// The offline runner: one source (rendered world or EuRoC-layout sequence), one front-end, one
// SlamPipeline per filter. Inputs are built exactly as the distributed system builds them: the
// odometry samples go through estimation::OdometryIntegrator (odometry_bridge's messages) into both
// the front-end's motion prior and every pipeline; each frame is offered to the pipelines after the
// odometry covering its stamp, so no frame is extrapolated.
#include "dvslam/offline/offline_run.hpp"

#include "dvslam/estimation/pipeline_assembly.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <stdexcept>
#include <unordered_map>

#include "dvslam/datasets/euroc.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/estimation/covariance_filter.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/map_error.hpp"
#include "dvslam/sim/trajectory.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/runtime/frontend_session.hpp"

namespace dvslam::offline {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Everything the runner needs from a source.
struct Source {
  std::string name;
  core::StereoRig rig;
  std::vector<core::TimeNs> stamps;  ///< frame times
  struct Odo {
    core::TimeNs t_ns;
    double v, w;
  };
  std::vector<Odo> odometry;  ///< measured samples, sorted
  sim::OdometryOptions odo_model;
  std::function<core::Pose2(core::TimeNs)> truth;
  // World runs.
  std::shared_ptr<const sim::World> world;
  std::unique_ptr<sim::StereoRenderer> renderer;
  // Sequence runs.
  std::optional<datasets::EurocSequence> sequence;
  // KITTI runs.
  std::optional<datasets::KittiSequence> kitti;
  std::vector<core::Isometry3> truth_W_B;  ///< per source frame (W = B at frame 0); empty without poses
  std::string extrinsics;
  bool has_truth{true};
  /// The source frame index of each stamp.
  std::vector<std::size_t> index;
};

Source open_world(const OfflineOptions& o) {
  Source s;
  sim::WorldOverrides ov;
  if (o.laps > 0) ov.laps = o.laps;
  ov.moving_objects = o.moving_objects;
  s.world = sim::World::load(o.world, ov);
  s.name = "world:" + s.world->name();
  s.rig = s.world->rig();
  const core::TimeNs end = s.world->trajectory().duration_ns();
  s.stamps = sim::frame_times(0, end, s.world->camera_rate_hz());
  s.odo_model = o.odometry.value_or(s.world->odometry_options());
  sim::OdometrySimulator odo(s.world->trajectory(), s.odo_model, 0, end);
  for (const auto& x : odo.generate_all()) s.odometry.push_back({x.t_ns, x.v, x.w});
  const sim::World* w = s.world.get();
  s.truth = [w](core::TimeNs t) { return w->trajectory().pose(t); };
  s.renderer = std::make_unique<sim::StereoRenderer>(s.world);
  return s;
}

core::Result<Source> open_sequence(const OfflineOptions& o) {
  Source s;
  auto seq = datasets::EurocSequence::open(o.sequence);
  if (!seq) return seq.error();
  auto rig = seq->rectified_rig();
  if (!rig) return rig.error();
  if (seq->odometry().empty())
    return core::make_error("layout", o.sequence + ": no odometry.csv (render it with dvslam-world render)");
  if (seq->ground_truth_2d().size() < 2)
    return core::make_error("layout", o.sequence + ": no groundtruth.csv (render it with dvslam-world render)");
  s.name = "sequence:" + o.sequence;
  s.rig = *rig;
  for (const auto& f : seq->stereo_frames()) s.stamps.push_back(f.t_ns);
  for (const auto& r : seq->odometry()) s.odometry.push_back({r.t_ns, r.v, r.w});
  s.odo_model = o.odometry.value_or(sim::OdometryOptions{});
  std::vector<estimation::StampedPose> gt;
  for (const auto& r : seq->ground_truth_2d()) gt.push_back({r.t_ns, r.pose});
  s.truth = [gt](core::TimeNs t) {
    if (t <= gt.front().t_ns) return gt.front().pose;
    if (t >= gt.back().t_ns) return gt.back().pose;
    return eval::interpolate_pose(gt, t, 1e9).value_or(gt.front().pose);
  };
  s.sequence.emplace(std::move(*seq));
  return s;
}


/// The robot frame of a KITTI camera: the option, else vision::camera_mounting (the raw calibration's
/// IMU frame with `extrinsics: calibration`, else the ground plane of frame 0).
core::Result<core::Isometry3> kitti_extrinsics(const OfflineOptions& o, const datasets::KittiSequence& seq,
                                               const core::StereoRig& rig, std::string& how) {
  if (o.T_B_C) {
    how = "option";
    return *o.T_B_C;
  }
  auto pair = seq.load_stereo(0);
  if (!pair) return pair.error();
  auto T = vision::camera_mounting(vision::rectified_calibration(rig, "kitti"), seq.T_C0_imu(), o.extrinsics == "calibration", pair->first,
                                   pair->second, o.ground, &how);
  if (!T) return core::make_error(T.error().kind, "KITTI " + o.kitti + ": no robot frame: " + T.error().detail);
  how += " of frame 0";
  return *T;
}

core::Result<Source> open_kitti(const OfflineOptions& o) {
  Source s;
  auto seq = datasets::KittiSequence::open(o.kitti);
  if (!seq) return seq.error();
  s.name = "kitti:" + o.kitti;
  s.rig = seq->calib().rig();
  auto T_B_C = kitti_extrinsics(o, *seq, s.rig, s.extrinsics);
  if (!T_B_C) return T_B_C.error();
  s.rig.T_B_C = *T_B_C;
  for (std::size_t i = 0; i < seq->size(); ++i) {
    // Without times.txt: 10 Hz, KITTI's rate.
    s.stamps.push_back(seq->time(i) != 0 || i == 0 ? seq->time(i) : static_cast<core::TimeNs>(seq->index(i)) * 100'000'000);
    s.index.push_back(i);
  }
  if (o.odometry_source == "oxts") {
    if (seq->oxts().empty()) return core::make_error("layout", o.kitti + ": --odometry oxts needs oxts/ (the raw layout)");
    for (const auto& x : datasets::oxts_odometry(seq->oxts(), o.oxts)) s.odometry.push_back({x.t_ns, x.v, x.w});
    // The noise the filters assume (the messages' twist covariance): the white noise plus the scale
    // error at the sequence's mean speed and the yaw-rate bias, as if they were white.
    double speed = 0;
    for (const auto& r : seq->oxts()) speed += std::abs(r.vf) / static_cast<double>(seq->oxts().size());
    s.odo_model.sigma_v = std::hypot(o.oxts.sigma_v, o.oxts.scale_v * speed);
    s.odo_model.sigma_w = std::hypot(o.oxts.sigma_w, o.oxts.bias_w);
  }
  s.has_truth = seq->has_poses();
  if (s.has_truth) {
    const core::Isometry3 T_B_C0 = *T_B_C;
    const core::Isometry3 T_C_B = T_B_C->inverse();
    const core::Isometry3 first = seq->pose(0);
    for (std::size_t i = 0; i < seq->size(); ++i) s.truth_W_B.push_back(T_B_C0 * first.inverse() * seq->pose(i) * T_C_B);
    std::vector<estimation::StampedPose> gt;
    for (std::size_t i = 0; i < seq->size(); ++i) gt.push_back({s.stamps[i], core::to_pose2(s.truth_W_B[i])});
    s.truth = [gt](core::TimeNs t) {
      if (t <= gt.front().t_ns) return gt.front().pose;
      if (t >= gt.back().t_ns) return gt.back().pose;
      return eval::interpolate_pose(gt, t, 10.0).value_or(gt.front().pose);
    };
  } else {
    s.truth = [](core::TimeNs) { return core::Pose2(); };
  }
  s.kitti.emplace(std::move(*seq));
  return s;
}

struct LandmarkTruth {
  Eigen::Vector3d p_W;
  int object;  ///< −1 static
};

bool open_point_errors(std::ofstream& out, const std::string& path) {
  out.open(path);
  if (!out) return false;
  out.precision(9);
  out << "t_ns,track,track_length,ex,ey,ez,cxx,cxy,cxz,cyy,cyz,czz,qx,qy,qz,u,v\n";
  return true;
}

/// One CSV line per stereo point of a static landmark with truth: its error in B against the true point.
void write_point_errors(std::ofstream& out, const core::FeatureFrame& frame, const core::Pose2& truth,
                        const std::unordered_map<std::uint64_t, LandmarkTruth>& lm_truth) {
  const double c = std::cos(truth.theta), s = std::sin(truth.theta);
  for (const auto& f : frame.features) {
    if (f.track_id == 0 || !f.has_point || f.dynamic) continue;
    const auto it = lm_truth.find(f.track_id);
    if (it == lm_truth.end() || it->second.object >= 0) continue;
    const Eigen::Vector3d d = it->second.p_W - Eigen::Vector3d(truth.x, truth.y, 0.0);
    const Eigen::Vector3d q_true(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
    const Eigen::Vector3d e = f.point_B - q_true;
    const Eigen::Matrix3d& C = f.cov_B;
    out << frame.header.stamp_ns << ',' << f.track_id << ',' << f.track_length << ',' << e.x() << ',' << e.y() << ','
        << e.z() << ',' << C(0, 0) << ',' << C(0, 1) << ',' << C(0, 2) << ',' << C(1, 1) << ',' << C(1, 2) << ','
        << C(2, 2) << ',' << f.point_B.x() << ',' << f.point_B.y() << ',' << f.point_B.z() << ',' << f.u << ',' << f.v << '\n';
  }
}

/// RMS error of the filter's map against the landmarks' true points (static ones only; those on moving
/// objects are counted): eval::map_error by estimate, inverse depth converted (MapPoints::kXyz).
eval::MapError map_error(const estimation::SlamFilter& f, const std::unordered_map<std::uint64_t, LandmarkTruth>& truth) {
  const auto lookup = [&truth](std::uint64_t id) -> std::optional<eval::MapTruthPoint> {
    const auto it = truth.find(id);
    if (it == truth.end()) return std::nullopt;
    return eval::MapTruthPoint{it->second.p_W, it->second.object >= 0};
  };
  return eval::map_error(f.landmarks(), lookup, eval::MapPoints::kXyz);
}


}  // namespace

vision::StereoFrontendOptions OfflineOptions::default_frontend_options() {
  vision::StereoFrontendOptions o;
  return o;
}

OfflineRunner::OfflineRunner(OfflineOptions options) : opt_(std::move(options)) {
  if (opt_.filters.empty()) throw std::invalid_argument("offline: no filter selected");
  if (!(opt_.seconds >= 0) || !(opt_.start_seconds >= 0)) throw std::invalid_argument("offline: negative time window");
  if (opt_.sequence.empty() && opt_.world.empty()) throw std::invalid_argument("offline: neither a world nor a sequence");
  const auto reg = estimation::builtin_filters();
  if (!opt_.make_filter)
    for (const auto& f : opt_.filters)
      if (!reg.contains(f)) {
        std::string known;
        for (const auto& k : reg.kinds()) known += " " + k;
        throw std::invalid_argument("offline: unknown filter '" + f + "' (known:" + known + ")");
      }
}

OfflineRunner::~OfflineRunner() = default;

namespace {

/// The motion source of a run (OfflineOptions::odometry resolved and checked against the source).
core::Result<std::string> resolve_odometry(const OfflineOptions& o, const Source& src) {
  const std::string mode = o.odometry_source.empty() ? (src.kitti ? "visual" : "wheel") : o.odometry_source;
  if (mode != "wheel" && mode != "oxts" && mode != "visual" && mode != "none")
    return core::make_error("config", "offline: unknown odometry '" + mode + "' (wheel | oxts | visual | none)");
  if (mode == "wheel" && src.kitti) return core::make_error("config", "offline: KITTI has no wheel odometry (use oxts, visual or none)");
  if (mode == "oxts" && !src.kitti) return core::make_error("config", "offline: --odometry oxts needs a KITTI raw sequence");
  if ((mode == "wheel" || mode == "oxts") && src.odometry.empty()) return core::make_error("layout", src.name + ": no odometry");
  return mode;
}

bool in_dropout(const OfflineOptions& o, core::TimeNs t) {
  const double ts = core::to_seconds(t);
  for (const auto& [a, b] : o.odometry_dropouts)
    if (ts >= a && ts < b) return true;
  return false;
}

/// One FrameRecord + RunStep of filter i at frame t.
void record_frame(FilterOutcome& out, const estimation::FrameResult& r, const estimation::SlamPipeline& pipeline,
                  core::TimeNs t, const core::Pose2& truth, double map_rmse, int map_matched) {
  FrameRecord rec;
  rec.t_ns = t;
  rec.frame_index = r.frame_index;
  rec.truth = truth;
  rec.estimate = r.pose;
  rec.P_rr = r.P_rr;
  rec.pose_covariance_trace = r.P_rr.trace();
  rec.filter_ms = r.step_time_us * 1e-3;
  rec.landmarks = pipeline.filter().num_landmarks();
  rec.updates = r.report.updates;
  rec.new_landmarks = r.report.new_landmarks;
  rec.rejected = r.report.rejected;
  rec.candidates = r.candidates;
  rec.loop_observations = r.loop_observations;
  rec.extrapolated = r.extrapolated;
  rec.motion = r.motion;
  rec.motion_points = r.motion_points;
  rec.map_rmse = map_rmse;
  rec.map_matched = map_matched;
  estimation::RunStep step;
  step.t_ns = t;
  step.pose = r.pose;
  step.P = r.P_rr;
  step.updates = r.report.updates;
  step.new_landmarks = r.report.new_landmarks;
  step.rejected = r.report.rejected;
  step.nis_sum = r.report.nis_sum;
  step.had_frame = true;
  step.step_ns = static_cast<std::int64_t>(r.step_time_us * 1e3);
  step.map_rmse = rec.map_rmse;
  step.map_matched = rec.map_matched;
  step.psi_diagonal = r.report.psi_diagonal;
  step.posterior_errors = r.report.posterior_errors;
  out.run.steps.push_back(std::move(step));
  out.run.total_updates += r.report.updates;
  out.run.total_new_landmarks += r.report.new_landmarks;
  out.run.total_rejected += r.report.rejected;
  out.frames.push_back(rec);
}

/// One pipeline per filter, with the observation kind and motion source of the run.
core::Result<std::vector<std::unique_ptr<estimation::SlamPipeline>>> make_pipelines(const OfflineOptions& o, const core::StereoRig& rig,
                                                                                    const std::string& mode) {
  const auto reg = estimation::builtin_filters();
  estimation::SlamPipelineOptions popt = o.pipeline;
  popt.observation = o.mono ? estimation::SlamPipelineOptions::ObservationKind::kMonoPixel
                            : estimation::SlamPipelineOptions::ObservationKind::kStereoPoint;
  auto mdl = estimation::observation_model(popt.observation, estimation::MonoCamera{rig.left, rig.T_B_C});
  if (!mdl) return mdl.error();
  const std::shared_ptr<const estimation::MeasurementModel> model = *mdl;
  using Src = estimation::SlamPipelineOptions::OdometrySource;
  popt.odometry = mode == "visual" ? Src::kVisual : mode == "none" ? Src::kNone : Src::kWheel;
  std::vector<std::unique_ptr<estimation::SlamPipeline>> pipelines;
  for (const auto& kind : o.filters) {
    std::unique_ptr<estimation::SlamFilter> f;
    f = o.make_filter ? o.make_filter(kind, model) : reg.create(kind, model, o.filter);
    if (!f) return core::make_error("config", "offline: the filter factory returned nothing for '" + kind + "'");
    estimation::prepare_filter_for(*f, *model);  // monocular: the model of converted XYZ landmarks
    pipelines.push_back(std::make_unique<estimation::SlamPipeline>(std::move(f), popt));
  }
  return pipelines;
}

/// The result's header: the source, the start, one outcome per filter.
OfflineResult empty_result(const OfflineOptions& o, const Source& src, const std::string& mode, const std::vector<core::TimeNs>& stamps) {
  OfflineResult res;
  res.source = src.name;
  res.mono = o.mono;
  res.kitti = src.kitti.has_value();
  res.odometry = mode;
  res.T_B_C = src.rig.T_B_C;
  res.extrinsics = src.extrinsics;
  res.input_frames = stamps.size();
  res.scenario = (src.world ? "world-" + src.world->name() : std::string(src.kitti ? "kitti" : "sequence")) + (o.mono ? "-mono" : "-stereo");
  res.truth.name = res.scenario;
  res.truth.t0_ns = stamps.front();
  res.truth.end_ns = stamps.back();
  res.truth.start_pose = src.truth(stamps.front());
  res.truth.start_covariance = o.P0;
  res.filters.resize(o.filters.size());
  for (std::size_t i = 0; i < o.filters.size(); ++i) {
    res.filters[i].filter = o.filters[i];
    res.filters[i].run.filter = o.filters[i];
  }
  return res;
}

/// The images of source frame `i` (stamp t): rendered (world), or read (sequence, KITTI).
core::Result<std::pair<cv::Mat, cv::Mat>> load_frame(const Source& src, std::size_t i, core::TimeNs t, const sim::RenderOptions& ropt,
                                                     sim::StereoFrame& images) {
  if (src.renderer) {
    images = src.renderer->render(t, ropt);
    return std::make_pair(images.left, images.right);
  }
  if (src.kitti) return src.kitti->load_stereo(i);
  return src.sequence->load_stereo(i);
}

/// A frame of a real sequence that could not be processed: counted with its reason.
void skip(OfflineResult& res, const Source& src, std::size_t i, const core::Error& e) {
  ++res.frames_skipped;
  res.skipped.push_back("frame " + std::to_string(src.kitti->index(i)) + ": " + e.detail);
}

/// KITTI: every input frame's camera pose per filter (held over skipped frames) and the metrics.
void kitti_outputs(OfflineResult& res, const Source& src, const std::vector<core::TimeNs>& stamps,
                   const std::vector<std::size_t>& index) {
  const core::Isometry3 T_B_C = src.rig.T_B_C, T_C_B = T_B_C.inverse();
  if (src.has_truth)
    for (std::size_t k = 0; k < stamps.size(); ++k) res.truth_camera.push_back(T_C_B * src.truth_W_B[index[k]] * T_B_C);
  for (auto& out : res.filters) {
    std::size_t j = 0;
    core::Pose2 pose = res.truth.start_pose;
    for (std::size_t k = 0; k < stamps.size(); ++k) {
      while (j < out.frames.size() && out.frames[j].t_ns <= stamps[k]) pose = out.frames[j++].estimate;
      out.camera_poses.push_back(T_C_B * core::to_isometry(pose) * T_B_C);
    }
    if (src.has_truth && stamps.size() >= 2) out.trajectory = eval::trajectory_metrics(res.truth_camera, out.camera_poses);
  }
}

/// The front-end's counts of a frame: features, stereo points, tracked, dynamic.
void count_features(const core::FeatureFrame& frame, FrontendRecord& fr) {
  for (const auto& f : frame.features) {
    fr.features++;
    fr.points += f.has_point;
    fr.tracked += f.track_length > 1;
    fr.dynamic += f.dynamic;
  }
}

/// Landmark truth: the true surface point behind each new track's first pixel (world runs).
void add_landmark_truth(const sim::StereoRenderer& renderer, const core::FeatureFrame& frame,
                        std::unordered_map<std::uint64_t, LandmarkTruth>& lm_truth) {
  for (const auto& f : frame.features) {
    if (f.track_id == 0 || lm_truth.count(f.track_id)) continue;
    if (auto hit = renderer.surface_point(frame.header.stamp_ns, sim::Eye::kLeft, f.u, f.v)) lm_truth[f.track_id] = {hit->point_W, hit->object};
  }
}

/// The visual motion's consistency: its planar increment against the truth's over the interval (`dt`).
double motion_nees(const estimation::FrameResult& r, const core::Pose2& dt) {
  const core::Pose2& dv = *r.motion_delta;
  const Eigen::Vector3d e(dv.x - dt.x, dv.y - dt.y, core::wrap_angle(dv.theta - dt.theta));
  return e.dot(r.motion_covariance.ldlt().solve(e));
}

/// Odometry messages as odometry_bridge publishes them, to the pipelines and to the front-end's
/// odometry history (the live front-end's policy, feature_frontend's default odometry_history_s: the
/// prediction is the live one by construction).
struct OdometryFeed {
  OdometryFeed(const OfflineOptions& o, const Source& src, const std::function<void(const core::Odometry&)>& observer)
      : opt(o), src(src), observer(observer), integrator(integrator_options(o, src)), history(runtime::odometry_history_options(10.0)) {}
  static estimation::OdometryIntegratorOptions integrator_options(const OfflineOptions& o, const Source& src) {
    estimation::OdometryIntegratorOptions iopt;
    iopt.sigma_v = std::max(1e-4, src.odo_model.sigma_v);
    iopt.sigma_w = std::max(1e-4, src.odo_model.sigma_w);
    if (o.integrator) iopt = *o.integrator;
    return iopt;
  }
  core::Odometry next_message() {
    const auto& s = src.odometry[next++];
    core::Odometry m = integrator.add(s.t_ns, s.v, s.w);
    history.add(m.header.stamp_ns, m.pose2());
    return m;
  }
  /// Up to the first frame; the pipelines start at the truth of the last sample fed.
  void start(std::vector<std::unique_ptr<estimation::SlamPipeline>>& pipelines, core::TimeNs first_frame, const Eigen::Matrix3d& P0) {
    while (next < src.odometry.size() && src.odometry[next].t_ns <= first_frame) {
      const core::Odometry m = next_message();
      if (next == src.odometry.size() || src.odometry[next].t_ns > first_frame) {
        for (auto& p : pipelines) {
          p->initialize(src.truth(m.header.stamp_ns), P0);
          p->add_odometry(m);
        }
        if (observer) observer(m);
      }
    }
  }
  /// Odometry covering the frame's stamp (the first sample at or after it included); samples inside
  /// a dropout are withheld, and none is fed from beyond one (a live estimator would not have it).
  void feed(std::vector<std::unique_ptr<estimation::SlamPipeline>>& pipelines, core::TimeNs t) {
    while (next < src.odometry.size() &&
           (src.odometry[next].t_ns <= t || (history.newest().value_or(0) < t && src.odometry[next].t_ns - t <= 500'000'000))) {
      if (in_dropout(opt, src.odometry[next].t_ns)) {
        ++next;
        continue;
      }
      const core::Odometry m = next_message();
      for (auto& p : pipelines) p->add_odometry(m);
      if (observer) observer(m);
    }
  }
  const OfflineOptions& opt;
  const Source& src;
  const std::function<void(const core::Odometry&)>& observer;
  estimation::OdometryIntegrator integrator;
  runtime::OdometryHistory history;
  std::size_t next{0};
};

core::Result<Source> open_source(const OfflineOptions& o) {
  if (!o.kitti.empty()) return open_kitti(o);
  if (o.sequence.empty()) return open_world(o);
  return open_sequence(o);
}

/// The frames to process, and the source frame of each (wheel runs: inside the odometry, so that none
/// is extrapolated).
std::vector<core::TimeNs> frames_to_process(const OfflineOptions& o, const Source& src, bool wheel, std::vector<std::size_t>& index) {
  const core::TimeNs t_begin = core::from_seconds(o.start_seconds);
  const core::TimeNs t_end = o.seconds > 0 ? t_begin + core::from_seconds(o.seconds) : std::numeric_limits<core::TimeNs>::max();
  std::vector<core::TimeNs> stamps;
  for (std::size_t i = 0; i < src.stamps.size(); ++i) {
    const core::TimeNs t = src.stamps[i];
    if (t < t_begin || t > t_end) continue;
    if (wheel && !src.kitti && !(t > src.odometry.front().t_ns && t <= src.odometry.back().t_ns)) continue;
    if (wheel && src.kitti && t < src.odometry.front().t_ns) continue;
    stamps.push_back(t);
    index.push_back(src.index.empty() ? i : src.index[i]);
  }
  return stamps;
}

/// Final maps, landmark truth in eval's terms, metrics.
void final_maps_and_metrics(const OfflineOptions& o, const Source& src, const std::vector<std::unique_ptr<estimation::SlamPipeline>>& pipelines,
                            const std::unordered_map<std::uint64_t, LandmarkTruth>& lm_truth, OfflineResult& res) {
  std::map<std::uint64_t, Eigen::Vector3d> truth_points;
  for (std::size_t i = 0; i < pipelines.size(); ++i) {
    auto& out = res.filters[i];
    out.final_map = pipelines[i]->filter().landmarks();
    out.run.final_map = out.final_map;
    out.counters = pipelines[i]->counters();
    if (o.landmark_truth && src.renderer) {
      out.landmarks_on_moving_objects = map_error(pipelines[i]->filter(), lm_truth).on_moving_objects;
    }
    for (const auto& e : out.final_map) {
      const auto it = lm_truth.find(e.id);
      if (it != lm_truth.end() && it->second.object < 0) truth_points[e.id] = it->second.p_W;
    }
  }
  for (const auto& [id, p] : truth_points) res.truth.landmarks.push_back({id, p});
  for (auto& out : res.filters) {
    out.errors = eval::error_series(res.truth, out.run);
    out.metrics = eval::run_metrics(res.truth, out.run, out.errors);
  }
}

}  // namespace

core::Result<OfflineResult> OfflineRunner::run() {
  const auto wall0 = std::chrono::steady_clock::now();
  auto opened = open_source(opt_);
  if (!opened) return opened.error();
  Source src = std::move(*opened);
  if (src.stamps.empty()) return core::make_error("layout", src.name + ": no frames");
  auto mode = resolve_odometry(opt_, src);
  if (!mode) return mode.error();
  const bool wheel = *mode == "wheel" || *mode == "oxts";
  std::vector<std::size_t> index;  // source frame of each stamp
  const std::vector<core::TimeNs> stamps = frames_to_process(opt_, src, wheel, index);
  if (stamps.empty()) return core::make_error("layout", src.name + ": no frame inside the odometry and the time window");

  auto made = make_pipelines(opt_, src.rig, *mode);
  if (!made) return made.error();
  auto pipelines = std::move(*made);
  OdometryFeed odometry(opt_, src, odometry_observer_);
  if (wheel) odometry.start(pipelines, stamps.front(), opt_.P0);
  else
    for (auto& p : pipelines) p->initialize(src.truth(stamps.front()), opt_.P0);
  const runtime::OdometryHistory& prior = odometry.history;

  vision::StereoFrontend frontend(opt_.frontend, vision::rectified_calibration(src.rig, src.name));
  runtime::PairProcessor processor(frontend, wheel ? runtime::MotionPrior::kAuto : runtime::MotionPrior::kVisual, opt_.mono, 0);
  core::ServiceCounters frontend_counters;  // what the live front-end would count (not reported offline)

  OfflineResult res = empty_result(opt_, src, *mode, stamps);
  std::unordered_map<std::uint64_t, LandmarkTruth> lm_truth;

  sim::RenderOptions ropt = opt_.render;
  ropt.left = true;
  ropt.right = !opt_.mono;
  core::TimeNs t_prev = -1;
  std::vector<estimation::FrameResult> results(pipelines.size());
  std::ofstream point_errors;
  if (!opt_.point_errors_csv.empty() && src.renderer && !open_point_errors(point_errors, opt_.point_errors_csv))
    return core::make_error("io", "cannot write " + opt_.point_errors_csv);
  for (std::size_t k = 0; k < stamps.size(); ++k) {
    const core::TimeNs t = stamps[k];
    if (wheel) odometry.feed(pipelines, t);
    FrontendRecord fr;
    fr.t_ns = t;
    const auto t0 = std::chrono::steady_clock::now();
    sim::StereoFrame images;
    auto lr = load_frame(src, index[k], t, ropt, images);
    if (!lr) {
      if (!src.kitti) return lr.error();
      skip(res, src, index[k], lr.error());  // a corrupt or missing image: counted, the run goes on
      continue;
    }
    fr.render_ms = ms_since(t0);
    // The front-end's motion prior: the odometry where it covers the interval, else its own (the live
    // front-end's step, motion_prior auto; without wheel odometry: visual).
    const auto t1 = std::chrono::steady_clock::now();
    auto frame = processor.process(lr->first, lr->second, t, 0, prior, frontend_counters);
    fr.frontend_ms = ms_since(t1);
    if (!frame) {
      if (!src.kitti) return core::make_error("frontend", "frame at " + std::to_string(t) + " ns: " + frame.error().detail);
      skip(res, src, index[k], frame.error());
      continue;
    }
    fr.timings = frontend.last_timings();
    count_features(*frame, fr);
    const core::Pose2 truth = src.truth(t);
    if (src.renderer && opt_.landmark_truth) {
      add_landmark_truth(*src.renderer, *frame, lm_truth);
      if (point_errors.is_open()) write_point_errors(point_errors, *frame, truth, lm_truth);
    }
    // Every pipeline processes the frame (odometry covers it, so it is processed now).
    for (std::size_t i = 0; i < pipelines.size(); ++i) {
      auto out = pipelines[i]->add_frame(*frame, t);
      if (out.empty()) out = pipelines[i]->flush();
      if (out.empty()) return core::make_error("pipeline", "frame at " + std::to_string(t) + " ns was not processed");
      results[i] = out.back();
    }
    // Loop closure source.
    if (place_) {
      if (auto match = place_(*frame, results.front())) {
        fr.place_match = true;
        ++res.place_matches;
        for (std::size_t i = 0; i < pipelines.size(); ++i) {
          const std::size_t a = pipelines[i]->add_place_match(*match);
          if (i == 0) fr.place_aliases = a;
        }
      }
    }
    const bool eval_map = opt_.landmark_truth && src.renderer && opt_.map_error_every > 0 &&
                          (k % static_cast<std::size_t>(opt_.map_error_every) == 0 || k + 1 == stamps.size());
    for (std::size_t i = 0; i < pipelines.size(); ++i) {
      const eval::MapError map = eval_map ? map_error(pipelines[i]->filter(), lm_truth) : eval::MapError{};
      record_frame(res.filters[i], results[i], *pipelines[i], t, truth, map.rmse, map.matched);
      if (results[i].motion_delta && t_prev >= 0 && src.has_truth)
        res.filters[i].frames.back().motion_nees = motion_nees(results[i], core::Pose2::between(src.truth(t_prev), truth));
    }
    res.truth.ground_truth.push_back({t, truth});
    res.frontend.push_back(fr);
    if (observer_) observer_(FrameContext{*frame, src.renderer ? &images : nullptr, truth, results, pipelines});
    if (progress_) progress_(k + 1, stamps.size());
    t_prev = t;
  }
  if (res.frontend.empty()) return core::make_error("layout", src.name + ": no frame could be processed");

  final_maps_and_metrics(opt_, src, pipelines, lm_truth, res);
  if (finish_observer_) finish_observer_(pipelines);
  if (src.kitti) kitti_outputs(res, src, stamps, index);
  res.wall_s = ms_since(wall0) * 1e-3;
  return res;
}

}  // namespace dvslam::offline
