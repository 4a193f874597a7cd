#pragma once
/// `map: {load: FILE, mode: extend}` (issue 20): a mapping session that starts in a saved map and adds
/// to it, so that the map it writes is the next session's.
///
///   start        no initial pose: each frame is relocalized against the map (localization::relocalize:
///                descriptor matching + stereo PnP) until one verifies; the pipeline starts there, with
///                every landmark of the map in its archive (and its descriptor).
///   afterwards   the frame's tracks that are not yet a map landmark's are matched against the map's
///                landmarks around the pipeline's pose (localization::associate: within
///                search_radius_m of the feature, nearest descriptor, ratio test) and handed to the
///                pipeline as a place match: the archived landmark comes back into the filter (the
///                place-match reinsertion of LandmarkMap, inflated) and the track updates it instead of
///                starting a duplicate. What the map never saw becomes new landmarks as usual.
///
/// Ids: the map's landmark ids are moved into [kMapIdBase, 2^62) — above every front-end track id, below
/// the filters' automatic ids (2^62) — keeping the ids already there, so that a map saved by one
/// extend session loads into the next without collisions.
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/localization/localizer.hpp"

namespace dvslam::runtime {

class MapExtension {
 public:
  static constexpr std::uint64_t kMapIdBase = std::uint64_t{1} << 61;

  /// Errors: "invalid" (a map with no point landmark with a descriptor, or planar landmarks only).
  static core::Result<std::shared_ptr<MapExtension>> create(const checkpoint::SlamMap& map, localization::LocalizerOptions options = {});

  /// Before the start: the pose of this frame in the map, if it verifies.
  core::Result<localization::Relocalization> relocalize(const core::FeatureFrame& frame) const;
  /// Puts every landmark of the map (renumbered) into the pipeline's archive, with its descriptor.
  void install(estimation::SlamPipeline& pipeline) const;
  /// After the start: the frame's tracks matched to map landmarks the pipeline does not use for them yet,
  /// as a place match (nullopt: none).
  std::optional<core::PlaceMatch> associate(const core::FeatureFrame& frame, const estimation::SlamPipeline& pipeline);

  std::size_t landmarks() const { return landmarks_.size(); }

 private:
  MapExtension() = default;
  std::vector<estimation::LandmarkEstimate> landmarks_;  ///< renumbered
  std::vector<std::pair<std::uint64_t, core::Descriptor>> descriptors_;
  std::shared_ptr<localization::LocalizationMap> map_;  ///< the same points, for matching
  localization::LocalizerOptions opt_;
  std::unordered_map<std::uint64_t, std::uint64_t> linked_;  ///< track id → map landmark id (handed over)
};

}  // namespace dvslam::runtime
