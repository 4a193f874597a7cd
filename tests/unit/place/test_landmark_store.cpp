#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "dvslam/place/landmark_store.hpp"
#include "place_test_world.hpp"
#include "test_support.hpp"

namespace dvslam::place {
namespace {

using testing::perturb;
using testing::random_unit;

std::shared_ptr<const Vocabulary> small_vocabulary(const std::vector<Descriptor>& base, std::mt19937_64& rng) {
  std::vector<std::vector<Descriptor>> images(20);
  for (std::size_t i = 0; i < base.size(); ++i) images[i % 20].push_back(perturb(base[i], 0.02f, rng));
  VocabularyOptions o;
  o.branching = 6;
  o.levels = 3;
  return std::make_shared<const Vocabulary>(Vocabulary::train(images, o).value());
}

TEST(LandmarkStore, KeepsBoundedDiverseViews) {
  std::mt19937_64 rng(1);
  LandmarkStoreOptions o;
  o.max_views = 3;
  LandmarkDescriptorStore s(nullptr, o);
  const Descriptor d = random_unit(rng);
  EXPECT_TRUE(s.add_observation(7, d));
  EXPECT_FALSE(s.add_observation(7, perturb(d, 0.001f, rng)));  // redundant: too close to a kept view
  EXPECT_TRUE(s.add_observation(7, perturb(d, 0.05f, rng)));
  EXPECT_TRUE(s.add_observation(7, perturb(d, 0.05f, rng)));
  EXPECT_EQ(s.views(7).size(), 3u);
  // full: a view far from the others replaces the most redundant one; the count stays bounded
  const Descriptor far = random_unit(rng);
  EXPECT_TRUE(s.add_observation(7, far));
  EXPECT_EQ(s.views(7).size(), 3u);
  bool kept_far = false;
  for (const auto& v : s.views(7)) kept_far |= v == far;
  EXPECT_TRUE(kept_far);
  for (int i = 0; i < 50; ++i) s.add_observation(7, perturb(d, 0.03f, rng));
  EXPECT_EQ(s.views(7).size(), 3u);
  EXPECT_EQ(s.observations(7), 55u);
  Descriptor nan = d;
  nan[0] = std::nanf("");
  EXPECT_FALSE(s.add_observation(8, nan));
  EXPECT_TRUE(s.views(8).empty());
  s.remove(7);
  EXPECT_EQ(s.num_landmarks(), 0u);
  EXPECT_FALSE(s.match(d));
}

TEST(LandmarkStore, MatchesByNearestViewWithRatioTest) {
  std::mt19937_64 rng(2);
  std::vector<Descriptor> base;
  for (int i = 0; i < 300; ++i) base.push_back(random_unit(rng));
  auto vocab = small_vocabulary(base, rng);
  LandmarkStoreOptions exhaustive;
  exhaustive.index_level = 0;
  LandmarkStoreOptions bucketed;
  bucketed.index_level = 1;
  LandmarkDescriptorStore a(vocab, exhaustive), b(vocab, bucketed);
  for (std::size_t i = 0; i < base.size(); ++i)
    for (int v = 0; v < 3; ++v) {
      const Descriptor d = perturb(base[i], 0.03f, rng);
      a.add_observation(i + 100, d);
      b.add_observation(i + 100, d);
    }
  int right_a = 0, right_b = 0, wrong = 0;
  for (std::size_t i = 0; i < base.size(); ++i) {
    const Descriptor q = perturb(base[i], 0.03f, rng);
    if (auto m = a.match(q)) (m->landmark_id == i + 100 ? right_a : wrong)++;
    if (auto m = b.match(q)) (m->landmark_id == i + 100 ? right_b : wrong)++;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(right_a, 295);
  EXPECT_GE(right_b, 250);  // the bucketed search misses queries quantized to another level-1 node
  // an unseen descriptor finds nothing close enough
  EXPECT_FALSE(a.match(random_unit(rng)));
  // two landmarks with the same appearance: ambiguous, refused by the ratio test
  LandmarkDescriptorStore twins(nullptr, exhaustive);
  twins.add_observation(1, base[0]);
  twins.add_observation(2, perturb(base[0], 0.01f, rng));
  EXPECT_FALSE(twins.match(perturb(base[0], 0.02f, rng)));
  const auto near = twins.nearest(base[0], 5);
  ASSERT_EQ(near.size(), 2u);
  EXPECT_EQ(near[0].landmark_id, 1u);
  EXPECT_LE(near[0].distance, near[1].distance);
}

TEST(LandmarkStoreFile, RoundTripAndCorruptFiles) {
  std::mt19937_64 rng(3);
  std::vector<Descriptor> base;
  for (int i = 0; i < 100; ++i) base.push_back(random_unit(rng));
  auto vocab = small_vocabulary(base, rng);
  LandmarkStoreOptions o;
  LandmarkDescriptorStore s(vocab, o);
  for (std::size_t i = 0; i < base.size(); ++i)
    for (int v = 0; v < 4; ++v) s.add_observation(i, perturb(base[i], 0.04f, rng));
  const std::string dir = test::scratch_dir("lmstore");
  ASSERT_TRUE(s.save(dir + "/lm.pb"));
  auto l = LandmarkDescriptorStore::load(dir + "/lm.pb", vocab, o);
  ASSERT_TRUE(l) << l.error().detail;
  EXPECT_EQ(l->num_landmarks(), s.num_landmarks());
  EXPECT_EQ(l->num_views(), s.num_views());
  for (std::size_t i = 0; i < base.size(); ++i) {
    EXPECT_EQ(l->views(i), s.views(i));
    EXPECT_EQ(l->observations(i), s.observations(i));
    const Descriptor q = perturb(base[i], 0.03f, rng);
    const auto ma = s.match(q), mb = l->match(q);
    ASSERT_EQ(ma.has_value(), mb.has_value());
    if (ma) {
      EXPECT_EQ(ma->landmark_id, mb->landmark_id);
      EXPECT_EQ(ma->distance, mb->distance);
    }
  }
  std::ifstream f(dir + "/lm.pb", std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(f)), {});
  auto load_bytes = [&](const std::string& b) {
    std::ofstream(dir + "/bad.pb", std::ios::binary) << b;
    return LandmarkDescriptorStore::load(dir + "/bad.pb", vocab, o);
  };
  EXPECT_EQ(load_bytes(good.substr(0, good.size() - 1)).error().kind, "truncated");
  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x80);
  EXPECT_EQ(load_bytes(flipped).error().kind, "checksum");
  EXPECT_EQ(LandmarkDescriptorStore::load(dir + "/none.pb", vocab, o).error().kind, "io");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace dvslam::place
