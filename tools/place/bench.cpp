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

}  // namespace

core::Result<nlohmann::json> run_bench(const BenchOptions& o) {
  nlohmann::json out;
  auto files = list_images(o.images);
  if (!files) return files.error();
  if (files->empty()) return core::make_error("io", "no images found");
  auto ex = make_extractor(o.detector, o.max_features);
  if (!ex) return ex.error();

  // 1. Descriptors of the real images.
  std::vector<std::vector<Descriptor>> per_image;
  std::vector<double> extract_ms;
  std::size_t total = 0;
  for (std::size_t i = 0; i < files->size(); ++i) {
    const cv::Mat im = cv::imread((*files)[i], cv::IMREAD_GRAYSCALE);
    if (im.empty()) continue;
    const auto t0 = Clock::now();
    auto f = (*ex)(im);
    extract_ms.push_back(ms_since(t0));
    if (f.descriptors.size() < 50) continue;
    total += f.descriptors.size();
    per_image.push_back(std::move(f.descriptors));
    if ((i + 1) % 20 == 0)
      std::fprintf(stderr, "[bench] extracted %zu/%zu images, %zu descriptors\n", i + 1, files->size(), total);
  }
  if (per_image.size() < 2) return core::make_error("io", "fewer than 2 usable images");
  out["images"] = per_image.size();
  out["descriptors"] = total;
  out["detector"] = o.detector;
  out["descriptor_type"] = descriptor_type_of(o.detector);
  out["extract_ms"] = summary(extract_ms);

  // 2. Vocabulary: train, save, load (vs reading + verifying the same file without building the tree).
  VocabularyOptions vo;
  vo.branching = o.branching;
  vo.levels = o.levels;
  vo.iterations = o.iterations;
  vo.seed = o.seed;
  vo.descriptor_type = descriptor_type_of(o.detector);
  auto t0 = Clock::now();
  auto vocab = Vocabulary::train(per_image, vo, [](std::size_t nodes, std::size_t) {
    if (nodes % 20000 == 0) std::fprintf(stderr, "[bench] training: %zu nodes\n", nodes);
  });
  if (!vocab) return vocab.error();
  const double train_s = ms_since(t0) / 1000;
  std::filesystem::create_directories(o.work_dir);
  const std::string vpath = o.work_dir + "/bench_vocab.pb";
  if (auto s = vocab->save(vpath); !s) return s.error();
  std::vector<double> load_ms, read_ms;
  for (int r = 0; r < 5; ++r) {
    t0 = Clock::now();
    auto raw = persist::read_file_verified(vpath, Vocabulary::kFileKind, Vocabulary::kFileVersion);
    read_ms.push_back(ms_since(t0));
    if (!raw) return raw.error();
    t0 = Clock::now();
    auto l = Vocabulary::load(vpath);
    load_ms.push_back(ms_since(t0));
    if (!l) return l.error();
    if (l->fingerprint() != vocab->fingerprint()) return core::make_error("internal", "vocabulary round trip differs");
  }
  out["vocabulary"] = {{"branching", o.branching},
                       {"levels", o.levels},
                       {"words", vocab->num_words()},
                       {"nodes", vocab->num_nodes()},
                       {"train_s", train_s},
                       {"file_bytes", std::filesystem::file_size(vpath)},
                       {"load_ms", summary(load_ms)},
                       {"baseline_read_verify_ms", summary(read_ms)},
                       {"load_over_read_verify", core::median(load_ms) / core::median(read_ms)}};
  auto vp = std::make_shared<const Vocabulary>(std::move(vocab).value());

  // 2b. The load-time bound needs a full-size tree (k = 10, L = 5: up to 100k leaves), which ~100k real
  // descriptors do not fill: train one on synthetic SURF-like descriptors (2 Lloyd iterations; only its
  // size matters here) and time its load the same way.
  if (o.full_tree_descriptors > 0) {
    std::mt19937_64 g(o.seed + 1);
    std::normal_distribution<float> N(0.f, 1.f);
    std::vector<std::vector<Descriptor>> synth(1000);
    for (int i = 0; i < o.full_tree_descriptors; ++i) {
      Descriptor d;
      float s = 0;
      for (auto& x : d) {
        x = std::abs(N(g));
        s += x * x;
      }
      for (auto& x : d) x /= std::sqrt(s);
      synth[static_cast<std::size_t>(i) % synth.size()].push_back(d);
    }
    VocabularyOptions fo = vo;
    fo.iterations = 2;
    fo.descriptor_type = "synthetic64";
    t0 = Clock::now();
    auto full = Vocabulary::train(synth, fo, [](std::size_t nodes, std::size_t) {
      if (nodes % 20000 == 0) std::fprintf(stderr, "[bench] full tree: %zu nodes\n", nodes);
    });
    if (!full) return full.error();
    const double ftrain_s = ms_since(t0) / 1000;
    synth.clear();
    const std::string fpath = o.work_dir + "/bench_full_vocab.pb";
    if (auto s = full->save(fpath); !s) return s.error();
    std::vector<double> fl, fr;
    for (int r = 0; r < 5; ++r) {
      t0 = Clock::now();
      auto raw = persist::read_file_verified(fpath, Vocabulary::kFileKind, Vocabulary::kFileVersion);
      fr.push_back(ms_since(t0));
      if (!raw) return raw.error();
      t0 = Clock::now();
      auto l = Vocabulary::load(fpath);
      fl.push_back(ms_since(t0));
      if (!l) return l.error();
    }
    out["vocabulary_full_tree"] = {{"training_descriptors", o.full_tree_descriptors},
                                   {"words", full->num_words()},
                                   {"nodes", full->num_nodes()},
                                   {"train_s", ftrain_s},
                                   {"file_bytes", std::filesystem::file_size(fpath)},
                                   {"load_ms", summary(fl)},
                                   {"baseline_read_verify_ms", summary(fr)},
                                   {"load_over_read_verify", core::median(fl) / core::median(fr)}};
    std::filesystem::remove(fpath);
  }

  // 3. Database of N keyframes (views of the real images' features).
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<std::vector<Eigen::Vector3d>> points(per_image.size());
  for (std::size_t s = 0; s < per_image.size(); ++s)
    for (std::size_t i = 0; i < per_image[s].size(); ++i) {
      const double depth = 1 + 14 * U(rng);
      points[s].emplace_back(depth, depth * (U(rng) - 0.5), 2.5 * U(rng));
    }
  PlaceDatabaseOptions dbo;
  // The previous keyframe of a shuffled benchmark database is unrelated to the query, so normalize
  // by nothing; verify every query (worst case: no temporal consistency delay).
  dbo.normalization = "none";
  dbo.min_normalized_score = 0.02;
  dbo.temporal_consistency = 1;
  dbo.min_keyframe_gap = 1;
  dbo.min_time_gap_s = 0;
  PlaceDatabase db(vp, dbo);
  std::vector<std::size_t> source_of;
  std::vector<double> add_ms;
  std::size_t kf_features = 0;
  for (int j = 0; j < o.keyframes; ++j) {
    const std::size_t s = static_cast<std::size_t>(j) % per_image.size();
    const auto f = make_view(per_image[s], points[s], o.features_per_keyframe, static_cast<std::uint64_t>(j), rng);
    kf_features += f.features.size();
    t0 = Clock::now();
    if (auto r = db.add_keyframe(f); !r) return r.error();
    add_ms.push_back(ms_since(t0));
    source_of.push_back(s);
  }
  std::fprintf(stderr, "[bench] database: %zu keyframes, %zu features\n", db.size(), kf_features);

  // 4. Queries: a new view of a random source image. Timed separately: quantization (BoW vector), the
  // inverted-file top-k, the full verified query, and the baseline scoring against every keyframe.
  std::vector<double> bow_ms, ifile_ms, brute_ms, full_ms, verify_ms;
  std::vector<double> stage_quantize, stage_score, stage_verify;
  int verified = 0, right_source = 0, retrieval_right = 0, retrieval_top10 = 0;
  std::uniform_int_distribution<std::size_t> pick(0, per_image.size() - 1);
  for (int q = 0; q < o.queries; ++q) {
    const std::size_t s = pick(rng);
    const auto f = make_view(per_image[s], points[s], o.features_per_keyframe,
                             static_cast<std::uint64_t>(o.keyframes + 1000 + q), rng);
    std::vector<Descriptor> d;
    for (const auto& x : f.features) d.push_back(x.descriptor);
    t0 = Clock::now();
    const BowVector v = vp->transform(d);
    bow_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto top = db.score_top_k(v, 10);
    ifile_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto topb = db.score_top_k_brute_force(v, 10);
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
  out["database"] = {{"keyframes", db.size()},
                     {"features", kf_features},
                     {"features_per_keyframe", static_cast<double>(kf_features) / static_cast<double>(db.size())},
                     {"add_keyframe_ms", summary(add_ms)}};
  out["query"] = {{"queries", o.queries},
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

  // 5. Database file: save / load time and size.
  const std::string dpath = o.work_dir + "/bench_db.pb";
  t0 = Clock::now();
  if (auto s2 = db.save(dpath); !s2) return s2.error();
  const double save_ms = ms_since(t0);
  t0 = Clock::now();
  auto raw = persist::read_file_verified(dpath, PlaceDatabase::kFileKind, PlaceDatabase::kFileVersion);
  const double dread_ms = ms_since(t0);
  if (!raw) return raw.error();
  t0 = Clock::now();
  auto l = PlaceDatabase::load(dpath, vp, dbo);
  const double dload_ms = ms_since(t0);
  if (!l) return l.error();
  out["database_file"] = {{"bytes", std::filesystem::file_size(dpath)},
                          {"save_ms", save_ms},
                          {"load_ms", dload_ms},
                          {"baseline_read_verify_ms", dread_ms},
                          {"load_over_read_verify", dload_ms / dread_ms}};
  std::filesystem::remove(vpath);
  std::filesystem::remove(dpath);
  return out;
}

}  // namespace dvslam::place::tool
