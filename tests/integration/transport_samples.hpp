#pragma once
/// The samples the two-process transport test exchanges: both processes build the same sequence from
/// the same seed (monotonic stamps, so the stamp-order check accepts them), then a fixed list of
/// invalid samples, each of which must be rejected with a known kind.
#include <string>
#include <tuple>
#include <vector>

#include "dvslam/transport/wire.hpp"
#include "sample_messages.hpp"

namespace dvslam::test {

struct ValidSet {
  std::vector<core::Image> images;
  std::vector<core::CameraInfo> camera_infos;
  std::vector<core::Odometry> odometry;
  std::vector<core::PoseWithCovarianceStamped> poses;
  std::vector<core::FeatureFrame> features;
  std::vector<core::LandmarkArray> maps;
  std::vector<core::PlaceMatch> matches;
  std::vector<core::ServiceStatus> statuses;
  std::vector<core::EstimatorDiagnostics> diagnostics;
};

inline ValidSet make_valid_set(std::uint32_t seed, int n) {
  SampleFactory f(seed);
  ValidSet s;
  for (int i = 0; i < n; ++i) {
    const core::TimeNs t = 1'000'000'000LL * (1000 + i);
    s.images.push_back(f.image());
    s.images.back().header.stamp_ns = t;
    s.camera_infos.push_back(f.camera_info());
    s.odometry.push_back(f.odometry());
    s.odometry.back().header.stamp_ns = t;
    s.poses.push_back(f.pose());
    s.poses.back().header.stamp_ns = t;
    s.features.push_back(transport::wire_rounded(f.feature_frame()));  // compact encoding: exact from here on
    s.features.back().header.stamp_ns = t;
    s.maps.push_back(f.landmarks());
    s.maps.back().header.stamp_ns = t;
    s.matches.push_back(f.place_match());
    s.matches.back().header.stamp_ns = t;
    s.statuses.push_back(f.status());
    s.diagnostics.push_back(f.diagnostics());
    s.diagnostics.back().header.stamp_ns = t;
  }
  return s;
}

/// Expected rejection kinds, per topic, of the invalid samples published after the valid ones.
inline const std::vector<std::pair<std::string, std::string>>& expected_rejections() {
  static const std::vector<std::pair<std::string, std::string>> k = {
      {"image", "size_mismatch"}, {"odometry", "nan"},     {"odometry", "out_of_order"}, {"features", "out_of_bounds"},
      {"features", "duplicate"},  {"pose", "bad_value"},   {"camera_info", "bad_value"}, {"map", "nan"},
      {"place", "nan"},           {"status", "bad_value"}, {"diagnostics", "nan"},
  };
  return k;
}

}  // namespace dvslam::test
