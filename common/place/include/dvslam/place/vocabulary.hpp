#pragma once
/// Vocabulary tree over 64-D float descriptors (ALGORITHMS.md §9; Nistér & Stewénius, "Scalable
/// Recognition with a Vocabulary Tree", CVPR 2006): hierarchical k-means with branching k and depth L,
/// a descriptor is quantized to a leaf ("word") by descending the tree (k·L distance computations), and
/// every word carries an IDF weight ln(N / n_w) from the training images (N images, n_w of them contain
/// the word). Bag-of-words vectors are TF-IDF weighted and L1-normalized; two vectors are compared with
/// the L1 score s(v, w) = 1 - ½‖v - w‖₁ ∈ [0, 1].
///
/// Distances are squared Euclidean in descriptor space (SURF/KAZE descriptors are unit-norm floats).
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"

namespace dvslam::place {

using core::Descriptor;
using WordId = std::uint32_t;
using NodeId = std::uint32_t;
constexpr int kDescriptorDim = 64;

/// Squared Euclidean distance of two 64-D descriptors (vectorized through Eigen).
float distance2(const Descriptor& a, const Descriptor& b);
float distance2(const float* a, const float* b);

/// A sparse bag-of-words vector: (word, weight) sorted by word, weights ≥ 0 summing to 1 (L1-normalized),
/// or empty when no descriptor carried information (all IDF weights zero).
struct BowVector {
  std::vector<std::pair<WordId, float>> entries;
  bool empty() const { return entries.empty(); }
  bool operator==(const BowVector&) const = default;
};

/// The L1 score of Nistér & Stewénius between two L1-normalized vectors: 1 - ½‖a - b‖₁, computed over
/// the common words only as -½ Σ (|a_i - b_i| - a_i - b_i). 0 for disjoint vectors, 1 for equal ones.
double score_l1(const BowVector& a, const BowVector& b);

struct VocabularyOptions {
  int branching{10};                      ///< k children per node, [2, 255]
  int levels{5};                          ///< L, depth of the leaves, [1, 16]
  int iterations{10};                     ///< Lloyd iterations per node after k-means++ seeding, [1, 1000]
  std::uint64_t seed{1};                  ///< RNG seed: training is deterministic for a given seed and input
  std::string descriptor_type{"surf64"};  ///< what the descriptors are; stored, checked by users

  /// Keys: branching, levels, iterations, seed, descriptor_type.
  void load(core::ConfigNode& n);
  /// Empty string when valid, else the reason.
  std::string validate() const;
};

/// Progress of training (stderr printing is the caller's business): nodes done, descriptors at this node.
using TrainProgress = std::function<void(std::size_t nodes_done, std::size_t descriptors)>;

class Vocabulary {
 public:
  /// Train on the descriptors of a set of training images (one vector per image; the image grouping is
  /// what the IDF weights count). Errors: "config" (bad options), "empty" (no descriptors).
  static core::Result<Vocabulary> train(const std::vector<std::vector<Descriptor>>& images,
                                        const VocabularyOptions& options, const TrainProgress& progress = {});

  /// The leaf word of `d`. If `node_at_level` is given, also the node on the descent path at tree level
  /// `level` (root = 0; a leaf shallower than `level` is its own node there) — the direct index key.
  WordId quantize(const Descriptor& d) const;
  WordId quantize(const Descriptor& d, int level, NodeId* node_at_level) const;

  /// TF-IDF bag-of-words vector of a set of descriptors (§9), L1-normalized. Optionally the word of each
  /// descriptor and its node at `level` (see quantize).
  BowVector transform(const std::vector<Descriptor>& descriptors, std::vector<WordId>* words = nullptr, int level = 0,
                      std::vector<NodeId>* nodes = nullptr) const;
  /// The same from precomputed words (used when loading a database).
  BowVector bow_from_words(const std::vector<WordId>& words) const;

  std::size_t num_words() const { return idf_.size(); }
  std::size_t num_nodes() const { return num_children_.size(); }
  int branching() const { return k_; }
  int levels() const { return L_; }
  float idf(WordId w) const { return idf_[w]; }
  int node_level(NodeId n) const { return level_of_node_[n]; }
  bool is_leaf(NodeId n) const { return num_children_[n] == 0; }
  const std::string& descriptor_type() const { return descriptor_type_; }
  std::uint64_t training_descriptors() const { return training_descriptors_; }
  std::uint32_t training_images() const { return training_images_; }
  /// A 32-bit hash of the tree structure, centroids and weights: a database records it to refuse another tree.
  std::uint32_t fingerprint() const { return fingerprint_; }

  /// Save as a persist file of kind "vocabulary" (compact binary, atomic, checksummed).
  core::Status save(const std::string& path) const;
  /// Load and validate; errors from persist ("io", "truncated", "checksum", ...) or "invalid" (the payload
  /// parses but is inconsistent). Never returns a half-built tree.
  static core::Result<Vocabulary> load(const std::string& path);

  /// Serialized payload (the Vocabulary message) and its inverse, for embedding/tests.
  std::string serialize() const;
  static core::Result<Vocabulary> deserialize(const std::string& bytes, const std::string& name = "<bytes>");

  static constexpr const char* kFileKind = "vocabulary";
  static constexpr std::uint32_t kFileVersion = 1;

 private:
  Vocabulary() = default;
  /// Derive first_child_, level_of_node_, word_of_node_ from num_children_ and check consistency.
  std::string finalize();
  const float* centroid(NodeId n) const { return centroids_.data() + static_cast<std::size_t>(n) * kDescriptorDim; }

  int k_{0}, L_{0};
  std::vector<std::uint8_t> num_children_;  // per node, BFS order
  std::vector<float> centroids_;            // num_nodes * 64 (root: zeros)
  std::vector<float> idf_;                  // per word
  std::vector<std::uint32_t> first_child_;  // per node
  std::vector<std::uint8_t> level_of_node_;
  std::vector<std::int32_t> word_of_node_;  // -1 for internal nodes
  std::string descriptor_type_;
  std::uint64_t training_descriptors_{0};
  std::uint32_t training_images_{0};
  std::uint64_t seed_{0};
  std::uint32_t iterations_{0};
  std::uint32_t fingerprint_{0};
};

}  // namespace dvslam::place
