// eval::run_sequence (a filter over a Sequence) and eval::map_error (the map error of both the runs over
// sequences and the offline runner).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/eval/map_error.hpp"
#include "dvslam/eval/run_sequence.hpp"
#include "dvslam/sim/paper_scenario.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using dvslam::eval::MapPoints;

TEST(RunSequence, DrivesAFilterAndRecordsEveryStamp) {
  auto o = sim::PaperScenarioOptions::paper();
  o.laps = 1;
  const Sequence seq = sim::generate_paper_run(o, 2).sequence;
  auto f = make_filter("ekf", std::make_shared<StereoPointModel>());
  RunOptions ro;
  int calls = 0;
  ro.progress = [&](double) { ++calls; };
  const RunResult r = eval::run_sequence(*f, seq, ro);
  // The control at t_0 only sets the velocities; the frame of t_k+1 shares its stamp with the control of
  // t_k+1: one step per interval.
  EXPECT_EQ(r.steps.size(), seq.controls.size());
  EXPECT_EQ(r.steps.back().t_ns, seq.end_ns);
  EXPECT_GT(calls, 10);
  EXPECT_EQ(r.total_new_landmarks, static_cast<std::int64_t>(f->num_landmarks()));
  EXPECT_LT(r.steps.back().map_rmse, 0.5);
  EXPECT_GT(r.steps.back().map_matched, 10);
  int matched = 0;
  EXPECT_EQ(r.steps.back().map_rmse, eval::map_rmse(*f, seq.landmarks, &matched));
  EXPECT_EQ(r.steps.back().map_matched, matched);
}

namespace {

/// A map and nothing else: counts the single-landmark and whole-map reads.
class MapOnlyFilter final : public SlamFilter {
 public:
  std::map<std::uint64_t, LandmarkEstimate> map;
  mutable int single_reads{0}, map_reads{0};

  std::string kind() const override { return "map_only"; }
  void initialize(const core::Pose2&, const Eigen::Matrix3d&) override {}
  void predict(const Control&) override {}
  UpdateReport update(const std::vector<Observation>&) override { return {}; }
  core::Pose2 pose() const override { return {}; }
  Eigen::Matrix3d pose_covariance() const override { return Eigen::Matrix3d::Identity(); }
  std::size_t num_landmarks() const override { return map.size(); }
  bool has_landmark(std::uint64_t id) const override { return map.count(id) != 0; }
  std::vector<std::uint64_t> landmark_ids() const override {
    std::vector<std::uint64_t> ids;
    for (const auto& [id, e] : map) ids.push_back(id);
    return ids;
  }
  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override {
    ++single_reads;
    const auto it = map.find(id);
    if (it == map.end()) return std::nullopt;
    return it->second;
  }
  std::vector<LandmarkEstimate> landmarks() const override {
    ++map_reads;
    std::vector<LandmarkEstimate> v;
    for (const auto& [id, e] : map) v.push_back(e);
    return v;
  }
  std::optional<Innovation> innovation(const Observation&, std::uint64_t) const override { return std::nullopt; }
  FilterSnapshot snapshot() const override { return {}; }
  void restore(const FilterSnapshot&) override {}
  const MeasurementModel& model() const override { return model_; }

 private:
  StereoPointModel model_;
};

LandmarkEstimate estimate(std::uint64_t id, LandmarkKind kind, const VecX6& mean) {
  LandmarkEstimate e;
  e.id = id;
  e.kind = kind;
  e.mean = mean;
  e.covariance = MatX6::Identity(mean.size(), mean.size());
  return e;
}

/// id 1: planar, 3 m off in y (its truth's z = 5 is not compared); id 2: a point, 4 m off in z; id 3: inverse
/// depth, 2 m off in y once converted; id 4: no truth; id 5: on a moving object.
struct MapFixture {
  MapOnlyFilter filter;
  std::vector<TruthLandmark> truth;
  MapFixture() {
    VecX6 inv(6);
    inv << 1.0, 2.0, 0.5, 0.3, -0.1, 0.25;
    const Eigen::Vector3d inv_point = InverseDepthModel::to_point(inv);
    filter.map[1] = estimate(1, LandmarkKind::kPoint2, VecX6(Eigen::Vector2d(1.0, 2.0)));
    filter.map[2] = estimate(2, LandmarkKind::kPoint3, VecX6(Eigen::Vector3d(0.0, 0.0, 0.0)));
    filter.map[3] = estimate(3, LandmarkKind::kInverseDepth, inv);
    filter.map[4] = estimate(4, LandmarkKind::kPoint3, VecX6(Eigen::Vector3d(9.0, 9.0, 9.0)));
    filter.map[5] = estimate(5, LandmarkKind::kPoint3, VecX6(Eigen::Vector3d(7.0, 7.0, 7.0)));
    truth = {{1, Eigen::Vector3d(1.0, 5.0, 5.0)},
             {2, Eigen::Vector3d(0.0, 0.0, 4.0)},
             {3, inv_point + Eigen::Vector3d(0.0, 2.0, 0.0)},
             {6, Eigen::Vector3d(1.0, 1.0, 1.0)}};  // never estimated
  }
  eval::MapTruthLookup lookup() const {
    return [this](std::uint64_t id) -> std::optional<eval::MapTruthPoint> {
      if (id == 5) return eval::MapTruthPoint{Eigen::Vector3d(7.0, 7.0, 7.0), true};
      for (const auto& t : truth)
        if (t.id == id) return eval::MapTruthPoint{t.position, false};
      return std::nullopt;
    };
  }
};

}  // namespace

TEST(MapError, ByTruthComparesPlanarIn2dPointsIn3dAndSkipsInverseDepth) {
  MapFixture m;
  const eval::MapError e = eval::map_error(m.filter, m.truth);
  EXPECT_EQ(e.matched, 2);  // ids 1 and 2
  EXPECT_DOUBLE_EQ(e.rmse, std::sqrt((9.0 + 16.0) / 2.0));
  EXPECT_EQ(e.on_moving_objects, 0u);
  // One read per true landmark, never the whole map.
  EXPECT_EQ(m.filter.single_reads, 4);
  EXPECT_EQ(m.filter.map_reads, 0);
  int matched = -1;
  EXPECT_EQ(eval::map_rmse(m.filter, m.truth, &matched), e.rmse);
  EXPECT_EQ(matched, 2);
}

TEST(MapError, XyzConvertsInverseDepthAndLeavesPlanarOut) {
  MapFixture m;
  const eval::MapError e = eval::map_error(m.filter, m.truth, MapPoints::kXyz);
  EXPECT_EQ(e.matched, 2);  // ids 2 and 3
  EXPECT_NEAR(e.rmse, std::sqrt((16.0 + 4.0) / 2.0), 1e-12);
}

TEST(MapError, ByEstimateCountsAndLeavesOutLandmarksOnMovingObjects) {
  MapFixture m;
  const eval::MapError e = eval::map_error(m.filter.landmarks(), m.lookup(), MapPoints::kXyz);
  EXPECT_EQ(e.matched, 2);  // ids 2 and 3; 1 is planar, 4 has no truth, 5 is on a moving object
  EXPECT_EQ(e.on_moving_objects, 1u);
  EXPECT_NEAR(e.rmse, std::sqrt((16.0 + 4.0) / 2.0), 1e-12);
  const eval::MapError a = eval::map_error(m.filter.landmarks(), m.lookup(), MapPoints::kAsEstimated);
  EXPECT_EQ(a.matched, 2);  // ids 1 and 2
  EXPECT_EQ(a.on_moving_objects, 1u);
  EXPECT_DOUBLE_EQ(a.rmse, std::sqrt((9.0 + 16.0) / 2.0));
}

TEST(MapError, NothingComparedIsNaN) {
  MapOnlyFilter empty;
  const eval::MapError e = eval::map_error(empty, {{1, Eigen::Vector3d::Zero()}});
  EXPECT_EQ(e.matched, 0);
  EXPECT_TRUE(std::isnan(e.rmse));
  int matched = -1;
  EXPECT_TRUE(std::isnan(eval::map_rmse(empty, {}, &matched)));
  EXPECT_EQ(matched, 0);
}
