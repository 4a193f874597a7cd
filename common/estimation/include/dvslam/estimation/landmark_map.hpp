#pragma once
/// The landmark map of SlamPipeline: which landmark a frame's track observes, and the map beside the
/// filter's state — the active window and the archive of the landmarks that left it (§6: never
/// dropped), duplicates merged, one-off points culled, the place-match aliases (track → old
/// landmark) and the one descriptor per landmark. It acts on the filter through the SlamFilter& of
/// each call; the pipeline's counters (PipelineCounters::frames is its clock) come the same way.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/landmark_descriptors.hpp"
#include "dvslam/estimation/pipeline_counters.hpp"

namespace dvslam::estimation {

struct LandmarkMapOptions {
  /// A new track becomes a landmark once it has been seen in this many frames.
  std::uint32_t min_track_length{2};
  /// At most this many observations per frame: known landmarks first, then new ones (longest tracks).
  std::size_t max_observations{60};
  /// At most this many new landmarks per frame.
  std::size_t max_new_landmarks{20};
  /// A track's stereo point is not a fixed point plus white noise: its error wanders (the keypoint
  /// slides over the surface, the disparity of a patch changes with the view). Measured on office_loop
  /// (dvslam-sim --point-errors + tools/sim/point_error_correlation.py): the errors' autocorrelation is
  /// 0.91 at one frame and 0.64 at ten, their structure function grows by ~0.23 × cov_B a frame. The
  /// landmark is therefore the track's (wandering) point, with a random walk of
  /// `landmark_drift` × R a frame (R of its observation, in W) added before each update: the filter
  /// no longer takes 60 frames of one track for 60 independent measurements. 0 = off.
  /// The default 8 is chosen by the pose NEES, not by the points' fit alone: the fit (R × 0.05, q 0.25)
  /// makes the updates' NIS honest (1.75 of 3) but leaves the pose ANEES at 89 — the errors shared by
  /// all tracks (not modelled) still count; two laps of office_loop, EKF: q 0 / 1 / 2 / 4 / 8 give
  /// ANEES 98 / 12.3 / 7.0 / 3.4 / 2.1 and position RMSE 0.063 / 0.073 / 0.070 / 0.057 / 0.048 m.
  /// Stereo points only (a monocular pixel's landmark keeps its inverse-depth model).
  double landmark_drift{8.0};
  /// Active window (§6 [choice]) for filters that support it (EKF, SVSF, ASVSF): once the state holds
  /// more than this many landmarks, those not observed for `archive_unseen_frames` frames leave the
  /// filter (exact marginalization) but stay in the map; a re-observation or a place match brings
  /// them back. 0 = no window. SEIF keeps every landmark (its cost per step does not grow with the map) unless
  /// SeifOptions::archiving is set (the deployments: memory bounded on repeated routes).
  std::size_t max_active_landmarks{150};
  std::uint32_t archive_unseen_frames{10};
  /// Duplicate landmarks on a revisited route (§6 [choice]): a landmark that leaves the window is fused
  /// with an archived one of the same kind (XYZ points) when they are the same point — closer than
  /// `merge_radius_m` and within the χ²(3) gate `merge_chi2` of their difference under Σ_a + Σ_b. The
  /// older id survives (keyframes and aliases refer to it; aliases of the other are redirected) with
  /// the estimate of smaller covariance trace and the summed observation count. The filter's state is
  /// not touched (archived landmarks are already marginalized out), so the map grows with the places
  /// seen rather than with the laps driven. 0 = off.
  double merge_radius_m{0.1};
  double merge_chi2{11.34};
  /// Map-point culling (as ORB-SLAM's): a landmark that leaves the window after fewer than this many
  /// observations (initialization included) and fuses with no archived one is dropped, not archived —
  /// a point seen in a frame or two, from one place, is no map point a revisit can use. Its
  /// information stays in the filter (it was marginalized exactly). 0 = keep all.
  std::uint32_t archive_min_observations{3};
  /// An archived landmark observed again by its own live track (it left the window while its track
  /// went on unused beyond max_observations): `restart` (default) initializes it again from this
  /// observation, as a new landmark of the same id; `reinsert` (the former behaviour) puts its archived
  /// mean and marginal covariance back uncorrelated with the pose, which counts the information it
  /// shares with the pose twice (every earlier observation of it updated both) and made the EKF's
  /// pose covariance stop growing (two laps of office_loop: 133 reinsertions, pose NEES 693).
  /// Place-match (loop closure) returns are reinserted in both modes.
  enum class SameTrackReturn { kRestart, kReinsert };
  SameTrackReturn same_track_return{SameTrackReturn::kRestart};
  /// A landmark reinserted from the archive (a place match's old landmark, or reinsert above) comes back
  /// with its archived marginal covariance plus `reinsert_inflation` × R of the returning observation
  /// (in W): the archived estimate is of the old track's point, the new track sees the same surface
  /// through another keypoint (their offset: twice the stationary variance of a track's wandering
  /// error, 2 × 2.2 R measured on office_loop), and its correlation with the pose was dropped when it
  /// was archived. 0 = the archived covariance as it is (the former behaviour). Measured with loop
  /// closures (dvslam-place eval --laps 2, EKF, pose NEES / RMSE): 0 73.2 / 0.0196 m, 4 58.2 / 0.0199 m,
  /// 32 41.7 / 0.0203 m; with reinsert_intersection 35.3 / 0.0205 m and 28.9 / 0.0205 m (4, the default).
  double reinsert_inflation{4.0};
  /// Landmarks reinserted together (one frame's returns, typically a loop closure's) were archived with
  /// their marginals only: the errors they share (the poses they were initialized from) are no longer
  /// known. Covariance intersection of the N estimates with unknown correlation: each comes back with
  /// its covariance × N (weights 1/N), so N anchors count once, not N times. It does not reach the
  /// errors shared with the landmarks that came back in earlier frames (open: keep the archived
  /// landmarks' joint covariance, Schmidt "consider" states).
  bool reinsert_intersection{true};
  /// reinsert_intersection counts the reinsertions of this many frames (this one included): a loop
  /// closure brings old landmarks back over many frames, and they share the errors of the old poses.
  /// Measured with loop closures (dvslam-place eval --laps 2, EKF, pose NEES / RMSE): window 1 28.9 /
  /// 0.0205 m, 100 2.50 / 0.0214 m (the default; 99.9 % of the frames inside the 95 % interval);
  /// without loop closures 1.94 / 0.047 m. (Restarting instead a match to a landmark updated < 300
  /// frames ago gave 22.1 with window 1 but nothing with 100, and kept small loops from closing: removed.)
  std::uint32_t reinsert_window_frames{100};
  /// An alias (a place match's track → old landmark) is forgotten once its track has not been seen for
  /// this many frames: the front-end does not resume a lost track, so the table stays at the size of
  /// the live tracks instead of every track ever matched.
  std::uint32_t alias_unseen_frames{30};
  static inline const core::EnumNames<SameTrackReturn> kSameTrackReturnNames{{"restart", SameTrackReturn::kRestart},
                                                                             {"reinsert", SameTrackReturn::kReinsert}};
  template <class V>
  void fields(V& v) {
    v("min_track_length", min_track_length, core::Range{1, 1000});
    v("max_observations", max_observations, core::Range{1, 100000});
    v("max_new_landmarks", max_new_landmarks, core::Range{0, 100000});
    v("landmark_drift", landmark_drift, core::Range{0.0, 100.0});
    v("reinsert_inflation", reinsert_inflation, core::Range{0.0, 1e6});
    v("reinsert_intersection", reinsert_intersection);
    v("reinsert_window_frames", reinsert_window_frames, core::Range{1, 1e9});
    v("max_active_landmarks", max_active_landmarks, core::Range{0, 1e7});
    v("archive_unseen_frames", archive_unseen_frames, core::Range{1, 1e6});
    v("merge_radius_m", merge_radius_m, core::Range{0, 100});
    v("merge_chi2", merge_chi2, core::Range{0, 1e6});
    v("alias_unseen_frames", alias_unseen_frames, core::Range{1, 1e6});
    v("archive_min_observations", archive_min_observations, core::Range{0, 1e6});
    v("same_track_return", same_track_return, kSameTrackReturnNames);
  }
};

class LandmarkMap {
 public:
  /// Its part of SlamPipeline::State (checkpoints).
  struct State {
    std::vector<std::pair<std::uint64_t, std::uint64_t>> aliases;        ///< track → landmark
    std::vector<std::pair<std::uint64_t, std::uint32_t>> pending_tracks;  ///< track → frames seen
    std::vector<LandmarkEstimate> archive;                                ///< landmarks outside the window
    std::vector<std::pair<std::uint64_t, std::uint64_t>> last_seen;        ///< landmark → frame counter
  };
  /// A feature of the frame chosen as an observation of landmark `id` (a known one, or a new one).
  struct Selected {
    const core::Feature* feat;
    std::uint64_t id;
    bool loop;  ///< a re-associated (place-match) landmark
  };

  explicit LandmarkMap(LandmarkMapOptions options = {}) : opt_(options) {}

  /// Forget the aliases and the pending tracks (SlamPipeline::initialize; the archive stays).
  void clear_tracks();
  /// The observations of a frame among its `usable` features, in the order of the update: known
  /// landmarks first, then new ones, within the per-frame limits. Archived landmarks used are brought
  /// back into the filter; pending tracks the frame did not continue and stale aliases are forgotten.
  /// `candidates`: the usable features before the limits.
  std::vector<Selected> select(SlamFilter& filter, const core::FeatureFrame& f, const std::vector<const core::Feature*>& usable,
                               std::size_t& candidates, PipelineCounters& counters);
  /// Before the update with `obs`: the landmark random walk (landmark_drift) and the reinsertion
  /// inflation (reinsert_inflation) of the landmarks brought back in this frame, which are then forgotten.
  void prepare_update(SlamFilter& filter, const std::vector<Observation>& obs, const PipelineCounters& counters);
  /// Apply the active-window policy after an update.
  void manage_window(SlamFilter& filter, const UpdateReport& report, PipelineCounters& counters);
  /// Keep a descriptor of every landmark this frame updated or created.
  void offer_descriptors(const SlamFilter& filter, const core::FeatureFrame& f);
  /// Register a verified place match (track ids → old landmark ids); returns the new aliases.
  std::size_t add_place_match(const SlamFilter& filter, const core::PlaceMatch& match, PipelineCounters& counters);

  /// Landmark id that a track's observations update (the track id itself unless aliased).
  std::uint64_t landmark_of(std::uint64_t track_id) const;
  bool is_archived(std::uint64_t id) const { return archive_.count(id) != 0; }
  /// The whole map: the landmarks in the filter and the archived ones (§6: never dropped).
  std::vector<LandmarkEstimate> map(const SlamFilter& filter) const;
  std::size_t archived_landmarks() const { return archive_.size(); }
  /// One descriptor per landmark (the first a frame offered while it was in the filter): for the map
  /// output and the checkpoints. Not part of State (a checkpoint stores them in their own section).
  const LandmarkDescriptors& descriptors() const { return descriptors_; }
  LandmarkDescriptors& descriptors() { return descriptors_; }

  State state() const;
  /// `frames`: the pipeline's frame counter at the checkpoint (the aliases count as seen then).
  void restore(const State& s, std::uint64_t frames);

 private:
  struct Candidate {
    const core::Feature* feat;
    std::uint64_t id;
    bool known;
    bool loop;
    bool archived;  ///< an archived landmark: reactivated only when it is used
  };
  /// Sorts the usable features into observations of known (or archived) landmarks and new ones.
  void classify(const SlamFilter& filter, const std::vector<const core::Feature*>& usable, std::vector<Candidate>& known,
                std::vector<Candidate>& fresh, const PipelineCounters& counters);
  /// reinsert_intersection: the covariance scale of the archived landmarks coming back in this frame.
  double reinsert_scale(const std::vector<Candidate>& known, const PipelineCounters& counters);
  /// Bring an archived landmark back into the filter; false if it is not archived or cannot be.
  /// `scale` multiplies its archived covariance (reinsert_intersection).
  bool reactivate(SlamFilter& filter, std::uint64_t id, double scale, PipelineCounters& counters);
  /// Landmark random walk since each observed landmark's last update (landmark_drift).
  void apply_landmark_drift(SlamFilter& filter, const std::vector<Observation>& obs, const PipelineCounters& counters);
  /// Archive `est` (it has left the filter), fused with an archived duplicate if there is one.
  void archive(const LandmarkEstimate& est, PipelineCounters& counters);
  /// Forget aliases whose track was not seen for alias_unseen_frames.
  void expire_aliases(PipelineCounters& counters);

  LandmarkMapOptions opt_;
  std::map<std::uint64_t, std::uint64_t> alias_;     ///< track id → landmark id
  std::unordered_map<std::uint64_t, std::uint64_t> alias_seen_;  ///< track id → frame counter (not checkpointed)
  std::map<std::uint64_t, std::uint32_t> pending_;   ///< track id → frames seen, before it is a landmark
  std::map<std::uint64_t, LandmarkEstimate> archive_;     ///< landmark id → estimate when archived
  std::unordered_map<std::uint64_t, std::uint64_t> last_seen_;  ///< landmark id → frame counter
  std::unordered_set<std::uint64_t> returned_;  ///< landmarks reinserted from the archive this frame
  std::deque<std::pair<std::uint64_t, std::size_t>> recent_returns_;  ///< (frame, reinsertions) of the last reinsert_window_frames
  LandmarkDescriptors descriptors_;
};

}  // namespace dvslam::estimation
