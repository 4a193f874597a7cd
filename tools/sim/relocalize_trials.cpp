#include "relocalize_trials.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/localization/localizer.hpp"
#include "dvslam/sim/world.hpp"

namespace dvslam::tools {
namespace {

namespace fs = std::filesystem;
using localization::Localizer;
using localization::LocalizerOptions;
using localization::LocalizationMap;
using localization::TrackingState;

/// One frame of session 2: its stereo features, the truth, the wheel odometry dead-reckoned.
struct LapFrame {
  core::FeatureFrame frame;
  core::Pose2 truth;
  core::Pose2 odometry;
  Eigen::Matrix3d odometry_covariance{Eigen::Matrix3d::Zero()};
};

localization::OdometryIncrement increment(const LapFrame& a, const LapFrame& b) {
  return localization::odometry_increment(a.odometry, a.odometry_covariance, b.odometry, b.odometry_covariance);
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Session 1: the map of the first filter after `laps` laps, saved to `path` and read back.
struct Mapping {
  checkpoint::SlamMap map;
  std::uintmax_t bytes{0};
  double rmse{0}, filter_ms_median{0}, filter_ms_mean{0};
  std::size_t frames{0};
};

Mapping map_session(offline::OfflineOptions o, const std::string& out_dir) {
  Mapping m;
  std::optional<checkpoint::SlamMap> saved;
  offline::OfflineRunner runner(o);
  runner.set_finish_observer([&](const std::vector<std::unique_ptr<estimation::SlamPipeline>>& p) { saved = checkpoint::map_of(*p.front(), "map"); });
  std::size_t last = 101;
  runner.set_progress([&](std::size_t done, std::size_t total) {
    const std::size_t pct = 100 * done / std::max<std::size_t>(1, total);
    if (pct == last || (pct % 10 != 0 && done != total)) return;
    last = pct;
    std::fprintf(stderr, "[dvslam-sim] session 1 (mapping, %s): frame %zu/%zu\n", o.filters.front().c_str(), done, total);
  });
  auto res = runner.run();
  if (!res) throw std::runtime_error("session 1: " + res.error().kind + ": " + res.error().detail);
  offline::ReportOptions ro;
  ro.plots = false;
  if (auto st = offline::write_report(*res, out_dir + "/mapping", ro); !st) throw std::runtime_error(st.error().detail);
  const auto& f = res->filters.front();
  m.rmse = f.metrics.rmse_position;
  std::vector<double> ms;
  for (const auto& r : f.frames) ms.push_back(r.filter_ms);
  m.frames = ms.size();
  m.filter_ms_median = core::median(ms);
  m.filter_ms_mean = ms.empty() ? 0.0 : std::accumulate(ms.begin(), ms.end(), 0.0) / static_cast<double>(ms.size());
  if (!saved) throw std::runtime_error("session 1: no map");
  const std::string path = out_dir + "/map.dvslam";
  if (auto st = checkpoint::save_map(path, *saved); !st) throw std::runtime_error(path + ": " + st.error().detail);
  auto loaded = checkpoint::load_map(path);
  if (!loaded) throw std::runtime_error(path + ": " + loaded.error().kind + ": " + loaded.error().detail);
  m.map = std::move(*loaded);
  m.bytes = fs::file_size(path);
  return m;
}

/// Session 2: the next laps' feature frames (a fresh front-end) with the truth and the dead-reckoned
/// wheel odometry.
std::vector<LapFrame> session_frames(offline::OfflineOptions o) {
  o.filters = {"odometry"};
  o.landmark_truth = false;
  o.map_error_every = 0;
  std::vector<LapFrame> lap;
  offline::OfflineRunner runner(o);
  runner.set_frame_observer([&](const offline::FrameContext& c) {
    LapFrame f;
    f.frame = c.frame;
    f.frame.features.clear();
    for (const auto& x : c.frame.features)
      if (x.has_point) f.frame.features.push_back(x);
    f.truth = c.truth;
    f.odometry = c.results.front().pose;
    f.odometry_covariance = c.results.front().P_rr;
    lap.push_back(std::move(f));
  });
  std::size_t last = 101;
  runner.set_progress([&](std::size_t done, std::size_t total) {
    const std::size_t pct = 100 * done / std::max<std::size_t>(1, total);
    if (pct == last || (pct % 10 != 0 && done != total)) return;
    last = pct;
    std::fprintf(stderr, "[dvslam-sim] session 2: frame %zu/%zu\n", done, total);
  });
  auto res = runner.run();
  if (!res) throw std::runtime_error("session 2: " + res.error().kind + ": " + res.error().detail);
  return lap;
}

/// A world's session 2: the `laps` laps after the `mapped_laps` ones.
std::vector<LapFrame> next_laps(offline::OfflineOptions o, int mapped_laps, int laps) {
  sim::WorldOverrides ov;
  ov.laps = mapped_laps + laps;
  const auto world = sim::World::load(o.world, ov);
  o.laps = mapped_laps + laps;
  o.start_seconds = core::to_seconds(world->trajectory().duration_ns()) * mapped_laps / (mapped_laps + laps);
  o.render.noise_seed = 20;  // other pixel noise than session 1
  return session_frames(o);
}

double position_error(const localization::LocalizerStep& s, const LapFrame& f) {
  return (s.pose.translation() - f.truth.translation()).norm();
}

struct Trial {
  std::size_t start{0};
  bool ok{false};
  double time_s{0}, error_m{0}, wall_ms{0};
  std::size_t frames{0};
  std::string reason;
};

/// A session started at lap[start] without a pose: until relocalized (or `give_up_s` of data).
Trial trial(const std::vector<LapFrame>& lap, std::size_t start, const std::shared_ptr<const LocalizationMap>& map,
            const LocalizerOptions& lo, double give_up_s) {
  Trial t;
  t.start = start;
  Localizer loc(map, lo);
  const double t0 = core::to_seconds(lap[start].frame.header.stamp_ns);
  for (std::size_t k = start; k < lap.size(); ++k) {
    const double dt = core::to_seconds(lap[k].frame.header.stamp_ns) - t0;
    if (dt > give_up_s) break;
    const auto inc = k > start ? std::optional(increment(lap[k - 1], lap[k])) : std::nullopt;
    const auto w0 = std::chrono::steady_clock::now();
    const auto step = loc.add_frame(lap[k].frame, inc ? std::optional(inc->delta) : std::nullopt, inc ? inc->covariance : Eigen::Matrix3d::Zero());
    t.wall_ms += ms_since(w0);
    ++t.frames;
    t.reason = step.reason;
    if (step.relocalized) {
      t.ok = true;
      t.time_s = dt;
      t.error_m = position_error(step, lap[k]);
      break;
    }
  }
  return t;
}

/// One Localizer over the frames `order` (indices into lap; a jump is a kidnap: the wheels report the
/// ordinary step `jump_step` across it).
struct LapRun {
  std::vector<localization::LocalizerStep> steps;
  std::vector<double> wall_ms;
};

LapRun run_lap(const std::vector<LapFrame>& lap, const std::vector<std::size_t>& order, const std::shared_ptr<const LocalizationMap>& map,
               const LocalizerOptions& lo) {
  LapRun r;
  Localizer loc(map, lo);
  for (std::size_t i = 0; i < order.size(); ++i) {
    std::optional<localization::OdometryIncrement> inc;
    if (i > 0) {
      const std::size_t a = order[i - 1], b = order[i];
      inc = b == a + 1 ? increment(lap[a], lap[b]) : increment(lap[b - 1], lap[b]);  // carried: an ordinary wheel step
    }
    const auto w0 = std::chrono::steady_clock::now();
    r.steps.push_back(
        loc.add_frame(lap[order[i]].frame, inc ? std::optional(inc->delta) : std::nullopt, inc ? inc->covariance : Eigen::Matrix3d::Zero()));
    r.wall_ms.push_back(ms_since(w0));
  }
  return r;
}

nlohmann::json localize_lap(const std::vector<LapFrame>& lap, const std::shared_ptr<const LocalizationMap>& map, const LocalizerOptions& lo,
                            const std::string& csv_path) {
  std::vector<std::size_t> all(lap.size());
  for (std::size_t i = 0; i < lap.size(); ++i) all[i] = i;
  const auto run = run_lap(lap, all, map, lo);
  std::ofstream csv(csv_path);
  csv << "t_s,x_true,y_true,theta_true,x,y,theta,sigma_x,sigma_y,sigma_theta,state,inliers,associated,wall_ms\n";
  double se = 0, nees = 0;
  std::size_t n = 0, lost = 0, in95 = 0;
  std::vector<double> track_ms;
  for (std::size_t i = 0; i < lap.size(); ++i) {
    const auto& s = run.steps[i];
    const auto& t = lap[i].truth;
    csv << core::to_seconds(lap[i].frame.header.stamp_ns) << ',' << t.x << ',' << t.y << ',' << t.theta << ',' << s.pose.x << ','
        << s.pose.y << ',' << s.pose.theta << ',' << std::sqrt(s.covariance(0, 0)) << ',' << std::sqrt(s.covariance(1, 1)) << ','
        << std::sqrt(s.covariance(2, 2)) << ',' << localization::to_string(s.state) << ',' << s.inliers << ',' << s.associated << ','
        << run.wall_ms[i] << '\n';
    if (s.state == TrackingState::kLost) ++lost;
    if (!s.has_pose) continue;
    se += (s.pose.translation() - t.translation()).squaredNorm();
    const Eigen::Vector3d e(s.pose.x - t.x, s.pose.y - t.y, core::wrap_angle(s.pose.theta - t.theta));
    const double q = e.dot(s.covariance.inverse() * e);
    nees += q;
    in95 += q <= 7.815;
    ++n;
    if (s.state == TrackingState::kTracking) track_ms.push_back(run.wall_ms[i]);
  }
  nlohmann::json j;
  j["frames"] = lap.size();
  j["frames_with_pose"] = n;
  j["localize_rmse_m"] = n ? std::sqrt(se / static_cast<double>(n)) : std::nan("");
  j["anees_pose"] = n ? nees / static_cast<double>(n) / 3.0 : std::nan("");
  j["nees_in_95"] = n ? static_cast<double>(in95) / static_cast<double>(n) : std::nan("");
  j["false_lost_frames"] = lost;
  j["localize_ms_per_frame_median"] = core::median(track_ms);
  j["localize_ms_per_frame_p90"] = core::percentile(track_ms, 0.9);
  return j;
}

/// The kidnap: frames [0, K) then [K + J, end), K a third of the frames, J a third.
nlohmann::json kidnap(const std::vector<LapFrame>& lap, const std::shared_ptr<const LocalizationMap>& map, const LocalizerOptions& lo) {
  const std::size_t K = lap.size() / 3, J = lap.size() / 3;
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < K; ++i) order.push_back(i);
  for (std::size_t i = K + J; i < lap.size(); ++i) order.push_back(i);
  const auto run = run_lap(lap, order, map, lo);
  nlohmann::json j;
  const double jump_m = (lap[K + J].truth.translation() - lap[K - 1].truth.translation()).norm();
  j["carried_m"] = jump_m;
  j["at_s"] = core::to_seconds(lap[K - 1].frame.header.stamp_ns - lap[0].frame.header.stamp_ns);
  std::size_t lost_before = 0;
  for (std::size_t i = 0; i < K; ++i) lost_before += run.steps[i].state == TrackingState::kLost;
  j["lost_before_the_jump_frames"] = lost_before;
  const double period = core::to_seconds(lap[1].frame.header.stamp_ns - lap[0].frame.header.stamp_ns);
  std::optional<std::size_t> lost_at, reloc_at;
  for (std::size_t i = K; i < order.size(); ++i) {
    if (!lost_at && run.steps[i].state == TrackingState::kLost) lost_at = i;
    if (lost_at && run.steps[i].relocalized) {
      reloc_at = i;
      break;
    }
  }
  // Data time since the jump: the first frame after it is 1 frame period of data.
  j["lost_after_s"] = lost_at ? (static_cast<double>(*lost_at - K) + 1) * period : std::nan("");
  j["relocalized_after_s"] = reloc_at ? (static_cast<double>(*reloc_at - K) + 1) * period : std::nan("");
  j["relocalized_error_m"] = reloc_at ? position_error(run.steps[*reloc_at], lap[order[*reloc_at]]) : std::nan("");
  j["detected"] = lost_at.has_value();
  j["recovered"] = reloc_at.has_value();
  return j;
}

}  // namespace

namespace {

/// The two sessions and where the trials start.
struct Sessions {
  std::string scenario;
  std::string filter;
  int mapped_laps{0};           ///< world runs
  std::size_t mapped_frames{0};  ///< KITTI runs: frames [0, M)
  Mapping mapping;
  std::vector<LapFrame> lap;  ///< session 2
  std::vector<std::size_t> starts;
  double give_up_s{5.0};
  bool with_kidnap{true};
};

std::string mapping_filter(const offline::OfflineOptions& o) {
  return o.filters.front() == "odometry" && o.filters.size() > 1 ? o.filters[1] : o.filters.front();
}

/// World: session 1 maps the first laps, session 2 is the next two; the trials spread over its first lap.
Sessions world_sessions(const SimAppOptions& opt, const offline::OfflineOptions& world) {
  Sessions s;
  s.scenario = "world-" + world.world + "-relocalization";
  s.filter = mapping_filter(world);
  s.mapped_laps = world.laps > 0 ? world.laps : 2;
  offline::OfflineOptions o1 = world;
  o1.laps = s.mapped_laps;
  o1.filters = {s.filter};
  s.mapping = map_session(o1, opt.out);
  s.lap = next_laps(world, s.mapped_laps, 2);
  if (s.lap.size() < 60) throw std::runtime_error("session 2: too few frames");
  const auto n = static_cast<std::size_t>(opt.relocalize_trials);
  for (std::size_t i = 0; i < n; ++i) s.starts.push_back(i * (s.lap.size() / 2) / n);
  return s;
}

/// KITTI: session 1 maps frames [F, F + M), session 2 is the frames after them (F = 0) or before them
/// (F > 0: the car drives towards what was mapped); a trial starts at each of its first N frames (and
/// may use the frames up to the end of session 2).
Sessions kitti_sessions(const SimAppOptions& opt, const offline::OfflineOptions& seq) {
  Sessions s;
  s.filter = mapping_filter(seq);
  s.scenario = "kitti-relocalization";
  s.mapped_frames = static_cast<std::size_t>(opt.map_frames);
  s.with_kidnap = false;
  auto kitti = datasets::KittiSequence::open(seq.kitti);
  if (!kitti) throw std::runtime_error(seq.kitti + ": " + kitti.error().detail);
  const auto from = static_cast<std::size_t>(opt.map_from), to = from + s.mapped_frames;
  if (to > kitti->size() || (from == 0 && to + 1 >= kitti->size()))
    throw std::invalid_argument("--map-from " + std::to_string(from) + " --map-frames " + std::to_string(s.mapped_frames) +
                                ": the sequence has " + std::to_string(kitti->size()) + " frames and some must be left to relocalize");
  // Boundaries between frames (the time windows are in seconds).
  auto between = [&](std::size_t k) { return 0.5 * core::to_seconds(kitti->time(k - 1) + kitti->time(k)); };
  const double t0 = from > 0 ? between(from) : 0.0;
  const double t1 = to < kitti->size() ? between(to) : core::to_seconds(kitti->time(kitti->size() - 1)) + 1.0;
  offline::OfflineOptions o1 = seq;
  o1.filters = {s.filter};
  o1.start_seconds = t0;
  o1.seconds = t1 - t0;
  s.mapping = map_session(o1, opt.out);
  offline::OfflineOptions o2 = seq;
  if (from > 0) {
    o2.seconds = t0;
  } else {
    o2.start_seconds = t1;
  }
  s.lap = session_frames(o2);
  if (s.lap.size() < 2) throw std::runtime_error("session 2: too few frames");
  for (std::size_t i = 0; i < std::min<std::size_t>(static_cast<std::size_t>(opt.relocalize_trials), s.lap.size()); ++i) s.starts.push_back(i);
  s.give_up_s = 1e9;
  return s;
}

nlohmann::json trial_summary(const std::vector<Trial>& trials) {
  std::vector<double> times, attempt_ms;
  double max_err = 0;
  int ok = 0, within = 0;
  for (const auto& t : trials) {
    attempt_ms.push_back(t.wall_ms / static_cast<double>(std::max<std::size_t>(1, t.frames)));
    if (!t.ok) continue;
    ++ok;
    times.push_back(t.time_s);
    max_err = std::max(max_err, t.error_m);
    within += t.time_s <= 2.0 && t.error_m <= 0.10;
  }
  nlohmann::json rel;
  rel["trials"] = trials.size();
  rel["succeeded"] = ok;
  rel["within_2s_and_0.10m"] = within;
  rel["median_time_s"] = times.empty() ? std::nan("") : core::median(times);
  rel["max_time_s"] = times.empty() ? std::nan("") : *std::max_element(times.begin(), times.end());
  rel["max_error_m"] = ok ? max_err : std::nan("");
  rel["relocalization_ms_per_frame_median"] = core::median(attempt_ms);
  return rel;
}

}  // namespace

int run_relocalize_trials(const SimAppOptions& opt, const offline::OfflineOptions& source) {
  if (!source.sequence.empty() || source.mono)
    throw std::invalid_argument("--relocalize-trials: a stereo --world or --sequence kitti:DIR run (not a rendered sequence, not --mono)");
  fs::create_directories(opt.out);
  const auto wall0 = std::chrono::steady_clock::now();
  Sessions s = source.kitti.empty() ? world_sessions(opt, source) : kitti_sessions(opt, source);
  const auto summary = checkpoint::summarize(s.mapping.map);
  auto map = std::make_shared<const LocalizationMap>(LocalizationMap::from_landmarks(s.mapping.map.landmarks, s.mapping.map.descriptors));
  std::fprintf(stderr, "[dvslam-sim] map: %zu landmarks (%zu matchable), %.2f MB, mapping RMSE %.4f m\n", summary.landmarks, map->size(),
               static_cast<double>(s.mapping.bytes) / 1e6, s.mapping.rmse);
  const LocalizerOptions lo;
  std::vector<Trial> trials;
  std::ofstream csv(opt.out + "/relocalization.csv");
  csv << "trial,start_s,x_true,y_true,relocalized,time_s,error_m,frames,wall_ms,reason\n";
  for (std::size_t i = 0; i < s.starts.size(); ++i) {
    const std::size_t start = s.starts[i];
    trials.push_back(trial(s.lap, start, map, lo, s.give_up_s));
    const auto& t = trials.back();
    const auto& f = s.lap[start];
    std::fprintf(stderr, "[dvslam-sim] trial %zu at t = %.1f s (%.2f, %.2f): %s in %.1f s, error %.3f m (%s)\n", i,
                 core::to_seconds(f.frame.header.stamp_ns), f.truth.x, f.truth.y, t.ok ? "relocalized" : "FAILED", t.time_s, t.error_m,
                 t.reason.c_str());
    csv << i << ',' << core::to_seconds(f.frame.header.stamp_ns) << ',' << f.truth.x << ',' << f.truth.y << ',' << t.ok << ',' << t.time_s
        << ',' << t.error_m << ',' << t.frames << ',' << t.wall_ms << ",\"" << t.reason << "\"\n";
  }
  auto rel = trial_summary(trials);
  auto lapj = localize_lap(s.lap, map, lo, opt.out + "/localize.csv");
  rel["localize_rmse_m"] = lapj["localize_rmse_m"];
  rel["localize"] = lapj;
  rel["localize"]["mapping_ms_per_frame_median"] = s.mapping.filter_ms_median;
  if (s.with_kidnap) rel["kidnap"] = kidnap(s.lap, map, lo);
  nlohmann::json all;
  all["scenario"] = s.scenario;
  all["relocalization"] = rel;
  all["mapping"] = {{"filter", s.filter}, {"rmse_position", s.mapping.rmse}, {"frames", s.mapping.frames},
                    {"filter_ms_per_frame_median", s.mapping.filter_ms_median}, {"filter_ms_per_frame_mean", s.mapping.filter_ms_mean},
                    {"map_file", opt.out + "/map.dvslam"}, {"map_bytes", s.mapping.bytes}, {"map_landmarks", summary.landmarks},
                    {"map_landmarks_matchable", map->size()}};
  if (s.mapped_laps) all["mapping"]["laps"] = s.mapped_laps;
  if (s.mapped_frames) {
    all["mapping"]["map_frames"] = s.mapped_frames;
    all["mapping"]["map_from"] = opt.map_from;
  }
  all["session2_frames"] = s.lap.size();
  all["wall_s"] = ms_since(wall0) * 1e-3;
  if (auto st = eval::write_json(opt.out + "/metrics.json", all); !st) throw std::runtime_error(st.error().detail);
  std::fprintf(stderr,
               "[dvslam-sim] relocalized %d of %zu (%d within 2 s and 0.10 m), max error %.3f m; localize RMSE %.4f m, %zu frames lost, "
               "%.2f ms/frame (mapping %.2f)\n",
               rel["succeeded"].get<int>(), trials.size(), rel["within_2s_and_0.10m"].get<int>(), rel["max_error_m"].get<double>(),
               lapj["localize_rmse_m"].get<double>(), lapj["false_lost_frames"].get<std::size_t>(),
               lapj["localize_ms_per_frame_median"].get<double>(), s.mapping.filter_ms_median);
  if (s.with_kidnap)
    std::fprintf(stderr, "[dvslam-sim] kidnap (carried %.1f m): lost after %.1f s, relocalized after %.1f s, error %.3f m\n",
                 rel["kidnap"]["carried_m"].get<double>(), rel["kidnap"]["lost_after_s"].get<double>(),
                 rel["kidnap"]["relocalized_after_s"].get<double>(), rel["kidnap"]["relocalized_error_m"].get<double>());
  std::fprintf(stderr, "[dvslam-sim] wrote %s/{metrics.json,relocalization.csv,localize.csv,map.dvslam,mapping/}\n", opt.out.c_str());
  return 0;
}

}  // namespace dvslam::tools
