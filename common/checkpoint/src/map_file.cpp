#include "dvslam/checkpoint/map_file.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "dvslam/persist/file.hpp"
#include "map.pb.h"
#include "pb_codec.hpp"

namespace dvslam::checkpoint {

using namespace detail;

SlamMap map_of(const estimation::SlamPipeline& pipeline, const std::string& frame_id) {
  SlamMap m;
  m.frame_id = frame_id;
  m.source_filter = pipeline.filter().kind();
  const auto state = pipeline.state();
  m.stamp_ns = state.last_frame_stamp_ns == estimation::SlamPipeline::kNoFrame ? 0 : state.last_frame_stamp_ns;
  m.landmarks = pipeline.map();
  std::sort(m.landmarks.begin(), m.landmarks.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
  std::set<std::uint64_t> ids;
  for (const auto& l : m.landmarks) ids.insert(l.id);
  for (const auto& [id, d] : pipeline.descriptors().sorted())
    if (ids.count(id)) m.descriptors.emplace_back(id, d);
  return m;
}

core::Status validate_map(const SlamMap& map, const std::string& what) {
  std::set<std::uint64_t> ids;
  for (std::size_t i = 0; i < map.landmarks.size(); ++i) {
    const auto& l = map.landmarks[i];
    const std::string field = "landmarks[" + std::to_string(i) + "]";
    if (!known_kind(static_cast<std::uint32_t>(l.kind))) return invalid(what, field, "unknown landmark kind");
    const int d = estimation::landmark_dim(l.kind);
    if (l.mean.size() != d || l.covariance.rows() != d || l.covariance.cols() != d)
      return invalid(what, field, "mean / covariance size does not fit its kind");
    if (!l.mean.allFinite() || !l.covariance.allFinite()) return invalid(what, field, "not finite");
    if ((l.covariance - l.covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + l.covariance.cwiseAbs().maxCoeff()))
      return invalid(what, field + ".covariance", "not symmetric");
    if (!ids.insert(l.id).second) return invalid(what, field, "duplicate landmark id " + std::to_string(l.id));
  }
  for (std::size_t i = 0; i < map.descriptors.size(); ++i) {
    const auto& [id, d] = map.descriptors[i];
    const std::string field = "descriptors[" + std::to_string(i) + "]";
    if (!ids.count(id)) return invalid(what, field, "of no landmark (id " + std::to_string(id) + ")");
    if (!std::all_of(d.begin(), d.end(), [](float x) { return std::isfinite(x); })) return invalid(what, field, "not finite");
  }
  return core::Ok{};
}

core::Result<std::string> encode_map(const SlamMap& map) {
  if (auto ok = validate_map(map); !ok) return ok.error();
  pb::SlamMap out;
  out.set_frame_id(map.frame_id);
  out.set_source_filter(map.source_filter);
  out.set_source_instance(map.source_instance);
  out.set_stamp_ns(map.stamp_ns);
  for (const auto& l : map.landmarks) to_pb(l, *out.add_landmarks());
  out.set_descriptor_dim(kDescriptorDim);
  std::string bytes;
  bytes.reserve(map.descriptors.size() * kDescriptorDim * 4);
  for (const auto& [id, d] : map.descriptors) {
    out.add_descriptor_ids(id);
    put_floats(bytes, d.data(), d.size());
  }
  out.set_descriptors(std::move(bytes));
  std::string payload;
  if (!out.SerializeToString(&payload)) return core::make_error("serialize", "cannot serialize the map");
  return payload;
}

core::Result<SlamMap> decode_map(const std::string& payload, const std::string& what) {
  pb::SlamMap in;
  if (!in.ParseFromString(payload)) return core::make_error("parse", what + ": payload is not a valid map");
  SlamMap m;
  m.frame_id = in.frame_id();
  m.source_filter = in.source_filter();
  m.source_instance = in.source_instance();
  m.stamp_ns = in.stamp_ns();
  m.landmarks.resize(static_cast<std::size_t>(in.landmarks_size()));
  for (int i = 0; i < in.landmarks_size(); ++i)
    if (auto ok = from_pb(in.landmarks(i), m.landmarks[static_cast<std::size_t>(i)], what, "landmarks[" + std::to_string(i) + "]"); !ok)
      return ok.error();
  if (in.descriptor_ids_size() > 0 && in.descriptor_dim() != static_cast<std::uint32_t>(kDescriptorDim))
    return invalid(what, "descriptor_dim", std::to_string(in.descriptor_dim()) + ", this program reads " + std::to_string(kDescriptorDim));
  const std::size_t n = static_cast<std::size_t>(in.descriptor_ids_size());
  if (in.descriptors().size() != n * kDescriptorDim * 4)
    return invalid(what, "descriptors", std::to_string(in.descriptors().size()) + " bytes for " + std::to_string(n) + " descriptors");
  m.descriptors.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    m.descriptors[i].first = in.descriptor_ids(static_cast<int>(i));
    for (int k = 0; k < kDescriptorDim; ++k)
      m.descriptors[i].second[static_cast<std::size_t>(k)] = get_float(in.descriptors().data() + (i * kDescriptorDim + k) * 4);
  }
  if (auto ok = validate_map(m, what); !ok) return ok.error();
  return m;
}

core::Status save_map(const std::string& path, const SlamMap& map) {
  auto payload = encode_map(map);
  if (!payload) return payload.error();
  return persist::write_file_atomic(path, kMapFileKind, kMapSchemaVersion, *payload, "dvslam-map");
}

core::Result<SlamMap> load_map(const std::string& path) {
  auto payload = persist::read_file_verified(path, kMapFileKind, kMapSchemaVersion);
  if (!payload) return payload.error();
  return decode_map(*payload, path);
}

MapSummary summarize(const SlamMap& map) {
  MapSummary s;
  s.frame_id = map.frame_id;
  s.source_filter = map.source_filter;
  s.source_instance = map.source_instance;
  s.stamp_ns = map.stamp_ns;
  s.landmarks = map.landmarks.size();
  s.with_descriptor = map.descriptors.size();
  std::vector<double> sigmas;
  bool first = true;
  for (const auto& l : map.landmarks) {
    if (l.active) ++s.active;
    if (l.kind == LandmarkKind::kInverseDepth) {
      ++s.inverse_depth;
      continue;
    }
    const int d = static_cast<int>(l.mean.size());
    (l.kind == LandmarkKind::kPoint2 ? s.point2 : s.point3)++;
    for (int k = 0; k < 3; ++k) {
      const double x = k < d ? l.mean(k) : 0.0;
      s.min_xyz[k] = first ? x : std::min(s.min_xyz[k], x);
      s.max_xyz[k] = first ? x : std::max(s.max_xyz[k], x);
    }
    first = false;
    sigmas.push_back(std::sqrt(std::max(0.0, l.covariance.trace()) / d));
  }
  if (!sigmas.empty()) {
    std::nth_element(sigmas.begin(), sigmas.begin() + static_cast<std::ptrdiff_t>(sigmas.size() / 2), sigmas.end());
    s.median_sigma_m = sigmas[sigmas.size() / 2];
  }
  return s;
}

}  // namespace dvslam::checkpoint
