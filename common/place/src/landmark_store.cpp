#include "dvslam/place/landmark_store.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dvslam/persist/file.hpp"
#include "packing.hpp"
#include "place.pb.h"

namespace dvslam::place {

void LandmarkStoreOptions::load(core::ConfigNode& n) {
  n.get("max_views", max_views, core::Range{1, 255});
  n.get("min_view_distance", min_view_distance, core::Range{0.0, 2.0});
  n.get("ratio", ratio, core::Range{0.0, 1.0, false, true});
  n.get("max_distance", max_distance, core::Range{0.0, 2.0, true, false});
  n.get("index_level", index_level, core::Range{0, 16});
}

LandmarkDescriptorStore::LandmarkDescriptorStore(std::shared_ptr<const Vocabulary> vocabulary,
                                                 LandmarkStoreOptions options)
    : vocabulary_(std::move(vocabulary)), options_(options) {
  if (options_.max_views < 1 || options_.max_views > 255)
    throw std::invalid_argument("LandmarkDescriptorStore: max_views in [1, 255]");
  if (!vocabulary_) options_.index_level = 0;
  if (vocabulary_ && options_.index_level > vocabulary_->levels())
    throw std::invalid_argument("LandmarkDescriptorStore: index_level beyond the vocabulary's levels");
}

NodeId LandmarkDescriptorStore::bucket_of(const Descriptor& d) const {
  if (options_.index_level == 0) return 0;
  NodeId node = 0;
  vocabulary_->quantize(d, options_.index_level, &node);
  return node;
}

void LandmarkDescriptorStore::bucket_add(NodeId b, std::uint64_t id) { buckets_[b].push_back(id); }

void LandmarkDescriptorStore::bucket_remove(NodeId b, std::uint64_t id) {
  auto it = buckets_.find(b);
  if (it == buckets_.end()) return;
  auto& v = it->second;
  auto pos = std::find(v.begin(), v.end(), id);
  if (pos != v.end()) {
    *pos = v.back();
    v.pop_back();
  }
  if (v.empty()) buckets_.erase(it);
}

bool LandmarkDescriptorStore::add_observation(std::uint64_t landmark_id, const Descriptor& d) {
  if (!std::all_of(d.begin(), d.end(), [](float x) { return std::isfinite(x); })) return false;
  Views& L = landmarks_[landmark_id];
  ++L.observations;
  const float min_d2 = static_cast<float>(options_.min_view_distance * options_.min_view_distance);
  float nearest = std::numeric_limits<float>::max();
  for (const auto& v : L.d) nearest = std::min(nearest, distance2(v, d));
  if (!L.d.empty() && nearest < min_d2) return false;  // redundant
  const NodeId b = bucket_of(d);
  if (static_cast<int>(L.d.size()) < options_.max_views) {
    L.d.push_back(d);
    L.bucket.push_back(b);
    bucket_add(b, landmark_id);
    return true;
  }
  if (L.d.size() == 1) return false;  // max_views == 1: the first view stays
  // Full: replace the most redundant view (smallest distance to its nearest sibling) if the new one is
  // more distinctive than it, which keeps the kept set spread over the observed appearances.
  std::size_t worst = 0;
  float worst_d = std::numeric_limits<float>::max();
  for (std::size_t i = 0; i < L.d.size(); ++i) {
    float di = std::numeric_limits<float>::max();
    for (std::size_t j = 0; j < L.d.size(); ++j)
      if (i != j) di = std::min(di, distance2(L.d[i], L.d[j]));
    if (di < worst_d) {
      worst_d = di;
      worst = i;
    }
  }
  // The new view's distance to the others once `worst` is gone.
  float new_d = std::numeric_limits<float>::max();
  for (std::size_t j = 0; j < L.d.size(); ++j)
    if (j != worst) new_d = std::min(new_d, distance2(L.d[j], d));
  if (new_d <= worst_d) return false;
  bucket_remove(L.bucket[worst], landmark_id);
  L.d[worst] = d;
  L.bucket[worst] = b;
  bucket_add(b, landmark_id);
  return true;
}

void LandmarkDescriptorStore::remove(std::uint64_t landmark_id) {
  auto it = landmarks_.find(landmark_id);
  if (it == landmarks_.end()) return;
  for (NodeId b : it->second.bucket) bucket_remove(b, landmark_id);
  landmarks_.erase(it);
}

template <class F>
void LandmarkDescriptorStore::for_each_view(const Descriptor& d, F&& f) const {
  if (options_.index_level == 0) {
    for (const auto& [id, L] : landmarks_)
      for (const auto& v : L.d) f(id, distance2(v, d));
    return;
  }
  const NodeId b = bucket_of(d);
  auto it = buckets_.find(b);
  if (it == buckets_.end()) return;
  std::vector<std::uint64_t> ids = it->second;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (std::uint64_t id : ids) {
    const Views& L = landmarks_.at(id);
    for (std::size_t i = 0; i < L.d.size(); ++i)
      if (L.bucket[i] == b) f(id, distance2(L.d[i], d));
  }
}

std::vector<LandmarkMatch> LandmarkDescriptorStore::nearest(const Descriptor& d, std::size_t k) const {
  std::unordered_map<std::uint64_t, float> best;
  for_each_view(d, [&](std::uint64_t id, float d2) {
    auto [it, fresh] = best.emplace(id, d2);
    if (!fresh) it->second = std::min(it->second, d2);
  });
  std::vector<LandmarkMatch> out;
  out.reserve(best.size());
  for (const auto& [id, d2] : best)
    out.push_back(LandmarkMatch{id, std::sqrt(d2), std::numeric_limits<float>::infinity()});
  const std::size_t m = std::min(k, out.size());
  std::partial_sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m), out.end(),
                    [](const auto& a, const auto& b) {
                      return a.distance != b.distance ? a.distance < b.distance : a.landmark_id < b.landmark_id;
                    });
  out.resize(m);
  if (out.size() >= 2) out[0].second_distance = out[1].distance;
  return out;
}

std::optional<LandmarkMatch> LandmarkDescriptorStore::match(const Descriptor& d) const {
  auto two = nearest(d, 2);
  if (two.empty()) return std::nullopt;
  const LandmarkMatch& m = two[0];
  if (m.distance > options_.max_distance) return std::nullopt;
  if (two.size() >= 2 && m.distance >= options_.ratio * m.second_distance) return std::nullopt;
  return m;
}

std::size_t LandmarkDescriptorStore::num_views() const {
  std::size_t n = 0;
  for (const auto& [id, L] : landmarks_) n += L.d.size();
  return n;
}

std::vector<Descriptor> LandmarkDescriptorStore::views(std::uint64_t landmark_id) const {
  auto it = landmarks_.find(landmark_id);
  return it == landmarks_.end() ? std::vector<Descriptor>{} : it->second.d;
}

std::uint32_t LandmarkDescriptorStore::observations(std::uint64_t landmark_id) const {
  auto it = landmarks_.find(landmark_id);
  return it == landmarks_.end() ? 0 : it->second.observations;
}

core::Status LandmarkDescriptorStore::save(const std::string& path) const {
  pb::LandmarkDescriptorStore m;
  m.set_max_views(static_cast<std::uint32_t>(options_.max_views));
  std::vector<std::uint64_t> ids;
  ids.reserve(landmarks_.size());
  for (const auto& [id, L] : landmarks_) ids.push_back(id);
  std::sort(ids.begin(), ids.end());  // deterministic file contents
  for (std::uint64_t id : ids) {
    const Views& L = landmarks_.at(id);
    auto* v = m.add_landmarks();
    v->set_landmark_id(id);
    v->set_num_views(static_cast<std::uint32_t>(L.d.size()));
    v->set_descriptors(detail::pack(L.d));
    v->set_observations(L.observations);
  }
  return persist::write_message(path, kFileKind, kFileVersion, m, "dvslam-place");
}

core::Result<LandmarkDescriptorStore> LandmarkDescriptorStore::load(const std::string& path,
                                                                    std::shared_ptr<const Vocabulary> vocabulary,
                                                                    LandmarkStoreOptions options) {
  auto msg = persist::read_message<pb::LandmarkDescriptorStore>(path, kFileKind, kFileVersion);
  if (!msg) return msg.error();
  LandmarkDescriptorStore s(std::move(vocabulary), options);
  for (const auto& v : msg->landmarks()) {
    Views L;
    if (v.num_views() == 0 || !detail::unpack(v.descriptors(), v.num_views(), L.d))
      return core::make_error("invalid",
                              path + ": landmark " + std::to_string(v.landmark_id()) + " has a bad view array");
    if (s.landmarks_.count(v.landmark_id()))
      return core::make_error("invalid", path + ": landmark " + std::to_string(v.landmark_id()) + " appears twice");
    for (const auto& d : L.d)
      if (!std::all_of(d.begin(), d.end(), [](float x) { return std::isfinite(x); }))
        return core::make_error("invalid",
                                path + ": landmark " + std::to_string(v.landmark_id()) + " has a non-finite view");
    // A store saved with more views than this one keeps: keep the first max_views.
    if (static_cast<int>(L.d.size()) > s.options_.max_views) L.d.resize(static_cast<std::size_t>(s.options_.max_views));
    L.observations = v.observations();
    for (const auto& d : L.d) {
      L.bucket.push_back(s.bucket_of(d));
      s.bucket_add(L.bucket.back(), v.landmark_id());
    }
    s.landmarks_.emplace(v.landmark_id(), std::move(L));
  }
  return s;
}

}  // namespace dvslam::place
