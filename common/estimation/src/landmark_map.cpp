#include "dvslam/estimation/landmark_map.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <iterator>

namespace dvslam::estimation {

void LandmarkMap::clear_tracks() {
  alias_.clear();
  alias_seen_.clear();
  pending_.clear();
}

void LandmarkMap::classify(const SlamFilter& filter, const std::vector<const core::Feature*>& usable, std::vector<Candidate>& known,
                           std::vector<Candidate>& fresh, const PipelineCounters& counters) {
  for (const core::Feature* feat : usable) {
    const std::uint64_t id = landmark_of(feat->track_id);
    const bool loop = id != feat->track_id;
    if (loop) alias_seen_[feat->track_id] = counters.frames;
    if (filter.has_landmark(id)) {
      known.push_back({feat, id, true, loop, false});
      continue;
    }
    if (archive_.count(id)) {  // brought back only if it is among the observations used (below)
      // A place match is a loop closure: reinserted. Its own track returning restarts it (by default).
      if (loop || opt_.same_track_return == LandmarkMapOptions::SameTrackReturn::kReinsert) {
        known.push_back({feat, id, true, loop, true});
      } else {
        fresh.push_back({feat, id, false, false, true});  // restarted from this observation
      }
      continue;
    }
    if (loop) continue;  // aliased to a landmark this filter does not have
    auto& seen = pending_[feat->track_id];
    seen = std::max<std::uint32_t>(seen + 1, feat->track_length);
    if (seen >= opt_.min_track_length) fresh.push_back({feat, id, false, false, false});
  }
}

double LandmarkMap::reinsert_scale(const std::vector<Candidate>& known, const PipelineCounters& counters) {
  double scale = 1.0;  // reinsert_intersection: the landmarks coming back in this frame and the recent ones
  if (opt_.reinsert_intersection) {
    std::size_t n = 0;
    for (std::size_t k = 0; k < known.size() && k < opt_.max_observations; ++k) n += known[k].archived;
    while (!recent_returns_.empty() && recent_returns_.front().first + opt_.reinsert_window_frames <= counters.frames)
      recent_returns_.pop_front();
    std::size_t earlier = 0;
    for (const auto& [frame, count] : recent_returns_) earlier += count;
    if (n > 0) recent_returns_.emplace_back(counters.frames, n);
    scale = std::max<double>(1.0, static_cast<double>(n + earlier));
  }
  return scale;
}

std::vector<LandmarkMap::Selected> LandmarkMap::select(SlamFilter& filter, const core::FeatureFrame& f,
                                                       const std::vector<const core::Feature*>& usable, std::size_t& candidates,
                                                       PipelineCounters& counters) {
  std::vector<Candidate> known, fresh;
  classify(filter, usable, known, fresh, counters);
  candidates = known.size() + fresh.size();
  // Known landmarks first (they correct the pose), loop closures before the rest; then new landmarks
  // from the longest tracks.
  std::stable_sort(known.begin(), known.end(), [](const Candidate& a, const Candidate& b) {
    if (a.loop != b.loop) return a.loop;
    return a.feat->track_length > b.feat->track_length;
  });
  std::stable_sort(fresh.begin(), fresh.end(), [](const Candidate& a, const Candidate& b) {
    if (a.feat->track_length != b.feat->track_length) return a.feat->track_length > b.feat->track_length;
    return a.feat->response > b.feat->response;
  });
  std::vector<Selected> out;
  // Archived landmarks come back into the filter only when they are observed: reactivating every
  // archived landmark a frame sees (also beyond max_observations) filled the window with landmarks
  // that were then not updated but counted as seen, and the EKF's state grew to 4x the window on the
  // demo's second lap (647 landmarks, 100-300 ms per frame).
  const double scale = reinsert_scale(known, counters);
  for (const auto& c : known) {
    if (out.size() >= opt_.max_observations) break;
    if (c.archived && !filter.has_landmark(c.id) && !reactivate(filter, c.id, scale, counters)) continue;
    out.push_back({c.feat, c.id, c.loop});
  }
  std::size_t added = 0;
  for (const auto& c : fresh) {
    if (out.size() >= opt_.max_observations || added >= opt_.max_new_landmarks) break;
    if (c.archived) {
      // Its archived estimate gives way to the new initialization (the map keeps the id).
      archive_.erase(c.id);
      ++counters.restarted;
    }
    out.push_back({c.feat, c.id, c.loop});
    pending_.erase(c.feat->track_id);
    ++added;
  }
  // Forget pending tracks this frame did not continue: a track the front-end lost does not come back,
  // and one that does carries its length (track_length) anyway. Keeps the table (and checkpoints) at
  // the size of one frame instead of every short track ever seen.
  std::unordered_set<std::uint64_t> in_frame;
  in_frame.reserve(f.features.size());
  for (const auto& x : f.features) in_frame.insert(x.track_id);
  for (auto it = pending_.begin(); it != pending_.end();) it = in_frame.count(it->first) ? std::next(it) : pending_.erase(it);
  expire_aliases(counters);
  return out;
}

void LandmarkMap::prepare_update(SlamFilter& filter, const std::vector<Observation>& obs, const PipelineCounters& counters) {
  if (opt_.landmark_drift > 0 || !returned_.empty()) apply_landmark_drift(filter, obs, counters);
  returned_.clear();
}

void LandmarkMap::apply_landmark_drift(SlamFilter& filter, const std::vector<Observation>& obs, const PipelineCounters& counters) {
  const double th = filter.pose().theta, c = std::cos(th), s = std::sin(th);
  Eigen::Matrix3d Rz;
  Rz << c, -s, 0, s, c, 0, 0, 0, 1;
  for (const auto& o : obs) {
    if (o.R.rows() != 3) continue;  // stereo points (XYZ landmarks) only
    if (returned_.count(o.landmark_id)) {
      if (opt_.reinsert_inflation > 0)
        filter.add_landmark_noise(o.landmark_id, opt_.reinsert_inflation * (Rz * o.R * Rz.transpose()));
      continue;
    }
    if (!(opt_.landmark_drift > 0)) continue;
    const auto it = last_seen_.find(o.landmark_id);
    if (it == last_seen_.end() || !filter.has_landmark(o.landmark_id)) continue;
    const double frames = static_cast<double>(counters.frames - it->second);
    if (!(frames > 0)) continue;
    filter.add_landmark_noise(o.landmark_id, opt_.landmark_drift * frames * (Rz * o.R * Rz.transpose()));
  }
}

bool LandmarkMap::reactivate(SlamFilter& filter, std::uint64_t id, double scale, PipelineCounters& counters) {
  auto it = archive_.find(id);
  if (it == archive_.end()) return false;
  LandmarkEstimate est = it->second;
  est.covariance *= scale;
  if (!filter.insert_landmark(est)) return false;
  archive_.erase(it);
  last_seen_[id] = counters.frames;
  returned_.insert(id);
  ++counters.reactivated;
  return true;
}

void LandmarkMap::manage_window(SlamFilter& filter, const UpdateReport& report, PipelineCounters& counters) {
  for (auto id : report.associated_ids)
    if (id != 0) last_seen_[id] = counters.frames;
  if (opt_.max_active_landmarks == 0 || !filter.supports_archiving()) return;
  if (filter.num_landmarks() <= opt_.max_active_landmarks) return;
  // The least recently observed landmarks not seen for archive_unseen_frames leave first, down to 80 %
  // of the bound (so this O(n²) step runs rarely).
  // Above 1.5x the bound the rule gives way: the least recently observed of those this frame did not
  // observe leave too (a loop closure can bring back more landmarks than leave in 10 frames).
  const bool hard = filter.num_landmarks() > opt_.max_active_landmarks * 3 / 2;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> candidates;  // (last seen, id)
  for (auto id : filter.landmark_ids()) {
    const std::uint64_t seen = last_seen_.count(id) ? last_seen_[id] : 0;
    if (counters.frames >= seen + opt_.archive_unseen_frames || (hard && seen < counters.frames)) candidates.emplace_back(seen, id);
  }
  std::sort(candidates.begin(), candidates.end());
  const std::size_t target = opt_.max_active_landmarks * 4 / 5;
  std::vector<std::uint64_t> out;
  std::vector<LandmarkEstimate> archived;
  for (const auto& [seen, id] : candidates) {
    if (filter.num_landmarks() - out.size() <= target) break;
    if (auto est = filter.landmark(id)) {
      archived.push_back(*est);
      out.push_back(id);
    }
  }
  const std::size_t removed = filter.remove_landmarks(out);
  for (auto id : out) last_seen_.erase(id);
  for (const auto& est : archived)
    if (!filter.has_landmark(est.id)) archive(est, counters);
  counters.archived += removed;
}

void LandmarkMap::archive(const LandmarkEstimate& est, PipelineCounters& counters) {
  if (opt_.merge_radius_m > 0 && est.kind == LandmarkKind::kPoint3 && est.mean.size() == 3) {
    const Eigen::Vector3d p = est.mean.head<3>();
    const Eigen::Matrix3d P = est.covariance.topLeftCorner<3, 3>();
    const double r2 = opt_.merge_radius_m * opt_.merge_radius_m;
    auto best = archive_.end();
    double best_d2 = opt_.merge_chi2;
    for (auto it = archive_.begin(); it != archive_.end(); ++it) {
      const LandmarkEstimate& a = it->second;
      if (a.kind != LandmarkKind::kPoint3 || a.mean.size() != 3) continue;
      const Eigen::Vector3d d = a.mean.head<3>() - p;
      if (d.squaredNorm() > r2) continue;
      const Eigen::Matrix3d S = P + a.covariance.topLeftCorner<3, 3>();
      Eigen::LLT<Eigen::Matrix3d> llt(S);
      if (llt.info() != Eigen::Success) continue;
      const double d2 = d.dot(llt.solve(d));
      if (d2 < best_d2) {
        best_d2 = d2;
        best = it;
      }
    }
    if (best != archive_.end()) {
      const LandmarkEstimate& a = best->second;
      LandmarkEstimate fused = est.covariance.trace() < a.covariance.trace() ? est : a;
      fused.id = std::min(est.id, a.id);
      fused.observations = est.observations + a.observations;
      fused.active = false;
      const std::uint64_t gone = fused.id == est.id ? a.id : est.id;
      archive_.erase(best);
      archive_[fused.id] = fused;
      for (auto& [track, target] : alias_)
        if (target == gone) target = fused.id;
      ++counters.merged;
      return;
    }
  }
  if (est.observations < opt_.archive_min_observations) {
    // Culled: aliases to it are forgotten, so their tracks may start landmarks of their own.
    for (auto it = alias_.begin(); it != alias_.end();) {
      if (it->second == est.id) {
        alias_seen_.erase(it->first);
        it = alias_.erase(it);
      } else {
        ++it;
      }
    }
    ++counters.culled;
    return;
  }
  archive_[est.id] = est;
}

void LandmarkMap::expire_aliases(PipelineCounters& counters) {
  for (auto it = alias_seen_.begin(); it != alias_seen_.end();) {
    if (counters.frames > it->second + opt_.alias_unseen_frames) {
      alias_.erase(it->first);
      it = alias_seen_.erase(it);
      ++counters.aliases_expired;
    } else {
      ++it;
    }
  }
}

void LandmarkMap::offer_descriptors(const SlamFilter& filter, const core::FeatureFrame& f) {
  for (const auto& feat : f.features) {  // a descriptor of every landmark this frame updated or created
    const auto id = landmark_of(feat.track_id);
    if (feat.track_id != 0 && filter.has_landmark(id)) descriptors_.offer(id, feat.descriptor);
  }
}

std::size_t LandmarkMap::add_place_match(const SlamFilter& filter, const core::PlaceMatch& match, PipelineCounters& counters) {
  ++counters.place_matches;
  std::size_t added = 0;
  for (const auto& c : match.correspondences) {
    if (c.track_id == 0 || c.track_id == c.landmark_id) continue;
    // Chains collapse: the old landmark may itself be an alias of an older one.
    const std::uint64_t target = landmark_of(c.landmark_id);
    if (!filter.has_landmark(target) && !archive_.count(target)) continue;
    auto [it, inserted] = alias_.emplace(c.track_id, target);
    alias_seen_[c.track_id] = counters.frames;
    if (!inserted) {
      if (it->second == target) continue;
      it->second = target;
    }
    pending_.erase(c.track_id);
    ++added;
  }
  counters.aliases += added;
  return added;
}

std::vector<LandmarkEstimate> LandmarkMap::map(const SlamFilter& filter) const {
  auto out = filter.landmarks();
  for (const auto& [id, est] : archive_) out.push_back(est);
  return out;
}

std::uint64_t LandmarkMap::landmark_of(std::uint64_t track_id) const {
  auto it = alias_.find(track_id);
  return it == alias_.end() ? track_id : it->second;
}

LandmarkMap::State LandmarkMap::state() const {
  State s;
  s.aliases.assign(alias_.begin(), alias_.end());
  s.pending_tracks.assign(pending_.begin(), pending_.end());
  for (const auto& [id, est] : archive_) s.archive.push_back(est);
  s.last_seen.assign(last_seen_.begin(), last_seen_.end());
  std::sort(s.last_seen.begin(), s.last_seen.end());
  return s;
}

void LandmarkMap::restore(const State& s, std::uint64_t frames) {
  alias_ = {s.aliases.begin(), s.aliases.end()};
  alias_seen_.clear();
  for (const auto& [track, target] : s.aliases) alias_seen_[track] = frames;
  pending_ = {s.pending_tracks.begin(), s.pending_tracks.end()};
  archive_.clear();
  for (const auto& est : s.archive) archive_[est.id] = est;
  last_seen_ = {s.last_seen.begin(), s.last_seen.end()};
  descriptors_.clear();  // a checkpoint brings them in its own section
}

}  // namespace dvslam::estimation
