// Merging two maps (localization/map_merge.hpp): B registered into A's frame by its descriptors, the
// shared landmarks fused, the rest added.
#include <gtest/gtest.h>

#include <random>

#include "dvslam/localization/map_merge.hpp"
#include "room_scenario.hpp"

using namespace dvslam;
using namespace dvslam::localization;

namespace {

estimation::LandmarkEstimate point(std::uint64_t id, const Eigen::Vector3d& p, double sigma) {
  estimation::LandmarkEstimate l;
  l.id = id;
  l.kind = estimation::LandmarkKind::kPoint3;
  l.mean = p;
  l.covariance = Eigen::Matrix3d::Identity() * sigma * sigma;
  l.observations = 3;
  return l;
}

Eigen::Vector3d apply(const core::Pose2& T, const Eigen::Vector3d& p) {
  const Eigen::Vector2d q = T.transform(p.head<2>());
  return {q.x(), q.y(), p.z()};
}

/// A: the room's wall points with x < 12; B: those with x > 8, seen in another frame (B's origin at
/// T_A_B in A), with their own errors and ids 1, 2, ... (colliding with A's).
struct TwoSessions {
  explicit TwoSessions(const core::Pose2& T_A_B) {
    std::mt19937 rng(5);
    std::normal_distribution<double> err(0, 0.02);
    a.source_filter = b.source_filter = "ekf";
    a.source_instance = "monday";
    b.source_instance = "tuesday";
    const auto T_B_A = T_A_B.inverse();
    std::uint64_t bid = 1;
    for (std::size_t i = 0; i < room.truth.size(); ++i) {
      const auto& p = room.truth[i];
      const auto& d = room.points[i].descriptor;
      if (p.x() < 12) {
        a.landmarks.push_back(point(room.points[i].id, p + Eigen::Vector3d(err(rng), err(rng), err(rng)), 0.02));
        a.descriptors.emplace_back(room.points[i].id, d);
      }
      if (p.x() > 8) {
        const Eigen::Vector3d pb = apply(T_B_A, p) + Eigen::Vector3d(err(rng), err(rng), err(rng));
        b.landmarks.push_back(point(bid, pb, 0.02));
        b.descriptors.emplace_back(bid, test::perturbed(d, 0.05f, rng));
        if (p.x() < 12) ++overlap;
        ++bid;
      }
    }
    auto by_id = [](const auto& x, const auto& y) { return x.id < y.id; };
    std::sort(a.landmarks.begin(), a.landmarks.end(), by_id);
    std::sort(a.descriptors.begin(), a.descriptors.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  }
  test::Room room;
  checkpoint::SlamMap a, b;
  std::size_t overlap{0};
};

}  // namespace

TEST(MapMerge, RegistersTheSecondSessionAndFusesWhatBothSaw) {
  const core::Pose2 T_A_B{3.0, -2.0, 0.9};
  TwoSessions s(T_A_B);
  MergeReport r;
  const auto m = merge_maps(s.a, s.b, {}, &r);
  ASSERT_TRUE(m) << m.error().kind << ": " << m.error().detail;
  EXPECT_NEAR(r.T_A_B.x, T_A_B.x, 0.03);  // B's origin is ~10 m from the overlap: a 1 mrad yaw moves it 1 cm
  EXPECT_NEAR(r.T_A_B.y, T_A_B.y, 0.03);
  EXPECT_NEAR(core::wrap_angle(r.T_A_B.theta - T_A_B.theta), 0.0, 0.002);
  // The overlap (8 < x < 12) is fused, not doubled; every other B landmark is added with a free id.
  EXPECT_GT(r.fused, s.overlap * 9 / 10);
  EXPECT_LE(r.fused, s.overlap);
  EXPECT_EQ(r.added, s.b.landmarks.size() - r.fused);
  EXPECT_EQ(m->landmarks.size(), s.a.landmarks.size() + r.added);
  EXPECT_GT(r.renumbered, 0u) << "B's ids collide with A's";
  EXPECT_EQ(m->descriptors.size(), m->landmarks.size());
  EXPECT_LT(r.inlier_rmse_m, 0.06);
  // Every merged landmark is where its wall point is, in A's frame; the fused ones are tighter.
  std::size_t far = 0;
  for (const auto& l : m->landmarks) {
    const Eigen::Vector3d p = l.mean.head<3>();
    const double to_wall = std::min({std::abs(p.y()), std::abs(p.y() - 12), std::abs(p.x()), std::abs(p.x() - 20)});
    far += to_wall > 0.1;
  }
  EXPECT_EQ(far, 0u);
  EXPECT_TRUE(checkpoint::validate_map(*m));
}

TEST(MapMerge, MapsOfDifferentPlacesAreNotMerged) {
  TwoSessions s({3.0, -2.0, 0.9});
  test::Room other(77);
  checkpoint::SlamMap c;
  for (const auto& p : other.points) {
    c.landmarks.push_back(point(p.id, p.p_W, 0.02));
    c.descriptors.emplace_back(p.id, p.descriptor);
  }
  const auto m = merge_maps(s.a, c, {});
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().kind, "no_overlap");
  // align none: the caller says they share a frame; nothing matches, so everything is added.
  MergeOptions none;
  none.align = MergeOptions::Align::kNone;
  MergeReport r;
  const auto all = merge_maps(s.a, c, none, &r);
  ASSERT_TRUE(all);
  EXPECT_EQ(r.fused, 0u);
  EXPECT_EQ(all->landmarks.size(), s.a.landmarks.size() + c.landmarks.size());
}
