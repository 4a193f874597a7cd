#pragma once
/// Landmark descriptor store (ALGORITHMS.md §6 [choice], §9): every map landmark's descriptors from
/// several views, so the estimator can re-associate old landmarks that left its active window. Each
/// landmark keeps at most `max_views` descriptors chosen for diversity (a new view replaces the most
/// redundant one when it is farther from the others than that one is). A query descriptor is matched to
/// the landmark with the nearest view, accepted by Lowe's ratio against the nearest *other* landmark.
///
/// With a vocabulary, views are bucketed by their tree node at `index_level` and a query searches only its
/// own bucket (approximate, like the direct index); without one, or at level 0, the search is exhaustive.
#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::place {

struct LandmarkStoreOptions {
  int max_views{5};                ///< descriptors kept per landmark, [1, 255]
  double min_view_distance{0.05};  ///< L2: a new view closer than this to a kept one adds nothing
  double ratio{0.8};               ///< Lowe ratio (nearest landmark / second nearest landmark)
  double max_distance{0.6};        ///< L2 distance above which no landmark is returned
  int index_level{2};              ///< vocabulary level of the buckets (0 = exhaustive search)

  void load(core::ConfigNode& n);
};

struct LandmarkMatch {
  std::uint64_t landmark_id{0};
  float distance{0};         ///< L2 to the nearest view of that landmark
  float second_distance{0};  ///< L2 to the nearest view of any other landmark (inf if none)
};

class LandmarkDescriptorStore {
 public:
  /// `vocabulary` may be null (exhaustive search).
  LandmarkDescriptorStore(std::shared_ptr<const Vocabulary> vocabulary, LandmarkStoreOptions options);

  /// Offer one observed descriptor of `landmark_id`. Returns true if it was kept as a view.
  bool add_observation(std::uint64_t landmark_id, const Descriptor& d);
  /// Forget a landmark (e.g. the estimator merged it into another).
  void remove(std::uint64_t landmark_id);

  /// The best landmark for `d` that passes the distance and ratio tests.
  std::optional<LandmarkMatch> match(const Descriptor& d) const;
  /// The `k` nearest landmarks (by their nearest view), nearest first, without the ratio test.
  std::vector<LandmarkMatch> nearest(const Descriptor& d, std::size_t k) const;

  std::size_t num_landmarks() const { return landmarks_.size(); }
  std::size_t num_views() const;
  /// Views of a landmark (empty if unknown).
  std::vector<Descriptor> views(std::uint64_t landmark_id) const;
  std::uint32_t observations(std::uint64_t landmark_id) const;

  /// Save as a persist file of kind "landmark-descriptors"; load re-buckets with the given vocabulary.
  core::Status save(const std::string& path) const;
  static core::Result<LandmarkDescriptorStore> load(const std::string& path,
                                                    std::shared_ptr<const Vocabulary> vocabulary,
                                                    LandmarkStoreOptions options);

  static constexpr const char* kFileKind = "landmark-descriptors";
  static constexpr std::uint32_t kFileVersion = 1;

 private:
  struct Views {
    std::vector<Descriptor> d;
    std::vector<NodeId> bucket;  // per view
    std::uint32_t observations{0};
  };
  NodeId bucket_of(const Descriptor& d) const;
  void bucket_add(NodeId b, std::uint64_t id);
  void bucket_remove(NodeId b, std::uint64_t id);
  /// Visit (landmark, distance²) of every view that a query for `d` may compare with.
  template <class F>
  void for_each_view(const Descriptor& d, F&& f) const;

  std::shared_ptr<const Vocabulary> vocabulary_;
  LandmarkStoreOptions options_;
  std::unordered_map<std::uint64_t, Views> landmarks_;
  std::unordered_map<NodeId, std::vector<std::uint64_t>> buckets_;  // bucket → landmarks with a view there (multiset)
};

}  // namespace dvslam::place
