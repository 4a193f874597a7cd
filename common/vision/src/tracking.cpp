#include "dvslam/vision/tracking.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>

#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/motion.hpp"

namespace dvslam::vision {

void TrackerOptions::load(core::ConfigNode& n) {
  n.get("search_radius_px", search_radius_px, core::Range{0.0, 1e4, true});
  n.get("search_radius_ray_px", search_radius_ray_px, core::Range{0.0, 1e4, true});
  n.get("ratio", ratio, core::Range{0.0, 1.0, false, true});
  n.get("max_distance", max_distance, core::Range{0.0, 2.0, true});
  n.get("max_scale_ratio", max_scale_ratio, core::Range{1.0, 100.0});
  n.get("check_laplacian", check_laplacian);
  n.get("max_missed_frames", max_missed_frames, core::Range{0, 1000});
  n.get("dynamic_enabled", dynamic_enabled);
  n.get("dynamic_chi2_gate", dynamic_chi2_gate, core::Range{0.0, 1e6, true});
  n.get("dynamic_window", dynamic_window, core::Range{1, 100});
  n.get("dynamic_min_votes", dynamic_min_votes, core::Range{1, 100});
  n.get("pixel_sigma", pixel_sigma, core::Range{0.0, 100.0, true});
  n.get("motion_sigma_m", motion_sigma_m, core::Range{0.0, 100.0});
  n.get("motion_sigma_rad", motion_sigma_rad, core::Range{0.0, 10.0});
  n.get("ego_motion_ransac", ego_motion_ransac);
  n.get("ego_ransac_px", ego_ransac_px, core::Range{0.0, 100.0, true});
  n.get("ego_min_inliers", ego_min_inliers, core::Range{4, 1e6});
  n.get("ego_max_deviation_m", ego_max_deviation_m, core::Range{0.0, 1e3, true});
  n.get("ego_max_deviation_rad", ego_max_deviation_rad, core::Range{0.0, 4.0, true});
  n.get("refined_motion_sigma_m", refined_motion_sigma_m, core::Range{0.0, 100.0});
  n.get("refined_motion_sigma_rad", refined_motion_sigma_rad, core::Range{0.0, 10.0});
  n.get("dynamic_hold", dynamic_hold);
  n.get("anchor_test", anchor_test);
  n.get("anchor_min_frames", anchor_min_frames, core::Range{1, 1000});
  n.get("anchor_max_frames", anchor_max_frames, core::Range{1, 1000});
  n.get("anchor_pixel_sigma", anchor_pixel_sigma, core::Range{0.0, 100.0, true});
  n.get("anchor_disparity_sigma", anchor_disparity_sigma, core::Range{0.0, 100.0, true});
  n.get("anchor_chi2_gate", anchor_chi2_gate, core::Range{0.0, 1e6, true});
  if (anchor_min_frames > anchor_max_frames) n.fail("anchor_min_frames", "must not exceed anchor_max_frames");
  if (dynamic_min_votes > dynamic_window) n.fail("dynamic_min_votes", "must not exceed dynamic_window");
}

Tracker::Tracker(TrackerOptions options, core::StereoRig rig) : options_(options), rig_(std::move(rig)) {
  rig_.validate();
}

void Tracker::reset() {
  tracks_.clear();
  next_id_ = 1;
}

std::optional<Eigen::Vector2d> Tracker::predict(const TrackState& t) const {
  const core::Isometry3 T_C_B = rig_.T_B_C.inverse();
  if (t.has_point) {
    const Eigen::Vector3d p_C = T_C_B * (t.T_last_curr.inverse() * t.point_B);
    return rig_.left.project(p_C);
  }
  // No point: a bearing at infinite depth only rotates.
  const Eigen::Vector3d ray_Clast = rig_.left.unproject(t.uv);
  const Eigen::Matrix3d R_curr_last = t.T_last_curr.linear().transpose();
  const Eigen::Vector3d ray_C = T_C_B.linear() * (R_curr_last * (rig_.T_B_C.linear() * ray_Clast));
  return rig_.left.project(ray_C);
}

Eigen::Matrix2d Tracker::predicted_covariance(const TrackState& t, double sigma_t, double sigma_r) const {
  const double s2 = options_.pixel_sigma * options_.pixel_sigma;
  Eigen::Matrix2d S = s2 * Eigen::Matrix2d::Identity();
  if (!t.has_point) return S;
  const core::Isometry3 T_curr_last = t.T_last_curr.inverse();
  const Eigen::Vector3d p_B = T_curr_last * t.point_B;
  Eigen::Matrix3d Sigma_B = T_curr_last.linear() * t.cov_B * T_curr_last.linear().transpose();
  // Odometry uncertainty accumulated over the frames since the last observation (random walk).
  const double k = std::max(1, t.frames_since_last);
  const double st2 = k * sigma_t * sigma_t;
  const double sr2 = k * sigma_r * sigma_r;
  Sigma_B += st2 * Eigen::Matrix3d::Identity() +
             sr2 * (p_B.squaredNorm() * Eigen::Matrix3d::Identity() - p_B * p_B.transpose());
  const Eigen::Matrix3d R_CB = rig_.T_B_C.linear().transpose();
  const Eigen::Vector3d p_C = rig_.T_B_C.inverse() * p_B;
  if (!(p_C.z() > 1e-6)) return S;
  const Eigen::Matrix3d Sigma_C = R_CB * Sigma_B * R_CB.transpose();
  const double fx = rig_.left.fx, fy = rig_.left.fy, X = p_C.x(), Y = p_C.y(), Z = p_C.z();
  Eigen::Matrix<double, 2, 3> J;  // ∂(u, v)/∂p_C of the pinhole projection
  J << fx / Z, 0, -fx * X / (Z * Z), 0, fy / Z, -fy * Y / (Z * Z);
  S += J * Sigma_C * J.transpose();
  return S;
}

std::optional<double> Tracker::anchor_chi2(const TrackState& t, double u, double v, double d, double sigma_t,
                                          double sigma_r) const {
  if (!t.has_anchor) return std::nullopt;
  const double fx = rig_.left.fx, fy = rig_.left.fy, b = rig_.baseline;
  // ∂(u, v, d)/∂p_C of the rectified rig at p.
  const auto J_uvd = [&](const Eigen::Vector3d& p) {
    const double X = p.x(), Y = p.y(), Z = p.z();
    Eigen::Matrix3d J;
    J << fx / Z, 0, -fx * X / (Z * Z),  //
        0, fy / Z, -fy * Y / (Z * Z),   //
        0, 0, -fx * b / (Z * Z);
    return J;
  };
  const core::Isometry3 T_C_B = rig_.T_B_C.inverse();
  const Eigen::Vector3d p_Ca = T_C_B * t.anchor_point_B;  // the anchor point in the anchor's camera
  const core::Isometry3 T_curr_anchor = t.T_anchor_curr.inverse();
  const Eigen::Vector3d p_B = T_curr_anchor * t.anchor_point_B;
  const Eigen::Vector3d p_C = T_C_B * p_B;
  if (!(p_C.z() > 1e-3) || !(p_Ca.z() > 1e-3)) return std::nullopt;
  const Eigen::Vector3d pred(rig_.left.cx + fx * p_C.x() / p_C.z(), rig_.left.cy + fy * p_C.y() / p_C.z(),
                             fx * b / p_C.z());
  const Eigen::Vector3d D(options_.anchor_pixel_sigma * options_.anchor_pixel_sigma,
                          options_.anchor_pixel_sigma * options_.anchor_pixel_sigma,
                          options_.anchor_disparity_sigma * options_.anchor_disparity_sigma);
  // The anchor observation's (u, v, d) noise as a point covariance in its camera, carried to the
  // current camera (it grows as the point comes closer), plus the current observation's noise and
  // the motion uncertainty since the anchor (random walk per frame, in B).
  const Eigen::Matrix3d Ja_inv = J_uvd(p_Ca).inverse();
  const Eigen::Matrix3d Sigma_Ca = Ja_inv * D.asDiagonal() * Ja_inv.transpose();
  const Eigen::Matrix3d R_CB = T_C_B.linear();
  const Eigen::Matrix3d R_c_a = R_CB * T_curr_anchor.linear() * rig_.T_B_C.linear();
  const double k = std::max(1, t.anchor_frames);
  const Eigen::Matrix3d Sigma_B =
      k * sigma_t * sigma_t * Eigen::Matrix3d::Identity() +
      k * sigma_r * sigma_r * (p_B.squaredNorm() * Eigen::Matrix3d::Identity() - p_B * p_B.transpose());
  const Eigen::Matrix3d Jc = J_uvd(p_C);
  Eigen::Matrix3d S = Jc * (R_c_a * Sigma_Ca * R_c_a.transpose() + R_CB * Sigma_B * R_CB.transpose()) * Jc.transpose();
  S += D.asDiagonal();
  const Eigen::Vector3d r = Eigen::Vector3d(u, v, d) - pred;
  const double c2 = r.dot(S.ldlt().solve(r));
  if (!std::isfinite(c2)) return std::nullopt;
  return c2;
}

namespace {

/// A candidate association of track `track` with feature `feature` at squared descriptor distance
/// `dist`, the track having been predicted at `predicted` (px).
struct Proposal {
  float dist;
  int track, feature;
  Eigen::Vector2d predicted;
};

/// Composes the motion of the new frame into every track's motion since its last observation and
/// since its anchor.
void advance_tracks(std::vector<TrackState>& tracks, const core::Isometry3& T_prev_curr) {
  for (auto& t : tracks) {
    t.T_last_curr = t.T_last_curr * T_prev_curr;
    ++t.frames_since_last;
    t.T_anchor_curr = t.T_anchor_curr * T_prev_curr;
    ++t.anchor_frames;
  }
}

/// Grid of the current features for the disc searches: feature indices by square cell of side `cell`
/// (px).
struct FeatureGrid {
  double cell;
  std::unordered_map<std::int64_t, std::vector<int>> cells;

  static std::int64_t key_of_cell(std::int64_t cx, std::int64_t cy) { return (cy << 32) ^ (cx & 0xffffffff); }

  FeatureGrid(const std::vector<core::Feature>& features, double cell_px) : cell(cell_px) {
    auto key = [this](double u, double v) {
      const auto cx = static_cast<std::int64_t>(std::floor(u / cell)),
                 cy = static_cast<std::int64_t>(std::floor(v / cell));
      return key_of_cell(cx, cy);
    };
    cells.reserve(features.size());
    for (int i = 0; i < static_cast<int>(features.size()); ++i)
      cells[key(features[static_cast<std::size_t>(i)].u, features[static_cast<std::size_t>(i)].v)].push_back(i);
  }
};

/// The best feature for track t (index ti) within `radius` px of its prediction `pred` that passes
/// the laplacian and scale gates, if it passes the distance gate (dmax2) and the ratio test against
/// the second best (r2max, both squared).
std::optional<Proposal> best_match_in_disc(const TrackerOptions& options, const std::vector<core::Feature>& features,
                                           const FeatureGrid& grid, const TrackState& t, int ti,
                                           const Eigen::Vector2d& pred, double radius, double r2max, double dmax2) {
  const double cell = grid.cell;
  float d1 = std::numeric_limits<float>::infinity(), d2 = d1;
  int best = -1;
  const auto cx0 = static_cast<std::int64_t>(std::floor((pred.x() - radius) / cell)),
             cx1 = static_cast<std::int64_t>(std::floor((pred.x() + radius) / cell));
  const auto cy0 = static_cast<std::int64_t>(std::floor((pred.y() - radius) / cell)),
             cy1 = static_cast<std::int64_t>(std::floor((pred.y() + radius) / cell));
  for (auto cy = cy0; cy <= cy1; ++cy)
    for (auto cx = cx0; cx <= cx1; ++cx) {
      const auto it = grid.cells.find(FeatureGrid::key_of_cell(cx, cy));
      if (it == grid.cells.end()) continue;
      for (int fi : it->second) {
        const core::Feature& f = features[static_cast<std::size_t>(fi)];
        const double du = f.u - pred.x(), dv = f.v - pred.y();
        if (du * du + dv * dv > radius * radius) continue;
        if (options.check_laplacian && f.laplacian != t.laplacian) continue;
        if (t.scale > 0 && f.scale > 0) {
          const double sr = f.scale > t.scale ? f.scale / t.scale : t.scale / f.scale;
          if (sr > options.max_scale_ratio) continue;
        }
        const float d = descriptor_distance_sq(f.descriptor, t.descriptor);
        if (d < d1) {
          d2 = d1;
          d1 = d;
          best = fi;
        } else if (d < d2) {
          d2 = d;
        }
      }
    }
  if (best < 0 || d1 > dmax2) return std::nullopt;
  if (std::isfinite(d2) && !(d1 < r2max * d2)) return std::nullopt;
  return Proposal{d1, ti, best, pred};
}

/// The proposals of every track that can be predicted, in track order (search radii in px for
/// tracks with and without a point).
std::vector<Proposal> propose_associations(const TrackerOptions& options, const std::vector<TrackState>& tracks,
                                           const std::vector<core::Feature>& features, const FeatureGrid& grid,
                                           const Tracker::Predictor& predict_fn, double radius_px,
                                           double radius_ray_px) {
  std::vector<Proposal> proposals;
  const double r2max = options.ratio * options.ratio, dmax2 = options.max_distance * options.max_distance;
  for (int ti = 0; ti < static_cast<int>(tracks.size()); ++ti) {
    const TrackState& t = tracks[static_cast<std::size_t>(ti)];
    const auto pred = predict_fn(t);
    if (!pred || !pred->allFinite()) continue;
    const double radius = t.has_point ? radius_px : radius_ray_px;
    if (auto p = best_match_in_disc(options, features, grid, t, ti, *pred, radius, r2max, dmax2))
      proposals.push_back(*p);
  }
  return proposals;
}

/// One feature per track and one track per feature: greedy by descriptor distance. Marks the
/// associated features and tracks as taken.
std::vector<Proposal> associate_greedy(std::vector<Proposal> proposals, std::vector<char>& feature_taken,
                                       std::vector<char>& track_taken) {
  std::sort(proposals.begin(), proposals.end(), [](const Proposal& a, const Proposal& b) { return a.dist < b.dist; });
  std::vector<Proposal> pairs;
  for (const auto& p : proposals) {
    if (feature_taken[static_cast<std::size_t>(p.feature)] || track_taken[static_cast<std::size_t>(p.track)]) continue;
    feature_taken[static_cast<std::size_t>(p.feature)] = 1;
    track_taken[static_cast<std::size_t>(p.track)] = 1;
    pairs.push_back(p);
  }
  return pairs;
}

/// Ego-motion consensus (§8): the associated points of the previous frame against this frame's pixels.
/// When PnP + RANSAC finds a motion within the allowed deviation from T_prev_curr (any, with
/// search.any_motion), sets the ego-motion fields of st, flags the pairs that are RANSAC outliers in
/// ransac_outlier, re-expresses every track's motion with it and returns true.
bool refine_ego_motion(const TrackerOptions& options, const core::StereoRig& rig,
                       const std::vector<core::Feature>& features, const std::vector<Proposal>& pairs,
                       const core::Isometry3& T_prev_curr, const TrackSearch& search, std::vector<TrackState>& tracks,
                       TrackStats& st, std::vector<char>& ransac_outlier) {
  const core::Isometry3 T_C_B = rig.T_B_C.inverse();
  const core::Isometry3 T_curr_prev = T_prev_curr.inverse();
  std::vector<Eigen::Vector3d> obj;
  std::vector<Eigen::Vector2d> img;
  std::vector<std::size_t> which;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const TrackState& t = tracks[static_cast<std::size_t>(pairs[i].track)];
    if (!t.has_point) continue;
    // The point in the previous robot frame: T_last_prev = T_last_curr · T_curr_prev.
    const Eigen::Vector3d p_Bprev = (t.T_last_curr * T_curr_prev).inverse() * t.point_B;
    obj.push_back(T_C_B * p_Bprev);
    const core::Feature& f = features[static_cast<std::size_t>(pairs[i].feature)];
    img.emplace_back(f.u, f.v);
    which.push_back(i);
  }
  PnpOptions po;
  po.reprojection_px = options.ego_ransac_px;
  po.min_inliers = options.ego_min_inliers;
  if (static_cast<int>(obj.size()) < options.ego_min_inliers) return false;
  auto r = solve_pnp_ransac(obj, img, rig.left, po);
  if (!r) return false;
  // T_Ccurr_Cprev → T_Bprev_Bcurr = T_B_C T_Cprev_Ccurr T_C_B.
  const core::Isometry3 T_ref = rig.T_B_C * r->T_cur_ref.inverse() * T_C_B;
  const core::Isometry3 dT = T_prev_curr.inverse() * T_ref;
  const double dang = Eigen::AngleAxisd(dT.linear()).angle();
  if (!(search.any_motion ||
        (dT.translation().norm() <= options.ego_max_deviation_m && dang <= options.ego_max_deviation_rad)))
    return false;
  st.ego_motion_refined = true;
  st.ego_inliers = r->inliers.size();
  st.ego_rms_px = r->rms_px;
  st.T_prev_curr = T_ref;
  std::vector<char> inlier(obj.size(), 0);
  for (int k : r->inliers) inlier[static_cast<std::size_t>(k)] = 1;
  for (std::size_t k = 0; k < obj.size(); ++k) ransac_outlier[which[k]] = !inlier[k];
  // Re-express every track's motion with the refined last step.
  const core::Isometry3 fix = T_curr_prev * T_ref;  // T_last_curr' = T_last_curr · T_curr_prev · T_ref
  for (auto& t : tracks) {
    t.T_last_curr = t.T_last_curr * fix;
    t.T_anchor_curr = t.T_anchor_curr * fix;
  }
  return true;
}

/// What a track keeps of its last observation f: position, appearance and stereo point.
void copy_observation(TrackState& t, const core::Feature& f) {
  t.uv = Eigen::Vector2d(f.u, f.v);
  t.scale = f.scale;
  t.laplacian = f.laplacian;
  t.descriptor = f.descriptor;
  t.has_point = f.has_point;
  t.point_B = f.point_B;
  t.cov_B = f.cov_B;
}

/// Track t takes observation f as its last one (and as its anchor when it has none or the anchor is
/// older than anchor_max_frames).
void observe(TrackState& t, const core::Feature& f, int anchor_max_frames) {
  copy_observation(t, f);
  t.T_last_curr = core::Isometry3::Identity();
  t.frames_since_last = 0;
  if (f.has_point && (!t.has_anchor || t.anchor_frames > anchor_max_frames)) {
    t.has_anchor = true;
    t.anchor_point_B = f.point_B;
    t.T_anchor_curr = core::Isometry3::Identity();
    t.anchor_frames = 0;
  }
  t.missed = 0;
  ++t.length;
}

/// A new track (id `id`) started by the unmatched feature f.
TrackState start_track(std::uint64_t id, const core::Feature& f) {
  TrackState t;
  t.id = id;
  t.length = 1;
  copy_observation(t, f);
  t.has_anchor = f.has_point;
  t.anchor_point_B = f.point_B;
  return t;
}

/// §8: one vote of track t (with a point), associated with feature f, on whether its point moved: the
/// normalized reprojection residual of the static-point hypothesis under the (refined) motion, the
/// RANSAC verdict and the anchor test; then its dynamic label from its recent votes. `predicted`: the
/// prediction the association used (taken unless the motion was refined).
void vote_dynamic(const Tracker& tracker, const core::StereoRig& rig, TrackState& t, const core::Feature& f,
                  const Eigen::Vector2d& predicted, bool ransac_outlier, bool refined, double sigma_t, double sigma_r) {
  const TrackerOptions& options = tracker.options();
  // §8: normalized reprojection residual of the static-point hypothesis under the (refined) motion.
  const auto pred = refined ? tracker.predict(t) : std::optional<Eigen::Vector2d>(predicted);
  bool violated = ransac_outlier || !pred;
  if (pred) {
    const Eigen::Vector2d r = Eigen::Vector2d(f.u, f.v) - *pred;
    const Eigen::Matrix2d S = tracker.predicted_covariance(t, sigma_t, sigma_r);
    violated = violated || r.dot(S.ldlt().solve(r)) > options.dynamic_chi2_gate;
  }
  if (options.anchor_test && f.has_point && t.has_anchor && t.anchor_frames >= options.anchor_min_frames) {
    // The observed disparity (features from other sources may leave it unset: from the point's depth).
    double d_obs = f.disparity;
    if (!(d_obs > 0)) {
      const double z_C = (rig.T_B_C.inverse() * f.point_B).z();
      d_obs = z_C > 1e-6 ? rig.left.fx * rig.baseline / z_C : 0.0;
    }
    const auto c2 = tracker.anchor_chi2(t, f.u, f.v, d_obs, sigma_t, sigma_r);
    t.last_anchor_chi2 = c2.value_or(0.0);
    violated = violated || (c2 && *c2 > options.anchor_chi2_gate);
  }
  t.votes.push_back(violated ? 1 : 0);
  while (static_cast<int>(t.votes.size()) > options.dynamic_window) t.votes.pop_front();
  int v = 0;
  for (auto x : t.votes) v += x;
  t.dynamic = v >= options.dynamic_min_votes || (options.dynamic_hold && t.dynamic);
}

}  // namespace

TrackStats Tracker::update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr) {
  return update(features, T_prev_curr, [this](const TrackState& t) { return predict(t); });
}

TrackStats Tracker::update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr,
                           const Predictor& predict_fn) {
  return update(features, T_prev_curr, predict_fn, TrackSearch{});
}

TrackStats Tracker::update(std::vector<core::Feature>& features, const core::Isometry3& T_prev_curr,
                           const Predictor& predict_fn, const TrackSearch& search) {
  TrackStats st;
  st.features = features.size();
  advance_tracks(tracks_, T_prev_curr);
  // Grid of the current features for the disc searches.
  const double radius_px = options_.search_radius_px * search.radius_scale;
  const double radius_ray_px = options_.search_radius_ray_px * search.radius_scale;
  const FeatureGrid grid(features, std::max(8.0, std::max(radius_px, radius_ray_px)));
  std::vector<Proposal> proposals =
      propose_associations(options_, tracks_, features, grid, predict_fn, radius_px, radius_ray_px);
  // One feature per track and one track per feature: greedy by descriptor distance.
  std::vector<char> feature_taken(features.size(), 0), track_taken(tracks_.size(), 0);
  const std::vector<Proposal> pairs = associate_greedy(std::move(proposals), feature_taken, track_taken);

  // Ego-motion consensus (§8), then the residuals against the refined motion if it was accepted.
  st.T_prev_curr = T_prev_curr;
  std::vector<char> ransac_outlier(pairs.size(), 0);
  double sigma_t = options_.motion_sigma_m, sigma_r = options_.motion_sigma_rad;
  if (options_.ego_motion_ransac &&
      refine_ego_motion(options_, rig_, features, pairs, T_prev_curr, search, tracks_, st, ransac_outlier)) {
    sigma_t = options_.refined_motion_sigma_m;
    sigma_r = options_.refined_motion_sigma_rad;
  }

  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Proposal& p = pairs[i];
    TrackState& t = tracks_[static_cast<std::size_t>(p.track)];
    core::Feature& f = features[static_cast<std::size_t>(p.feature)];
    if (options_.dynamic_enabled && t.has_point)
      vote_dynamic(*this, rig_, t, f, p.predicted, ransac_outlier[i] != 0, st.ego_motion_refined, sigma_t, sigma_r);
    observe(t, f, options_.anchor_max_frames);
    f.track_id = t.id;
    f.track_length = t.length;
    f.dynamic = t.dynamic;
    ++st.continued;
    if (t.dynamic) ++st.dynamic;
  }
  // Unobserved tracks age out; unmatched features start tracks.
  std::vector<TrackState> kept;
  kept.reserve(tracks_.size() + features.size());
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    TrackState& t = tracks_[i];
    if (!track_taken[i] && ++t.missed > options_.max_missed_frames) {
      ++st.dropped;
      continue;
    }
    kept.push_back(std::move(t));
  }
  for (std::size_t i = 0; i < features.size(); ++i) {
    if (feature_taken[i]) continue;
    core::Feature& f = features[i];
    TrackState t = start_track(next_id_++, f);
    f.track_id = t.id;
    f.track_length = 1;
    f.dynamic = false;
    kept.push_back(std::move(t));
    ++st.started;
  }
  tracks_ = std::move(kept);
  return st;
}

}  // namespace dvslam::vision
