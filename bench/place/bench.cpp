#include "bench.hpp"

#include <chrono>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "dvslam/core/stats.hpp"
#include "dvslam/persist/file.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/extractor.hpp"

namespace dvslam::place::tool {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

nlohmann::json summary(const std::vector<double>& v) {
  return {{"p50", core::median(v)},
          {"p99", core::percentile(v, 0.99)},
          {"min", core::percentile(v, 0.0)},
          {"mean", core::mean(v)},
          {"n", v.size()}};
}

Descriptor perturb(const Descriptor& d, float sigma, std::mt19937_64& rng) {
  std::normal_distribution<float> n(0.f, sigma);
  Descriptor o = d;
  float s = 0;
  for (auto& x : o) {
    x += n(rng);
    s += x * x;
  }
  for (auto& x : o) x /= std::sqrt(s);
  return o;
}

// One "view" of a real image's features: a random subset of its descriptors, each re-noised as a new
// observation would be, with 3D points (fixed per source feature) seen from a slightly different planar
// pose. The descriptors' statistics (and so the word distribution and inverted-file lengths) are those
// of real images; the geometry is synthetic because the images have no depth.
core::FeatureFrame make_view(const std::vector<Descriptor>& desc, const std::vector<Eigen::Vector3d>& points,
                             int n_features, std::uint64_t index, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  std::normal_distribution<double> N(0, 0.01);
  std::vector<std::size_t> idx(desc.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::shuffle(idx.begin(), idx.end(), rng);
  idx.resize(std::min<std::size_t>(idx.size(), static_cast<std::size_t>(n_features)));
  const core::Isometry3 T = core::to_isometry(core::Pose2{0.3 * U(rng), 0.3 * U(rng), 0.1 * U(rng)});
  core::FeatureFrame f;
  f.frame_index = index;
  f.header.stamp_ns = static_cast<core::TimeNs>(index) * 1'000'000'000;
  f.fx = f.fy = 450;
  f.cx = 376;
  f.cy = 240;
  f.baseline = 0.11;
  for (std::size_t i : idx) {
    core::Feature x;
    x.descriptor = perturb(desc[i], 0.02f, rng);
    x.has_point = true;
    x.point_B = T * points[i] + Eigen::Vector3d(N(rng), N(rng), N(rng));
    x.cov_B = 1e-4 * Eigen::Matrix3d::Identity();
    x.track_id = index * 10000 + i;
    x.laplacian = 0;
    f.features.push_back(x);
  }
  return f;
}

/// The real images' descriptors (images with fewer than 50 are left out) and the extraction times.
struct ImageDescriptors {
  std::vector<std::vector<Descriptor>> per_image;
  std::vector<double> extract_ms;
  std::size_t total{0};
};

ImageDescriptors extract_descriptors(const std::vector<std::string>& files, const DescriptorExtractor& ex) {
  ImageDescriptors d;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const cv::Mat im = cv::imread(files[i], cv::IMREAD_GRAYSCALE);
    if (im.empty()) continue;
    const auto t0 = Clock::now();
    auto f = ex(im);
    d.extract_ms.push_back(ms_since(t0));
    if (f.descriptors.size() < 50) continue;
    d.total += f.descriptors.size();
    d.per_image.push_back(std::move(f.descriptors));
    if ((i + 1) % 20 == 0)
      std::fprintf(stderr, "[bench] extracted %zu/%zu images, %zu descriptors\n", i + 1, files.size(), d.total);
  }
  return d;
}

VocabularyOptions vocabulary_options(const BenchOptions& o) {
  VocabularyOptions vo;
  vo.branching = o.branching;
  vo.levels = o.levels;
  vo.iterations = o.iterations;
  vo.seed = o.seed;
  vo.descriptor_type = descriptor_type_of(o.detector);
  return vo;
}

/// Five timed loads of a vocabulary file, each against the baseline: reading + verifying the same file.
struct LoadTimes {
  std::vector<double> load_ms, read_ms;
};

/// `expected`, when given: every load must give its fingerprint.
core::Result<LoadTimes> time_vocabulary_loads(const std::string& path, const Vocabulary* expected) {
  LoadTimes t;
  for (int r = 0; r < 5; ++r) {
    auto t0 = Clock::now();
    auto raw = persist::read_file_verified(path, Vocabulary::kFileKind, Vocabulary::kFileVersion);
    t.read_ms.push_back(ms_since(t0));
    if (!raw) return raw.error();
    t0 = Clock::now();
    auto l = Vocabulary::load(path);
    t.load_ms.push_back(ms_since(t0));
    if (!l) return l.error();
    if (expected && l->fingerprint() != expected->fingerprint())
      return core::make_error("internal", "vocabulary round trip differs");
  }
  return t;
}

/// A vocabulary file's figures: its size, the training time, the load time against the baseline.
nlohmann::json vocabulary_file_json(const Vocabulary& v, double train_s, const std::string& path, const LoadTimes& t) {
  return {{"words", v.num_words()},
          {"nodes", v.num_nodes()},
          {"train_s", train_s},
          {"file_bytes", std::filesystem::file_size(path)},
          {"load_ms", summary(t.load_ms)},
          {"baseline_read_verify_ms", summary(t.read_ms)},
          {"load_over_read_verify", core::median(t.load_ms) / core::median(t.read_ms)}};
}

struct BenchVocabulary {
  std::shared_ptr<const Vocabulary> vocabulary;
  nlohmann::json stats;  // out["vocabulary"]
};

/// The vocabulary of the real images' descriptors: trained, saved to `vpath` and loaded back.
core::Result<BenchVocabulary> bench_vocabulary(const std::vector<std::vector<Descriptor>>& per_image,
                                               const VocabularyOptions& vo, const BenchOptions& o,
                                               const std::string& vpath) {
  const auto t0 = Clock::now();
  auto vocab = Vocabulary::train(per_image, vo, [](std::size_t nodes, std::size_t) {
    if (nodes % 20000 == 0) std::fprintf(stderr, "[bench] training: %zu nodes\n", nodes);
  });
  if (!vocab) return vocab.error();
  const double train_s = ms_since(t0) / 1000;
  std::filesystem::create_directories(o.work_dir);
  if (auto s = vocab->save(vpath); !s) return s.error();
  auto times = time_vocabulary_loads(vpath, &*vocab);
  if (!times) return times.error();
  BenchVocabulary b;
  b.stats = vocabulary_file_json(*vocab, train_s, vpath, *times);
  b.stats["branching"] = o.branching;
  b.stats["levels"] = o.levels;
  b.vocabulary = std::make_shared<const Vocabulary>(std::move(vocab).value());
  return b;
}

/// `n` synthetic SURF-like descriptors (absolute Gaussian components, unit norm) over 1000 "images".
std::vector<std::vector<Descriptor>> synthetic_descriptors(int n, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  std::normal_distribution<float> N(0.f, 1.f);
  std::vector<std::vector<Descriptor>> synth(1000);
  for (int i = 0; i < n; ++i) {
    Descriptor d;
    float s = 0;
    for (auto& x : d) {
      x = std::abs(N(g));
      s += x * x;
    }
    for (auto& x : d) x /= std::sqrt(s);
    synth[static_cast<std::size_t>(i) % synth.size()].push_back(d);
  }
  return synth;
}

// 2b. The load-time bound needs a full-size tree (k = 10, L = 5: up to 100k leaves), which ~100k real
// descriptors do not fill: train one on synthetic SURF-like descriptors (2 Lloyd iterations; only its
// size matters here) and time its load the same way.
core::Result<nlohmann::json> bench_full_tree(const BenchOptions& o, const VocabularyOptions& vo) {
  std::vector<std::vector<Descriptor>> synth = synthetic_descriptors(o.full_tree_descriptors, o.seed + 1);
  VocabularyOptions fo = vo;
  fo.iterations = 2;
  fo.descriptor_type = "synthetic64";
  const auto t0 = Clock::now();
  auto full = Vocabulary::train(synth, fo, [](std::size_t nodes, std::size_t) {
    if (nodes % 20000 == 0) std::fprintf(stderr, "[bench] full tree: %zu nodes\n", nodes);
  });
  if (!full) return full.error();
  const double ftrain_s = ms_since(t0) / 1000;
  synth.clear();
  const std::string fpath = o.work_dir + "/bench_full_vocab.pb";
  if (auto s = full->save(fpath); !s) return s.error();
  auto times = time_vocabulary_loads(fpath, nullptr);
  if (!times) return times.error();
  nlohmann::json j = vocabulary_file_json(*full, ftrain_s, fpath, *times);
  j["training_descriptors"] = o.full_tree_descriptors;
  std::filesystem::remove(fpath);
  return j;
}

/// Fixed 3D points of every source feature (drawn from `rng`): 1–15 m ahead, up to 2.5 m high.
std::vector<std::vector<Eigen::Vector3d>> source_points(const std::vector<std::vector<Descriptor>>& per_image,
                                                        std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<std::vector<Eigen::Vector3d>> points(per_image.size());
  for (std::size_t s = 0; s < per_image.size(); ++s)
    for (std::size_t i = 0; i < per_image[s].size(); ++i) {
      const double depth = 1 + 14 * U(rng);
      points[s].emplace_back(depth, depth * (U(rng) - 0.5), 2.5 * U(rng));
    }
  return points;
}

PlaceDatabaseOptions bench_database_options() {
  PlaceDatabaseOptions dbo;
  // The previous keyframe of a shuffled benchmark database is unrelated to the query, so normalize
  // by nothing; verify every query (worst case: no temporal consistency delay).
  dbo.normalization = place::PlaceDatabaseOptions::Normalization::kNone;
  dbo.min_normalized_score = 0.02;
  dbo.temporal_consistency = 1;
  dbo.min_keyframe_gap = 1;
  dbo.min_time_gap_s = 0;
  return dbo;
}

/// The views the benchmark draws: the real images' descriptors, the fixed points of their features
/// and the one random stream of the views.
struct ViewSource {
  const std::vector<std::vector<Descriptor>>& per_image;
  const std::vector<std::vector<Eigen::Vector3d>>& points;
  std::mt19937_64& rng;
};

/// The keyframes added to the database: the source image of each, the add times, the features.
struct Keyframes {
  std::vector<std::size_t> source_of;
  std::vector<double> add_ms;
  std::size_t features{0};
};

core::Result<Keyframes> fill_database(PlaceDatabase& db, const BenchOptions& o, ViewSource& v) {
  Keyframes k;
  for (int j = 0; j < o.keyframes; ++j) {
    const std::size_t s = static_cast<std::size_t>(j) % v.per_image.size();
    const auto f =
        make_view(v.per_image[s], v.points[s], o.features_per_keyframe, static_cast<std::uint64_t>(j), v.rng);
    k.features += f.features.size();
    const auto t0 = Clock::now();
    if (auto r = db.add_keyframe(f); !r) return r.error();
    k.add_ms.push_back(ms_since(t0));
    k.source_of.push_back(s);
  }
  std::fprintf(stderr, "[bench] database: %zu keyframes, %zu features\n", db.size(), k.features);
  return k;
}

// 4. Queries: a new view of a random source image. Timed separately: quantization (BoW vector), the
// inverted-file top-k, the full verified query, and the baseline scoring against every keyframe.
core::Result<nlohmann::json> bench_queries(PlaceDatabase& db, const Vocabulary& vocab, const BenchOptions& o,
                                           ViewSource& v, const std::vector<std::size_t>& source_of) {
  std::vector<double> bow_ms, ifile_ms, brute_ms, full_ms, verify_ms;
  std::vector<double> stage_quantize, stage_score, stage_verify;
  int verified = 0, right_source = 0, retrieval_right = 0, retrieval_top10 = 0;
  std::uniform_int_distribution<std::size_t> pick(0, v.per_image.size() - 1);
  for (int q = 0; q < o.queries; ++q) {
    const std::size_t s = pick(v.rng);
    const auto f = make_view(v.per_image[s], v.points[s], o.features_per_keyframe,
                             static_cast<std::uint64_t>(o.keyframes + 1000 + q), v.rng);
    std::vector<Descriptor> d;
    for (const auto& x : f.features) d.push_back(x.descriptor);
    auto t0 = Clock::now();
    const BowVector bow = vocab.transform(d);
    bow_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto top = db.score_top_k(bow, 10);
    ifile_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto topb = db.score_top_k_brute_force(bow, 10);
    brute_ms.push_back(ms_since(t0));
    if (!top.empty() && !topb.empty() && top[0].entry != topb[0].entry)
      return core::make_error("internal", "inverted file and brute force disagree");
    if (!top.empty() && source_of[top[0].entry] == s) ++retrieval_right;
    for (const auto& c : top)
      if (source_of[c.entry] == s) {
        ++retrieval_top10;
        break;
      }
    t0 = Clock::now();
    const QueryResult r = db.query_detailed(f);
    full_ms.push_back(ms_since(t0));
    stage_quantize.push_back(r.quantize_ms);
    stage_score.push_back(r.score_ms);
    stage_verify.push_back(r.verify_ms);
    if (r.match) {
      ++verified;
      for (std::size_t e = 0; e < db.size(); ++e)
        if (db.frame_index(e) == r.match->keyframe_index && source_of[e] == s) ++right_source;
    }
  }
  const double p50_full = core::median(full_ms), p50_brute = core::median(brute_ms), p50_if = core::median(ifile_ms);
  return nlohmann::json{
      {"queries", o.queries},
      {"full_query_ms", summary(full_ms)},
      {"full_query_stages_ms",
       {{"copy_and_quantize", summary(stage_quantize)},
        {"score_gaps_islands", summary(stage_score)},
        {"match_and_ransac", summary(stage_verify)}}},
      {"bow_transform_ms", summary(bow_ms)},
      {"inverted_file_top10_ms", summary(ifile_ms)},
      {"baseline_brute_force_top10_ms", summary(brute_ms)},
      {"brute_force_over_inverted_file", p50_brute / p50_if},
      {"full_query_over_bow_transform", p50_full / core::median(bow_ms)},
      {"retrieval_top1_same_source", static_cast<double>(retrieval_right) / o.queries},
      {"retrieval_top10_same_source", static_cast<double>(retrieval_top10) / o.queries},
      {"retrieval_note",
       "the 190 EuRoC frames are near-duplicates of one static scene, so the top keyframe is often "
       "a view of another EuRoC frame; verification then fails (its synthetic 3D points differ) and "
       "only same-source matches verify. The inverted-file lists are long for the same reason: "
       "a pessimistic case (a robot in one room for 1,000 keyframes)."},
      {"verified", verified},
      {"verified_same_source", right_source},
      {"note",
       "full_query = quantize + inverted file + gaps/islands + descriptor matching + RANSAC 3D-3D, "
       "temporal consistency 1, normalization none"}};
}

// 5. Database file: save / load time and size.
core::Result<nlohmann::json> bench_database_file(const PlaceDatabase& db, const std::string& dpath,
                                                 std::shared_ptr<const Vocabulary> vp,
                                                 const PlaceDatabaseOptions& dbo) {
  auto t0 = Clock::now();
  if (auto s2 = db.save(dpath); !s2) return s2.error();
  const double save_ms = ms_since(t0);
  t0 = Clock::now();
  auto raw = persist::read_file_verified(dpath, PlaceDatabase::kFileKind, PlaceDatabase::kFileVersion);
  const double dread_ms = ms_since(t0);
  if (!raw) return raw.error();
  t0 = Clock::now();
  auto l = PlaceDatabase::load(dpath, std::move(vp), dbo);
  const double dload_ms = ms_since(t0);
  if (!l) return l.error();
  return nlohmann::json{{"bytes", std::filesystem::file_size(dpath)},
                        {"save_ms", save_ms},
                        {"load_ms", dload_ms},
                        {"baseline_read_verify_ms", dread_ms},
                        {"load_over_read_verify", dload_ms / dread_ms}};
}

}  // namespace

core::Result<nlohmann::json> run_bench(const BenchOptions& o) {
  nlohmann::json out;
  auto files = list_images(o.images);
  if (!files) return files.error();
  if (files->empty()) return core::make_error("io", "no images found");
  auto ex = make_extractor(o.detector, o.max_features);
  if (!ex) return ex.error();

  // 1. Descriptors of the real images.
  const ImageDescriptors images = extract_descriptors(*files, *ex);
  const auto& per_image = images.per_image;
  if (per_image.size() < 2) return core::make_error("io", "fewer than 2 usable images");
  out["images"] = per_image.size();
  out["descriptors"] = images.total;
  out["detector"] = o.detector;
  out["descriptor_type"] = descriptor_type_of(o.detector);
  out["extract_ms"] = summary(images.extract_ms);

  // 2. Vocabulary: train, save, load (vs reading + verifying the same file without building the tree).
  const VocabularyOptions vo = vocabulary_options(o);
  const std::string vpath = o.work_dir + "/bench_vocab.pb";
  auto bv = bench_vocabulary(per_image, vo, o, vpath);
  if (!bv) return bv.error();
  out["vocabulary"] = std::move(bv->stats);
  const std::shared_ptr<const Vocabulary> vp = bv->vocabulary;

  if (o.full_tree_descriptors > 0) {
    auto full = bench_full_tree(o, vo);
    if (!full) return full.error();
    out["vocabulary_full_tree"] = std::move(*full);
  }

  // 3. Database of N keyframes (views of the real images' features).
  std::mt19937_64 rng(o.seed);
  const std::vector<std::vector<Eigen::Vector3d>> points = source_points(per_image, rng);
  ViewSource views{per_image, points, rng};
  const PlaceDatabaseOptions dbo = bench_database_options();
  PlaceDatabase db(vp, dbo);
  auto kf = fill_database(db, o, views);
  if (!kf) return kf.error();

  auto query = bench_queries(db, *vp, o, views, kf->source_of);
  if (!query) return query.error();
  out["database"] = {{"keyframes", db.size()},
                     {"features", kf->features},
                     {"features_per_keyframe", static_cast<double>(kf->features) / static_cast<double>(db.size())},
                     {"add_keyframe_ms", summary(kf->add_ms)}};
  out["query"] = std::move(*query);

  const std::string dpath = o.work_dir + "/bench_db.pb";
  auto file = bench_database_file(db, dpath, vp, dbo);
  if (!file) return file.error();
  out["database_file"] = std::move(*file);
  std::filesystem::remove(vpath);
  std::filesystem::remove(dpath);
  return out;
}

}  // namespace dvslam::place::tool
