#include "eval.hpp"

#include <time.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "dvslam/core/config.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/eval/plot.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::place::tool {
namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
double thread_cpu_ms() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

nlohmann::json times_of(const std::vector<double>& v) {
  if (v.empty()) return {{"n", 0}};
  return {{"n", v.size()},
          {"p50_ms", core::median(v)},
          {"p99_ms", core::percentile(v, 0.99)},
          {"max_ms", core::percentile(v, 1.0)},
          {"mean_ms", core::mean(v)}};
}
}  // namespace

double planar_distance(const core::Pose2& a, const core::Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }
double yaw_difference(const core::Pose2& a, const core::Pose2& b) {
  return std::abs(core::wrap_angle(a.theta - b.theta));
}

PlaceEvaluator::PlaceEvaluator(std::shared_ptr<const Vocabulary> vocabulary, PlaceDatabaseOptions db_options,
                               int keyframe_every, RevisitOptions revisit, bool skip_revisit)
    : db_(std::move(vocabulary), std::move(db_options)),
      keyframe_every_(std::max(1, keyframe_every)),
      skip_revisit_(skip_revisit),
      revisit_(revisit) {}

bool PlaceEvaluator::within(const core::Pose2& a, const core::Pose2& b) const {
  return planar_distance(a, b) <= revisit_.distance_m && yaw_difference(a, b) <= revisit_.yaw_rad;
}

std::optional<core::PlaceMatch> PlaceEvaluator::on_frame(const core::FeatureFrame& frame, const core::Pose2& truth,
                                                         const std::optional<core::Pose2>& estimate,
                                                         const std::vector<std::uint64_t>& landmark_ids) {
  if (last_truth_) path_length_ += planar_distance(*last_truth_, truth);
  last_truth_ = truth;
  QueryRecord r;
  r.frame = frames_;
  r.t_s = core::to_seconds(frame.header.stamp_ns);
  r.database_size = db_.size();
  r.truth = truth;
  // Ground truth: is there a keyframe the database may report (its own gaps) within the revisit bounds?
  const PlaceDatabaseOptions& o = db_.options();
  const auto min_gap_ns = static_cast<core::TimeNs>(o.min_time_gap_s * 1e9);
  const std::size_t N = kf_truth_.size();
  for (std::size_t id = 0; id < N; ++id) {
    const KeyframeTruth& k = kf_truth_[id];
    if (candidates_ - k.seq < static_cast<std::size_t>(o.min_keyframe_gap)) break;  // later ones are newer still
    if (frame.header.stamp_ns - k.stamp_ns < min_gap_ns) continue;
    if (o.min_travel_m > 0 && path_length_ - k.path_length < o.min_travel_m) continue;
    if (within(truth, k.pose)) {
      r.revisit = true;
      break;
    }
  }
  const double c0 = thread_cpu_ms();
  const auto t0 = Clock::now();
  QueryResult q = db_.query_detailed(frame, estimate);
  r.query_ms = ms_since(t0);
  r.query_cpu_ms = thread_cpu_ms() - c0;
  r.quantize_ms = q.quantize_ms;
  r.score_ms = q.score_ms;
  r.verify_ms = q.verify_ms;
  r.outcome = q.outcome;
  if (q.match) {
    r.reported = true;
    r.keyframe_index = q.match->keyframe_index;
    r.inliers = q.match->inliers;
    // the entry of the matched keyframe (frame indices are increasing in the database)
    for (std::size_t id = 0; id < db_.size(); ++id)
      if (db_.frame_index(id) == q.match->keyframe_index) {
        r.match_distance_m = planar_distance(truth, kf_truth_[id].pose);
        r.match_yaw_rad = yaw_difference(truth, kf_truth_[id].pose);
        r.correct = within(truth, kf_truth_[id].pose);
        r.match_truth = kf_truth_[id].pose;
        break;
      }
  }
  if (q.match) matched_since_candidate_ = true;
  if (frames_ % static_cast<std::size_t>(keyframe_every_) == 0) {
    const bool skip = skip_revisit_ && matched_since_candidate_ && db_.skip_keyframe(frame);
    matched_since_candidate_ = false;
    const bool added = !skip && db_.add_keyframe(frame, estimate, landmark_ids).ok();
    if (added) kf_truth_.push_back({truth, frame.header.stamp_ns, path_length_, candidates_});
    if (skip || added) ++candidates_;
  }
  ++frames_;
  records_.push_back(r);
  return std::move(q.match);
}

nlohmann::json PlaceEvaluator::summary() const {
  std::size_t revisits = 0, reported = 0, correct = 0, recalled = 0, false_on_revisit = 0;
  std::map<std::string, std::size_t> outcomes;
  std::vector<double> all_ms, ms_1000, quantize_1000, score_1000, verify_1000, cpu_all, cpu_1000;
  double worst_distance = 0, worst_yaw = 0;
  nlohmann::json false_positives = nlohmann::json::array();
  for (const auto& r : records_) {
    ++outcomes[r.outcome];
    all_ms.push_back(r.query_ms);
    cpu_all.push_back(r.query_cpu_ms);
    if (r.database_size >= 1000) {
      ms_1000.push_back(r.query_ms);
      cpu_1000.push_back(r.query_cpu_ms);
      quantize_1000.push_back(r.quantize_ms);
      score_1000.push_back(r.score_ms);
      verify_1000.push_back(r.verify_ms);
    }
    if (r.revisit) ++revisits;
    if (r.reported) {
      ++reported;
      if (r.correct) {
        ++correct;
        worst_distance = std::max(worst_distance, r.match_distance_m);
        worst_yaw = std::max(worst_yaw, r.match_yaw_rad);
      } else {
        if (r.revisit) ++false_on_revisit;
        false_positives.push_back({{"frame", r.frame},
                                   {"t_s", r.t_s},
                                   {"keyframe_index", r.keyframe_index},
                                   {"true_distance_m", r.match_distance_m},
                                   {"true_yaw_deg", r.match_yaw_rad * 180 / M_PI},
                                   {"inliers", r.inliers}});
      }
    }
    if (r.revisit && r.reported && r.correct) ++recalled;
  }
  // query time by database size (bins of 250 keyframes)
  std::map<std::size_t, std::vector<double>> by_size;
  for (const auto& r : records_) by_size[r.database_size / 250 * 250].push_back(r.query_ms);
  nlohmann::json bins = nlohmann::json::array();
  for (const auto& [lo, v] : by_size) {
    nlohmann::json b = times_of(v);
    b["database_size_from"] = lo;
    b["database_size_to"] = lo + 249;
    bins.push_back(b);
  }
  nlohmann::json oc;
  for (const auto& [k, n] : outcomes) oc[k] = n;
  return {{"queries", records_.size()},
          {"keyframes", db_.size()},
          {"revisit_definition",
           {{"distance_m", revisit_.distance_m},
            {"yaw_deg", revisit_.yaw_rad * 180 / M_PI},
            {"note",
             "a query is a revisit when its true pose is within these bounds of an earlier keyframe old enough "
             "for the database (min_keyframe_gap, min_time_gap_s, min_travel_m)"}}},
          {"revisits", revisits},
          {"reported", reported},
          {"correct", correct},
          {"false_positives", reported - correct},
          {"false_positives_on_revisits", false_on_revisit},
          {"recalled_revisits", recalled},
          {"precision", reported ? static_cast<double>(correct) / static_cast<double>(reported) : 1.0},
          {"recall", revisits ? static_cast<double>(recalled) / static_cast<double>(revisits) : 0.0},
          {"worst_correct_match_distance_m", worst_distance},
          {"worst_correct_match_yaw_deg", worst_yaw * 180 / M_PI},
          {"false_positive_list", false_positives},
          {"outcomes", oc},
          {"query_time", times_of(all_ms)},
          {"query_time_database_ge_1000", times_of(ms_1000)},
          {"query_cpu_time", times_of(cpu_all)},
          {"query_cpu_time_database_ge_1000", times_of(cpu_1000)},
          {"query_stages_database_ge_1000",
           {{"copy_and_quantize", times_of(quantize_1000)},
            {"score_gaps_islands", times_of(score_1000)},
            {"match_and_ransac", times_of(verify_1000)}}},
          {"query_time_by_database_size", bins}};
}

core::Status write_records_csv(const std::string& path, const std::vector<QueryRecord>& records) {
  std::ofstream f(path);
  if (!f) return core::make_error("io", "cannot write " + path);
  f << "frame,t_s,database_size,query_ms,query_cpu_ms,quantize_ms,score_ms,verify_ms,outcome,revisit,reported,correct,"
       "keyframe_index,inliers,"
       "match_distance_m,match_yaw_deg,x,y,theta\n";
  for (const auto& r : records)
    f << r.frame << ',' << r.t_s << ',' << r.database_size << ',' << r.query_ms << ',' << r.query_cpu_ms << ','
      << r.quantize_ms << ',' << r.score_ms << ',' << r.verify_ms << ',' << r.outcome << ',' << r.revisit << ','
      << r.reported << ',' << r.correct << ',' << r.keyframe_index << ',' << r.inliers << ',' << r.match_distance_m
      << ',' << r.match_yaw_rad * 180 / M_PI << ',' << r.truth.x << ',' << r.truth.y << ',' << r.truth.theta << '\n';
  if (!f) return core::make_error("io", "cannot write " + path);
  return core::Ok{};
}

namespace {

/// Ground-truth path with the revisit queries, the recalled ones and the matches (query → keyframe).
core::Status plot_matches(const std::string& path, const std::vector<QueryRecord>& records, const std::string& title) {
  eval::Axes ax;
  ax.title = title;
  ax.xlabel = "x (m)";
  ax.ylabel = "y (m)";
  ax.equal_aspect = true;
  eval::Series gt{"ground truth", {}, {}, cv::Scalar(160, 160, 160), 1};
  eval::Series missed{"revisit, no match",     {}, {}, cv::Scalar(0, 140, 255), 1, eval::Series::Style::kMarkers,
                      cv::MARKER_TILTED_CROSS, 6};
  eval::Series hit{"revisit, correct match", {}, {}, cv::Scalar(0, 160, 0), 1, eval::Series::Style::kMarkers,
                   cv::MARKER_SQUARE,        4};
  eval::Series wrong{"false match", {}, {}, cv::Scalar(0, 0, 220), 2, eval::Series::Style::kLine};
  for (const auto& r : records) {
    gt.x.push_back(r.truth.x);
    gt.y.push_back(r.truth.y);
    if (r.revisit && !(r.reported && r.correct)) {
      missed.x.push_back(r.truth.x);
      missed.y.push_back(r.truth.y);
    }
    if (r.reported && r.correct) {
      hit.x.push_back(r.truth.x);
      hit.y.push_back(r.truth.y);
    }
    if (r.reported && !r.correct) {
      wrong.x.insert(wrong.x.end(), {r.truth.x, r.match_truth.x, NAN});
      wrong.y.insert(wrong.y.end(), {r.truth.y, r.match_truth.y, NAN});
    }
  }
  ax.series = {gt, missed, hit};
  if (!wrong.x.empty()) ax.series.push_back(wrong);
  return eval::save_png(path, eval::render_axes(ax, cv::Size(900, 800)));
}

core::Status plot_query_time(const std::string& path, const std::vector<QueryRecord>& records,
                             const std::string& title) {
  eval::Axes ax;
  ax.title = title;
  ax.xlabel = "keyframes in the database";
  ax.ylabel = "query time (ms)";
  eval::Series all{"query (quantize + inverted file + verification)",
                   {},
                   {},
                   cv::Scalar(200, 90, 0),
                   1,
                   eval::Series::Style::kMarkers,
                   cv::MARKER_CROSS,
                   4};
  eval::Series matched{"verified match reported", {}, {}, cv::Scalar(0, 160, 0), 1, eval::Series::Style::kMarkers,
                       cv::MARKER_SQUARE,         4};
  for (const auto& r : records) {
    (r.reported ? matched : all).x.push_back(static_cast<double>(r.database_size));
    (r.reported ? matched : all).y.push_back(r.query_ms);
  }
  ax.series = {all, matched};
  ax.hlines.push_back({5.0, cv::Scalar(0, 0, 200), "5 ms", true});
  return eval::save_png(path, eval::render_axes(ax, cv::Size(900, 600)));
}

}  // namespace

PlaceDatabaseOptions eval_database_options() {
  PlaceDatabaseOptions o;
  // A corridor seen 5 s earlier from a few metres back verifies (it is the same place, seen from
  // farther): that is no loop. Candidates must be 10 m of odometry behind, and only relative poses
  // inside the revisit bounds are reported.
  o.min_travel_m = 10.0;
  o.max_match_distance_m = 1.0;
  o.max_match_yaw_rad = 30.0 * M_PI / 180.0;
  return o;
}

namespace {

/// The vocabulary of --vocab; it must hold the front-end's descriptors (surf64).
core::Result<std::shared_ptr<const Vocabulary>> load_eval_vocabulary(const EvalOptions& o) {
  auto v = Vocabulary::load(o.vocabulary);
  if (!v) return v.error();
  auto vocab = std::make_shared<const Vocabulary>(std::move(v).value());
  if (vocab->descriptor_type() != "surf64")
    return core::make_error("descriptor_type",
                            o.vocabulary + " holds " + vocab->descriptor_type() +
                                " descriptors; the front-end gives surf64 (train with --detector surf)");
  return vocab;
}

/// eval_database_options() with --config applied.
core::Result<PlaceDatabaseOptions> eval_database_options_of(const EvalOptions& o) {
  PlaceDatabaseOptions dbo = eval_database_options();
  if (!o.config.empty()) {
    try {
      auto n = core::ConfigNode::load_file(o.config);
      dbo.load(n);
      n.finish();
    } catch (const std::exception& e) {
      return core::make_error("config", e.what());
    }
  }
  return dbo;
}

/// o.frames, with the odometry noise scaled by o.odometry_noise_scale.
core::Result<WorldFrameOptions> eval_frame_options(const EvalOptions& o) {
  WorldFrameOptions fo = o.frames;
  if (o.odometry_noise_scale != 1.0) {
    // the world's odometry model, noisier (the tracker prior and the SLAM runs both see these samples)
    try {
      sim::WorldOverrides ov;
      ov.laps = fo.laps;
      sim::OdometryOptions odo = sim::World::load(fo.world, ov)->odometry_options();
      odo.sigma_v *= o.odometry_noise_scale;
      odo.sigma_w *= o.odometry_noise_scale;
      fo.odometry = odo;
    } catch (const std::exception& e) {
      return core::make_error("config", e.what());
    }
  }
  return fo;
}

/// What the frame loop leaves besides the evaluator's records: the world, the SLAM runs (with
/// o.slam), and per-frame timings and feature counts.
struct EvalRun {
  std::shared_ptr<const sim::World> world;
  std::unique_ptr<LoopClosureComparison> slam;
  std::vector<double> render_ms, frontend_ms;
  std::vector<double> features;
};

/// Every rendered frame through the evaluator (and the SLAM runs).
core::Status run_eval_frames(const EvalOptions& o, const WorldFrameOptions& fo, PlaceEvaluator& ev, EvalRun& run) {
  core::Status slam_status = core::Ok{};
  std::size_t n_frames = 0;
  auto& world = run.world;
  auto& slam = run.slam;
  auto st = for_each_world_frame(
      fo,
      [&](WorldFrame& wf) {
        if (n_frames == 0) n_frames = world_frame_times(*world, o.frames.rate_hz).size();
        if (o.slam && !slam) {
          try {
            slam = std::make_unique<LoopClosureComparison>(o.loop_closure,
                                                           fo.odometry ? *fo.odometry : world->odometry_options());
          } catch (const std::exception& e) {
            slam_status = core::make_error("config", e.what());
            return false;
          }
        }
        if (slam) {
          slam_status = slam->on_frame(wf.odometry_samples, wf.frame, wf.truth, wf.lap);
          if (!slam_status) return false;
        }
        run.render_ms.push_back(wf.render_ms);
        run.frontend_ms.push_back(wf.frontend_ms);
        run.features.push_back(static_cast<double>(wf.frame.features.size()));
        auto match = ev.on_frame(wf.frame, wf.truth, wf.odometry);
        if (match && slam) slam->on_place_match(*match);
        const auto& r = ev.records().back();
        if (r.reported || wf.index % 50 == 0)
          std::fprintf(stderr, "[eval] frame %zu/%zu t=%.1fs lap %d: %zu keyframes, query %.2f ms, %s%s\n",
                       wf.index + 1, n_frames, core::to_seconds(wf.t_ns), wf.lap + 1, r.database_size, r.query_ms,
                       r.outcome.c_str(), r.reported ? (r.correct ? " (correct)" : " (FALSE)") : "");
        return true;
      },
      &world);
  if (!st) return st.error();
  if (!slam_status) return slam_status.error();
  return core::Ok{};
}

nlohmann::json eval_frames_json(const EvalOptions& o, const PlaceEvaluator& ev, const EvalRun& run,
                                Clock::time_point t_start) {
  return {{"count", ev.records().size()},
          {"rate_hz", o.frames.rate_hz > 0 ? o.frames.rate_hz : run.world->camera_rate_hz()},
          {"keyframe_every", o.keyframe_every},
          {"skip_revisit_keyframes", o.skip_revisit_keyframes},
          {"keyframes", ev.database().size()},
          {"keyframes_skipped_revisit", ev.database().skipped_keyframes()},
          {"features_per_frame_p50", core::median(run.features)},
          {"render_ms_p50", core::median(run.render_ms)},
          {"frontend_ms_p50", core::median(run.frontend_ms)},
          {"wall_s", ms_since(t_start) / 1000}};
}

nlohmann::json database_options_json(const PlaceDatabaseOptions& d) {
  return {{"min_keyframe_gap", d.min_keyframe_gap},
          {"min_time_gap_s", d.min_time_gap_s},
          {"min_travel_m", d.min_travel_m},
          {"max_match_distance_m", d.max_match_distance_m},
          {"max_match_yaw_deg", d.max_match_yaw_rad * 180 / M_PI},
          {"temporal_consistency", d.temporal_consistency},
          {"min_normalized_score", d.min_normalized_score},
          {"verification_min_inliers", d.verification.min_inliers},
          {"verification_threshold", core::enum_name(place::VerificationOptions::kThresholdNames, d.verification.threshold)}};
}

/// The PNG figures into o.figures_dir, listed in j["figures"].
core::Status write_eval_figures(const EvalOptions& o, const sim::World& world, const PlaceEvaluator& ev,
                                const LoopClosureComparison* slam, nlohmann::json& j) {
  std::filesystem::create_directories(o.figures_dir);
  const auto& p = j["place"];
  char title[256];
  std::snprintf(title, sizeof title, "%s: place recognition, precision %.3f, recall %.3f (%d/%d revisits)",
                world.name().c_str(), p["precision"].get<double>(), p["recall"].get<double>(),
                p["recalled_revisits"].get<int>(), p["revisits"].get<int>());
  if (auto s = plot_matches(o.figures_dir + "/place_matches.png", ev.records(), title); !s) return s.error();
  if (auto s = plot_query_time(o.figures_dir + "/place_query_time.png", ev.records(),
                               world.name() + ": query time against the database size");
      !s)
    return s.error();
  j["figures"] = {o.figures_dir + "/place_matches.png", o.figures_dir + "/place_query_time.png"};
  if (slam) {
    if (auto s = slam->plot(o.figures_dir + "/loop_closure.png",
                            world.name() + ": SLAM pipeline with and without loop closure");
        !s)
      return s.error();
    j["figures"].push_back(o.figures_dir + "/loop_closure.png");
  }
  return core::Ok{};
}

}  // namespace

core::Result<nlohmann::json> run_place_eval(const EvalOptions& o) {
  auto vocab_or = load_eval_vocabulary(o);
  if (!vocab_or) return vocab_or.error();
  const std::shared_ptr<const Vocabulary> vocab = *vocab_or;
  auto dbo = eval_database_options_of(o);
  if (!dbo) return dbo.error();
  PlaceEvaluator ev(vocab, *dbo, o.keyframe_every, o.revisit, o.skip_revisit_keyframes);
  auto fo_or = eval_frame_options(o);
  if (!fo_or) return fo_or.error();
  const WorldFrameOptions& fo = *fo_or;
  EvalRun run;
  const auto t_start = Clock::now();
  if (auto st = run_eval_frames(o, fo, ev, run); !st) return st.error();
  const sim::World& world = *run.world;
  const auto& slam = run.slam;
  nlohmann::json j;
  j["world"] = {{"name", world.name()},
                {"laps", world.trajectory().laps()},
                {"duration_s", world.trajectory().duration_s()},
                {"lap_length_m", world.trajectory().lap_length()},
                {"moving_objects", world.moving_objects_enabled()}};
  j["frames"] = eval_frames_json(o, ev, run, t_start);
  j["vocabulary"] = {{"file", o.vocabulary},
                     {"words", vocab->num_words()},
                     {"branching", vocab->branching()},
                     {"levels", vocab->levels()},
                     {"training_images", vocab->training_images()},
                     {"descriptor_type", vocab->descriptor_type()}};
  j["place"] = ev.summary();
  j["database_options"] = database_options_json(ev.database().options());
  if (slam) {
    j["slam"] = slam->summary();
    j["slam"]["odometry"] = {{"noise_scale", o.odometry_noise_scale},
                             {"sigma_v", fo.odometry ? fo.odometry->sigma_v : world.odometry_options().sigma_v},
                             {"sigma_w", fo.odometry ? fo.odometry->sigma_w : world.odometry_options().sigma_w}};
    if (!o.slam_csv.empty())
      if (auto s = slam->write_csv(o.slam_csv); !s) return s.error();
  }
  if (!o.records_csv.empty())
    if (auto s = write_records_csv(o.records_csv, ev.records()); !s) return s.error();
  if (!o.figures_dir.empty())
    if (auto s = write_eval_figures(o, world, ev, slam.get(), j); !s) return s.error();
  return j;
}

}  // namespace dvslam::place::tool
