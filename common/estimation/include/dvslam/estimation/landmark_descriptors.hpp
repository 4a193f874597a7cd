#pragma once
/// One descriptor per landmark: the first one a frame offered while the landmark was in the filter.
/// The pipeline keeps it beside its map (filter + archive) so that the map output and the checkpoints
/// come from one place (DESIGN.md "Persistence and restart"); nobody keeps copies of frames for it.
#include <algorithm>
#include <cstdint>
#include <unordered_map>
#include <utility>
#include <vector>

#include "dvslam/core/messages.hpp"

namespace dvslam::estimation {

class LandmarkDescriptors {
 public:
  /// Keeps `d` for `landmark_id` unless it has one already.
  void offer(std::uint64_t landmark_id, const core::Descriptor& d) { by_id_.try_emplace(landmark_id, d); }
  /// The landmark's descriptor, or nullptr.
  const core::Descriptor* find(std::uint64_t landmark_id) const {
    const auto it = by_id_.find(landmark_id);
    return it == by_id_.end() ? nullptr : &it->second;
  }
  std::size_t size() const { return by_id_.size(); }
  void clear() { by_id_.clear(); }
  /// All of them, by landmark id (a checkpoint's order does not depend on the hash map's).
  std::vector<std::pair<std::uint64_t, core::Descriptor>> sorted() const {
    std::vector<std::pair<std::uint64_t, core::Descriptor>> out(by_id_.begin(), by_id_.end());
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    return out;
  }

 private:
  std::unordered_map<std::uint64_t, core::Descriptor> by_id_;
};

}  // namespace dvslam::estimation
