#pragma once
/// Saved SLAM maps (idl/proto/map.proto): the landmarks of a mapping session, with their marginal
/// covariances and descriptors, in one versioned, checksummed file written atomically (common/persist),
/// for a later session to start in (issue 20).
///
/// This is the map file and its tool (`dvslam-map save|info`). Not yet here: the place database and the
/// vocabulary inside the map, and the estimator loading it (`map: {load, mode}`).
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

namespace dvslam::checkpoint {

inline constexpr const char* kMapFileKind = "dvslam-map";
inline constexpr std::uint32_t kMapSchemaVersion = 1;

struct SlamMap {
  std::string frame_id{"map"};  ///< the frame of the landmark means (W of the mapping session)
  std::string source_filter;    ///< filter kind that built it
  std::string source_instance;  ///< estimator instance (free text)
  core::TimeNs stamp_ns{0};     ///< data time of the last frame mapped
  std::vector<estimation::LandmarkEstimate> landmarks;                  ///< filter + archive, by id
  std::vector<std::pair<std::uint64_t, core::Descriptor>> descriptors;  ///< one per landmark that has one, by id
};

/// The map of a running pipeline: every landmark (SlamPipeline::map(): the filter's and the archive's),
/// sorted by id, and the descriptors of those landmarks.
SlamMap map_of(const estimation::SlamPipeline& pipeline, const std::string& frame_id = "map");

/// Errors ("invalid", naming the field): an unknown landmark kind, a mean or covariance of the wrong size
/// or not finite, a covariance that is not symmetric, duplicate landmark ids, a descriptor of no landmark
/// or not finite.
core::Status validate_map(const SlamMap& map, const std::string& what = "map");

core::Result<std::string> encode_map(const SlamMap& map);
core::Result<SlamMap> decode_map(const std::string& payload, const std::string& what = "map");

/// Atomic write (a crash leaves the old file or the new one). Errors: "invalid", "serialize", "io".
core::Status save_map(const std::string& path, const SlamMap& map);
/// Read and verify. Errors (Error::kind): persist's "io", "bad_magic", "truncated", "checksum",
/// "wrong_kind" (e.g. a checkpoint), "version" (written by a newer program), then "parse", "invalid".
core::Result<SlamMap> load_map(const std::string& path);

/// What `dvslam-map info` prints.
struct MapSummary {
  std::string frame_id, source_filter, source_instance;
  core::TimeNs stamp_ns{0};
  std::size_t landmarks{0}, point2{0}, point3{0}, inverse_depth{0}, active{0}, with_descriptor{0};
  double min_xyz[3]{0, 0, 0}, max_xyz[3]{0, 0, 0};  ///< bounding box of the point means (m)
  double median_sigma_m{0};                          ///< median of √(trace Σ / dim) over point landmarks
};
MapSummary summarize(const SlamMap& map);

}  // namespace dvslam::checkpoint
