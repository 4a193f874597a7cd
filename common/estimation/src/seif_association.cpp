#include "seif_impl.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <tuple>
#include <vector>

#include "information_common.hpp"

namespace dvslam::estimation::seif_detail {

// ---------------------------------------------------------------------------------------------------
// Data association (Mahalanobis nearest neighbour over the spatial grid) and innovations (seif_impl.hpp).
// ---------------------------------------------------------------------------------------------------

/// Id-less observations: Mahalanobis nearest neighbour with a χ² gate (§5.1), one-to-one within the
/// frame (greedy in increasing distance, as associate_nearest_neighbour does), among the landmarks
/// whose means lie within association_radius of the back-projected observation (spatial grid: O(the
/// landmarks nearby), never a scan of the map), with Markov-blanket marginals (PR §12.6).
template <int D>
std::vector<typename SeifCore<D>::Assigned> SeifCore<D>::associate_frame(
    const std::vector<Observation>& observations) const {
  std::vector<Assigned> out(observations.size());
  std::vector<std::tuple<double, std::size_t, std::uint32_t>> pairs;
  const double R = opt_.association_radius, c = opt_.association_cell;
  for (std::size_t k = 0; k < observations.size(); ++k) {
    const Observation& obs = observations[k];
    if (obs.landmark_id != 0 || !detail::observation_ok(obs, model_.z_dim())) continue;
    const auto init = model_.initialize(pose(), obs);
    if (!init || init->m.size() < 2) continue;
    const double px = init->m(0), py = init->m(1);
    const auto x0 = static_cast<std::int64_t>(std::floor((px - R) / c));
    const auto x1 = static_cast<std::int64_t>(std::floor((px + R) / c));
    const auto y0 = static_cast<std::int64_t>(std::floor((py - R) / c));
    const auto y1 = static_cast<std::int64_t>(std::floor((py + R) / c));
    for (std::int64_t ix = x0; ix <= x1; ++ix) {
      for (std::int64_t iy = y0; iy <= y1; ++iy) {
        const auto it = grid_.find((ix << 32) ^ (iy & 0xffffffffLL));
        if (it == grid_.end()) continue;
        for (std::uint32_t j : it->second) {
          const double dx = mu_[j](0) - px, dy = mu_[j](1) - py;
          if (dx * dx + dy * dy > R * R) continue;
          MatX3 hr;
          MatX6 hm;
          VecX6 ej;
          if (!linearize(obs, j, &hr, &hm, &ej)) continue;
          const auto inn = innovation_from(obs, j, hr, hm, ej);
          if (inn && inn->mahalanobis2 < gate_) pairs.emplace_back(inn->mahalanobis2, k, j);
        }
      }
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<std::uint32_t> used;
  for (const auto& [d2, k, j] : pairs) {
    if (out[k].index != kNone || std::find(used.begin(), used.end(), j) != used.end()) continue;
    out[k].index = j;
    out[k].mahalanobis2 = d2;
    used.push_back(j);
  }
  // Known ids: the landmark if the filter has it.
  for (std::size_t k = 0; k < observations.size(); ++k) {
    if (observations[k].landmark_id == 0) continue;
    const auto it = index_.find(observations[k].landmark_id);
    if (it != index_.end()) out[k].index = it->second;
  }
  return out;
}

template <int D>
std::optional<Innovation> SeifCore<D>::innovation_from(const Observation& obs, std::uint32_t i, const MatX3& H_r,
                                                       const MatX6& H_m, const VecX6& e) const {
  const Eigen::Matrix<double, 3 + D, 3 + D> J = blanket_joint(i);
  Eigen::MatrixXd H(model_.z_dim(), 3 + D);
  H << H_r, H_m;
  Innovation inn;
  inn.e = e;
  inn.S = H * J * H.transpose() + obs.R;
  inn.S = (0.5 * (inn.S + inn.S.transpose())).eval();
  Eigen::LDLT<MatX6> ldlt(inn.S);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0).all()) return std::nullopt;
  inn.mahalanobis2 = e.dot(ldlt.solve(e));
  return inn;
}

template <int D>
std::optional<Innovation> SeifCore<D>::innovation(const Observation& obs, std::uint64_t id) const {
  const auto it = index_.find(id);
  if (it == index_.end() || !detail::observation_ok(obs, model_.z_dim())) return std::nullopt;
  MatX3 H_r;
  MatX6 H_m;
  VecX6 e;
  if (!linearize(obs, it->second, &H_r, &H_m, &e)) return std::nullopt;
  return innovation_from(obs, it->second, H_r, H_m, e);
}

// ---- association grid over the landmark means (x, y) ----
template <int D>
std::int64_t SeifCore<D>::cell_of(double x, double y) const {
  const double c = opt_.association_cell;
  const auto ix = static_cast<std::int64_t>(std::floor(x / c));
  const auto iy = static_cast<std::int64_t>(std::floor(y / c));
  return (ix << 32) ^ (iy & 0xffffffffLL);
}

/// After the landmarks were renumbered (restore, remove_landmarks): the per-landmark scratch and the
/// association grid from the current means.
template <int D>
void SeifCore<D>::rebuild_scratch_and_grid() {
  scratch_pos_.assign(mu_.size(), kNone);
  grid_.clear();
  for (std::uint32_t i = 0; i < mu_.size(); ++i) {
    meta_[i].cell = kNoCell;
    regrid(i);
  }
}

template <int D>
void SeifCore<D>::regrid(std::uint32_t i) {
  if (!mu_[i].allFinite()) return;
  const std::int64_t c = cell_of(mu_[i](0), mu_[i](1));
  Meta& m = meta_[i];
  if (c == m.cell) return;
  if (m.cell != kNoCell) {
    auto it = grid_.find(m.cell);
    if (it != grid_.end()) {
      auto& v = it->second;
      const auto p = std::find(v.begin(), v.end(), i);
      if (p != v.end()) {
        *p = v.back();
        v.pop_back();
      }
      if (v.empty()) grid_.erase(it);
    }
  }
  grid_[c].push_back(i);
  m.cell = c;
}

// The members defined here, for every landmark block size (seif_impl.hpp).
#define DVSLAM_SEIF_ASSOCIATION_MEMBERS(D)                                                                         \
  template std::vector<SeifCore<D>::Assigned> SeifCore<D>::associate_frame(const std::vector<Observation>&) const; \
  template std::optional<Innovation> SeifCore<D>::innovation_from(const Observation&, std::uint32_t, const MatX3&, \
                                                                  const MatX6&, const VecX6&) const;               \
  template std::optional<Innovation> SeifCore<D>::innovation(const Observation&, std::uint64_t) const;             \
  template std::int64_t SeifCore<D>::cell_of(double, double) const;                                                \
  template void SeifCore<D>::rebuild_scratch_and_grid();                                                           \
  template void SeifCore<D>::regrid(std::uint32_t);
DVSLAM_SEIF_FOR_EACH_D(DVSLAM_SEIF_ASSOCIATION_MEMBERS)
#undef DVSLAM_SEIF_ASSOCIATION_MEMBERS

}  // namespace dvslam::estimation::seif_detail
