#pragma once
/// Keyframe database for place recognition (ALGORITHMS.md §9; Nistér & Stewénius 2006, Gálvez-López &
/// Tardós 2012 "DBoW2"): TF-IDF bag-of-words vectors over a vocabulary tree, an inverted file
/// (word → keyframes holding it), top-k scoring with the L1 score, normalization by the score of the
/// query against the newest keyframe, grouping of candidates into islands of neighbouring keyframes,
/// temporal consistency over consecutive queries, a minimum keyframe / time / travelled-distance gap so
/// recent frames are never reported, and geometric verification (verification.hpp) of the best
/// candidates. A reported loop is a verified core::PlaceMatch.
///
/// Not thread-safe: one owner (a service or a tool) calls it.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/place/features.hpp"
#include "dvslam/place/verification.hpp"
#include "dvslam/place/vocabulary.hpp"

namespace dvslam::place {

namespace pb {
class Keyframe;
class ConsistencyState;
}  // namespace pb
class PlaceStore;

struct PlaceDatabaseOptions {
  int direct_index_level{2};              ///< tree level of the direct index (0 = root: brute-force matching)
  int max_candidates{10};                 ///< best-scoring keyframes kept from the inverted file
  double min_score{0.005};                ///< raw L1 score below which a keyframe is no candidate
  /// kPrevious ("previous"): η = s(q, c) / s(q, newest keyframe) (DBoW2); kNone ("none"): η = s
  enum class Normalization { kPrevious, kNone };
  static inline const core::EnumNames<Normalization> kNormalizationNames{{"previous", Normalization::kPrevious},
                                                                         {"none", Normalization::kNone}};
  Normalization normalization{Normalization::kPrevious};
  double min_normalized_score{0.3};       ///< α: candidates need η ≥ α
  double min_previous_score{0.005};       ///< "previous": a query scoring below this against the newest
                                          ///< keyframe is uninformative (no loop reported)
  int min_keyframe_gap{20};               ///< candidates must be at least this many keyframes older than the query
                                          ///< (counted in keyframe candidates: skipped ones too, see skip_keyframe)
  double min_time_gap_s{5.0};             ///< s, and at least this much older (by stamp)
  double min_travel_m{0.0};               ///< m, and the robot must have travelled this far since (path length
                                          ///< along the keyframe poses; 0 = off; needs poses)
  int island_gap{3};                      ///< candidates at most this many keyframes apart form one island
  int temporal_consistency{2};  ///< consecutive queries whose best islands agree before a loop is verified (1 = off)
  int consistency_gap{3};       ///< keyframes by which consecutive best islands may be apart and still agree
  int verify_candidates{3};     ///< best keyframes of the best island tried by geometric verification
  double max_match_distance_m{0.0};  ///< m, report only verified matches whose relative pose moves less than
                                     ///< this in the plane (0 = any): e.g. 1 m for the "revisit" definition
  double max_match_yaw_rad{0.0};     ///< rad, and turns less than this (0 = any)
  VerificationOptions verification;  ///< child "verification"

  /// Keys as the member names (+ child "verification"). Throws core::ConfigError.
  template <class V>
  void fields(V& v) {
    v("direct_index_level", direct_index_level, core::Range{0, 16});
    v("max_candidates", max_candidates, core::Range{1, 1e6});
    v("min_score", min_score, core::Range{0.0, 1.0});
    v("normalization", normalization, kNormalizationNames);
    v("min_normalized_score", min_normalized_score, core::Range{0.0, 1e6});
    v("min_previous_score", min_previous_score, core::Range{0.0, 1.0});
    v("min_keyframe_gap", min_keyframe_gap, core::Range{1, 1e9});
    v("min_time_gap_s", min_time_gap_s, core::Range{0.0, 1e9});
    v("min_travel_m", min_travel_m, core::Range{0.0, 1e9});
    v("island_gap", island_gap, core::Range{0, 1e6});
    v("temporal_consistency", temporal_consistency, core::Range{1, 1000});
    v("consistency_gap", consistency_gap, core::Range{0, 1e6});
    v("verify_candidates", verify_candidates, core::Range{1, 1000});
    v("max_match_distance_m", max_match_distance_m, core::Range{0.0, 1e6});
    v("max_match_yaw_rad", max_match_yaw_rad, core::Range{0.0, 3.2});
    v.child("verification", verification);
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
};

/// A keyframe scored by the inverted file.
struct PlaceCandidate {
  std::size_t entry{0};          ///< position in the database (0 = first keyframe added)
  std::uint64_t frame_index{0};  ///< the keyframe's FeatureFrame::frame_index
  double score{0};               ///< L1 score s ∈ [0, 1]
  double normalized{0};          ///< η
};

/// Everything a query found out (the service turns `outcome` into counters).
struct QueryResult {
  std::optional<core::PlaceMatch> match;  ///< set only when verified
  /// "match", "empty_database", "no_features", "uninformative", "no_candidate", "inconsistent",
  /// "verification_failed"
  std::string outcome;
  std::vector<PlaceCandidate> candidates;         ///< best first (after gap filtering)
  double previous_score{0};                       ///< s(q, newest keyframe)
  int consistency{0};                             ///< consecutive agreeing queries, this one included
  std::size_t island_first{0}, island_last{0};    ///< entries of the best island (if any)
  std::vector<VerificationResult> verifications;  ///< one per candidate tried
  /// Wall time (ms, steady clock) of the stages: feature copy + quantization (BoW transform), inverted-file
  /// scoring + gaps + islands + consistency, descriptor matching + RANSAC of the tried candidates.
  double quantize_ms{0}, score_ms{0}, verify_ms{0};
};

class PlaceDatabase {
 public:
  PlaceDatabase(std::shared_ptr<const Vocabulary> vocabulary, PlaceDatabaseOptions options);

  /// Add a keyframe. `T_W_B` is the robot pose estimate at that frame, if known (used by the distance gap and
  /// stored). `landmark_ids`: one per frame feature (the estimator's landmark), else track ids are used.
  /// Returns the entry id. Errors: "no_features" (nothing usable in the frame).
  core::Result<std::size_t> add_keyframe(const core::FeatureFrame& frame,
                                         const std::optional<core::Pose2>& T_W_B = std::nullopt,
                                         const std::vector<std::uint64_t>& landmark_ids = {});

  /// A keyframe candidate that is not added because the robot is at a place the database already holds
  /// (memory management on repeated routes, as RTAB-Map's: a revisit adds no keyframe). The frame
  /// becomes the reference of the "previous" normalization (η = s(q, c) / s(q, reference), §9) in place
  /// of the newest keyframe, which during a revisit lies far behind: without this, queries along a
  /// revisited route would score "uninformative" against that stale keyframe. The next add_keyframe
  /// ends it. The reference is not persisted: a database loaded from a file normalizes by its newest
  /// keyframe again until the next keyframe is added or skipped. A skipped candidate also advances the
  /// keyframe-gap clock (min_keyframe_gap counts candidates, not entries: otherwise the newest entries
  /// would stay "too recent" for as long as the robot revisits). Loaded databases count their entries
  /// (the skips are not persisted either). Returns false (nothing changed) if the frame has no usable
  /// features.
  bool skip_keyframe(const core::FeatureFrame& frame);
  /// Keyframe candidates skipped by skip_keyframe since construction.
  std::uint64_t skipped_keyframes() const { return skipped_; }
  /// True while the normalization reference is a skipped frame (not the newest keyframe).
  bool reference_is_skipped_frame() const { return reference_.has_value(); }

  /// Look for a verified loop closure with an older keyframe; nullopt if none.
  std::optional<core::PlaceMatch> query(const core::FeatureFrame& frame,
                                        const std::optional<core::Pose2>& T_W_B = std::nullopt);
  /// The same with the diagnostics.
  QueryResult query_detailed(const core::FeatureFrame& frame, const std::optional<core::Pose2>& T_W_B = std::nullopt);

  /// Top-k keyframes by raw L1 score through the inverted file, no gaps, no normalization (retrieval only).
  std::vector<PlaceCandidate> score_top_k(const BowVector& v, std::size_t k) const;
  /// The same by comparing `v` with every keyframe's vector (the baseline without an inverted file).
  std::vector<PlaceCandidate> score_top_k_brute_force(const BowVector& v, std::size_t k) const;

  std::size_t size() const { return entries_.size(); }
  /// Heap bytes held by the keyframes and the inverted file (vector capacities; the direct index counted
  /// as its two arrays): what the database itself costs in memory, for the status log and the soak.
  std::size_t memory_bytes() const;
  const Vocabulary& vocabulary() const { return *vocabulary_; }
  const PlaceDatabaseOptions& options() const { return options_; }
  /// The stored features and bag-of-words vector of an entry.
  const FeatureSet& features(std::size_t entry) const { return entries_.at(entry).features; }
  const BowVector& bow(std::size_t entry) const { return entries_.at(entry).bow; }
  std::uint64_t frame_index(std::size_t entry) const { return entries_.at(entry).frame_index; }
  /// Forget the temporal-consistency history (e.g. after the estimator relocalized).
  void reset_consistency() { consistency_ = {}; }

  /// Save as a persist file of kind "place-database" (atomic, checksummed; records the vocabulary's
  /// fingerprint and the temporal-consistency state, so a loaded copy answers queries identically).
  core::Status save(const std::string& path) const;
  /// Load a database saved with the same vocabulary. Errors: persist errors, "invalid", "vocabulary_mismatch".
  static core::Result<PlaceDatabase> load(const std::string& path, std::shared_ptr<const Vocabulary> vocabulary,
                                          PlaceDatabaseOptions options);

  static constexpr const char* kFileKind = "place-database";
  static constexpr std::uint32_t kFileVersion = 1;

 private:
  friend class PlaceStore;  // the journal (store.hpp) writes and replays single keyframes
  struct Entry {
    std::uint64_t frame_index{0};
    core::TimeNs stamp_ns{0};
    std::string camera_id;
    std::optional<core::Pose2> pose;
    double path_length{0};  // m
    FeatureSet features;
    std::vector<WordId> words;
    std::vector<NodeId> nodes;  // at options_.direct_index_level (as saved)
    BowVector bow;
    DirectIndex index;
    std::uint64_t seq{0};  // keyframe candidates (added or skipped) before this one: the keyframe-gap clock
  };
  struct Consistency {
    bool valid{false};
    std::size_t first{0}, last{0};
    int count{0};
  };
  void insert(Entry e);
  /// Number of leading entries old enough (gaps) for a query at `stamp` with travelled distance `path`.
  std::size_t eligible_entries(core::TimeNs stamp_ns, double path_length) const;
  double path_length_at(const std::optional<core::Pose2>& T_W_B) const;
  core::PlaceMatch make_match(const core::FeatureFrame& frame, const FeatureSet& q, const Entry& kf, double score,
                              const VerificationResult& v) const;
  // File codec of one keyframe and of the consistency state (database.cpp; used by save/load and PlaceStore).
  void entry_to_pb(std::size_t entry, pb::Keyframe& k) const;
  /// Validate and append a keyframe whose node ids were saved at direct-index level `saved_level`.
  /// Errors: "invalid" ("<what>: <reason>"); nothing is changed on error.
  core::Status insert_from_pb(const pb::Keyframe& k, std::uint32_t saved_level, const std::string& what);
  void consistency_to_pb(pb::ConsistencyState& c) const;
  core::Status consistency_from_pb(const pb::ConsistencyState& c, std::uint64_t queries, const std::string& what);

  std::shared_ptr<const Vocabulary> vocabulary_;
  PlaceDatabaseOptions options_;
  int index_level_{2};
  std::vector<Entry> entries_;
  std::vector<std::vector<std::pair<std::uint32_t, float>>> inverted_;  // word → (entry, weight)
  Consistency consistency_;
  std::uint64_t queries_{0};
  std::optional<BowVector> reference_;  // the last skipped keyframe candidate's vector (cleared by insert)
  std::uint64_t skipped_{0};
  std::uint64_t candidates_{0};  // keyframe candidates so far, added or skipped (entries_.size() without skips)
  // The last query's vector, reused by skip_keyframe for the same frame (no second quantization).
  BowVector last_query_bow_;
  std::uint64_t last_query_frame_{0};
  core::TimeNs last_query_stamp_ns_{0};
  bool last_query_valid_{false};
  mutable std::vector<double> acc_;  // scratch accumulator per entry
  FeatureSet query_features_;        // scratch of query_detailed (its buffers are reused: no per-query allocation)
  std::vector<NodeId> query_nodes_;  // scratch: the query features' direct-index nodes
};

}  // namespace dvslam::place
