#include "dvslam/place/features.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace dvslam::place {

std::size_t FeatureSet::num_points() const {
  return static_cast<std::size_t>(std::count(has_point.begin(), has_point.end(), std::uint8_t{1}));
}

void FeatureSet::reserve(std::size_t n) {
  descriptors.reserve(n);
  pixels.reserve(n);
  laplacian.reserve(n);
  has_point.reserve(n);
  points_B.reserve(n);
  cov_B.reserve(n);
  track_ids.reserve(n);
  landmark_ids.reserve(n);
  source_index.reserve(n);
}

void FeatureSet::clear() {
  descriptors.clear();
  pixels.clear();
  laplacian.clear();
  has_point.clear();
  points_B.clear();
  cov_B.clear();
  track_ids.clear();
  landmark_ids.clear();
  source_index.clear();
}

FeatureSet FeatureSet::from_frame(const core::FeatureFrame& frame, const std::vector<std::uint64_t>& landmark_ids,
                                  std::size_t* rejected) {
  FeatureSet s;
  s.assign(frame, landmark_ids, rejected);
  return s;
}

void FeatureSet::assign(const core::FeatureFrame& frame, const std::vector<std::uint64_t>& landmark_ids,
                        std::size_t* rejected) {
  FeatureSet& s = *this;
  s.clear();
  s.fx = frame.fx;
  s.fy = frame.fy;
  s.cx = frame.cx;
  s.cy = frame.cy;
  s.baseline = frame.baseline;
  s.T_B_C = frame.T_B_C;
  s.reserve(frame.features.size());
  const bool use_ids = landmark_ids.size() == frame.features.size();
  std::size_t bad = 0;
  for (std::size_t i = 0; i < frame.features.size(); ++i) {
    const core::Feature& f = frame.features[i];
    if (f.dynamic) continue;
    const bool finite_desc =
        std::all_of(f.descriptor.begin(), f.descriptor.end(), [](float x) { return std::isfinite(x); });
    const bool finite_px = std::isfinite(f.u) && std::isfinite(f.v);
    const bool point_ok = !f.has_point || (f.point_B.allFinite() && f.cov_B.allFinite());
    if (!finite_desc || !finite_px || !point_ok) {
      ++bad;
      continue;
    }
    s.descriptors.push_back(f.descriptor);
    s.pixels.emplace_back(f.u, f.v);
    s.laplacian.push_back(f.laplacian);
    s.has_point.push_back(f.has_point ? 1 : 0);
    s.points_B.push_back(f.has_point ? f.point_B : Eigen::Vector3d::Zero());
    s.cov_B.push_back(f.has_point ? f.cov_B : Eigen::Matrix3d::Zero());
    s.track_ids.push_back(f.track_id);
    s.landmark_ids.push_back(use_ids ? landmark_ids[i] : f.track_id);
    s.source_index.push_back(static_cast<std::uint32_t>(i));
  }
  if (rejected) *rejected = bad;
}

DirectIndex::DirectIndex(const std::vector<NodeId>& nodes) {
  std::vector<std::uint32_t> order(nodes.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return nodes[a] < nodes[b]; });
  node_.reserve(nodes.size());
  feature_.reserve(nodes.size());
  for (std::uint32_t i : order) {
    node_.push_back(nodes[i]);
    feature_.push_back(i);
  }
}

std::pair<const std::uint32_t*, const std::uint32_t*> DirectIndex::features_at(NodeId node) const {
  const auto [lo, hi] = std::equal_range(node_.begin(), node_.end(), node);
  const std::uint32_t* base = feature_.data();
  return {base + (lo - node_.begin()), base + (hi - node_.begin())};
}

}  // namespace dvslam::place
