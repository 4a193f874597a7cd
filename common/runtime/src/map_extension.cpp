#include "dvslam/runtime/map_extension.hpp"

#include <algorithm>

namespace dvslam::runtime {

core::Result<std::shared_ptr<MapExtension>> MapExtension::create(const checkpoint::SlamMap& map, localization::LocalizerOptions options) {
  std::shared_ptr<MapExtension> x(new MapExtension());
  x->opt_ = std::move(options);
  // Ids: those already in [base, 2^62) stay, the others get the next free ones above them.
  constexpr std::uint64_t kAutoIds = std::uint64_t{1} << 62;
  std::uint64_t next = kMapIdBase;
  for (const auto& l : map.landmarks)
    if (l.id >= kMapIdBase && l.id < kAutoIds) next = std::max(next, l.id + 1);
  std::unordered_map<std::uint64_t, std::uint64_t> renumber;
  for (const auto& l : map.landmarks) {
    if (l.kind == estimation::LandmarkKind::kPoint2) continue;  // a planar map: not for the visual pipeline
    auto e = l;
    e.active = false;
    if (!(l.id >= kMapIdBase && l.id < kAutoIds)) e.id = next++;
    renumber[l.id] = e.id;
    x->landmarks_.push_back(std::move(e));
  }
  for (const auto& [id, d] : map.descriptors)
    if (const auto it = renumber.find(id); it != renumber.end()) x->descriptors_.emplace_back(it->second, d);
  x->map_ = std::make_shared<localization::LocalizationMap>(localization::LocalizationMap::from_landmarks(x->landmarks_, x->descriptors_));
  if (x->map_->empty()) return core::make_error("invalid", "the map has no point landmark with a descriptor to start in");
  return x;
}

core::Result<localization::Relocalization> MapExtension::relocalize(const core::FeatureFrame& frame) const {
  return localization::relocalize(frame, *map_, opt_.relocalizer);
}

void MapExtension::install(estimation::SlamPipeline& pipeline) const {
  auto s = pipeline.state();
  s.archive.insert(s.archive.end(), landmarks_.begin(), landmarks_.end());
  pipeline.restore(s);
  for (const auto& [id, d] : descriptors_) pipeline.descriptors().offer(id, d);
}

std::optional<core::PlaceMatch> MapExtension::associate(const core::FeatureFrame& frame, const estimation::SlamPipeline& pipeline) {
  const core::Pose2 pose = pipeline.filter().pose();
  core::PlaceMatch pm;
  pm.header = frame.header;
  pm.query_frame_index = frame.frame_index;
  for (std::size_t i = 0; i < frame.features.size(); ++i) {
    const auto& f = frame.features[i];
    if (!f.has_point || f.dynamic || f.track_id == 0 || !f.point_B.allFinite()) continue;
    if (linked_.count(f.track_id) || pipeline.landmark_of(f.track_id) != f.track_id) continue;  // already a landmark's
    const auto k = localization::associate(*map_, f, pose, opt_);
    if (!k) continue;
    const std::uint64_t id = map_->points()[*k].id;
    core::Correspondence c;
    c.feature_index = static_cast<std::uint32_t>(i);
    c.track_id = f.track_id;
    c.landmark_id = id;
    c.query_point = f.point_B;
    c.old_point = map_->points()[*k].p_W;
    pm.correspondences.push_back(c);
    linked_[f.track_id] = id;
  }
  if (pm.correspondences.empty()) return std::nullopt;
  pm.inliers = static_cast<std::uint32_t>(pm.correspondences.size());
  return pm;
}

}  // namespace dvslam::runtime
