#include "dvslam/localization/localizer.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/estimation/visual_odometry.hpp"

namespace dvslam::localization {

LocalizationMap LocalizationMap::from_landmarks(const std::vector<estimation::LandmarkEstimate>& landmarks,
                                                const std::vector<std::pair<std::uint64_t, core::Descriptor>>& descriptors,
                                                double cell_m) {
  std::unordered_map<std::uint64_t, const core::Descriptor*> desc;
  for (const auto& [id, d] : descriptors) desc[id] = &d;
  std::vector<MapPoint> pts;
  for (const auto& l : landmarks) {
    const auto it = desc.find(l.id);
    if (it == desc.end()) continue;
    MapPoint p;
    const auto xyz = estimation::landmark_xyz(l, &p.cov_W);
    if (!xyz || !xyz->allFinite() || !p.cov_W.allFinite()) continue;
    p.id = l.id;
    p.p_W = *xyz;
    p.descriptor = *it->second;
    pts.push_back(p);
  }
  return LocalizationMap(std::move(pts), cell_m);
}

LocalizationMap::LocalizationMap(std::vector<MapPoint> points, double cell_m) : points_(std::move(points)), cell_m_(cell_m) {
  train_.keypoints.resize(points_.size());
  train_.descriptors.reserve(points_.size());
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const auto& p = points_[i];
    by_id_[p.id] = i;
    train_.descriptors.push_back(p.descriptor);
    const auto cx = static_cast<std::int64_t>(std::floor(p.p_W.x() / cell_m_));
    const auto cy = static_cast<std::int64_t>(std::floor(p.p_W.y() / cell_m_));
    grid_[key(cx, cy)].push_back(i);
  }
}

std::optional<std::size_t> LocalizationMap::find(std::uint64_t id) const {
  const auto it = by_id_.find(id);
  if (it == by_id_.end()) return std::nullopt;
  return it->second;
}

std::vector<std::size_t> LocalizationMap::near(const Eigen::Vector2d& xy, double radius) const {
  std::vector<std::size_t> out;
  const auto x0 = static_cast<std::int64_t>(std::floor((xy.x() - radius) / cell_m_));
  const auto x1 = static_cast<std::int64_t>(std::floor((xy.x() + radius) / cell_m_));
  const auto y0 = static_cast<std::int64_t>(std::floor((xy.y() - radius) / cell_m_));
  const auto y1 = static_cast<std::int64_t>(std::floor((xy.y() + radius) / cell_m_));
  for (auto cx = x0; cx <= x1; ++cx)
    for (auto cy = y0; cy <= y1; ++cy) {
      const auto it = grid_.find(key(cx, cy));
      if (it == grid_.end()) continue;
      for (const auto i : it->second)
        if ((points_[i].p_W.head<2>() - xy).squaredNorm() <= radius * radius) out.push_back(i);
    }
  return out;
}

namespace {

/// χ²(3) 99 %: a 3D point residual against its covariance (PnP inliers' associations, the planar start).
constexpr double kChi2Point = 11.34;

/// Residual of a stereo feature against a map point at pose r: e = q_B − R(θ)ᵀ (p_W − t), with its
/// covariance S (without the pose part) and the Jacobian of h with respect to (x, y, θ).
struct PointResidual {
  Eigen::Vector3d e;
  Eigen::Matrix3d R_noise;  ///< Σ_q + Rᵀ Σ_W R
  Eigen::Matrix3d H;
};

PointResidual point_residual(const core::Pose2& r, const core::Feature& f, const MapPoint& m) {
  const double c = std::cos(r.theta), s = std::sin(r.theta);
  Eigen::Matrix3d Rz;
  Rz << c, -s, 0, s, c, 0, 0, 0, 1;
  const Eigen::Vector3d d = m.p_W - Eigen::Vector3d(r.x, r.y, 0.0);
  PointResidual out;
  out.e = f.point_B - Rz.transpose() * d;
  out.R_noise = f.cov_B + Rz.transpose() * m.cov_W * Rz;
  // h = Rᵀ d: ∂h/∂t = −Rᵀ (columns x, y), ∂h/∂θ = (∂Rᵀ/∂θ) d.
  Eigen::Matrix3d dRt;
  dRt << -s, c, 0, -c, -s, 0, 0, 0, 0;
  out.H.setZero();
  out.H.leftCols<2>() = -Rz.transpose().leftCols<2>();
  out.H.col(2) = dRt * d;
  return out;
}

double mahalanobis(const Eigen::Vector3d& e, const Eigen::Matrix3d& S) {
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(S);
  if (ldlt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return e.dot(ldlt.solve(e));
}

/// The map's error common to the landmarks in view (see the header): each landmark's marginal is the
/// common part plus its own, so the landmark of the smallest (x, y) covariance bounds the common part;
/// a common rotation of the map about the robot by δθ moves that landmark by ρ δθ (ρ its distance), so
/// σ_θ ≤ σ / ρ.
class MapFloor {
 public:
  void add(const MapPoint& p, const core::Pose2& r) {
    const double tr = p.cov_W.topLeftCorner<2, 2>().trace();
    if (tr >= best_) return;
    best_ = tr;
    xy_ = p.cov_W.topLeftCorner<2, 2>();
    range_ = std::max(0.5, (p.p_W.head<2>() - r.translation()).norm());
  }
  Eigen::Matrix3d covariance() const {
    Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
    if (!std::isfinite(best_)) return c;
    c.topLeftCorner<2, 2>() = xy_;
    c(2, 2) = 0.5 * best_ / (range_ * range_);
    return c;
  }

 private:
  double best_{std::numeric_limits<double>::infinity()};
  Eigen::Matrix2d xy_{Eigen::Matrix2d::Zero()};
  double range_{1.0};
};

bool usable(const core::Feature& f) {
  return f.has_point && !f.dynamic && f.disparity > 0 && f.point_B.allFinite() && f.cov_B.allFinite();
}

/// The planar pose (x, y, θ) of B in W from 2-pair hypotheses over the matched points (q in B, p in W),
/// the one most pairs agree with within χ²(3) of Σ_p + R Σ_q Rᵀ; nullopt when no hypothesis has 3.
std::optional<core::Pose2> planar_guess(const std::vector<estimation::MotionPoint>& pts, const std::vector<Eigen::Matrix3d>& Cq,
                                        const RelocalizerOptions& o) {
  if (pts.size() < 3) return std::nullopt;
  auto agrees = [&](std::size_t k, const core::Pose2& T, const Eigen::Matrix3d& R) {
    const auto& m = pts[k];
    const Eigen::Vector3d e = m.p - (R * m.q + Eigen::Vector3d(T.x, T.y, 0.0));
    return mahalanobis(e, m.C + R * Cq[k] * R.transpose()) <= kChi2Point;
  };
  std::mt19937_64 rng(o.pnp.ransac_seed);
  std::uniform_int_distribution<std::size_t> pick(0, pts.size() - 1);
  std::optional<core::Pose2> best;
  std::size_t best_n = 2;
  for (int it = 0; it < o.planar_ransac_iterations; ++it) {
    const std::size_t i = pick(rng), j = pick(rng);
    if (i == j) continue;
    const Eigen::Vector2d dp = pts[j].p.head<2>() - pts[i].p.head<2>(), dq = pts[j].q.head<2>() - pts[i].q.head<2>();
    if (dq.norm() < 0.3) continue;
    const double th = std::atan2(dq.x() * dp.y() - dq.y() * dp.x(), dq.dot(dp));
    const Eigen::Vector2d t = pts[i].p.head<2>() - Eigen::Rotation2Dd(th) * pts[i].q.head<2>();
    const core::Pose2 T{t.x(), t.y(), th};
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    R.topLeftCorner<2, 2>() = T.rotation();
    std::size_t n = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) n += agrees(k, T, R);
    if (n > best_n) {
      best_n = n;
      best = T;
    }
  }
  return best;
}

}  // namespace

core::Result<Relocalization> relocalize(const core::FeatureFrame& frame, const LocalizationMap& map,
                                        const RelocalizerOptions& options) {
  if (map.empty()) return core::make_error("no_map", "the map has no landmark with a descriptor");
  vision::FeatureSet query;
  std::vector<std::size_t> feature_of;
  for (std::size_t i = 0; i < frame.features.size(); ++i) {
    const auto& f = frame.features[i];
    if (!usable(f)) continue;
    vision::Keypoint k;
    k.x = f.u;
    k.y = f.v;
    query.keypoints.push_back(k);
    query.descriptors.push_back(f.descriptor);
    feature_of.push_back(i);
  }
  const auto matches = vision::match_brute_force(query, map.train_set(), options.match);
  if (matches.size() < options.min_inliers)
    return core::make_error("too_few_matches", std::to_string(matches.size()) + " descriptor matches of " +
                                                   std::to_string(query.size()) + " stereo features (" +
                                                   std::to_string(options.min_inliers) + " needed)");
  std::vector<estimation::MotionPoint> pts;
  std::vector<Eigen::Matrix3d> Cq;
  pts.reserve(matches.size());
  for (const auto& m : matches) {
    const auto& f = frame.features[feature_of[static_cast<std::size_t>(m.query)]];
    const auto& p = map.points()[static_cast<std::size_t>(m.train)];
    estimation::MotionPoint mp;
    mp.p = p.p_W;
    mp.C = p.cov_W;
    mp.uv = {f.u, f.v};
    mp.disparity = f.disparity;
    mp.q = f.point_B;
    pts.push_back(mp);
    Cq.push_back(f.cov_B);
  }
  // The start of the PnP: a planar RANSAC on the 3D points (a ground robot: both frames on the floor)
  // gated by the points' covariances, which knows how uncertain a far stereo point or landmark is;
  // the PnP's own RANSAC scores in pixels and misses it when the matched points are far and few.
  const auto guess = planar_guess(pts, Cq, options);
  auto pnp = estimation::estimate_visual_motion(pts, estimation::rig_of(frame), guess ? core::to_isometry(*guess) : core::Isometry3::Identity(),
                                                options.pnp);
  if (!pnp)
    return core::make_error("not_verified", std::to_string(matches.size()) + " matches of " + std::to_string(query.size()) +
                                                " stereo features: " + pnp.error().detail);
  const double ratio = static_cast<double>(pnp->inliers) / static_cast<double>(matches.size());
  if (pnp->inliers < options.min_inliers || ratio < options.min_inlier_ratio)
    return core::make_error("not_verified", std::to_string(pnp->inliers) + " of " + std::to_string(matches.size()) +
                                                " matches fit the best pose (" + std::to_string(options.min_inliers) +
                                                " and a ratio of " + std::to_string(options.min_inlier_ratio) + " needed)");
  Relocalization out;
  out.pose = core::to_pose2(pnp->T_prev_curr);
  out.covariance = pnp->planar_covariance;
  out.matches = matches.size();
  out.inliers = pnp->inliers;
  for (const auto& m : matches) {
    const auto& f = frame.features[feature_of[static_cast<std::size_t>(m.query)]];
    const auto& p = map.points()[static_cast<std::size_t>(m.train)];
    const auto r = point_residual(out.pose, f, p);
    if (mahalanobis(r.e, r.R_noise) <= kChi2Point) out.associations.emplace_back(f.track_id, p.id);
  }
  return out;
}

OdometryIncrement odometry_increment(const core::Pose2& a, const Eigen::Matrix3d& P_a, const core::Pose2& b, const Eigen::Matrix3d& P_b) {
  OdometryIncrement out;
  out.delta = core::Pose2::between(a, b);
  Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
  F(0, 2) = -(b.y - a.y);
  F(1, 2) = b.x - a.x;
  Eigen::Matrix3d Gi = Eigen::Matrix3d::Identity();
  Gi.topLeftCorner<2, 2>() = a.rotation().transpose();
  Eigen::Matrix3d Q = Gi * (P_b - F * P_a * F.transpose()) * Gi.transpose();
  Q = 0.5 * (Q + Q.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Q);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(Eigen::Vector3d(1e-8, 1e-8, 1e-10));
  out.covariance = es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
  return out;
}

const char* to_string(TrackingState s) {
  switch (s) {
    case TrackingState::kInitializing: return "initializing";
    case TrackingState::kTracking: return "tracking";
    case TrackingState::kLost: return "lost";
    case TrackingState::kRelocalized: return "relocalized";
  }
  return "?";
}

Localizer::Localizer(std::shared_ptr<const LocalizationMap> map, LocalizerOptions options)
    : map_(std::move(map)), opt_(std::move(options)) {}

void Localizer::predict(const core::Pose2& d, const Eigen::Matrix3d& Q) {
  // r ⊕ d: F = ∂/∂r, G = ∂/∂d (the increment in the previous robot frame).
  const double c = std::cos(pose_.theta), s = std::sin(pose_.theta);
  Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
  F(0, 2) = -s * d.x - c * d.y;
  F(1, 2) = c * d.x - s * d.y;
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
  G.topLeftCorner<2, 2>() << c, -s, s, c;
  pose_ = pose_ * d;
  P_ = F * P_ * F.transpose() + G * Q * G.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
}

LocalizerStep Localizer::try_relocalize(const core::FeatureFrame& frame, const std::string& why) {
  LocalizerStep step;
  auto r = relocalize(frame, *map_, opt_.relocalizer);
  if (!r) {
    step.state = state_;
    step.reason = why + "; relocalization: " + r.error().kind + " (" + r.error().detail + ")";
    step.has_pose = state_ == TrackingState::kLost;  // dead-reckoned
    step.pose = pose_;
    step.covariance = P_ + map_floor_;
    return step;
  }
  pose_ = r->pose;
  P_ = r->covariance * opt_.relocalization_inflation;
  tracks_.clear();
  MapFloor floor;
  for (const auto& [track, id] : r->associations)
    if (const auto i = map_->find(id)) {
      tracks_[track] = {*i, 0};
      floor.add(map_->points()[*i], pose_);
    }
  map_floor_ = opt_.map_error_correlation * floor.covariance();
  state_ = TrackingState::kRelocalized;
  bad_frames_ = 0;
  step.state = state_;
  step.reason = "relocalized: " + std::to_string(r->inliers) + " of " + std::to_string(r->matches) + " matches fit";
  step.has_pose = true;
  step.relocalized = true;
  step.pose = pose_;
  step.covariance = P_ + map_floor_;
  step.inliers = r->inliers;
  step.relocalization = std::move(*r);
  return step;
}

std::optional<std::size_t> associate(const LocalizationMap& map, const core::Feature& f, const core::Pose2& pose,
                                     const LocalizerOptions& opt_) {
  // The feature's position in W at the pose, and the landmarks around it.
  const Eigen::Vector2d xy = pose.transform(f.point_B.head<2>());
  double best = std::numeric_limits<double>::infinity(), second = best;
  std::optional<std::size_t> pick;
  for (const auto i : map.near(xy, opt_.search_radius_m)) {
    const auto& p = map.points()[i];
    if (std::abs(p.p_W.z() - f.point_B.z()) > opt_.search_radius_m) continue;
    const double d = std::sqrt(vision::descriptor_distance_sq(f.descriptor, p.descriptor));
    if (d < best) {
      second = best;
      best = d;
      pick = i;
    } else if (d < second) {
      second = d;
    }
  }
  if (!pick || best > opt_.max_descriptor_distance || best >= opt_.descriptor_ratio * second) return std::nullopt;
  return pick;
}

LocalizerStep Localizer::track(const core::FeatureFrame& frame) {
  LocalizerStep step;
  double nis_sum = 0;
  MapFloor floor;
  for (const auto& f : frame.features) {
    if (!usable(f)) continue;
    auto it = tracks_.find(f.track_id);
    std::optional<std::size_t> point;
    if (it != tracks_.end()) point = it->second.point;
    else point = associate(*map_, f, pose_, opt_);
    if (!point) continue;
    ++step.associated;
    const auto r = point_residual(pose_, f, map_->points()[*point]);
    const Eigen::Matrix3d S = r.H * P_ * r.H.transpose() + r.R_noise;
    const double nis = mahalanobis(r.e, S);
    if (!(nis <= opt_.gate_chi2)) {
      if (it != tracks_.end() && ++it->second.misses > opt_.max_track_misses) tracks_.erase(it);
      continue;
    }
    // EKF update of the pose alone (the map is fixed).
    const Eigen::Matrix3d K = P_ * r.H.transpose() * S.inverse();
    pose_ = core::Pose2::from_vector(pose_.vector() + K * r.e);
    const Eigen::Matrix3d IKH = Eigen::Matrix3d::Identity() - K * r.H;
    P_ = IKH * P_ * IKH.transpose() + K * r.R_noise * K.transpose();  // Joseph form
    P_ = 0.5 * (P_ + P_.transpose());
    nis_sum += nis;
    floor.add(map_->points()[*point], pose_);
    ++step.inliers;
    if (it != tracks_.end()) it->second.misses = 0;
    else tracks_[f.track_id] = {*point, 0};
  }
  step.nis_mean = step.inliers ? nis_sum / static_cast<double>(step.inliers) : 0.0;
  if (step.inliers) map_floor_ = opt_.map_error_correlation * floor.covariance();
  step.pose = pose_;
  step.covariance = P_ + map_floor_;
  step.has_pose = true;
  return step;
}

LocalizerStep Localizer::add_frame(const core::FeatureFrame& frame, const std::optional<core::Pose2>& increment,
                                   const Eigen::Matrix3d& increment_covariance) {
  if (state_ != TrackingState::kInitializing && increment) predict(*increment, increment_covariance);
  if (state_ == TrackingState::kInitializing) return try_relocalize(frame, "no pose yet");
  if (state_ == TrackingState::kLost) return try_relocalize(frame, "lost");
  auto step = track(frame);
  if (step.inliers < opt_.min_inliers_tracking) {
    ++bad_frames_;
  } else {
    bad_frames_ = 0;
  }
  const std::string fit = std::to_string(step.inliers) + " of " + std::to_string(step.associated) + " associated features fit the map";
  if (bad_frames_ >= opt_.lost_after_frames) {
    state_ = TrackingState::kLost;
    tracks_.clear();
    step.reason = std::to_string(bad_frames_) + " frames with fewer than " + std::to_string(opt_.min_inliers_tracking) +
                  " features fitting the map (now " + fit + ")";
  } else {
    state_ = TrackingState::kTracking;
    step.reason = fit;
  }
  step.state = state_;
  return step;
}

}  // namespace dvslam::localization
