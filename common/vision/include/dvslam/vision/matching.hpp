#pragma once
/// Descriptor matching (ALGORITHMS.md §6, §7): brute-force L2 with Lowe's ratio test and Laplacian-sign
/// rejection, an optional mutual-consistency check, and an approximate variant on OpenCV FLANN
/// randomized KD-trees for large sets.
#include <limits>
#include <memory>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/vision/surf.hpp"

namespace dvslam::vision {

/// query[query] ↔ train[train]; distance = L2 between the descriptors.
struct Match {
  int query{-1};
  int train{-1};
  float distance{0};
};

struct MatchOptions {
  /// Lowe ratio: accept when d1 < ratio · d2 (d2 = second-nearest among admissible candidates; a lone
  /// candidate passes). 1 disables the test.
  double ratio{0.8};
  bool check_laplacian{true};  ///< only compare descriptors with the same Laplacian sign
  bool mutual{false};          ///< keep only pairs that are each other's nearest neighbour
  double max_distance{std::numeric_limits<double>::infinity()};  ///< absolute L2 gate

  void load(core::ConfigNode& n);
};

/// Exact nearest neighbours (blocked GEMM of the descriptor matrices: d² = |q|² + |t|² − 2 q·t).
/// Results are sorted by query index.
std::vector<Match> match_brute_force(const FeatureSet& query, const FeatureSet& train,
                                     const MatchOptions& options = {});

struct FlannOptions {
  int trees{4};    ///< randomized KD-trees
  int checks{64};  ///< leaves visited per query (accuracy/speed trade-off)
  void load(core::ConfigNode& n);
};

/// An approximate-NN index over one FeatureSet (one KD-forest per Laplacian sign when the match
/// options ask for the sign check). Build once, query many times.
class FlannMatcher {
 public:
  FlannMatcher(const FeatureSet& train, FlannOptions options = {});
  ~FlannMatcher();
  FlannMatcher(FlannMatcher&&) noexcept;
  FlannMatcher& operator=(FlannMatcher&&) noexcept;

  /// Ratio-test matches of `query` against the train set (mutual check by a reverse query through a
  /// temporary index over `query`). Sorted by query index.
  std::vector<Match> match(const FeatureSet& query, const MatchOptions& options = {}) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Squared L2 distance of two 64-D descriptors (unrolled; used by the stereo and tracking searches).
float descriptor_distance_sq(const core::Descriptor& a, const core::Descriptor& b);

}  // namespace dvslam::vision
