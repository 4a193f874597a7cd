#pragma once
/// Fixtures shared by the place targets (target_files.cpp: place, persist_file; target_place_store.cpp):
/// a tiny deterministic vocabulary and sample keyframes.
#include <cstdint>
#include <memory>

#include "dvslam/core/messages.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::fuzz::detail {

/// A tiny deterministic vocabulary (k = 3, L = 2), trained once per process.
std::shared_ptr<const place::Vocabulary> tiny_vocabulary();
/// A FeatureFrame of `features` random features with descriptors, deterministic in `seed`.
core::FeatureFrame place_frame(std::uint32_t seed, int features = 12);

}  // namespace dvslam::fuzz::detail
