#include "dvslam/place/vocabulary.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <numeric>
#include <random>

#include "dvslam/persist/file.hpp"
#include "packing.hpp"
#include "place.pb.h"

namespace dvslam::place {
namespace {

using Vec64f = Eigen::Matrix<float, kDescriptorDim, 1>;
using MapC = Eigen::Map<const Vec64f>;

// One node of the tree under construction: its id and the training descriptors that reached it.
struct Pending {
  NodeId id;
  int level;
  std::vector<std::uint32_t> members;
};

// k-means++ seeding (Arthur & Vassilvitskii 2007) then Lloyd iterations over `members`. Returns the
// centroids (≤ k of them: fewer when the members have fewer distinct values) and the assignment.
void kmeans(const std::vector<const float*>& X, const std::vector<std::uint32_t>& members, int k, int iterations,
            std::mt19937_64& rng, std::vector<Vec64f>& centers, std::vector<int>& assign) {
  const std::size_t n = members.size();
  centers.clear();
  std::vector<float> d2(n, std::numeric_limits<float>::max());
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  centers.push_back(MapC(X[members[pick(rng)]]));
  std::uniform_real_distribution<double> U(0.0, 1.0);
  while (static_cast<int>(centers.size()) < k) {
    const Vec64f& c = centers.back();
    double total = 0;
    for (std::size_t i = 0; i < n; ++i) {
      d2[i] = std::min(d2[i], (MapC(X[members[i]]) - c).squaredNorm());
      total += d2[i];
    }
    if (total <= 0) break;  // every member coincides with a center: no more distinct values
    double r = U(rng) * total;
    std::size_t chosen = n - 1;
    for (std::size_t i = 0; i < n; ++i) {
      r -= d2[i];
      if (r <= 0 && d2[i] > 0) {
        chosen = i;
        break;
      }
    }
    if (d2[chosen] <= 0) {  // rounding at the end of the scan: take the farthest member
      chosen = static_cast<std::size_t>(std::max_element(d2.begin(), d2.end()) - d2.begin());
    }
    centers.push_back(MapC(X[members[chosen]]));
  }
  const int m = static_cast<int>(centers.size());
  assign.assign(n, -1);
  std::vector<Vec64f> sums(static_cast<std::size_t>(m));
  std::vector<std::size_t> counts(static_cast<std::size_t>(m));
  std::vector<float> best_d(n);
  // The last pass only assigns (no mean update), so the partition matches nearest-centroid descent.
  for (int it = 0; it <= iterations; ++it) {
    bool changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      const MapC x(X[members[i]]);
      int best = 0;
      float bd = std::numeric_limits<float>::max();
      for (int c = 0; c < m; ++c) {
        const float d = (x - centers[static_cast<std::size_t>(c)]).squaredNorm();
        if (d < bd) {
          bd = d;
          best = c;
        }
      }
      best_d[i] = bd;
      if (assign[i] != best) {
        assign[i] = best;
        changed = true;
      }
    }
    if (it == iterations || (!changed && it > 0)) break;
    for (auto& s : sums) s.setZero();
    std::fill(counts.begin(), counts.end(), 0);
    for (std::size_t i = 0; i < n; ++i) {
      sums[static_cast<std::size_t>(assign[i])] += MapC(X[members[i]]);
      ++counts[static_cast<std::size_t>(assign[i])];
    }
    for (int c = 0; c < m; ++c) {
      const auto cu = static_cast<std::size_t>(c);
      if (counts[cu] > 0) {
        centers[cu] = sums[cu] / static_cast<float>(counts[cu]);
      } else {
        // Empty cluster: move it to the member farthest from its center, which splits the worst cluster.
        const auto far = static_cast<std::size_t>(std::max_element(best_d.begin(), best_d.end()) - best_d.begin());
        centers[cu] = MapC(X[members[far]]);
        best_d[far] = 0;
      }
    }
  }
  // Drop clusters that ended empty (only possible with duplicate members).
  std::vector<int> remap(static_cast<std::size_t>(m), -1);
  std::vector<Vec64f> kept;
  std::vector<std::size_t> cnt(static_cast<std::size_t>(m), 0);
  for (int a : assign) ++cnt[static_cast<std::size_t>(a)];
  for (int c = 0; c < m; ++c) {
    if (cnt[static_cast<std::size_t>(c)] > 0) {
      remap[static_cast<std::size_t>(c)] = static_cast<int>(kept.size());
      kept.push_back(centers[static_cast<std::size_t>(c)]);
    }
  }
  for (int& a : assign) a = remap[static_cast<std::size_t>(a)];
  centers = std::move(kept);
}

// 64-bit multiply-xorshift hash over 8-byte words (tail byte-wise); deterministic across runs/hosts.
std::uint64_t fast_hash(const void* data, std::size_t n, std::uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  constexpr std::uint64_t kMul = 0xff51afd7ed558ccdull;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    h = (h ^ w) * kMul;
    h ^= h >> 31;
  }
  for (; i < n; ++i) h = (h ^ p[i]) * kMul;
  h ^= n;
  h ^= h >> 33;
  return h;
}

}  // namespace

float distance2(const float* a, const float* b) { return (MapC(a) - MapC(b)).squaredNorm(); }
float distance2(const Descriptor& a, const Descriptor& b) { return distance2(a.data(), b.data()); }

double score_l1(const BowVector& a, const BowVector& b) {
  double s = 0;
  auto i = a.entries.begin();
  auto j = b.entries.begin();
  while (i != a.entries.end() && j != b.entries.end()) {
    if (i->first < j->first) {
      ++i;
    } else if (j->first < i->first) {
      ++j;
    } else {
      const double x = i->second, y = j->second;
      s += std::abs(x - y) - x - y;
      ++i;
      ++j;
    }
  }
  return -0.5 * s;
}

void VocabularyOptions::load(core::ConfigNode& n) {
  n.get("branching", branching, core::Range{2, 255});
  n.get("levels", levels, core::Range{1, 16});
  n.get("iterations", iterations, core::Range{1, 1000});
  n.get("seed", seed);
  n.get("descriptor_type", descriptor_type);
  const std::string why = validate();
  if (!why.empty()) n.fail("branching", why);
}

std::string VocabularyOptions::validate() const {
  if (branching < 2 || branching > 255) return "branching must be in [2, 255]";
  if (levels < 1 || levels > 16) return "levels must be in [1, 16]";
  if (iterations < 1 || iterations > 1000) return "iterations must be in [1, 1000]";
  if (std::pow(static_cast<double>(branching), levels) > 5e7) return "branching^levels exceeds 5e7 leaves";
  if (descriptor_type.empty()) return "descriptor_type must not be empty";
  return {};
}

core::Result<Vocabulary> Vocabulary::train(const std::vector<std::vector<Descriptor>>& images,
                                           const VocabularyOptions& options, const TrainProgress& progress) {
  if (auto why = options.validate(); !why.empty()) return core::make_error("config", why);
  std::vector<const float*> X;
  for (const auto& im : images)
    for (const auto& d : im) X.push_back(d.data());
  if (X.empty()) return core::make_error("empty", "no training descriptors");
  for (const float* x : X)
    for (int i = 0; i < kDescriptorDim; ++i)
      if (!std::isfinite(x[i])) return core::make_error("nan", "a training descriptor is not finite");

  Vocabulary v;
  v.k_ = options.branching;
  v.L_ = options.levels;
  v.descriptor_type_ = options.descriptor_type;
  v.training_descriptors_ = X.size();
  v.training_images_ = static_cast<std::uint32_t>(images.size());
  v.seed_ = options.seed;
  v.iterations_ = static_cast<std::uint32_t>(options.iterations);

  std::mt19937_64 rng(options.seed);
  std::deque<Pending> queue;
  {
    Pending root{0, 0, std::vector<std::uint32_t>(X.size())};
    std::iota(root.members.begin(), root.members.end(), 0u);
    queue.push_back(std::move(root));
  }
  v.num_children_.push_back(0);
  v.centroids_.assign(kDescriptorDim, 0.0f);
  std::vector<Vec64f> centers;
  std::vector<int> assign;
  std::size_t done = 0;
  // Breadth-first: nodes are processed in id order and their children appended at the end, so every
  // node's children are contiguous and the layout is the BFS order the file format describes.
  while (!queue.empty()) {
    Pending node = std::move(queue.front());
    queue.pop_front();
    ++done;
    if (progress && (done % 1000 == 0 || node.level <= 1)) progress(done, node.members.size());
    if (node.level >= v.L_ || node.members.size() <= 1) continue;  // leaf
    kmeans(X, node.members, v.k_, options.iterations, rng, centers, assign);
    if (centers.size() <= 1) continue;  // all members identical: nothing to split
    std::vector<Pending> kids(centers.size());
    for (std::size_t c = 0; c < centers.size(); ++c) {
      kids[c].id = static_cast<NodeId>(v.num_children_.size() + c);
      kids[c].level = node.level + 1;
    }
    for (std::size_t i = 0; i < node.members.size(); ++i)
      kids[static_cast<std::size_t>(assign[i])].members.push_back(node.members[i]);
    v.num_children_[node.id] = static_cast<std::uint8_t>(centers.size());
    for (std::size_t c = 0; c < centers.size(); ++c) {
      v.num_children_.push_back(0);
      v.centroids_.insert(v.centroids_.end(), centers[c].data(), centers[c].data() + kDescriptorDim);
      queue.push_back(std::move(kids[c]));
    }
    node.members.clear();
    node.members.shrink_to_fit();
  }
  const std::size_t words = static_cast<std::size_t>(
      std::count(v.num_children_.begin(), v.num_children_.end(), static_cast<std::uint8_t>(0)));
  v.idf_.assign(words, 0.0f);
  if (auto why = v.finalize(); !why.empty()) return core::make_error("internal", why);

  // IDF from the training images, counted with the same descent a query uses (§9).
  std::vector<std::uint32_t> n_w(words, 0);
  std::vector<std::uint32_t> last_image(words, std::numeric_limits<std::uint32_t>::max());
  for (std::size_t im = 0; im < images.size(); ++im) {
    for (const auto& d : images[im]) {
      const WordId w = v.quantize(d);
      if (last_image[w] != im) {
        last_image[w] = static_cast<std::uint32_t>(im);
        ++n_w[w];
      }
    }
  }
  const double N = static_cast<double>(images.size());
  for (std::size_t w = 0; w < words; ++w)
    v.idf_[w] = static_cast<float>(std::log(N / static_cast<double>(std::max<std::uint32_t>(n_w[w], 1))));
  v.finalize();  // the fingerprint covers the weights
  return v;
}

std::string Vocabulary::finalize() {
  const std::size_t n = num_children_.size();
  if (n == 0) return "no nodes";
  if (centroids_.size() != n * kDescriptorDim) return "centroid array has the wrong size";
  first_child_.assign(n, 0);
  level_of_node_.assign(n, 0);
  word_of_node_.assign(n, -1);
  std::size_t next = 1;
  std::int32_t words = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0 && i >= next) return "node " + std::to_string(i) + " is not reachable from the root";
    first_child_[i] = static_cast<std::uint32_t>(next);
    if (num_children_[i] == 0) {
      word_of_node_[i] = words++;
      continue;
    }
    if (num_children_[i] == 1 || num_children_[i] > k_) return "node " + std::to_string(i) + " has a bad child count";
    if (level_of_node_[i] >= L_) return "node " + std::to_string(i) + " is deeper than the tree's levels";
    if (next + num_children_[i] > n) return "node " + std::to_string(i) + " has children beyond the node count";
    for (std::size_t c = 0; c < num_children_[i]; ++c)
      level_of_node_[next + c] = static_cast<std::uint8_t>(level_of_node_[i] + 1);
    next += num_children_[i];
  }
  if (next != n) return "child counts do not add up to the node count";
  if (static_cast<std::size_t>(words) != idf_.size()) return "IDF array size differs from the number of leaves";
  for (float c : centroids_)
    if (!std::isfinite(c)) return "a centroid is not finite";
  for (float w : idf_)
    if (!std::isfinite(w) || w < 0) return "an IDF weight is negative or not finite";
  // The file itself is CRC-checked by persist; the fingerprint only identifies the tree, so a fast
  // word-wise hash suffices (a byte-wise CRC over 28 MB of centroids would add ~1/3 to the load time).
  std::uint64_t h = fast_hash(num_children_.data(), num_children_.size(), 0x9E3779B97F4A7C15ull);
  h = fast_hash(centroids_.data(), centroids_.size() * sizeof(float), h);
  h = fast_hash(idf_.data(), idf_.size() * sizeof(float), h);
  const std::uint32_t kl[2] = {static_cast<std::uint32_t>(k_), static_cast<std::uint32_t>(L_)};
  h = fast_hash(kl, sizeof(kl), h);
  fingerprint_ = static_cast<std::uint32_t>(h ^ (h >> 32));
  return {};
}

WordId Vocabulary::quantize(const Descriptor& d) const { return quantize(d, 0, nullptr); }

WordId Vocabulary::quantize(const Descriptor& d, int level, NodeId* node_at_level) const {
  const MapC x(d.data());
  NodeId node = 0;
  if (node_at_level && level <= 0) *node_at_level = 0;
  while (num_children_[node] != 0) {
    const NodeId first = first_child_[node];
    const NodeId end = first + num_children_[node];
    NodeId best = first;
    float bd = std::numeric_limits<float>::max();
    for (NodeId c = first; c < end; ++c) {
      const float dd = (x - MapC(centroid(c))).squaredNorm();
      if (dd < bd) {
        bd = dd;
        best = c;
      }
    }
    node = best;
    if (node_at_level && level_of_node_[node] == level) *node_at_level = node;
  }
  if (node_at_level && level_of_node_[node] < level) *node_at_level = node;  // shallow leaf
  return static_cast<WordId>(word_of_node_[node]);
}

BowVector Vocabulary::bow_from_words(const std::vector<WordId>& words) const {
  std::vector<WordId> sorted = words;
  std::sort(sorted.begin(), sorted.end());
  BowVector v;
  double total = 0;
  for (std::size_t i = 0; i < sorted.size();) {
    std::size_t j = i;
    while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
    // tf = count / n; the 1/n cancels in the L1 normalization.
    const double w = static_cast<double>(j - i) * idf_[sorted[i]];
    if (w > 0) {
      v.entries.emplace_back(sorted[i], static_cast<float>(w));
      total += w;
    }
    i = j;
  }
  if (total <= 0) return {};
  for (auto& e : v.entries) e.second = static_cast<float>(e.second / total);
  return v;
}

BowVector Vocabulary::transform(const std::vector<Descriptor>& descriptors, std::vector<WordId>* words, int level,
                                std::vector<NodeId>* nodes) const {
  std::vector<WordId> w(descriptors.size());
  if (nodes) nodes->resize(descriptors.size());
  for (std::size_t i = 0; i < descriptors.size(); ++i)
    w[i] = nodes ? quantize(descriptors[i], level, &(*nodes)[i]) : quantize(descriptors[i]);
  BowVector v = bow_from_words(w);
  if (words) *words = std::move(w);
  return v;
}

std::string Vocabulary::serialize() const {
  pb::Vocabulary m;
  m.set_branching(static_cast<std::uint32_t>(k_));
  m.set_levels(static_cast<std::uint32_t>(L_));
  m.set_dim(kDescriptorDim);
  m.set_num_nodes(static_cast<std::uint32_t>(num_children_.size()));
  m.set_num_children(detail::pack(num_children_));
  m.set_centroids(detail::pack(centroids_));
  m.set_idf(detail::pack(idf_));
  m.set_descriptor_type(descriptor_type_);
  m.set_training_descriptors(training_descriptors_);
  m.set_training_images(training_images_);
  m.set_seed(seed_);
  m.set_kmeans_iterations(iterations_);
  std::string out;
  m.SerializeToString(&out);
  return out;
}

core::Result<Vocabulary> Vocabulary::deserialize(const std::string& bytes, const std::string& name) {
  pb::Vocabulary m;
  if (!m.ParseFromString(bytes)) return core::make_error("parse", name + ": not a vocabulary message");
  auto bad = [&](const std::string& why) { return core::make_error("invalid", name + ": invalid vocabulary: " + why); };
  if (m.dim() != kDescriptorDim) return bad("descriptor dimension " + std::to_string(m.dim()) + " (expected 64)");
  if (m.branching() < 2 || m.branching() > 255) return bad("branching " + std::to_string(m.branching()));
  if (m.levels() < 1 || m.levels() > 16) return bad("levels " + std::to_string(m.levels()));
  if (m.num_nodes() == 0) return bad("no nodes");
  Vocabulary v;
  v.k_ = static_cast<int>(m.branching());
  v.L_ = static_cast<int>(m.levels());
  const std::size_t n = m.num_nodes();
  if (!detail::unpack(m.num_children(), n, v.num_children_)) return bad("num_children has the wrong size");
  if (!detail::unpack(m.centroids(), n * kDescriptorDim, v.centroids_)) return bad("centroids have the wrong size");
  const std::size_t words = static_cast<std::size_t>(
      std::count(v.num_children_.begin(), v.num_children_.end(), static_cast<std::uint8_t>(0)));
  if (!detail::unpack(m.idf(), words, v.idf_))
    return bad("idf has the wrong size for " + std::to_string(words) + " leaves");
  v.descriptor_type_ = m.descriptor_type();
  v.training_descriptors_ = m.training_descriptors();
  v.training_images_ = m.training_images();
  v.seed_ = m.seed();
  v.iterations_ = m.kmeans_iterations();
  if (auto why = v.finalize(); !why.empty()) return bad(why);
  return v;
}

core::Status Vocabulary::save(const std::string& path) const {
  return persist::write_file_atomic(path, kFileKind, kFileVersion, serialize(), "dvslam-place");
}

core::Result<Vocabulary> Vocabulary::load(const std::string& path) {
  auto payload = persist::read_file_verified(path, kFileKind, kFileVersion);
  if (!payload) return payload.error();
  return deserialize(*payload, path);
}

}  // namespace dvslam::place
