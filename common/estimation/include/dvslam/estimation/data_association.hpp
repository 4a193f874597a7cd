#pragma once
/// Data association for observations without a landmark id (ALGORITHMS.md §5.1, §6): Mahalanobis
/// nearest neighbour with a χ² gate, one landmark per observation and one observation per landmark
/// within a frame (greedy in increasing Mahalanobis distance). Works with any SlamFilter through
/// SlamFilter::innovation(), so the information-form filters can use it too.
#include <cstdint>
#include <limits>
#include <vector>

#include "dvslam/estimation/filter.hpp"

namespace dvslam::estimation {

struct Association {
  /// The associated landmark, or 0 when no landmark is inside the gate (→ a new landmark).
  std::uint64_t landmark_id{0};
  /// eᵀ S⁻¹ e of the chosen landmark, or of the nearest one when none was inside the gate (∞ when the
  /// map is empty or nothing is observable).
  double mahalanobis2{std::numeric_limits<double>::infinity()};
};

/// Associates every observation of `observations` (their landmark_id is ignored) against the filter's
/// map. `gate_probability` is the χ² probability of the gate (0.999 per §5.1).
/// `candidates` restricts the search to these ids (empty: all landmarks).
std::vector<Association> associate_nearest_neighbour(const SlamFilter& filter, const std::vector<Observation>& observations,
                                                     double gate_probability,
                                                     const std::vector<std::uint64_t>& candidates = {});

}  // namespace dvslam::estimation
