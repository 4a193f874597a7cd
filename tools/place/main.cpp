// dvslam-place: the place-recognition vocabulary and database from the command line (ALGORITHMS.md §9).
//   train  --images DIR... | --world NAME  --out vocab.pb [--k 10 --levels 5 --detector surf|kaze|akaze]
//   info   FILE [--vocab vocab.pb]
//   query  --vocab vocab.pb --images DIR... [--top 5 --gap 20]     (image retrieval, unverified: no depth)
//   eval   --world NAME --vocab vocab.pb [--out eval.json]         (precision/recall/timing + loop closure)
//   bench  --images DIR... --out place.json [--keyframes 1000 --features 400]   (runs dvslam-bench-place)
// JSON results on stdout (or --out), progress on stderr.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench_alias.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/persist/file.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/extractor.hpp"
#include "dvslam/place/landmark_store.hpp"
#include "eval.hpp"
#include "place.pb.h"
#include "world_frames.hpp"

namespace {

using namespace dvslam;
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

int fail(const core::Error& e) {
  std::fprintf(stderr, "dvslam-place: error: %s: %s\n", e.kind.c_str(), e.detail.c_str());
  return 1;
}

int emit(const nlohmann::json& j, const std::string& out) {
  if (out.empty() || out == "-") {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  const std::filesystem::path p(out);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream f(out);
  f << j.dump(2) << "\n";
  if (!f) return fail(core::make_error("io", "cannot write " + out));
  std::fprintf(stderr, "dvslam-place: wrote %s\n", out.c_str());
  return 0;
}

struct TrainArgs {
  std::vector<std::string> images;
  std::string world;
  double rate_hz{2.0};
  int laps{0};
  std::string out;
  std::string detector{place::default_extractor()};
  int k{10}, levels{5}, iterations{10}, max_features{1000}, max_images{0};
  std::uint64_t seed{1};
};

int cmd_train(const TrainArgs& a) {
  if (a.images.empty() == a.world.empty()) return fail(core::make_error("usage", "give either --images or --world"));
  auto ex = place::make_extractor(a.detector, a.max_features);
  if (!ex) return fail(ex.error());
  std::vector<std::vector<core::Descriptor>> per_image;
  std::size_t total = 0, unreadable = 0, sources = 0;
  const auto t0 = Clock::now();
  nlohmann::json source;
  if (!a.world.empty()) {
    // Left images of the world rendered along its trajectory at --rate (both laps unless --laps).
    place::tool::WorldFrameOptions wo;
    wo.world = a.world;
    wo.rate_hz = a.rate_hz;
    if (a.laps > 0) wo.laps = a.laps;
    wo.frontend = false;
    std::shared_ptr<const sim::World> world;
    std::size_t n_frames = 0;
    auto st = place::tool::for_each_world_frame(
        wo,
        [&](place::tool::WorldFrame& wf) {
          if (n_frames == 0 && world) n_frames = place::tool::world_frame_times(*world, a.rate_hz).size();
          auto f = (*ex)(wf.left);
          total += f.descriptors.size();
          per_image.push_back(std::move(f.descriptors));
          ++sources;
          std::fprintf(stderr, "\r[train] %s: rendered frame %zu/%zu (t = %.1f s), %zu descriptors", a.detector.c_str(),
                       wf.index + 1, n_frames, core::to_seconds(wf.t_ns), total);
          return a.max_images <= 0 || static_cast<int>(sources) < a.max_images;
        },
        &world);
    std::fprintf(stderr, "\n");
    if (!st) return fail(st.error());
    source = {{"world", world->name()}, {"rate_hz", a.rate_hz}, {"laps", world->trajectory().laps()}};
  } else {
    auto files = place::list_images(a.images);
    if (!files) return fail(files.error());
    if (files->empty()) return fail(core::make_error("io", "no images under the given paths"));
    if (a.max_images > 0 && static_cast<int>(files->size()) > a.max_images) {
      // an even subsample over the sequence, not its first frames
      std::vector<std::string> sub;
      for (int i = 0; i < a.max_images; ++i)
        sub.push_back((*files)[static_cast<std::size_t>(i) * files->size() / static_cast<std::size_t>(a.max_images)]);
      *files = sub;
    }
    for (std::size_t i = 0; i < files->size(); ++i) {
      const cv::Mat im = cv::imread((*files)[i], cv::IMREAD_GRAYSCALE);
      if (im.empty()) {
        ++unreadable;
        std::fprintf(stderr, "dvslam-place: skipping unreadable image %s\n", (*files)[i].c_str());
        continue;
      }
      auto f = (*ex)(im);
      total += f.descriptors.size();
      per_image.push_back(std::move(f.descriptors));
      std::fprintf(stderr, "\r[train] %s: %zu/%zu images, %zu descriptors", a.detector.c_str(), i + 1, files->size(),
                   total);
    }
    std::fprintf(stderr, "\n");
    source = {{"images", a.images}};
  }
  const double extract_s = ms_since(t0) / 1000;
  place::VocabularyOptions o;
  o.branching = a.k;
  o.levels = a.levels;
  o.iterations = a.iterations;
  o.seed = a.seed;
  o.descriptor_type = place::descriptor_type_of(a.detector);
  const auto t1 = Clock::now();
  auto v = place::Vocabulary::train(per_image, o, [](std::size_t nodes, std::size_t n) {
    std::fprintf(stderr, "\r[train] k-means: %zu nodes done (current node: %zu descriptors)   ", nodes, n);
  });
  std::fprintf(stderr, "\n");
  if (!v) return fail(v.error());
  const double train_s = ms_since(t1) / 1000;
  if (auto s = v->save(a.out); !s) return fail(s.error());
  return emit({{"out", a.out},
               {"source", source},
               {"images", per_image.size()},
               {"unreadable_images", unreadable},
               {"descriptors", total},
               {"descriptor_type", v->descriptor_type()},
               {"branching", v->branching()},
               {"levels", v->levels()},
               {"words", v->num_words()},
               {"nodes", v->num_nodes()},
               {"fingerprint", v->fingerprint()},
               {"extract_s", extract_s},
               {"train_s", train_s},
               {"file_bytes", std::filesystem::file_size(a.out)}},
              "-");
}

int cmd_info(const std::string& path, const std::string& vocab_path) {
  persist::FileInfo info;
  nlohmann::json j;
  for (const std::string kind :
       {place::Vocabulary::kFileKind, place::PlaceDatabase::kFileKind, place::LandmarkDescriptorStore::kFileKind}) {
    auto t0 = Clock::now();
    auto payload = persist::read_file_verified(path, kind, 1, &info);
    if (!payload) {
      if (payload.error().kind == "wrong_kind") continue;
      return fail(payload.error());
    }
    j = {{"file", path},
         {"kind", info.kind},
         {"schema_version", info.schema_version},
         {"writer", info.writer},
         {"written_wall_ns", info.written_wall_ns},
         {"file_bytes", info.file_size}};
    if (kind == place::Vocabulary::kFileKind) {
      auto v = place::Vocabulary::deserialize(*payload, path);
      if (!v) return fail(v.error());
      j["load_ms"] = ms_since(t0);
      j["branching"] = v->branching();
      j["levels"] = v->levels();
      j["words"] = v->num_words();
      j["nodes"] = v->num_nodes();
      j["descriptor_type"] = v->descriptor_type();
      j["training_images"] = v->training_images();
      j["training_descriptors"] = v->training_descriptors();
      j["fingerprint"] = v->fingerprint();
    } else if (kind == place::PlaceDatabase::kFileKind) {
      place::pb::PlaceDatabase m;
      if (!m.ParseFromString(*payload)) return fail(core::make_error("parse", path + ": not a place database"));
      std::size_t features = 0;
      for (const auto& k : m.keyframes()) features += k.num_features();
      j["keyframes"] = m.keyframes_size();
      j["features"] = features;
      j["vocabulary_fingerprint"] = m.vocabulary_fingerprint();
      if (!vocab_path.empty()) {  // full validation against the vocabulary
        auto v = place::Vocabulary::load(vocab_path);
        if (!v) return fail(v.error());
        auto db = place::PlaceDatabase::load(path, std::make_shared<const place::Vocabulary>(std::move(v).value()), {});
        if (!db) return fail(db.error());
        j["validated_with"] = vocab_path;
      }
    } else {
      place::pb::LandmarkDescriptorStore m;
      if (!m.ParseFromString(*payload)) return fail(core::make_error("parse", path + ": not a landmark store"));
      std::size_t views = 0;
      for (const auto& l : m.landmarks()) views += l.num_views();
      j["landmarks"] = m.landmarks_size();
      j["views"] = views;
    }
    return emit(j, "-");
  }
  return fail(core::make_error("wrong_kind", path + " is not a vocabulary, place database or landmark store"));
}

struct QueryArgs {
  std::string vocab;
  std::vector<std::string> images;
  std::string detector{place::default_extractor()};
  int max_features{1000}, top{5}, gap{20};
  std::string save_db;
};

int cmd_query(const QueryArgs& a) {
  auto v = place::Vocabulary::load(a.vocab);
  if (!v) return fail(v.error());
  auto vp = std::make_shared<const place::Vocabulary>(std::move(v).value());
  if (vp->descriptor_type() != place::descriptor_type_of(a.detector))
    return fail(core::make_error("descriptor_type", "the vocabulary holds " + vp->descriptor_type() +
                                                        " descriptors, --detector " + a.detector + " gives " +
                                                        place::descriptor_type_of(a.detector)));
  auto files = place::list_images(a.images);
  if (!files) return fail(files.error());
  auto ex = place::make_extractor(a.detector, a.max_features);
  if (!ex) return fail(ex.error());
  place::PlaceDatabase db(vp, {});
  nlohmann::json results = nlohmann::json::array();
  std::vector<double> query_ms;
  for (std::size_t i = 0; i < files->size(); ++i) {
    const cv::Mat im = cv::imread((*files)[i], cv::IMREAD_GRAYSCALE);
    if (im.empty()) {
      std::fprintf(stderr, "dvslam-place: skipping unreadable image %s\n", (*files)[i].c_str());
      continue;
    }
    const auto frame = place::to_feature_frame((*ex)(im), i, static_cast<core::TimeNs>(i) * 100'000'000);
    std::vector<core::Descriptor> d;
    for (const auto& f : frame.features) d.push_back(f.descriptor);
    const auto t0 = Clock::now();
    const auto top = db.score_top_k(vp->transform(d), static_cast<std::size_t>(a.top + a.gap));
    query_ms.push_back(ms_since(t0));
    nlohmann::json best = nlohmann::json::array();
    for (const auto& c : top) {
      if (c.entry + static_cast<std::size_t>(a.gap) > db.size()) continue;  // too recent
      best.push_back({{"image", (*files)[db.frame_index(c.entry)]}, {"score", c.score}});
      if (static_cast<int>(best.size()) >= a.top) break;
    }
    results.push_back({{"image", (*files)[i]}, {"features", frame.features.size()}, {"best", best}});
    if (auto r = db.add_keyframe(frame); !r)
      std::fprintf(stderr, "dvslam-place: %s: %s\n", (*files)[i].c_str(), r.error().detail.c_str());
    std::fprintf(stderr, "\r[query] %zu/%zu", i + 1, files->size());
  }
  std::fprintf(stderr, "\n");
  if (!a.save_db.empty()) {
    if (auto s = db.save(a.save_db); !s) return fail(s.error());
  }
  return emit(
      {{"vocabulary", a.vocab},
       {"note", "retrieval only (L1 score through the inverted file); images carry no depth, so no verification"},
       {"query_ms_p50", core::median(query_ms)},
       {"results", results}},
      "-");
}

/// The sub-commands' options. Each add_* returns its sub-command.
CLI::App* add_train(CLI::App& app, TrainArgs& ta) {
  auto* train = app.add_subcommand("train", "train a vocabulary tree (hierarchical k-means) on images");
  train->add_option("--images", ta.images, "image directories (searched recursively) or files");
  train->add_option("--world", ta.world,
                    "or: render the left images of a synthetic world (built-in name, e.g. office_loop, or YAML path)");
  train->add_option("--rate", ta.rate_hz, "--world: frames per second of the trajectory")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 100.0));
  train->add_option("--laps", ta.laps, "--world: laps (0 = the world's)")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  train->add_option("--out", ta.out, "output vocabulary file")->required();
  train->add_option("--k", ta.k, "branching factor")->capture_default_str()->check(CLI::Range(2, 255));
  train->add_option("--levels", ta.levels, "depth L")->capture_default_str()->check(CLI::Range(1, 16));
  train->add_option("--iterations", ta.iterations, "Lloyd iterations per node")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  train->add_option("--seed", ta.seed, "k-means++ seed")->capture_default_str();
  train
      ->add_option(
          "--detector", ta.detector,
          "descriptor source: surf (ours, U-SURF, as the front-end), kaze (cv::KAZE, ~1 s/frame) or akaze (AKAZE "
          "detector, KAZE's M-SURF descriptor)")
      ->capture_default_str()
      ->check(CLI::IsMember(place::extractor_names()));
  train->add_option("--max-features", ta.max_features, "strongest features kept per image")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  train
      ->add_option("--max-images", ta.max_images,
                   "use at most this many images, evenly spread (--world: the first ones; 0 = all)")
      ->capture_default_str();
  return train;
}

CLI::App* add_info(CLI::App& app, std::string& info_path, std::string& info_vocab) {
  auto* info = app.add_subcommand("info", "describe a vocabulary, place database or landmark store file (verifies it)");
  info->add_option("file", info_path, "the file")->required();
  info->add_option("--vocab", info_vocab, "vocabulary to validate a database against");
  return info;
}

CLI::App* add_query(CLI::App& app, QueryArgs& qa) {
  auto* query = app.add_subcommand("query", "image retrieval over a sequence: each image against the earlier ones");
  query->add_option("--vocab", qa.vocab, "vocabulary file")->required();
  query->add_option("--images", qa.images, "image directories or files, in sequence order")->required();
  query->add_option("--detector", qa.detector, "descriptor source (must match the vocabulary)")
      ->capture_default_str()
      ->check(CLI::IsMember(place::extractor_names()));
  query->add_option("--max-features", qa.max_features, "strongest features kept per image")->capture_default_str();
  query->add_option("--top", qa.top, "results per image")->capture_default_str();
  query->add_option("--gap", qa.gap, "the last N images are never reported")->capture_default_str();
  query->add_option("--save-db", qa.save_db, "save the database built from the images");
  return query;
}

/// eval's options: EvalOptions and the command-line forms that cmd_eval turns into EvalOptions.
struct EvalArgs {
  place::tool::EvalOptions eo;
  std::string out;
  double yaw_deg = 30.0;
  bool no_objects = false;
  int laps = 0;
  std::string filters = "ekf";
  bool no_slam = false;
};

CLI::App* add_eval(CLI::App& app, EvalArgs& ea) {
  place::tool::EvalOptions& eo = ea.eo;
  auto* evalc = app.add_subcommand(
      "eval",
      "render a world, run the stereo front-end, query the place database with every frame and judge the answers "
      "against the ground truth (precision, recall, query time against the database size), and run the SLAM "
      "pipeline with and without the verified loop closures (position RMSE, covariance trace)");
  evalc->add_option("--world", eo.frames.world, "built-in world name or YAML path")->capture_default_str();
  evalc->add_option("--vocab", eo.vocabulary, "vocabulary file (surf64; dvslam-place train)")->required();
  evalc->add_option("--config", eo.config, "YAML with the database options (PlaceDatabaseOptions keys)");
  evalc->add_option("--rate", eo.frames.rate_hz, "frames per second (0 = the world's camera rate)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  evalc->add_option("--laps", ea.laps, "laps (0 = the world's)")->capture_default_str()->check(CLI::Range(0, 100));
  evalc->add_flag("--no-moving-objects", ea.no_objects, "render without the moving objects");
  evalc->add_option("--keyframe-every", eo.keyframe_every, "every n-th frame becomes a keyframe")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  evalc->add_flag("--skip-revisit-keyframes", eo.skip_revisit_keyframes,
                  "the place service's policy: no keyframe where a query since the previous one verified a match");
  evalc->add_option("--revisit-distance", eo.revisit.distance_m, "revisit: within this distance (m)")
      ->capture_default_str();
  evalc->add_option("--revisit-yaw", ea.yaw_deg, "revisit: and this heading difference (deg)")->capture_default_str();
  evalc->add_option("--max-frames", eo.frames.max_frames, "stop after this many frames (0 = all)")
      ->capture_default_str();
  evalc->add_option("--noise", eo.frames.noise_sigma, "render pixel noise (gray levels)")->capture_default_str();
  evalc->add_option("--figures", eo.figures_dir, "write PNG figures into this directory");
  evalc->add_option("--records", eo.records_csv, "write the per-query records (CSV)");
  evalc->add_option("--out", ea.out, "JSON output file (default: stdout)");
  evalc
      ->add_option("--filters", ea.filters,
                   "comma-separated filters run with and without loop closure (ekf, svsf, asvsf, ...)")
      ->capture_default_str();
  evalc->add_flag("--no-slam", ea.no_slam, "place recognition only (no SLAM runs)");
  evalc
      ->add_option("--odometry-noise-scale", eo.odometry_noise_scale,
                   "multiply the world's odometry noise (sigma_v, sigma_w)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1000.0));
  evalc
      ->add_option("--max-active-landmarks", eo.loop_closure.pipeline.max_active_landmarks,
                   "SlamPipeline active window (0 = no window)")
      ->capture_default_str();
  evalc
      ->add_option("--merge-radius", eo.loop_closure.pipeline.merge_radius_m,
                   "SlamPipeline: fuse a landmark leaving the window with an archived one this close (m; 0 = off)")
      ->capture_default_str();
  evalc->add_option("--slam-csv", eo.slam_csv, "write the per-frame records of the SLAM runs (CSV)");
  evalc
      ->add_option("--estimator-config", eo.loop_closure.estimator_config,
                   "estimator service YAML (e.g. deploy/config/estimator_asvsf.yaml): its common, pipeline and "
                   "filter_options sections apply to the SLAM runs (default: library defaults)")
      ->check(CLI::ExistingFile);
  return evalc;
}

int cmd_eval(EvalArgs& ea) {
  place::tool::EvalOptions& eo = ea.eo;
  eo.revisit.yaw_rad = ea.yaw_deg * M_PI / 180.0;
  eo.slam = !ea.no_slam;
  eo.loop_closure.filters.clear();
  for (std::size_t a = 0; a <= ea.filters.size();) {
    const std::size_t b = std::min(ea.filters.find(',', a), ea.filters.size());
    if (b > a) eo.loop_closure.filters.push_back(ea.filters.substr(a, b - a));
    a = b + 1;
  }
  if (ea.laps > 0) eo.frames.laps = ea.laps;
  if (ea.no_objects) eo.frames.moving_objects = false;
  auto r = place::tool::run_place_eval(eo);
  if (!r) return fail(r.error());
  return emit(*r, ea.out);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "dvslam-place: train, inspect, query and benchmark the place-recognition vocabulary and database "
      "(ALGORITHMS.md §9). Descriptors: our 64-D U-SURF (common/vision) by default."};
  app.require_subcommand(1);
  // The benchmark is bench/place's dvslam-bench-place; `bench` stays as its alias, same options.
  if (argc >= 2 && std::string(argv[1]) == "bench")
    return dvslam::tools::exec_sibling("dvslam-place", "dvslam-bench-place", {argv + 2, argv + argc});
  TrainArgs ta;
  auto* train = add_train(app, ta);
  std::string info_path, info_vocab;
  auto* info = add_info(app, info_path, info_vocab);
  QueryArgs qa;
  auto* query = add_query(app, qa);
  EvalArgs ea;
  auto* evalc = add_eval(app, ea);
  app.add_subcommand("bench",
                     "benchmark: query time with N keyframes, vocabulary load time, against baselines "
                     "(runs dvslam-bench-place with the same options)");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*train) return cmd_train(ta);
    if (*info) return cmd_info(info_path, info_vocab);
    if (*query) return cmd_query(qa);
    if (*evalc) return cmd_eval(ea);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvslam-place: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
