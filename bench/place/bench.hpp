#pragma once
// The benchmark of dvslam-bench-place (bench/bench_place.sh, `dvslam-place bench`): query time with N
// keyframes in the database, vocabulary load time, each against a baseline measured in the same run.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"

namespace dvslam::place::tool {

struct BenchOptions {
  std::vector<std::string> images;
  std::string detector{"surf"};  // our U-SURF (common/vision); "akaze"/"kaze": the phase-1 stand-ins
  int max_features{500};
  int keyframes{1000};
  int features_per_keyframe{400};
  int queries{200};
  int branching{10};
  int levels{5};
  int iterations{10};
  std::uint64_t seed{1};
  int full_tree_descriptors{0};  // > 0: also time loading a k^L-leaf tree trained on this many synthetic descriptors
  std::string work_dir;          // where the vocabulary and database files are written (temporary)
};

core::Result<nlohmann::json> run_bench(const BenchOptions& o);

}  // namespace dvslam::place::tool
