#include <gtest/gtest.h>

#include <random>

#include "dvslam/place/verification.hpp"
#include "place_test_world.hpp"

namespace dvslam::place {
namespace {

core::Isometry3 random_pose(std::mt19937_64& rng, double trans = 3.0, double rot = 1.0) {
  std::uniform_real_distribution<double> U(-1, 1);
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = Eigen::AngleAxisd(rot * U(rng), Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized()).toRotationMatrix();
  T.translation() = trans * Eigen::Vector3d(U(rng), U(rng), U(rng));
  return T;
}

core::Isometry3 planar_pose(double x, double y, double yaw) { return core::to_isometry(core::Pose2{x, y, yaw}); }

double rot_err(const core::Isometry3& a, const core::Isometry3& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

TEST(FitRigid, RecoversExactTransformAndRejectsDegenerateSets) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> U(-5, 5);
  for (int trial = 0; trial < 20; ++trial) {
    const core::Isometry3 T = random_pose(rng, 5.0, 3.0);
    std::vector<Eigen::Vector3d> src, dst;
    for (int i = 0; i < (trial % 5) + 3; ++i) {
      src.emplace_back(U(rng), U(rng), U(rng));
      dst.push_back(T * src.back());
    }
    const auto est = fit_rigid(src, dst);
    ASSERT_TRUE(est);
    EXPECT_LT((est->matrix() - T.matrix()).norm(), 1e-9);
    EXPECT_NEAR(est->linear().determinant(), 1.0, 1e-12);
  }
  std::vector<Eigen::Vector3d> line{{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  EXPECT_FALSE(fit_rigid(line, line));
  EXPECT_FALSE(fit_rigid({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}));
  EXPECT_FALSE(fit_rigid({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 0, 0}, {1, 0, 0}}));
  // a mirrored set gives a proper rotation (the best one), never a reflection
  std::vector<Eigen::Vector3d> s{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}}, m;
  for (const auto& p : s) m.emplace_back(-p.x(), p.y(), p.z());
  const auto r = fit_rigid(s, m);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->linear().determinant(), 1.0, 1e-12);
}

TEST(FitRigid, WeightsFavourPreciseRows) {
  std::mt19937_64 rng(2);
  const core::Isometry3 T = random_pose(rng);
  std::uniform_real_distribution<double> U(-5, 5);
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<double> w;
  for (int i = 0; i < 10; ++i) {
    src.emplace_back(U(rng), U(rng), U(rng));
    dst.push_back(T * src.back());
    w.push_back(1.0);
  }
  dst[0] += Eigen::Vector3d(1, -1, 0.5);  // a bad row
  w[0] = 1e-9;
  const auto weighted = fit_rigid(src, dst, w);
  const auto plain = fit_rigid(src, dst);
  ASSERT_TRUE(weighted && plain);
  EXPECT_LT((weighted->matrix() - T.matrix()).norm(), 1e-6);
  EXPECT_GT((plain->matrix() - T.matrix()).norm(), 1e-3);
}

struct Cloud {
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<Eigen::Matrix3d> cs, cd;
  std::vector<bool> inlier;
};

// Stereo-like cloud in front of a robot (x forward): depth-dependent covariance along the viewing ray.
Cloud make_cloud(const core::Isometry3& T_dst_src, int n, double outlier_fraction, std::mt19937_64& rng,
                 double max_depth = 15) {
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 1);
  Cloud c;
  auto cov_of = [](const Eigen::Vector3d& p) {
    const Eigen::Vector3d r = p.normalized();
    const double sa = 0.004 * p.squaredNorm(), sx = 0.01;
    return Eigen::Matrix3d(sx * sx * Eigen::Matrix3d::Identity() + (sa * sa - sx * sx) * r * r.transpose());
  };
  auto noisy = [&](const Eigen::Vector3d& p, const Eigen::Matrix3d& C) {
    Eigen::LLT<Eigen::Matrix3d> llt(C);
    return Eigen::Vector3d(p + llt.matrixL() * Eigen::Vector3d(N(rng), N(rng), N(rng)));
  };
  for (int i = 0; i < n; ++i) {
    const double depth = 1 + (max_depth - 1) * U(rng);
    const Eigen::Vector3d p(depth, (2 * U(rng) - 1) * depth * 0.6, 2 * U(rng));
    const Eigen::Vector3d q_true = T_dst_src * p;
    const Eigen::Matrix3d Cs = cov_of(p), Cd = cov_of(q_true);
    const bool in = U(rng) >= outlier_fraction;
    c.src.push_back(noisy(p, Cs));
    c.cs.push_back(Cs);
    c.cd.push_back(Cd);
    c.dst.push_back(in ? noisy(q_true, Cd) : Eigen::Vector3d(1 + 14 * U(rng), 10 * (U(rng) - 0.5), 2 * U(rng)));
    c.inlier.push_back(in);
  }
  return c;
}

TEST(RansacRigid, RecoversPoseWithHalfOutliersAndFindsTheInliers) {
  std::mt19937_64 rng(3);
  VerificationOptions o;
  for (int trial = 0; trial < 10; ++trial) {
    const core::Isometry3 T = planar_pose(2 * (trial % 3) - 2, 0.5 * trial - 2, 0.3 * trial - 1.5);
    const Cloud c = make_cloud(T, 200, 0.5, rng);
    const auto r = ransac_rigid(c.src, c.dst, c.cs, c.cd, o);
    ASSERT_TRUE(r);
    EXPECT_LT((r->T.translation() - T.translation()).norm(), 0.05);
    EXPECT_LT(rot_err(r->T, T), 0.01);
    int tp = 0, fp = 0, truth = 0;
    for (std::size_t i = 0; i < c.inlier.size(); ++i) truth += c.inlier[i] ? 1 : 0;
    for (auto i : r->inliers) (c.inlier[i] ? tp : fp)++;
    EXPECT_GE(tp, 0.9 * truth);  // χ²(99 %) gate: ~1 % of true inliers fall outside
    EXPECT_LE(fp, 3);            // random outliers rarely land inside a gate
  }
}

TEST(RansacRigid, MahalanobisKeepsFarInliersThatAFixedThresholdDrops) {
  std::mt19937_64 rng(4);
  const core::Isometry3 T = planar_pose(1.0, -0.5, 0.4);
  const Cloud c = make_cloud(T, 300, 0.3, rng, 20);
  VerificationOptions maha, fixed;
  fixed.threshold = VerificationOptions::Threshold::kFixed;
  fixed.inlier_threshold_m = 0.10;
  const auto rm = ransac_rigid(c.src, c.dst, c.cs, c.cd, maha);
  const auto rf = ransac_rigid(c.src, c.dst, c.cs, c.cd, fixed);
  ASSERT_TRUE(rm && rf);
  auto far_inliers = [&](const RansacResult& r) {
    int n = 0;
    for (auto i : r.inliers) n += (c.inlier[i] && c.src[i].norm() > 10) ? 1 : 0;
    return n;
  };
  int far_truth = 0;
  for (std::size_t i = 0; i < c.src.size(); ++i) far_truth += (c.inlier[i] && c.src[i].norm() > 10) ? 1 : 0;
  ASSERT_GT(far_truth, 40);
  EXPECT_GE(far_inliers(*rm), 0.85 * far_truth);
  EXPECT_LT(far_inliers(*rf), 0.5 * far_truth);
  // with an isotropic floor only (no covariances) the gate is √χ² σ_floor
  const auto r0 = ransac_rigid(c.src, c.dst, {}, {}, maha);
  ASSERT_TRUE(r0);
}

TEST(RansacRigid, FailsOnPureNoiseAndTooFewPoints) {
  std::mt19937_64 rng(5);
  const Cloud c = make_cloud(core::Isometry3::Identity(), 100, 1.0, rng);  // all outliers
  VerificationOptions o;
  const auto r = ransac_rigid(c.src, c.dst, c.cs, c.cd, o);
  if (r) {
    EXPECT_LT(r->inliers.size(), 12u);  // never a consensus big enough to accept
  }
  EXPECT_FALSE(ransac_rigid({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}, {}, {}, o));
  EXPECT_FALSE(ransac_rigid({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 0, 0}}, {}, {}, o));
}

TEST(RansacPnp, RecoversRelativePoseFromPixels) {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 0.5);
  FeatureSet q;
  q.fx = q.fy = 450;
  q.cx = 376;
  q.cy = 240;
  q.T_B_C.linear() = core::R_B_C_forward();
  q.T_B_C.translation() = Eigen::Vector3d(0.1, 0, 0.8);
  const core::Isometry3 T_kf_q = planar_pose(0.8, 0.3, 0.25);
  const core::Isometry3 T_C_kf = q.T_B_C.inverse() * T_kf_q.inverse();
  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2f> px;
  std::vector<bool> in;
  while (X.size() < 150) {
    const Eigen::Vector3d p_kf(2 + 10 * U(rng), 8 * (U(rng) - 0.5), 2.5 * U(rng));
    const Eigen::Vector3d pc = T_C_kf * p_kf;
    if (pc.z() < 0.5) continue;
    Eigen::Vector2f uv(static_cast<float>(q.fx * pc.x() / pc.z() + q.cx + N(rng)),
                       static_cast<float>(q.fy * pc.y() / pc.z() + q.cy + N(rng)));
    if (uv.x() < 0 || uv.x() > 752 || uv.y() < 0 || uv.y() > 480) continue;
    const bool inlier = U(rng) > 0.4;
    if (!inlier) uv = Eigen::Vector2f(static_cast<float>(752 * U(rng)), static_cast<float>(480 * U(rng)));
    X.push_back(p_kf);
    px.push_back(uv);
    in.push_back(inlier);
  }
  VerificationOptions o;
  const auto r = ransac_pnp(X, px, q, o);
  ASSERT_TRUE(r);
  EXPECT_LT((r->T.translation() - T_kf_q.translation()).norm(), 0.05);
  EXPECT_LT(rot_err(r->T, T_kf_q), 0.01);
  int fp = 0;
  for (auto i : r->inliers) fp += in[i] ? 0 : 1;
  EXPECT_LE(fp, 3);
  EXPECT_GE(r->inliers.size(), 70u);
  // deterministic
  const auto r2 = ransac_pnp(X, px, q, o);
  ASSERT_TRUE(r2);
  EXPECT_EQ(r->inliers, r2->inliers);
  // degenerate: all points identical → no pose, no throw
  std::vector<Eigen::Vector3d> same(10, Eigen::Vector3d(5, 0, 1));
  std::vector<Eigen::Vector2f> spx(10, Eigen::Vector2f(300, 200));
  EXPECT_FALSE(ransac_pnp(same, spx, q, o));
  FeatureSet no_k;
  EXPECT_FALSE(ransac_pnp(X, px, no_k, o));
}

// Two FeatureSets sharing landmarks, for match_features / verify_matches.
void make_pair(const core::Isometry3& T_kf_q, FeatureSet& q, FeatureSet& kf, std::mt19937_64& rng, int n = 120) {
  std::uniform_real_distribution<double> U(0, 1);
  for (auto* s : {&q, &kf}) {
    s->fx = s->fy = 400;
    s->cx = 320;
    s->cy = 240;
    s->T_B_C.linear() = core::R_B_C_forward();
  }
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p_q(2 + 8 * U(rng), 6 * (U(rng) - 0.5), 2 * U(rng));
    const Descriptor d = testing::random_unit(rng);
    const Eigen::Vector3d p_kf = T_kf_q * p_q;
    const Eigen::Vector3d pc = q.T_B_C.inverse() * p_q;
    q.descriptors.push_back(testing::perturb(d, 0.02f, rng));
    q.pixels.emplace_back(static_cast<float>(400 * pc.x() / pc.z() + 320),
                          static_cast<float>(400 * pc.y() / pc.z() + 240));
    q.laplacian.push_back(1);
    q.has_point.push_back(1);
    q.points_B.push_back(p_q);
    q.cov_B.push_back(1e-4 * Eigen::Matrix3d::Identity());
    q.track_ids.push_back(static_cast<std::uint64_t>(1000 + i));
    q.landmark_ids.push_back(static_cast<std::uint64_t>(1000 + i));
    q.source_index.push_back(static_cast<std::uint32_t>(i));
    kf.descriptors.push_back(testing::perturb(d, 0.02f, rng));
    kf.pixels.emplace_back(0.f, 0.f);
    kf.laplacian.push_back(1);
    kf.has_point.push_back(1);
    kf.points_B.push_back(p_kf);
    kf.cov_B.push_back(1e-4 * Eigen::Matrix3d::Identity());
    kf.track_ids.push_back(static_cast<std::uint64_t>(i));
    kf.landmark_ids.push_back(static_cast<std::uint64_t>(i));
    kf.source_index.push_back(static_cast<std::uint32_t>(i));
  }
}

TEST(MatchFeatures, NearestWithRatioAndOneToOne) {
  std::mt19937_64 rng(7);
  FeatureSet q, kf;
  make_pair(core::Isometry3::Identity(), q, kf, rng, 50);
  VerificationOptions o;
  const std::vector<NodeId> nodes(q.size(), 0);
  const DirectIndex all(std::vector<NodeId>(kf.size(), 0));
  auto m = match_features(q, nodes, kf, all, o);
  ASSERT_EQ(m.size(), 50u);
  for (const auto& x : m) EXPECT_EQ(x.q, x.k);
  // a duplicated keyframe feature makes the ratio test refuse that query feature
  kf.descriptors[0] = kf.descriptors[1];
  m = match_features(q, nodes, kf, all, o);
  for (const auto& x : m) EXPECT_NE(x.q, 0u);
  // a keyframe feature claimed by two query features keeps only the closer one
  q.descriptors[2] = testing::perturb(q.descriptors[3], 0.005f, rng);
  o.ratio = 0.99;
  m = match_features(q, nodes, kf, all, o);
  int to3 = 0;
  for (const auto& x : m) to3 += x.k == 3 ? 1 : 0;
  EXPECT_EQ(to3, 1);
  // Laplacian sign mismatch
  o.ratio = 0.8;
  q.laplacian[10] = -1;
  m = match_features(q, nodes, kf, all, o);
  for (const auto& x : m) EXPECT_NE(x.q, 10u);
  // features in different direct-index nodes are never compared
  std::vector<NodeId> other(q.size(), 1);
  EXPECT_TRUE(match_features(q, other, kf, all, o).empty());
}

TEST(VerifyMatches, AcceptsPlanarMotionRejectsTiltAndFewMatches) {
  std::mt19937_64 rng(8);
  VerificationOptions o;
  {
    FeatureSet q, kf;
    const core::Isometry3 T = planar_pose(0.5, -0.2, 0.3);
    make_pair(T, q, kf, rng);
    const auto m =
        match_features(q, std::vector<NodeId>(q.size(), 0), kf, DirectIndex(std::vector<NodeId>(kf.size(), 0)), o);
    const auto v = verify_matches(q, kf, m, o);
    ASSERT_TRUE(v.ok) << v.reason;
    EXPECT_EQ(v.method, "3d3d");
    EXPECT_GE(v.inliers.size(), 110u);
    EXPECT_LT((v.T_kf_query.matrix() - T.matrix()).norm(), 0.02);
    // the same pairs through PnP (query pixels vs keyframe points)
    VerificationOptions p = o;
    p.mode = VerificationOptions::Mode::kPnp;
    const auto vp = verify_matches(q, kf, m, p);
    ASSERT_TRUE(vp.ok) << vp.reason;
    EXPECT_EQ(vp.method, "pnp");
    EXPECT_LT((vp.T_kf_query.translation() - T.translation()).norm(), 0.05);
    // auto falls back to PnP when the query has no 3D points
    FeatureSet mono = q;
    std::fill(mono.has_point.begin(), mono.has_point.end(), 0);
    const auto va = verify_matches(mono, kf, m, o);
    ASSERT_TRUE(va.ok) << va.reason;
    EXPECT_EQ(va.method, "pnp");
    // too few matches
    const std::vector<FeatureMatch> few(m.begin(), m.begin() + 5);
    EXPECT_EQ(verify_matches(q, kf, few, o).reason, "few_matches");
  }
  {
    FeatureSet q, kf;
    core::Isometry3 T = planar_pose(0.5, 0, 0.1);
    T.linear() = T.linear() * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()).toRotationMatrix();  // 29° roll
    make_pair(T, q, kf, rng);
    const auto m =
        match_features(q, std::vector<NodeId>(q.size(), 0), kf, DirectIndex(std::vector<NodeId>(kf.size(), 0)), o);
    EXPECT_EQ(verify_matches(q, kf, m, o).reason, "not_planar");
    VerificationOptions off = o;
    off.planar_check = false;
    EXPECT_TRUE(verify_matches(q, kf, m, off).ok);
  }
}

TEST(VerificationOptions, FromYaml) {
  auto n = core::ConfigNode::from_string(
      "mode: pnp\nratio: 0.7\nthreshold: fixed\ninlier_threshold_m: 0.2\nmin_inliers: 20\n");
  VerificationOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.mode, VerificationOptions::Mode::kPnp);
  EXPECT_DOUBLE_EQ(o.ratio, 0.7);
  EXPECT_EQ(o.threshold, VerificationOptions::Threshold::kFixed);
  EXPECT_EQ(o.min_inliers, 20);
  auto bad = core::ConfigNode::from_string("mode: lidar\n");
  EXPECT_THROW(o.load(bad), core::ConfigError);
  auto zero = core::ConfigNode::from_string("sigma_floor_m: 0\n");
  VerificationOptions z;
  EXPECT_THROW(z.load(zero), core::ConfigError);
}

}  // namespace
}  // namespace dvslam::place
