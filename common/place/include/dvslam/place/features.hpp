#pragma once
/// The features of one frame as the place database keeps them: a struct of arrays built from a
/// core::FeatureFrame, without the features flagged dynamic (§8: moving objects never describe a place).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/messages.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::place {

struct FeatureSet {
  std::vector<Descriptor> descriptors;
  std::vector<Eigen::Vector2f> pixels;    ///< rectified left pixel (px)
  std::vector<std::int8_t> laplacian;     ///< ±1 (0: unknown, never used to reject)
  std::vector<std::uint8_t> has_point;    ///< 1 if points_B is a measured 3D point
  std::vector<Eigen::Vector3d> points_B;  ///< m, robot frame of this frame
  std::vector<Eigen::Matrix3d> cov_B;     ///< m², robot frame (zero: unknown)
  std::vector<std::uint64_t> track_ids;
  std::vector<std::uint64_t> landmark_ids;  ///< the landmark each feature observes (default: its track id)
  std::vector<std::uint32_t> source_index;  ///< index of the feature in the FeatureFrame it came from
  double fx{0}, fy{0}, cx{0}, cy{0};        ///< rectified left intrinsics (px)
  double baseline{0};                       ///< m (0: monocular)
  core::Isometry3 T_B_C{core::Isometry3::Identity()};

  std::size_t size() const { return descriptors.size(); }
  std::size_t num_points() const;
  void reserve(std::size_t n);

  /// Build from a frame. `landmark_ids`, if non-empty, must have one id per frame feature (the estimator's
  /// landmark for that feature); otherwise the track id is used. Features with a non-finite descriptor,
  /// pixel or point are dropped (counted in `rejected`, if given).
  static FeatureSet from_frame(const core::FeatureFrame& frame, const std::vector<std::uint64_t>& landmark_ids = {},
                               std::size_t* rejected = nullptr);
  /// The same into this set, reusing its buffers (a per-query scratch set allocates nothing once warm).
  void assign(const core::FeatureFrame& frame, const std::vector<std::uint64_t>& landmark_ids = {},
              std::size_t* rejected = nullptr);
  /// Empty every array (capacity kept).
  void clear();
};

/// Direct index (DBoW2): the features of a frame grouped by their vocabulary node at one tree level, so
/// putative matches are searched only among features that share a node. Level 0 (the root) = all features.
class DirectIndex {
 public:
  DirectIndex() = default;
  explicit DirectIndex(const std::vector<NodeId>& nodes);
  /// Feature indices whose node is `node` (a contiguous range).
  std::pair<const std::uint32_t*, const std::uint32_t*> features_at(NodeId node) const;
  std::size_t size() const { return feature_.size(); }

 private:
  std::vector<NodeId> node_;            // sorted
  std::vector<std::uint32_t> feature_;  // parallel to node_
};

}  // namespace dvslam::place
