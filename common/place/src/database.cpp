#include "dvslam/place/database.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "dvslam/persist/file.hpp"
#include "packing.hpp"
#include "place.pb.h"

namespace dvslam::place {

PlaceDatabase::PlaceDatabase(std::shared_ptr<const Vocabulary> vocabulary, PlaceDatabaseOptions options)
    : vocabulary_(std::move(vocabulary)), options_(std::move(options)) {
  if (!vocabulary_) throw std::invalid_argument("PlaceDatabase: null vocabulary");
  if (options_.direct_index_level < 0 || options_.direct_index_level > vocabulary_->levels())
    throw std::invalid_argument("PlaceDatabase: direct_index_level " + std::to_string(options_.direct_index_level) +
                                " outside the vocabulary's levels [0, " + std::to_string(vocabulary_->levels()) + "]");
  index_level_ = options_.direct_index_level;
  inverted_.resize(vocabulary_->num_words());
}

double PlaceDatabase::path_length_at(const std::optional<core::Pose2>& T_W_B) const {
  if (entries_.empty()) return 0.0;
  const Entry& last = entries_.back();
  if (T_W_B && last.pose) return last.path_length + std::hypot(T_W_B->x - last.pose->x, T_W_B->y - last.pose->y);
  return last.path_length;
}

void PlaceDatabase::insert(Entry e) {
  const auto id = static_cast<std::uint32_t>(entries_.size());
  for (const auto& [w, weight] : e.bow.entries) inverted_[w].emplace_back(id, weight);
  e.index = DirectIndex(e.nodes);
  e.seq = candidates_++;
  entries_.push_back(std::move(e));
  reference_.reset();  // the newest keyframe is the normalization reference again
}

bool PlaceDatabase::skip_keyframe(const core::FeatureFrame& frame) {
  if (last_query_valid_ && last_query_frame_ == frame.frame_index && last_query_stamp_ns_ == frame.header.stamp_ns) {
    if (last_query_bow_.empty()) return false;
    reference_ = last_query_bow_;
  } else {
    query_features_.assign(frame);
    if (query_features_.size() == 0) return false;
    BowVector v = vocabulary_->transform(query_features_.descriptors, nullptr, index_level_, &query_nodes_);
    if (v.empty()) return false;
    reference_ = std::move(v);
  }
  ++skipped_;
  ++candidates_;
  return true;
}

core::Result<std::size_t> PlaceDatabase::add_keyframe(const core::FeatureFrame& frame,
                                                      const std::optional<core::Pose2>& T_W_B,
                                                      const std::vector<std::uint64_t>& landmark_ids) {
  if (!landmark_ids.empty() && landmark_ids.size() != frame.features.size())
    return core::make_error("size_mismatch", "landmark_ids has " + std::to_string(landmark_ids.size()) +
                                                 " entries for " + std::to_string(frame.features.size()) + " features");
  Entry e;
  e.features = FeatureSet::from_frame(frame, landmark_ids);
  if (e.features.size() == 0)
    return core::make_error("no_features", "frame " + std::to_string(frame.frame_index) + " has no usable features");
  e.frame_index = frame.frame_index;
  e.stamp_ns = frame.header.stamp_ns;
  e.camera_id = frame.camera_id;
  e.pose = T_W_B;
  e.path_length = path_length_at(T_W_B);
  e.bow = vocabulary_->transform(e.features.descriptors, &e.words, index_level_, &e.nodes);
  insert(std::move(e));
  return entries_.size() - 1;
}

std::size_t PlaceDatabase::memory_bytes() const {
  auto cap = [](const auto& v) { return v.capacity() * sizeof(typename std::decay_t<decltype(v)>::value_type); };
  std::size_t b = cap(entries_) + cap(inverted_);
  for (const auto& w : inverted_) b += cap(w);
  for (const Entry& e : entries_) {
    const FeatureSet& f = e.features;
    b += cap(f.descriptors) + cap(f.pixels) + cap(f.laplacian) + cap(f.has_point) + cap(f.points_B) + cap(f.cov_B) +
         cap(f.track_ids) + cap(f.landmark_ids) + cap(f.source_index) + cap(e.words) + cap(e.nodes) + cap(e.bow.entries) +
         e.nodes.size() * (sizeof(NodeId) + sizeof(std::uint32_t)) + e.camera_id.capacity();
  }
  return b;
}

std::vector<PlaceCandidate> PlaceDatabase::score_top_k(const BowVector& v, std::size_t k) const {
  acc_.assign(entries_.size(), 0.0);
  std::vector<std::uint32_t> touched;
  for (const auto& [w, qw] : v.entries) {
    for (const auto& [id, ew] : inverted_[w]) {
      if (acc_[id] == 0.0) touched.push_back(id);
      // -½ Σ_common (|q - e| - q - e): every term is < 0, so a touched entry never returns to 0.
      acc_[id] += std::abs(static_cast<double>(qw) - ew) - qw - ew;
    }
  }
  std::vector<PlaceCandidate> out;
  out.reserve(touched.size());
  for (std::uint32_t id : touched) {
    const double s = -0.5 * acc_[id];
    out.push_back(PlaceCandidate{id, entries_[id].frame_index, s, s});
  }
  const std::size_t m = std::min(k, out.size());
  std::partial_sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m), out.end(),
                    [](const PlaceCandidate& a, const PlaceCandidate& b) {
                      return a.score != b.score ? a.score > b.score : a.entry < b.entry;
                    });
  out.resize(m);
  return out;
}

std::vector<PlaceCandidate> PlaceDatabase::score_top_k_brute_force(const BowVector& v, std::size_t k) const {
  std::vector<PlaceCandidate> out;
  for (std::size_t id = 0; id < entries_.size(); ++id) {
    const double s = score_l1(v, entries_[id].bow);
    if (s > 0) out.push_back(PlaceCandidate{id, entries_[id].frame_index, s, s});
  }
  const std::size_t m = std::min(k, out.size());
  std::partial_sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m), out.end(),
                    [](const PlaceCandidate& a, const PlaceCandidate& b) {
                      return a.score != b.score ? a.score > b.score : a.entry < b.entry;
                    });
  out.resize(m);
  return out;
}

std::optional<core::PlaceMatch> PlaceDatabase::query(const core::FeatureFrame& frame,
                                                     const std::optional<core::Pose2>& T_W_B) {
  return query_detailed(frame, T_W_B).match;
}

namespace {
/// Islands of neighbouring keyframes (entries at most `island_gap` apart): the first and last entry of
/// the one with the largest summed score (ties: the larger best score).
std::pair<std::size_t, std::size_t> best_island(std::vector<PlaceCandidate> by_entry, std::size_t island_gap) {
  std::sort(by_entry.begin(), by_entry.end(), [](const auto& a, const auto& b) { return a.entry < b.entry; });
  std::size_t best_first = 0, best_last = 0;
  double best_sum = -1, best_top = -1;
  for (std::size_t i = 0; i < by_entry.size();) {
    std::size_t j = i;
    double sum = by_entry[i].score, top = by_entry[i].score;
    while (j + 1 < by_entry.size() && by_entry[j + 1].entry - by_entry[j].entry <= island_gap) {
      ++j;
      sum += by_entry[j].score;
      top = std::max(top, by_entry[j].score);
    }
    if (sum > best_sum || (sum == best_sum && top > best_top)) {
      best_sum = sum;
      best_top = top;
      best_first = by_entry[i].entry;
      best_last = by_entry[j].entry;
    }
    i = j + 1;
  }
  return {best_first, best_last};
}
}  // namespace

QueryResult PlaceDatabase::query_detailed(const core::FeatureFrame& frame, const std::optional<core::Pose2>& T_W_B) {
  ++queries_;
  last_query_valid_ = false;
  QueryResult r;
  using Clock = std::chrono::steady_clock;
  auto t_stage = Clock::now();
  auto lap = [&t_stage](double& into) {
    const auto now = Clock::now();
    into += std::chrono::duration<double, std::milli>(now - t_stage).count();
    t_stage = now;
  };
  query_features_.assign(frame);
  const FeatureSet& q = query_features_;
  lap(r.quantize_ms);
  auto fail = [&](const char* outcome) {
    consistency_ = {};
    r.outcome = outcome;
    lap(r.score_ms);
    return r;
  };
  if (q.size() == 0) return fail("no_features");
  if (entries_.empty()) return fail("empty_database");
  std::vector<NodeId>& nodes = query_nodes_;
  const BowVector v = vocabulary_->transform(q.descriptors, nullptr, index_level_, &nodes);
  lap(r.quantize_ms);
  last_query_bow_ = v;
  last_query_frame_ = frame.frame_index;
  last_query_stamp_ns_ = frame.header.stamp_ns;
  last_query_valid_ = true;
  if (v.empty()) return fail("uninformative");
  r.previous_score = score_l1(v, reference_ ? *reference_ : entries_.back().bow);
  const bool normalize = options_.normalization == PlaceDatabaseOptions::Normalization::kPrevious;
  if (normalize && r.previous_score < options_.min_previous_score) return fail("uninformative");

  // Gaps (§9): a candidate must be old enough in keyframes, in time and, optionally, in travelled distance.
  const std::size_t N = entries_.size();
  const double path_q = path_length_at(T_W_B);
  const auto min_gap_ns = static_cast<core::TimeNs>(options_.min_time_gap_s * 1e9);
  auto eligible = [&](std::size_t id) {
    const Entry& e = entries_[id];
    if (candidates_ - e.seq < static_cast<std::uint64_t>(options_.min_keyframe_gap)) return false;
    if (frame.header.stamp_ns - e.stamp_ns < min_gap_ns) return false;
    if (options_.min_travel_m > 0 && path_q - e.path_length < options_.min_travel_m) return false;
    return true;
  };
  std::vector<PlaceCandidate> all = score_top_k(v, N);
  for (const auto& c : all) {
    if (!eligible(c.entry) || c.score < options_.min_score) continue;
    PlaceCandidate k = c;
    k.normalized = normalize ? c.score / r.previous_score : c.score;
    if (k.normalized < options_.min_normalized_score) continue;
    r.candidates.push_back(k);
    if (static_cast<int>(r.candidates.size()) >= options_.max_candidates) break;
  }
  if (r.candidates.empty()) return fail("no_candidate");

  const auto [best_first, best_last] = best_island(r.candidates, static_cast<std::size_t>(options_.island_gap));
  r.island_first = best_first;
  r.island_last = best_last;

  // Temporal consistency: this island must agree with the previous query's best island.
  const auto gap = static_cast<std::size_t>(options_.consistency_gap);
  const bool agrees =
      consistency_.valid && best_first <= consistency_.last + gap && consistency_.first <= best_last + gap;
  consistency_.count = agrees ? consistency_.count + 1 : 1;
  consistency_.valid = true;
  consistency_.first = best_first;
  consistency_.last = best_last;
  r.consistency = consistency_.count;
  lap(r.score_ms);
  if (consistency_.count < options_.temporal_consistency) {
    r.outcome = "inconsistent";
    return r;
  }

  // Geometric verification of the island's best keyframes, best first.
  int tried = 0;
  for (const auto& c : r.candidates) {
    if (c.entry < best_first || c.entry > best_last) continue;
    if (tried++ >= options_.verify_candidates) break;
    const Entry& kf = entries_[c.entry];
    const auto matches = match_features(q, nodes, kf.features, kf.index, options_.verification);
    VerificationResult ver = verify_matches(q, kf.features, matches, options_.verification);
    if (ver.ok) {
      const core::Pose2 rel = core::to_pose2(ver.T_kf_query);
      if ((options_.max_match_distance_m > 0 && std::hypot(rel.x, rel.y) > options_.max_match_distance_m) ||
          (options_.max_match_yaw_rad > 0 && std::abs(rel.theta) > options_.max_match_yaw_rad)) {
        ver.ok = false;
        ver.reason = "too_far";
      }
    }
    if (ver.ok) {
      r.match = make_match(frame, q, kf, c.score, ver);
      r.verifications.push_back(std::move(ver));
      r.outcome = "match";
      lap(r.verify_ms);
      return r;
    }
    r.verifications.push_back(std::move(ver));
  }
  r.outcome = "verification_failed";
  lap(r.verify_ms);
  return r;
}

core::PlaceMatch PlaceDatabase::make_match(const core::FeatureFrame& frame, const FeatureSet& q, const Entry& kf,
                                           double score, const VerificationResult& v) const {
  core::PlaceMatch m;
  m.header = frame.header;
  m.query_frame_index = frame.frame_index;
  m.keyframe_index = kf.frame_index;
  m.keyframe_stamp_ns = kf.stamp_ns;
  m.score = score;
  m.inliers = static_cast<std::uint32_t>(v.inliers.size());
  m.T_kf_query = v.T_kf_query;
  const core::Isometry3 T_query_kf = v.T_kf_query.inverse();
  for (const auto& in : v.inliers) {
    core::Correspondence c;
    c.feature_index = q.source_index[in.q];
    c.track_id = q.track_ids[in.q];
    c.landmark_id = kf.features.landmark_ids[in.k];
    c.old_point = kf.features.points_B[in.k];
    // A monocular query has no point of its own: report the keyframe point moved into the query frame.
    c.query_point = q.has_point[in.q] ? q.points_B[in.q] : Eigen::Vector3d(T_query_kf * c.old_point);
    m.correspondences.push_back(c);
  }
  return m;
}

// ---- persistence ----

void PlaceDatabase::entry_to_pb(std::size_t entry, pb::Keyframe& k) const {
  const Entry& e = entries_.at(entry);
  const FeatureSet& f = e.features;
  const std::size_t n = f.size();
  k.set_frame_index(e.frame_index);
  k.set_stamp_ns(e.stamp_ns);
  k.set_camera_id(e.camera_id);
  k.set_has_pose(e.pose.has_value());
  if (e.pose) {
    k.set_pose_x(e.pose->x);
    k.set_pose_y(e.pose->y);
    k.set_pose_theta(e.pose->theta);
  }
  k.set_path_length(e.path_length);
  k.set_fx(f.fx);
  k.set_fy(f.fy);
  k.set_cx(f.cx);
  k.set_cy(f.cy);
  k.set_baseline(f.baseline);
  k.set_t_b_c(detail::pack(f.T_B_C.matrix().data(), 16));
  k.set_num_features(static_cast<std::uint32_t>(n));
  k.set_descriptors(detail::pack(f.descriptors));
  k.set_pixels(detail::pack(f.pixels));
  k.set_laplacian(detail::pack(f.laplacian));
  k.set_has_point(detail::pack(f.has_point));
  std::vector<double> pts, cov;
  pts.reserve(3 * n);
  cov.reserve(6 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& p = f.points_B[i];
    const auto& C = f.cov_B[i];
    pts.insert(pts.end(), {p.x(), p.y(), p.z()});
    cov.insert(cov.end(), {C(0, 0), C(0, 1), C(0, 2), C(1, 1), C(1, 2), C(2, 2)});
  }
  k.set_points_b(detail::pack(pts));
  k.set_cov_b(detail::pack(cov));
  k.set_track_ids(detail::pack(f.track_ids));
  k.set_landmark_ids(detail::pack(f.landmark_ids));
  k.set_word_ids(detail::pack(e.words));
  k.set_node_ids(detail::pack(e.nodes));
}

core::Status PlaceDatabase::insert_from_pb(const pb::Keyframe& k, std::uint32_t saved_level, const std::string& what) {
  auto bad = [&](const std::string& why) { return core::make_error("invalid", what + ": " + why); };
  const std::size_t n = k.num_features();
  Entry e;
  e.frame_index = k.frame_index();
  e.stamp_ns = k.stamp_ns();
  e.camera_id = k.camera_id();
  if (k.has_pose()) e.pose = core::Pose2{k.pose_x(), k.pose_y(), k.pose_theta()};
  e.path_length = k.path_length();
  if (e.pose && !(std::isfinite(e.pose->x) && std::isfinite(e.pose->y) && std::isfinite(e.pose->theta)))
    return bad("non-finite pose");
  if (!std::isfinite(e.path_length)) return bad("non-finite path length");
  FeatureSet& f = e.features;
  f.fx = k.fx();
  f.fy = k.fy();
  f.cx = k.cx();
  f.cy = k.cy();
  f.baseline = k.baseline();
  std::vector<double> T, pts, cov;
  if (!detail::unpack(k.t_b_c(), 16, T)) return bad("T_B_C has the wrong size");
  f.T_B_C.matrix() = Eigen::Map<const Eigen::Matrix4d>(T.data());
  if (!detail::unpack(k.descriptors(), n, f.descriptors) || !detail::unpack(k.pixels(), n, f.pixels) ||
      !detail::unpack(k.laplacian(), n, f.laplacian) || !detail::unpack(k.has_point(), n, f.has_point) ||
      !detail::unpack(k.points_b(), 3 * n, pts) || !detail::unpack(k.cov_b(), 6 * n, cov) ||
      !detail::unpack(k.track_ids(), n, f.track_ids) || !detail::unpack(k.landmark_ids(), n, f.landmark_ids) ||
      !detail::unpack(k.word_ids(), n, e.words) || !detail::unpack(k.node_ids(), n, e.nodes))
    return bad("a feature array does not have " + std::to_string(n) + " elements");
  f.points_B.resize(n);
  f.cov_B.resize(n);
  f.source_index.resize(n);
  std::iota(f.source_index.begin(), f.source_index.end(), 0u);
  const bool same_level = saved_level == static_cast<std::uint32_t>(index_level_);
  for (std::size_t j = 0; j < n; ++j) {
    f.points_B[j] = Eigen::Vector3d(pts[3 * j], pts[3 * j + 1], pts[3 * j + 2]);
    const double* c = &cov[6 * j];
    f.cov_B[j] << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
    if (e.words[j] >= vocabulary_->num_words()) return bad("word id out of range");
    if (!f.points_B[j].allFinite() || !f.cov_B[j].allFinite() || !f.pixels[j].allFinite() ||
        !std::all_of(f.descriptors[j].begin(), f.descriptors[j].end(), [](float x) { return std::isfinite(x); }))
      return bad("feature " + std::to_string(j) + " has a non-finite value");
    if (same_level && (e.nodes[j] >= vocabulary_->num_nodes())) return bad("node id out of range");
  }
  if (!same_level) {  // saved with another direct-index level: re-derive the nodes
    for (std::size_t j = 0; j < n; ++j) vocabulary_->quantize(f.descriptors[j], index_level_, &e.nodes[j]);
  }
  e.bow = vocabulary_->bow_from_words(e.words);
  insert(std::move(e));
  return core::Ok{};
}

void PlaceDatabase::consistency_to_pb(pb::ConsistencyState& c) const {
  c.set_valid(consistency_.valid);
  c.set_island_first(consistency_.first);
  c.set_island_last(consistency_.last);
  c.set_count(static_cast<std::uint32_t>(consistency_.count));
}

core::Status PlaceDatabase::consistency_from_pb(const pb::ConsistencyState& c, std::uint64_t queries,
                                                const std::string& what) {
  if (c.valid() && (c.island_first() > c.island_last() || c.island_last() >= entries_.size()))
    return core::make_error("invalid", what + ": consistency state refers to missing keyframes");
  if (c.count() > 1000000u) return core::make_error("invalid", what + ": implausible consistency count");
  consistency_.valid = c.valid();
  consistency_.first = c.island_first();
  consistency_.last = c.island_last();
  consistency_.count = static_cast<int>(c.count());
  queries_ = queries;
  return core::Ok{};
}

core::Status PlaceDatabase::save(const std::string& path) const {
  pb::PlaceDatabase m;
  m.set_vocabulary_fingerprint(vocabulary_->fingerprint());
  m.set_direct_index_level(static_cast<std::uint32_t>(index_level_));
  for (std::size_t i = 0; i < entries_.size(); ++i) entry_to_pb(i, *m.add_keyframes());
  consistency_to_pb(*m.mutable_consistency());
  m.set_queries(queries_);
  return persist::write_message(path, kFileKind, kFileVersion, m, "dvslam-place");
}

core::Result<PlaceDatabase> PlaceDatabase::load(const std::string& path, std::shared_ptr<const Vocabulary> vocabulary,
                                                PlaceDatabaseOptions options) {
  if (!vocabulary) return core::make_error("invalid", "no vocabulary given to load " + path);
  auto msg = persist::read_message<pb::PlaceDatabase>(path, kFileKind, kFileVersion);
  if (!msg) return msg.error();
  const pb::PlaceDatabase& m = *msg;
  if (m.vocabulary_fingerprint() != vocabulary->fingerprint())
    return core::make_error("vocabulary_mismatch",
                            path + ": the database was built with another vocabulary (fingerprint " +
                                std::to_string(m.vocabulary_fingerprint()) + ", given " +
                                std::to_string(vocabulary->fingerprint()) + ")");
  PlaceDatabase db(vocabulary, std::move(options));
  for (int i = 0; i < m.keyframes_size(); ++i) {
    if (auto st = db.insert_from_pb(m.keyframes(i), m.direct_index_level(), path + ": keyframe " + std::to_string(i));
        !st)
      return st.error();
  }
  if (auto st = db.consistency_from_pb(m.consistency(), m.queries(), path); !st) return st.error();
  return db;
}

}  // namespace dvslam::place
