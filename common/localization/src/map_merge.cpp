#include "dvslam/localization/map_merge.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>
#include <unordered_map>
#include <unordered_set>

#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/vision/matching.hpp"

namespace dvslam::localization {
namespace {

/// A landmark as a point in its map's frame (inverse depth converted).
struct Pt {
  std::size_t index;  ///< into the map's landmarks
  Eigen::Vector3d p;
  Eigen::Matrix3d C;
  const core::Descriptor* d;
};

std::vector<Pt> points_of(const checkpoint::SlamMap& m) {
  std::unordered_map<std::uint64_t, const core::Descriptor*> desc;
  for (const auto& [id, d] : m.descriptors) desc[id] = &d;
  std::vector<Pt> out;
  for (std::size_t i = 0; i < m.landmarks.size(); ++i) {
    const auto it = desc.find(m.landmarks[i].id);
    if (it == desc.end()) continue;
    Eigen::Matrix3d C;
    const auto xyz = estimation::landmark_xyz(m.landmarks[i], &C);
    if (!xyz || !xyz->allFinite() || !C.allFinite()) continue;
    out.push_back({i, *xyz, C, it->second});
  }
  return out;
}

Eigen::Matrix3d rot(double th) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  R.topLeftCorner<2, 2>() << std::cos(th), -std::sin(th), std::sin(th), std::cos(th);
  return R;
}

Eigen::Vector3d apply(const core::Pose2& T, const Eigen::Vector3d& p) { return rot(T.theta) * p + Eigen::Vector3d(T.x, T.y, 0.0); }

struct Pair {
  const Pt* a;
  const Pt* b;
};

bool fits(const Pair& m, const core::Pose2& T, double gate) {
  const Eigen::Vector3d e = m.a->p - apply(T, m.b->p);
  const Eigen::Matrix3d R = rot(T.theta);
  const Eigen::Matrix3d S = m.a->C + R * m.b->C * R.transpose();
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(S);
  return ldlt.info() == Eigen::Success && e.dot(ldlt.solve(e)) <= gate;
}

/// Weighted 2D Procrustes: the (x, y, θ) that maps the B points onto the A points (weights 1/trace).
core::Pose2 fit_planar(const std::vector<Pair>& pairs) {
  double W = 0;
  Eigen::Vector2d ca = Eigen::Vector2d::Zero(), cb = Eigen::Vector2d::Zero();
  for (const auto& m : pairs) {
    const double w = 1.0 / std::max(1e-9, (m.a->C + m.b->C).topLeftCorner<2, 2>().trace());
    W += w;
    ca += w * m.a->p.head<2>();
    cb += w * m.b->p.head<2>();
  }
  ca /= W;
  cb /= W;
  double sxx = 0, sxy = 0;
  for (const auto& m : pairs) {
    const double w = 1.0 / std::max(1e-9, (m.a->C + m.b->C).topLeftCorner<2, 2>().trace());
    const Eigen::Vector2d qa = m.a->p.head<2>() - ca, qb = m.b->p.head<2>() - cb;
    sxx += w * qb.dot(qa);
    sxy += w * (qb.x() * qa.y() - qb.y() * qa.x());
  }
  const double th = std::atan2(sxy, sxx);
  const Eigen::Vector2d t = ca - Eigen::Rotation2Dd(th) * cb;
  return {t.x(), t.y(), th};
}

std::vector<Pair> inliers_of(const std::vector<Pair>& matches, const core::Pose2& T, double gate) {
  std::vector<Pair> in;
  for (const auto& m : matches)
    if (fits(m, T, gate)) in.push_back(m);
  return in;
}

core::Result<core::Pose2> register_maps(const std::vector<Pair>& matches, const MergeOptions& o, std::vector<Pair>& inliers) {
  if (matches.size() < o.min_inliers)
    return core::make_error("no_overlap", std::to_string(matches.size()) + " descriptor matches between the maps (" +
                                              std::to_string(o.min_inliers) + " inliers needed)");
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<std::size_t> pick(0, matches.size() - 1);
  core::Pose2 best;
  std::size_t best_n = 0;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const std::size_t i = pick(rng), j = pick(rng);
    if (i == j) continue;
    const Eigen::Vector2d da = matches[j].a->p.head<2>() - matches[i].a->p.head<2>();
    const Eigen::Vector2d db = matches[j].b->p.head<2>() - matches[i].b->p.head<2>();
    if (db.norm() < 0.3 || std::abs(da.norm() - db.norm()) > 0.3) continue;  // the pair's distance is kept by a rigid motion
    const double th = std::atan2(db.x() * da.y() - db.y() * da.x(), db.dot(da));
    const Eigen::Vector2d t = matches[i].a->p.head<2>() - Eigen::Rotation2Dd(th) * matches[i].b->p.head<2>();
    const core::Pose2 T{t.x(), t.y(), th};
    std::size_t n = 0;
    for (const auto& m : matches) n += fits(m, T, o.gate_chi2);
    if (n > best_n) {
      best_n = n;
      best = T;
    }
  }
  inliers = inliers_of(matches, best, o.gate_chi2);
  for (int pass = 0; pass < 3 && inliers.size() >= 2; ++pass) {
    const auto T = fit_planar(inliers);
    auto in = inliers_of(matches, T, o.gate_chi2);
    if (in.size() < inliers.size()) break;
    best = T;
    inliers = std::move(in);
  }
  if (inliers.size() < o.min_inliers)
    return core::make_error("no_overlap", std::to_string(inliers.size()) + " of " + std::to_string(matches.size()) +
                                              " descriptor matches agree on one rigid transform (" + std::to_string(o.min_inliers) +
                                              " needed)");
  return best;
}

/// A's landmark fused with B's (already in A's frame): information-weighted.
void fuse(estimation::LandmarkEstimate& a, const Eigen::Vector3d& pa, const Eigen::Matrix3d& Ca, const Eigen::Vector3d& pb,
          const Eigen::Matrix3d& Cb, std::uint32_t b_observations) {
  const Eigen::Matrix3d Ia = Ca.inverse(), Ib = Cb.inverse();
  Eigen::Matrix3d C = (Ia + Ib).inverse();
  C = 0.5 * (C + C.transpose());
  a.kind = estimation::LandmarkKind::kPoint3;
  a.mean = C * (Ia * pa + Ib * pb);
  a.covariance = C;
  a.observations += b_observations;
}

}  // namespace

core::Result<checkpoint::SlamMap> merge_maps(const checkpoint::SlamMap& a, const checkpoint::SlamMap& b, const MergeOptions& o,
                                              MergeReport* report) {
  if (auto ok = checkpoint::validate_map(a, "map A"); !ok) return ok.error();
  if (auto ok = checkpoint::validate_map(b, "map B"); !ok) return ok.error();
  const auto pa = points_of(a), pb = points_of(b);
  vision::FeatureSet qa, qb;
  for (const auto& p : pa) {
    qa.keypoints.emplace_back();
    qa.descriptors.push_back(*p.d);
  }
  for (const auto& p : pb) {
    qb.keypoints.emplace_back();
    qb.descriptors.push_back(*p.d);
  }
  vision::MatchOptions mo;
  mo.ratio = o.match_ratio;
  mo.check_laplacian = false;
  std::vector<Pair> matches;
  for (const auto& m : vision::match_brute_force(qb, qa, mo))
    matches.push_back({&pa[static_cast<std::size_t>(m.train)], &pb[static_cast<std::size_t>(m.query)]});
  MergeReport rep;
  rep.a_landmarks = a.landmarks.size();
  rep.b_landmarks = b.landmarks.size();
  rep.matches = matches.size();
  std::vector<Pair> inliers;
  if (o.align == MergeOptions::Align::kAuto) {
    auto T = register_maps(matches, o, inliers);
    if (!T) return T.error();
    rep.T_A_B = *T;
  } else {
    inliers = inliers_of(matches, rep.T_A_B, o.gate_chi2);
  }
  rep.inliers = inliers.size();
  double se = 0;
  for (const auto& m : inliers) se += (m.a->p - apply(rep.T_A_B, m.b->p)).squaredNorm();
  rep.inlier_rmse_m = inliers.empty() ? 0.0 : std::sqrt(se / static_cast<double>(inliers.size()));

  checkpoint::SlamMap out = a;
  out.source_filter = a.source_filter == b.source_filter ? a.source_filter : a.source_filter + "+" + b.source_filter;
  out.source_instance = "merge(" + a.source_instance + ", " + b.source_instance + ")";
  out.stamp_ns = std::max(a.stamp_ns, b.stamp_ns);
  std::unordered_map<std::size_t, const Pair*> fused_b;  // B landmark index → its pair
  for (const auto& m : inliers) fused_b.emplace(m.b->index, &m);
  std::unordered_set<std::size_t> a_fused;
  for (const auto& [bi, m] : fused_b) {
    if (!a_fused.insert(m->a->index).second) continue;  // two B landmarks on one A landmark: the first is fused
    const Eigen::Matrix3d R = rot(rep.T_A_B.theta);
    fuse(out.landmarks[m->a->index], m->a->p, m->a->C, apply(rep.T_A_B, m->b->p), R * m->b->C * R.transpose(), b.landmarks[bi].observations);
    ++rep.fused;
  }
  std::unordered_set<std::uint64_t> ids;
  std::uint64_t next = 0;
  for (const auto& l : a.landmarks) {
    ids.insert(l.id);
    next = std::max(next, l.id + 1);
  }
  std::unordered_map<std::uint64_t, const core::Descriptor*> bdesc;
  for (const auto& [id, d] : b.descriptors) bdesc[id] = &d;
  const Eigen::Matrix3d R = rot(rep.T_A_B.theta);
  for (std::size_t i = 0; i < b.landmarks.size(); ++i) {
    if (fused_b.count(i) && a_fused.count(fused_b.at(i)->a->index)) continue;
    const auto& l = b.landmarks[i];
    Eigen::Matrix3d C;
    const auto xyz = estimation::landmark_xyz(l, &C);
    if (!xyz) continue;  // a planar landmark or one at infinity: nothing to place in A's frame
    estimation::LandmarkEstimate n = l;
    n.kind = estimation::LandmarkKind::kPoint3;
    n.mean = apply(rep.T_A_B, *xyz);
    n.covariance = R * C * R.transpose();
    n.active = false;
    if (!ids.insert(n.id).second) {
      n.id = next++;
      ids.insert(n.id);
      ++rep.renumbered;
    }
    out.landmarks.push_back(n);
    if (const auto it = bdesc.find(l.id); it != bdesc.end()) out.descriptors.emplace_back(n.id, *it->second);
    ++rep.added;
  }
  std::sort(out.landmarks.begin(), out.landmarks.end(), [](const auto& x, const auto& y) { return x.id < y.id; });
  std::sort(out.descriptors.begin(), out.descriptors.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  if (auto ok = checkpoint::validate_map(out, "merged map"); !ok) return ok.error();
  if (report) *report = rep;
  return out;
}

}  // namespace dvslam::localization
