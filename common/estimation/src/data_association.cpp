#include "dvslam/estimation/data_association.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>

#include "dvslam/estimation/chi2.hpp"

namespace dvslam::estimation {

std::vector<Association> associate_nearest_neighbour(const SlamFilter& filter, const std::vector<Observation>& observations,
                                                     double gate_probability,
                                                     const std::vector<std::uint64_t>& candidates) {
  std::vector<Association> out(observations.size());
  const std::vector<std::uint64_t> ids = candidates.empty() ? filter.landmark_ids() : candidates;
  // All (distance, observation, landmark) pairs inside the gate; the nearest overall per observation.
  std::vector<std::tuple<double, std::size_t, std::uint64_t>> pairs;
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const auto& obs = observations[i];
    if (obs.z.size() == 0) continue;
    const double gate = chi2_quantile(gate_probability, static_cast<double>(obs.z.size()));
    for (std::uint64_t id : ids) {
      const auto inn = filter.innovation(obs, id);
      if (!inn || !std::isfinite(inn->mahalanobis2)) continue;
      if (inn->mahalanobis2 < out[i].mahalanobis2) out[i].mahalanobis2 = inn->mahalanobis2;
      if (inn->mahalanobis2 < gate) pairs.emplace_back(inn->mahalanobis2, i, id);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<bool> obs_used(observations.size(), false);
  std::vector<std::uint64_t> lm_used;
  for (const auto& [d2, i, id] : pairs) {
    if (obs_used[i] || std::find(lm_used.begin(), lm_used.end(), id) != lm_used.end()) continue;
    obs_used[i] = true;
    lm_used.push_back(id);
    out[i].landmark_id = id;
    out[i].mahalanobis2 = d2;
  }
  return out;
}

}  // namespace dvslam::estimation
