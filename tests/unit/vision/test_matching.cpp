// Descriptor matching: brute force, ratio test, Laplacian sign, mutual check, FLANN.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/surf.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

core::Descriptor random_unit(std::mt19937& rng) {
  std::normal_distribution<float> n(0, 1);
  core::Descriptor d;
  double s = 0;
  for (float& v : d) {
    v = n(rng);
    s += static_cast<double>(v) * v;
  }
  for (float& v : d) v = static_cast<float>(v / std::sqrt(s));
  return d;
}

FeatureSet random_set(int n, std::mt19937& rng) {
  FeatureSet f;
  std::bernoulli_distribution coin(0.5);
  for (int i = 0; i < n; ++i) {
    Keypoint k;
    k.laplacian = coin(rng) ? 1 : -1;
    f.keypoints.push_back(k);
    f.descriptors.push_back(random_unit(rng));
  }
  return f;
}

/// A train set whose first n entries are noisy copies of the query's (so there are true matches).
FeatureSet perturbed(const FeatureSet& q, int extra, float noise, std::mt19937& rng) {
  FeatureSet t;
  std::normal_distribution<float> n(0, noise);
  for (std::size_t i = 0; i < q.size(); ++i) {
    core::Descriptor d = q.descriptors[i];
    double s = 0;
    for (float& v : d) {
      v += n(rng);
      s += static_cast<double>(v) * v;
    }
    for (float& v : d) v = static_cast<float>(v / std::sqrt(s));
    t.keypoints.push_back(q.keypoints[i]);
    t.descriptors.push_back(d);
  }
  FeatureSet r = random_set(extra, rng);
  t.keypoints.insert(t.keypoints.end(), r.keypoints.begin(), r.keypoints.end());
  t.descriptors.insert(t.descriptors.end(), r.descriptors.begin(), r.descriptors.end());
  return t;
}

/// Reference implementation: exhaustive double-precision search.
std::vector<Match> exhaustive(const FeatureSet& q, const FeatureSet& t, const MatchOptions& o) {
  std::vector<Match> out;
  std::vector<std::pair<double, int>> best_of_train(t.size(), {1e30, -1});
  std::vector<std::pair<double, int>> best(q.size(), {1e30, -1});
  std::vector<double> second(q.size(), 1e30);
  for (std::size_t i = 0; i < q.size(); ++i)
    for (std::size_t j = 0; j < t.size(); ++j) {
      if (o.check_laplacian && q.keypoints[i].laplacian != t.keypoints[j].laplacian) continue;
      double d2 = 0;
      for (int k = 0; k < 64; ++k)
        d2 += std::pow(static_cast<double>(q.descriptors[i][static_cast<std::size_t>(k)]) -
                           t.descriptors[j][static_cast<std::size_t>(k)],
                       2);
      const double d = std::sqrt(d2);
      if (d < best[i].first) {
        second[i] = best[i].first;
        best[i] = {d, static_cast<int>(j)};
      } else if (d < second[i]) {
        second[i] = d;
      }
      if (d < best_of_train[j].first) best_of_train[j] = {d, static_cast<int>(i)};
    }
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (best[i].second < 0) continue;
    if (second[i] < 1e29 && !(best[i].first < o.ratio * second[i])) continue;
    if (best[i].first > o.max_distance) continue;
    if (o.mutual && best_of_train[static_cast<std::size_t>(best[i].second)].second != static_cast<int>(i)) continue;
    out.push_back({static_cast<int>(i), best[i].second, static_cast<float>(best[i].first)});
  }
  return out;
}

}  // namespace

TEST(Matching, BruteForceEqualsExhaustiveSearch) {
  std::mt19937 rng(11);
  const FeatureSet q = random_set(300, rng);
  const FeatureSet t = perturbed(q, 500, 0.03f, rng);
  for (bool lap : {true, false})
    for (bool mutual : {false, true})
      for (double ratio : {0.8, 1.0}) {
        MatchOptions o;
        o.check_laplacian = lap;
        o.mutual = mutual;
        o.ratio = ratio;
        const auto a = match_brute_force(q, t, o);
        const auto b = exhaustive(q, t, o);
        ASSERT_EQ(a.size(), b.size()) << "lap " << lap << " mutual " << mutual << " ratio " << ratio;
        for (std::size_t i = 0; i < a.size(); ++i) {
          EXPECT_EQ(a[i].query, b[i].query);
          EXPECT_EQ(a[i].train, b[i].train);
          EXPECT_NEAR(a[i].distance, b[i].distance, 1e-5);
        }
      }
  // The planted matches are recovered.
  const auto m = match_brute_force(q, t);
  int planted = 0;
  for (const auto& x : m) planted += x.query == x.train;
  EXPECT_GT(planted, 290);
}

TEST(Matching, RatioTestRejectsAmbiguousMatches) {
  std::mt19937 rng(12);
  FeatureSet q = random_set(1, rng), t;
  q.keypoints[0].laplacian = 1;
  // Two equally good candidates: ambiguous → rejected; with ratio 1 disabled only by equality.
  t.keypoints = {q.keypoints[0], q.keypoints[0]};
  t.descriptors = {q.descriptors[0], q.descriptors[0]};
  EXPECT_TRUE(match_brute_force(q, t).empty());
  // A lone admissible candidate passes (the other has the opposite sign).
  t.keypoints[1].laplacian = -1;
  const auto m = match_brute_force(q, t);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].train, 0);
  EXPECT_NEAR(m[0].distance, 0.0f, 1e-6);
}

TEST(Matching, LaplacianSignRejection) {
  std::mt19937 rng(13);
  FeatureSet q = random_set(1, rng), t = q;
  t.keypoints[0].laplacian = static_cast<std::int8_t>(-q.keypoints[0].laplacian);
  EXPECT_TRUE(match_brute_force(q, t).empty());
  MatchOptions o;
  o.check_laplacian = false;
  EXPECT_EQ(match_brute_force(q, t, o).size(), 1u);
}

TEST(Matching, MutualKeepsOnlyReciprocalPairs) {
  std::mt19937 rng(14);
  FeatureSet t = random_set(1, rng);
  FeatureSet q;
  // Two queries whose nearest train is t0; q0 is closer.
  for (float eps : {0.01f, 0.2f}) {
    core::Descriptor d = t.descriptors[0];
    d[0] += eps;
    q.descriptors.push_back(d);
    q.keypoints.push_back(t.keypoints[0]);
  }
  MatchOptions o;
  EXPECT_EQ(match_brute_force(q, t, o).size(), 2u);
  o.mutual = true;
  const auto m = match_brute_force(q, t, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].query, 0);
  o.mutual = false;
  o.max_distance = 0.1;
  EXPECT_EQ(match_brute_force(q, t, o).size(), 1u);
}

TEST(Matching, EmptySets) {
  FeatureSet e;
  std::mt19937 rng(15);
  const FeatureSet f = random_set(5, rng);
  EXPECT_TRUE(match_brute_force(e, f).empty());
  EXPECT_TRUE(match_brute_force(f, e).empty());
  FlannMatcher fm(e);
  EXPECT_TRUE(fm.match(f).empty());
  FlannMatcher fm2(f);
  EXPECT_TRUE(fm2.match(e).empty());
}

TEST(Matching, FlannAgreesWithBruteForceOnRealDescriptors) {
  Surf surf;
  auto a = surf.detect_and_describe(euroc_image(0));
  auto b = surf.detect_and_describe(euroc_image(10));
  ASSERT_TRUE(a.ok() && b.ok());
  for (bool mutual : {false, true}) {
    MatchOptions o;
    o.mutual = mutual;
    const auto bf = match_brute_force(*a, *b, o);
    FlannMatcher fm(*b, FlannOptions{4, 128});
    const auto fl = fm.match(*a, o);
    std::map<int, int> bf_map;
    for (const auto& m : bf) bf_map[m.query] = m.train;
    int same = 0;
    for (const auto& m : fl) same += bf_map.count(m.query) && bf_map[m.query] == m.train;
    std::printf("mutual=%d: brute force %zu, flann %zu, identical %d\n", mutual, bf.size(), fl.size(), same);
    ASSERT_GT(bf.size(), 200u);
    EXPECT_GT(same, static_cast<int>(0.9 * static_cast<double>(bf.size())));
    EXPECT_LT(fl.size(), bf.size() + bf.size() / 10);
  }
}

TEST(Matching, OptionsLoad) {
  auto n = core::ConfigNode::from_string("ratio: 0.7\ncheck_laplacian: false\nmutual: true\nmax_distance: 0.4\n");
  MatchOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.ratio, 0.7);
  EXPECT_FALSE(o.check_laplacian);
  EXPECT_TRUE(o.mutual);
  EXPECT_EQ(o.max_distance, 0.4);
  auto bad = core::ConfigNode::from_string("ratio: 1.5\n");
  EXPECT_THROW(o.load(bad), core::ConfigError);
}
