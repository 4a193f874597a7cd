#include "seif_impl.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace dvslam::estimation::seif_detail {

namespace {

constexpr int kSnapshotFormat = 1;
constexpr std::size_t kExtraHeader = 7;  // format, D, cursor, step, sparsifications, auto-id offset, N

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Snapshots and the state queries (seif_impl.hpp).
// ---------------------------------------------------------------------------------------------------

// ---- snapshots ----
template <int D>
FilterSnapshot SeifCore<D>::snapshot() const {
  FilterSnapshot s;
  s.filter = "seif";
  s.mean = mean_vector();
  s.xi = full_xi();
  s.sparse_triplets = info_.triplets();
  s.landmarks.reserve(meta_.size());
  for (std::uint32_t i = 0; i < meta_.size(); ++i) {
    FilterSnapshot::Slot sl;
    sl.id = meta_[i].id;
    sl.kind = model_.landmark_kind();
    sl.observations = meta_[i].observations;
    sl.active = info_.linked_to_pose(i);
    s.landmarks.push_back(sl);
  }
  s.extra = {static_cast<double>(kSnapshotFormat),  static_cast<double>(D),
             static_cast<double>(cursor_),          static_cast<double>(step_),
             static_cast<double>(sparsifications_), static_cast<double>(next_auto_id_ - common_.auto_id_base),
             static_cast<double>(meta_.size())};
  for (const auto& m : meta_) s.extra.push_back(static_cast<double>(m.last_seen));
  return s;
}

template <int D>
void SeifCore<D>::restore(const FilterSnapshot& s) {
  auto fail = [](const std::string& why) { throw std::invalid_argument("Seif::restore: " + why); };
  if (s.filter != "seif") fail("snapshot of filter '" + s.filter + "'");
  const std::size_t N = s.landmarks.size();
  const auto n = static_cast<Eigen::Index>(3 + D * N);
  if (s.mean.size() != n || s.xi.size() != n) fail("mean/xi size does not match " + std::to_string(N) + " landmarks");
  if (s.dense.size() != 0) fail("a SEIF snapshot carries sparse triplets, not a dense matrix");
  if (s.extra.size() != kExtraHeader + N || s.extra[0] != kSnapshotFormat || s.extra[1] != D ||
      s.extra[6] != static_cast<double>(N))
    fail("missing or unknown SEIF extra data (format/dimension)");
  if (!s.mean.allFinite() || !s.xi.allFinite()) fail("non-finite mean or information vector");
  for (const auto& t : s.sparse_triplets)
    if (!std::isfinite(t.value())) fail("non-finite information matrix entry");
  Info info;
  if (!info.from_triplets(N, s.sparse_triplets)) fail("information matrix triplets outside the state or asymmetric");
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  std::vector<Meta> meta(N);
  for (std::uint32_t i = 0; i < N; ++i) {
    const auto& sl = s.landmarks[i];
    if (sl.kind != model_.landmark_kind()) fail("landmark kind does not match the measurement model");
    if (sl.id == 0 || !index.emplace(sl.id, i).second) fail("zero or duplicate landmark id " + std::to_string(sl.id));
    if (sl.active != info.linked_to_pose(i))
      fail("active flags do not match the pose links of the information matrix");
    meta[i].id = sl.id;
    meta[i].observations = sl.observations;
    meta[i].last_seen = static_cast<std::int64_t>(s.extra[kExtraHeader + i]);
  }
  info_ = std::move(info);
  index_ = std::move(index);
  meta_ = std::move(meta);
  mu_r_ = s.mean.head<3>();
  xi_r_ = s.xi.head<3>();
  mu_.resize(N);
  xi_.resize(N);
  for (std::uint32_t i = 0; i < N; ++i) {
    const auto o = static_cast<Eigen::Index>(Info::offset(i));
    mu_[i] = s.mean.segment<D>(o);
    xi_[i] = s.xi.segment<D>(o);
  }
  cursor_ = static_cast<std::size_t>(s.extra[2]);
  step_ = static_cast<std::int64_t>(s.extra[3]);
  sparsifications_ = static_cast<std::uint64_t>(s.extra[4]);
  next_auto_id_ = common_.auto_id_base + static_cast<std::uint64_t>(std::max(0.0, s.extra[5]));
  for (const auto& m : meta_)
    if (m.id >= common_.auto_id_base) next_auto_id_ = std::max(next_auto_id_, m.id + 1);
  rebuild_scratch_and_grid();
  touch();
}

// ---- state queries ----
template <int D>
std::vector<std::uint64_t> SeifCore<D>::landmark_ids() const {
  std::vector<std::uint64_t> ids;
  ids.reserve(meta_.size());
  for (const auto& m : meta_) ids.push_back(m.id);
  return ids;
}

template <int D>
std::vector<std::uint64_t> SeifCore<D>::active_ids() const {
  std::vector<std::uint64_t> ids;
  for (std::size_t s = 0; s < info_.num_pose_links(); ++s) ids.push_back(meta_[info_.pose_link_landmark(s)].id);
  return ids;
}

template <int D>
Eigen::VectorXd SeifCore<D>::mean_vector() const {
  Eigen::VectorXd m(static_cast<Eigen::Index>(info_.dim()));
  m.head<3>() = mu_r_;
  for (std::uint32_t i = 0; i < mu_.size(); ++i) m.segment<D>(static_cast<Eigen::Index>(Info::offset(i))) = mu_[i];
  return m;
}

template <int D>
SeifStats SeifCore<D>::stats() const {
  SeifStats st;
  st.landmarks = mu_.size();
  st.active = info_.num_pose_links();
  st.links = info_.num_links();
  for (std::uint32_t i = 0; i < mu_.size(); ++i) st.max_degree = std::max(st.max_degree, info_.degree(i));
  st.memory_bytes = info_.memory_bytes();
  st.sparsifications = sparsifications_;
  st.relocations = relocations_;
  st.exact_cg = exact_cg_;
  st.exact_cg_failed = exact_cg_failed_;
  st.exact_cholesky = exact_cholesky_;
  st.exact_cg_last_iterations = cg_last_iterations_;
  st.exact_cg_last_residual = cg_last_residual_;
  return st;
}

template <int D>
Eigen::VectorXd SeifCore<D>::full_xi() const {
  Eigen::VectorXd x(static_cast<Eigen::Index>(info_.dim()));
  x.head<3>() = xi_r_;
  for (std::uint32_t i = 0; i < xi_.size(); ++i) x.segment<D>(static_cast<Eigen::Index>(Info::offset(i))) = xi_[i];
  return x;
}

template <int D>
LandmarkEstimate SeifCore<D>::estimate_base(std::uint32_t i) const {
  LandmarkEstimate e;
  e.id = meta_[i].id;
  e.kind = model_.landmark_kind();
  e.observations = meta_[i].observations;
  e.active = info_.linked_to_pose(i);
  return e;
}

// The members defined here, for every landmark block size (seif_impl.hpp).
#define DVSLAM_SEIF_SNAPSHOT_MEMBERS(D)                                  \
  template FilterSnapshot SeifCore<D>::snapshot() const;                 \
  template void SeifCore<D>::restore(const FilterSnapshot&);             \
  template std::vector<std::uint64_t> SeifCore<D>::landmark_ids() const; \
  template std::vector<std::uint64_t> SeifCore<D>::active_ids() const;   \
  template Eigen::VectorXd SeifCore<D>::mean_vector() const;             \
  template SeifStats SeifCore<D>::stats() const;                         \
  template Eigen::VectorXd SeifCore<D>::full_xi() const;                 \
  template LandmarkEstimate SeifCore<D>::estimate_base(std::uint32_t) const;
DVSLAM_SEIF_FOR_EACH_D(DVSLAM_SEIF_SNAPSHOT_MEMBERS)
#undef DVSLAM_SEIF_SNAPSHOT_MEMBERS

}  // namespace dvslam::estimation::seif_detail
