#pragma once
// Internals shared by the SURF translation units (surf.cpp, surf_detector.cpp, surf_descriptor.cpp);
// not part of the public API.
#include <vector>

#include "dvslam/vision/surf.hpp"

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DVSLAM_TARGET_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DVSLAM_TARGET_CLONES
#endif

namespace dvslam::vision {

struct Surf::Workspace {
  std::vector<ResponseMap> maps;
};

}  // namespace dvslam::vision
