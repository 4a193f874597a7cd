#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "dvslam/persist/file.hpp"
#include "dvslam/place/extractor.hpp"
#include "dvslam/place/vocabulary.hpp"
#include "place_test_world.hpp"
#include "test_support.hpp"

namespace dvslam::place {
namespace {

using testing::perturb;
using testing::random_unit;

// Images made of noisy copies of a few well-separated prototype descriptors.
std::vector<std::vector<Descriptor>> clustered_images(int prototypes, int images, int per_image, std::uint64_t seed,
                                                      std::vector<Descriptor>* protos_out = nullptr) {
  std::mt19937_64 rng(seed);
  std::vector<Descriptor> protos;
  for (int i = 0; i < prototypes; ++i) protos.push_back(random_unit(rng));
  std::vector<std::vector<Descriptor>> out(static_cast<std::size_t>(images));
  std::uniform_int_distribution<int> pick(0, prototypes - 1);
  for (auto& im : out)
    for (int j = 0; j < per_image; ++j) im.push_back(perturb(protos[static_cast<std::size_t>(pick(rng))], 0.01f, rng));
  if (protos_out) *protos_out = protos;
  return out;
}

std::string write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}
std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

TEST(Vocabulary, SeparatedClustersGetTheirOwnWords) {
  std::vector<Descriptor> protos;
  const auto images = clustered_images(6, 20, 60, 1, &protos);
  VocabularyOptions o;
  o.branching = 6;
  o.levels = 1;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v) << v.error().detail;
  EXPECT_EQ(v->num_words(), 6u);
  // every noisy copy of a prototype lands in the prototype's word, and prototypes have distinct words
  std::mt19937_64 rng(99);
  std::set<WordId> words;
  for (const auto& p : protos) {
    const WordId w = v->quantize(p);
    words.insert(w);
    for (int i = 0; i < 20; ++i) EXPECT_EQ(v->quantize(perturb(p, 0.01f, rng)), w);
  }
  EXPECT_EQ(words.size(), 6u);
}

TEST(Vocabulary, TreeShapeLevelsAndDirectIndexNodes) {
  const auto images = clustered_images(300, 30, 100, 2);
  VocabularyOptions o;
  o.branching = 5;
  o.levels = 3;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v) << v.error().detail;
  EXPECT_LE(v->num_words(), 125u);
  EXPECT_GT(v->num_words(), 60u);
  EXPECT_EQ(v->branching(), 5);
  EXPECT_EQ(v->levels(), 3);
  std::mt19937_64 rng(5);
  for (int i = 0; i < 200; ++i) {
    const Descriptor d = random_unit(rng);
    NodeId n1 = 999999, n2 = 999999, n0 = 999999;
    const WordId w = v->quantize(d, 1, &n1);
    EXPECT_EQ(v->quantize(d, 2, &n2), w);
    EXPECT_EQ(v->quantize(d, 0, &n0), w);
    EXPECT_EQ(n0, 0u);
    EXPECT_EQ(v->node_level(n1), 1);
    EXPECT_EQ(v->node_level(n2), 2);
    EXPECT_LT(w, v->num_words());
  }
}

TEST(Vocabulary, TrainingIsDeterministicPerSeed) {
  const auto images = clustered_images(200, 20, 80, 3);
  VocabularyOptions o;
  o.branching = 4;
  o.levels = 3;
  auto a = Vocabulary::train(images, o);
  auto b = Vocabulary::train(images, o);
  o.seed = 2;
  auto c = Vocabulary::train(images, o);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->fingerprint(), b->fingerprint());
  EXPECT_EQ(a->serialize(), b->serialize());
  EXPECT_NE(a->fingerprint(), c->fingerprint());
}

TEST(Vocabulary, FewerDescriptorsThanBranchingAndDuplicates) {
  std::mt19937_64 rng(4);
  const Descriptor a = random_unit(rng), b = random_unit(rng), c = random_unit(rng);
  // 3 distinct values (with duplicates) and k = 10: 3 leaves under the root, no empty or repeated words.
  std::vector<std::vector<Descriptor>> images{{a, a, b}, {c, a}, {b, b, b}};
  VocabularyOptions o;
  o.branching = 10;
  o.levels = 4;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v) << v.error().detail;
  EXPECT_EQ(v->num_words(), 3u);
  std::set<WordId> w{v->quantize(a), v->quantize(b), v->quantize(c)};
  EXPECT_EQ(w.size(), 3u);
  // a single descriptor: the root is the only word
  auto one = Vocabulary::train({{a}}, o);
  ASSERT_TRUE(one);
  EXPECT_EQ(one->num_words(), 1u);
  EXPECT_EQ(one->quantize(b), 0u);
  // all identical
  auto same = Vocabulary::train({{a, a, a, a}, {a, a}}, o);
  ASSERT_TRUE(same);
  EXPECT_EQ(same->num_words(), 1u);
}

TEST(Vocabulary, RejectsBadInput) {
  VocabularyOptions o;
  EXPECT_EQ(Vocabulary::train({}, o).error().kind, "empty");
  EXPECT_EQ(Vocabulary::train({{}, {}}, o).error().kind, "empty");
  o.branching = 1;
  std::mt19937_64 rng(1);
  EXPECT_EQ(Vocabulary::train({{random_unit(rng)}}, o).error().kind, "config");
  o.branching = 10;
  Descriptor bad = random_unit(rng);
  bad[3] = std::nanf("");
  EXPECT_EQ(Vocabulary::train({{bad}}, o).error().kind, "nan");
}

TEST(Vocabulary, OptionsFromYaml) {
  auto n = core::ConfigNode::from_string("branching: 8\nlevels: 4\niterations: 5\nseed: 3\ndescriptor_type: surf64\n");
  VocabularyOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.branching, 8);
  EXPECT_EQ(o.levels, 4);
  EXPECT_EQ(o.descriptor_type, "surf64");
  auto bad = core::ConfigNode::from_string("branching: 300\n");
  EXPECT_THROW(o.load(bad), core::ConfigError);
  auto unknown = core::ConfigNode::from_string("brnching: 3\n");
  VocabularyOptions o2;
  o2.load(unknown);
  EXPECT_THROW(unknown.finish(), core::ConfigError);
}

TEST(Vocabulary, IdfCountsTrainingImages) {
  std::mt19937_64 rng(6);
  const Descriptor common = random_unit(rng), rare = random_unit(rng), other = random_unit(rng);
  // `common` in all 4 images, `rare` in 1, `other` in 2
  std::vector<std::vector<Descriptor>> images{{common, rare}, {common, other}, {common, other}, {common}};
  VocabularyOptions o;
  o.branching = 3;
  o.levels = 1;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v);
  ASSERT_EQ(v->num_words(), 3u);
  EXPECT_FLOAT_EQ(v->idf(v->quantize(common)), 0.0f);
  EXPECT_NEAR(v->idf(v->quantize(rare)), std::log(4.0), 1e-6);
  EXPECT_NEAR(v->idf(v->quantize(other)), std::log(2.0), 1e-6);
}

TEST(Bow, TfIdfL1NormalizedAndScore) {
  const auto images = clustered_images(100, 40, 50, 7);
  VocabularyOptions o;
  o.branching = 4;
  o.levels = 3;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v);
  const BowVector a = v->transform(images[0]), b = v->transform(images[1]);
  double sa = 0;
  for (auto& [w, x] : a.entries) {
    EXPECT_GT(x, 0.f);
    sa += x;
  }
  EXPECT_NEAR(sa, 1.0, 1e-5);
  for (std::size_t i = 1; i < a.entries.size(); ++i) EXPECT_LT(a.entries[i - 1].first, a.entries[i].first);
  EXPECT_NEAR(score_l1(a, a), 1.0, 1e-6);
  // the common-words formula equals 1 - ½‖a - b‖₁ computed densely
  std::vector<double> da(v->num_words(), 0.0), db(v->num_words(), 0.0);
  for (auto& [w, x] : a.entries) da[w] = x;
  for (auto& [w, x] : b.entries) db[w] = x;
  double l1 = 0;
  for (std::size_t i = 0; i < da.size(); ++i) l1 += std::abs(da[i] - db[i]);
  EXPECT_NEAR(score_l1(a, b), 1.0 - 0.5 * l1, 1e-6);
  EXPECT_NEAR(score_l1(a, b), score_l1(b, a), 1e-12);
  BowVector disjoint{{{static_cast<WordId>(v->num_words()), 1.0f}}};
  EXPECT_EQ(score_l1(a, disjoint), 0.0);
  // transform with words/nodes gives the same vector as bow_from_words
  std::vector<WordId> words;
  std::vector<NodeId> nodes;
  const BowVector c = v->transform(images[2], &words, 2, &nodes);
  EXPECT_EQ(c, v->bow_from_words(words));
  EXPECT_EQ(nodes.size(), images[2].size());
}

TEST(VocabularyFile, RoundTripGivesIdenticalQuantization) {
  const auto images = clustered_images(400, 30, 100, 8);
  VocabularyOptions o;
  o.branching = 6;
  o.levels = 3;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v);
  const std::string dir = test::scratch_dir("vocab_rt");
  const std::string path = dir + "/vocab.pb";
  ASSERT_TRUE(v->save(path));
  auto l = Vocabulary::load(path);
  ASSERT_TRUE(l) << l.error().detail;
  EXPECT_EQ(l->fingerprint(), v->fingerprint());
  EXPECT_EQ(l->num_words(), v->num_words());
  EXPECT_EQ(l->descriptor_type(), "surf64");
  EXPECT_EQ(l->training_images(), 30u);
  std::mt19937_64 rng(11);
  for (int i = 0; i < 500; ++i) {
    const Descriptor d = random_unit(rng);
    NodeId a = 0, b = 0;
    EXPECT_EQ(v->quantize(d, 2, &a), l->quantize(d, 2, &b));
    EXPECT_EQ(a, b);
  }
  EXPECT_EQ(v->transform(images[3]), l->transform(images[3]));
  std::filesystem::remove_all(dir);
}

TEST(VocabularyFile, TruncatedBitFlippedAndInconsistentFilesAreRejected) {
  const auto images = clustered_images(200, 10, 100, 9);
  VocabularyOptions o;
  o.branching = 5;
  o.levels = 2;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v);
  const std::string dir = test::scratch_dir("vocab_bad");
  const std::string path = dir + "/vocab.pb";
  ASSERT_TRUE(v->save(path));
  const std::string good = read_bytes(path);
  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, std::size_t{20}, good.size() / 2, good.size() - 1}) {
    auto r = Vocabulary::load(write_bytes(dir + "/cut.pb", good.substr(0, cut)));
    ASSERT_FALSE(r) << "cut at " << cut;
    EXPECT_TRUE(r.error().kind == "truncated" || r.error().kind == "bad_magic")
        << r.error().kind << ": " << r.error().detail;
  }
  for (std::size_t pos : {std::size_t{40}, good.size() / 3, good.size() / 2, good.size() - 10}) {
    std::string flipped = good;
    flipped[pos] = static_cast<char>(flipped[pos] ^ 0x10);
    auto r = Vocabulary::load(write_bytes(dir + "/flip.pb", flipped));
    ASSERT_FALSE(r) << "flip at " << pos;
    EXPECT_FALSE(r.error().detail.empty());
  }
  EXPECT_EQ(Vocabulary::load(dir + "/missing.pb").error().kind, "io");
  // A file of another kind is refused by kind.
  ASSERT_TRUE(persist::write_file_atomic(dir + "/other.pb", "place-database", 1, v->serialize()));
  EXPECT_EQ(Vocabulary::load(dir + "/other.pb").error().kind, "wrong_kind");
  // A well-formed file whose payload is inconsistent (checksums fine) is refused by validation.
  std::string payload = v->serialize();
  auto broken = Vocabulary::deserialize(payload.substr(0, payload.size() - 3));
  EXPECT_FALSE(broken);
  ASSERT_TRUE(persist::write_file_atomic(dir + "/short.pb", "vocabulary", 1, payload.substr(0, payload.size() / 2)));
  auto r = Vocabulary::load(dir + "/short.pb");
  ASSERT_FALSE(r);
  EXPECT_TRUE(r.error().kind == "invalid" || r.error().kind == "parse") << r.error().kind;
  // A newer schema version is refused.
  ASSERT_TRUE(persist::write_file_atomic(dir + "/newer.pb", "vocabulary", 2, payload));
  EXPECT_EQ(Vocabulary::load(dir + "/newer.pb").error().kind, "version");
  std::filesystem::remove_all(dir);
}

// Real images, KAZE-family (M-SURF) 64-D stand-in for SURF: a EuRoC frame retrieves its neighbour frame before any
// KITTI frame.
TEST(VocabularyRealImages, SurfRetrievalOnEurocAndKitti) {
  auto euroc = list_images({test::data_path("euroc_v101_micro/mav0/cam0/data")});
  auto kitti = list_images({test::data_path("kitti_snippets/seq06_pyslam")});
  ASSERT_TRUE(euroc && kitti);
  ASSERT_GE(euroc->size(), 60u);
  std::vector<std::string> kitti_gray;
  for (const auto& p : *kitti)
    if (p.find("color") == std::string::npos && p.find("-R") == std::string::npos) kitti_gray.push_back(p);
  ASSERT_GE(kitti_gray.size(), 4u);
  vision::SurfOptions so;
  so.max_features = 300;
  const auto surf = make_surf_extractor(so);  // our U-SURF, the default descriptor source
  auto describe = [&](const std::string& p) {
    const cv::Mat im = cv::imread(p, cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(im.empty()) << p;
    return surf(im).descriptors;
  };
  // train on EuRoC frames 0, 10, .., 50 and 2 KITTI frames; query EuRoC frame 61 against {60, KITTI 3, KITTI 4}
  std::vector<std::vector<Descriptor>> train;
  for (int i = 0; i <= 50; i += 10) train.push_back(describe((*euroc)[static_cast<std::size_t>(i)]));
  train.push_back(describe(kitti_gray[0]));
  train.push_back(describe(kitti_gray[1]));
  for (const auto& t : train) {
    ASSERT_GT(t.size(), 100u);
    for (const auto& d : t) {
      float n = 0;
      for (float x : d) n += x * x;
      ASSERT_NEAR(n, 1.0f, 1e-4f);
    }
  }
  VocabularyOptions o;
  o.branching = 8;
  o.levels = 3;
  auto v = Vocabulary::train(train, o);
  ASSERT_TRUE(v);
  const BowVector q = v->transform(describe((*euroc)[61]));
  const double s_near = score_l1(q, v->transform(describe((*euroc)[60])));
  const double s_k3 = score_l1(q, v->transform(describe(kitti_gray[2])));
  const double s_k4 = score_l1(q, v->transform(describe(kitti_gray[3])));
  EXPECT_GT(s_near, 2.0 * s_k3);
  EXPECT_GT(s_near, 2.0 * s_k4);
}

}  // namespace
}  // namespace dvslam::place

namespace dvslam::place {
namespace {

TEST(Extractor, SurfKazeAndAkazeGiveUnitNorm64DDescriptors) {
  cv::Mat im = cv::imread(test::data_path("kitti_snippets/seq00_slambook2/000001.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(im.empty());
  cv::resize(im, im, cv::Size(), 0.5, 0.5);  // keep KAZE quick
  EXPECT_EQ(extractor_names(), (std::vector<std::string>{"surf", "kaze", "akaze"}));
  EXPECT_EQ(std::string(default_extractor()), "surf");
  for (const std::string& name : extractor_names()) {
    auto ex = make_extractor(name, 200);
    ASSERT_TRUE(ex);
    const auto f = (*ex)(im);
    EXPECT_GT(f.descriptors.size(), 50u) << name;
    EXPECT_LE(f.descriptors.size(), 200u) << name;
    EXPECT_EQ(f.descriptors.size(), f.keypoints.size());
    if (name == "surf") {  // SURF carries the Laplacian sign into the FeatureFrame
      ASSERT_EQ(f.laplacian.size(), f.descriptors.size());
      EXPECT_TRUE(std::all_of(f.laplacian.begin(), f.laplacian.end(), [](std::int8_t l) { return l == 1 || l == -1; }));
      const auto fr = to_feature_frame(f, 3, 0);
      ASSERT_EQ(fr.features.size(), f.descriptors.size());
      for (std::size_t i = 0; i < fr.features.size(); ++i) EXPECT_EQ(fr.features[i].laplacian, f.laplacian[i]);
    } else {
      EXPECT_TRUE(f.laplacian.empty());
    }
    for (const auto& d : f.descriptors) {
      float n = 0;
      for (float x : d) n += x * x;
      ASSERT_NEAR(n, 1.0f, 1e-4f);
    }
    EXPECT_TRUE((*ex)(cv::Mat()).descriptors.empty());
    EXPECT_TRUE((*ex)(cv::Mat(10, 10, CV_32F, cv::Scalar(0))).descriptors.empty());  // wrong type: nothing, no throw
  }
  EXPECT_EQ(make_extractor("sift", 10).error().kind, "unknown_detector");
  EXPECT_EQ(descriptor_type_of("akaze"), "msurf64");
  EXPECT_EQ(descriptor_type_of("surf"), "surf64");
  EXPECT_EQ(list_images({"/nonexistent/dir"}).error().kind, "io");
}

}  // namespace
}  // namespace dvslam::place

namespace dvslam::place {
namespace {

// Payload corruption that the file checksums cannot see (a bug in a writer, not a disk): validation must
// refuse or accept a consistent tree, never crash or hand out an inconsistent one.
TEST(VocabularyFile, MutatedPayloadsNeverCrash) {
  const auto images = clustered_images(100, 10, 60, 12);
  VocabularyOptions o;
  o.branching = 4;
  o.levels = 3;
  auto v = Vocabulary::train(images, o);
  ASSERT_TRUE(v);
  const std::string good = v->serialize();
  std::mt19937_64 rng(13);
  std::uniform_int_distribution<std::size_t> pos(0, good.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  int accepted = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::string m = good;
    const int edits = 1 + trial % 4;
    for (int e = 0; e < edits; ++e) m[pos(rng)] = static_cast<char>(byte(rng));
    if (trial % 7 == 0) m.resize(pos(rng));
    auto r = Vocabulary::deserialize(m);
    if (!r) {
      EXPECT_FALSE(r.error().detail.empty());
      continue;
    }
    ++accepted;  // e.g. a changed centroid value: still a consistent tree, so it must work
    const WordId w = r->quantize(images[0][0]);
    EXPECT_LT(w, r->num_words());
    r->transform(images[1]);
  }
  EXPECT_LT(accepted, 2000);
}

}  // namespace
}  // namespace dvslam::place
