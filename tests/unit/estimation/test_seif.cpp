#include <gtest/gtest.h>

#include <Eigen/LU>
#include <numeric>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/seif.hpp"
#include "test_seif_support.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using namespace dvslam::estimation::testing;

namespace {

std::shared_ptr<const MeasurementModel> stereo() { return std::make_shared<StereoPointModel>(); }
std::shared_ptr<const MeasurementModel> range_bearing() { return std::make_shared<RangeBearingModel>(); }

Eigen::MatrixXd dense(const Seif& s) { return Eigen::MatrixXd(s.information_matrix()); }

double rel_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

SeifOptions reference_options() {
  SeifOptions o;
  o.max_active = 1000;
  o.sparsify = false;
  o.mean_recovery = SeifOptions::MeanRecovery::kExact;
  return o;
}

void run(SlamFilter& f, const SimProblem& p, int from, int to) {
  for (int k = from; k < to; ++k) {
    f.predict(p.steps[k].u);
    f.update(p.steps[k].obs);
  }
}

// The index of a landmark id in state order.
long index_of(const SlamFilter& f, std::uint64_t id) {
  const auto ids = f.landmark_ids();
  return std::find(ids.begin(), ids.end(), id) - ids.begin();
}

// ---------------------------------------------------------------------------------------------------
// SEIF with max_active ≥ N, no sparsification and exact recovery equals the EIF.
// ---------------------------------------------------------------------------------------------------
void expect_seif_equals_eif(std::shared_ptr<const MeasurementModel> model, unsigned seed) {
  const SimProblem p = make_problem(*model, 8, 80, seed);
  Seif seif(model, {}, reference_options());
  Eif eif(model);
  seif.initialize(p.r0, p.P0);
  eif.initialize(p.r0, p.P0);
  double worst_mu = 0, worst_Om = 0, worst_xi = 0;
  for (const auto& st : p.steps) {
    seif.predict(st.u);
    eif.predict(st.u);
    const auto rs = seif.update(st.obs);
    const auto re = eif.update(st.obs);
    EXPECT_EQ(rs.updates, re.updates);
    EXPECT_EQ(rs.new_landmarks, re.new_landmarks);
    worst_mu = std::max(worst_mu, max_state_diff(seif.mean_vector(), eif.mean_vector()));
    worst_Om = std::max(worst_Om, rel_diff(dense(seif), eif.information_matrix()));
    worst_xi = std::max(worst_xi, rel_diff(seif.information_vector(), eif.information_vector()));
  }
  EXPECT_EQ(seif.num_landmarks(), observed_landmarks(p));
  EXPECT_GE(seif.num_landmarks(), 6u);
  EXPECT_EQ(seif.active_ids().size(), seif.num_landmarks());
  EXPECT_LT(worst_mu, 1e-9) << model->name();
  EXPECT_LT(worst_Om, 1e-9) << model->name();
  EXPECT_LT(worst_xi, 1e-9) << model->name();
  EXPECT_LT((seif.pose_covariance() - eif.pose_covariance()).cwiseAbs().maxCoeff(), 1e-9);
  // The whole map (exact recovery) and the marginals agree too.
  const auto ms = seif.landmarks(), me = eif.landmarks();
  ASSERT_EQ(ms.size(), me.size());
  for (std::size_t i = 0; i < ms.size(); ++i) {
    EXPECT_EQ(ms[i].id, me[i].id);
    EXPECT_LT((ms[i].mean - me[i].mean).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((Eigen::MatrixXd(ms[i].covariance) - Eigen::MatrixXd(me[i].covariance)).cwiseAbs().maxCoeff(), 1e-9);
  }
  // With every landmark active and a blanket as large as the map, the Markov-blanket marginal is exact.
  const Observation& o = p.steps.back().obs.front();
  const auto is = seif.innovation(o, o.landmark_id), ie = eif.innovation(o, o.landmark_id);
  ASSERT_TRUE(is && ie);
  EXPECT_LT((Eigen::MatrixXd(is->S) - Eigen::MatrixXd(ie->S)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(is->mahalanobis2, ie->mahalanobis2, 1e-6);
}

}  // namespace

TEST(Seif, ExactWithoutSparsificationEqualsEifStereoPoint) { expect_seif_equals_eif(stereo(), 11); }
TEST(Seif, ExactWithoutSparsificationEqualsEifRangeBearing) { expect_seif_equals_eif(range_bearing(), 12); }

// ---------------------------------------------------------------------------------------------------
// Each step function on a hand-checkable 2-landmark case, against dense brute-force formulas.
// ---------------------------------------------------------------------------------------------------
namespace {

struct TwoLandmarks {
  std::shared_ptr<const MeasurementModel> model = stereo();
  Seif seif;
  Observation o1, o2;
  /// Known ids ungated unless asked (the library gates them).
  static FilterOptions ungated() {
    FilterOptions c;
    c.gate_known_ids = false;
    return c;
  }
  explicit TwoLandmarks(SeifOptions opt, FilterOptions common = ungated()) : seif(model, common, opt) {
    seif.initialize(core::Pose2(1.0, 2.0, 0.3), Eigen::Vector3d(0.01, 0.02, 0.003).asDiagonal());
    o1.landmark_id = 1;
    o1.z = Eigen::Vector3d(2.0, 0.5, 0.7);
    o1.R = Eigen::Vector3d(0.01, 0.02, 0.005).asDiagonal();
    o2.landmark_id = 2;
    o2.z = Eigen::Vector3d(3.0, -1.0, 1.1);
    o2.R = Eigen::Vector3d(0.03, 0.01, 0.02).asDiagonal();
    seif.observe(o1);
    seif.observe(o2);
  }
};

SeifOptions step_options() {
  SeifOptions o;
  o.refine = SeifOptions::Refine::kNone;  // isolate each step
  o.recovery_block = SeifOptions::RecoveryBlock::kCoordinate;
  o.recovery_sweeps = 0;
  o.recovery_batch = 0;
  return o;
}

}  // namespace

TEST(SeifSteps, LandmarkInitializationIsTheInformationFormOfTheAugmentation) {
  TwoLandmarks t(step_options());
  // Covariance of (r, m1, m2) by the covariance-form augmentation (§3.1) from P0.
  DenseEkf ekf(*t.model);
  ekf.initialize(core::Pose2(1.0, 2.0, 0.3), Eigen::Vector3d(0.01, 0.02, 0.003).asDiagonal());
  ekf.update({t.o1, t.o2});
  EXPECT_LT(rel_diff(dense(t.seif).inverse(), ekf.P()), 1e-12);
  EXPECT_LT(max_state_diff(t.seif.mean_vector(), ekf.X()), 1e-12);
  EXPECT_LT(rel_diff(dense(t.seif) * ekf.X(), t.seif.information_vector()), 1e-12);
  EXPECT_EQ(t.seif.active_ids(), (std::vector<std::uint64_t>{1, 2}));
}

TEST(SeifSteps, MotionUpdateMatchesDenseFormulaEvenWithAnApproximateMean) {
  TwoLandmarks t(step_options());
  // Make the filter's μ differ from Ω⁻¹ξ (as amortized recovery leaves it): the motion update must
  // still be exact for the model linearized at the filter's μ_r.
  FilterSnapshot s = t.seif.snapshot();
  s.mean(0) += 0.05;
  s.mean(2) += 0.02;
  s.mean(4) -= 0.1;
  t.seif.restore(s);
  const Eigen::MatrixXd Om = dense(t.seif);
  const Eigen::VectorXd xi = t.seif.information_vector();
  const Eigen::VectorXd mu = t.seif.mean_vector();
  const Eigen::VectorXd mu_star = Om.ldlt().solve(xi);
  Control u;
  u.v = 0.8;
  u.w = -0.4;
  u.dt = 0.25;
  u.M = Eigen::Vector2d(0.02, 0.01).asDiagonal();
  t.seif.predict(u);

  UnicycleModel motion;
  Eigen::Matrix3d F;
  Eigen::Matrix<double, 3, 2> Fu;
  const core::Pose2 r0(mu(0), mu(1), mu(2));
  const core::Pose2 r1 = motion.predict(r0, u, &F, &Fu);
  const Eigen::Matrix3d Q = motion.process_noise(Fu, u.M);
  const long n = Om.rows();
  Eigen::MatrixXd G = Eigen::MatrixXd::Identity(n, n);
  G.topLeftCorner<3, 3>() = F;
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(n, n);
  R.topLeftCorner<3, 3>() = Q;
  const Eigen::MatrixXd P_bar = G * Om.inverse() * G.transpose() + R;
  const Eigen::MatrixXd Om_bar = P_bar.inverse();
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  b.head<3>() = Eigen::Vector3d(r1.x, r1.y, r0.theta + u.w * u.dt) - F * mu.head<3>();
  const Eigen::VectorXd xi_bar = Om_bar * (G * mu_star + b);

  EXPECT_LT(rel_diff(dense(t.seif), Om_bar), 1e-10);
  EXPECT_LT(rel_diff(t.seif.information_vector(), xi_bar), 1e-10);
  // μ̄ = μ + F_xᵀ δ: the pose moves, the landmarks do not.
  const Eigen::VectorXd mu_bar = t.seif.mean_vector();
  EXPECT_NEAR(mu_bar(0), r1.x, 1e-12);
  EXPECT_NEAR(mu_bar(1), r1.y, 1e-12);
  EXPECT_NEAR(mu_bar(2), r1.theta, 1e-12);
  EXPECT_EQ(mu_bar.tail(n - 3), mu.tail(n - 3));
  // The pitfall of §5.4: with R in place of Q⁻¹ in κ the result would differ; the formula must see Q.
  const Eigen::MatrixXd Phi = [&] {
    Eigen::MatrixXd Gi = G.inverse();
    return Eigen::MatrixXd(Gi.transpose() * Om * Gi);
  }();
  const Eigen::Matrix3d W = (Q.inverse() + Phi.topLeftCorner<3, 3>()).inverse();
  const Eigen::MatrixXd kappa = Phi.leftCols(3) * W * Phi.topRows(3);
  EXPECT_LT(rel_diff(dense(t.seif), Phi - kappa), 1e-10);
}

TEST(SeifSteps, MeasurementUpdateAddsHtRinvHAndPlusHmu) {
  TwoLandmarks t(step_options());
  const Eigen::MatrixXd Om = dense(t.seif);
  const Eigen::VectorXd xi = t.seif.information_vector();
  const Eigen::VectorXd mu = t.seif.mean_vector();
  Observation o = t.o1;
  o.z = Eigen::Vector3d(2.05, 0.45, 0.72);
  MatX3 Hr;
  MatX6 Hm;
  const auto zh = t.model->predict(t.seif.pose(), VecX6(mu.segment(3, 3)), &Hr, &Hm);
  ASSERT_TRUE(zh);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, mu.size());
  H.leftCols(3) = Hr;
  H.middleCols(3, 3) = Hm;
  const Eigen::MatrixXd Rinv = Eigen::MatrixXd(o.R).inverse();
  const Eigen::VectorXd e = o.z - *zh;
  EXPECT_EQ(t.seif.observe(o), 1u);
  EXPECT_LT(rel_diff(dense(t.seif), Om + H.transpose() * Rinv * H), 1e-13);
  EXPECT_LT(rel_diff(t.seif.information_vector(), xi + H.transpose() * Rinv * (e + H * mu)), 1e-13);
}

TEST(SeifSteps, SparsificationMatchesTable12_4) {
  // Three landmarks: first deactivate m3 (m⁻ = ∅), then m2 with m3 passive (m⁺ = {m1}, m⁰ = {m2},
  // m⁻ = {m3}); each against the dense PR formula with explicit projection matrices S.
  TwoLandmarks t(step_options());
  Observation o3;
  o3.landmark_id = 3;
  o3.z = Eigen::Vector3d(1.5, 2.0, 0.4);
  o3.R = Eigen::Vector3d(0.02, 0.02, 0.01).asDiagonal();
  t.seif.observe(o3);
  Control u;
  u.v = 0.5;
  u.w = 0.2;
  u.dt = 0.5;
  t.seif.predict(u);  // links the three landmarks to each other
  t.seif.observe(t.o1);

  for (const auto& [m0, keep] :
       std::vector<std::pair<std::uint64_t, std::vector<std::uint64_t>>>{{3, {1, 2}}, {2, {1}}}) {
    const Eigen::MatrixXd Om = dense(t.seif);
    const Eigen::VectorXd xi = t.seif.information_vector();
    const Eigen::VectorXd mu = t.seif.mean_vector();
    const long n = Om.rows();
    auto cols_of = [&](std::uint64_t id) { return 3 + 3 * index_of(t.seif, id); };
    auto S_of = [&](bool with_pose, const std::vector<std::uint64_t>& ids) {
      Eigen::MatrixXd S = Eigen::MatrixXd::Zero(n, (with_pose ? 3 : 0) + 3 * static_cast<long>(ids.size()));
      long c = 0;
      if (with_pose) {
        S.topLeftCorner<3, 3>().setIdentity();
        c = 3;
      }
      for (auto id : ids) {
        S.block(cols_of(id), c, 3, 3).setIdentity();
        c += 3;
      }
      return S;
    };
    std::vector<std::uint64_t> xpm0 = keep;
    xpm0.push_back(m0);
    const Eigen::MatrixXd S_xp0 = S_of(true, xpm0), S_0 = S_of(false, {m0}), S_x0 = S_of(true, {m0}),
                          S_x = S_of(true, {});
    const Eigen::MatrixXd Om0 = S_xp0 * S_xp0.transpose() * Om * S_xp0 * S_xp0.transpose();
    const Eigen::MatrixXd expected = Om - Om0 * S_0 * (S_0.transpose() * Om0 * S_0).inverse() * S_0.transpose() * Om0 +
                                     Om0 * S_x0 * (S_x0.transpose() * Om0 * S_x0).inverse() * S_x0.transpose() * Om0 -
                                     Om * S_x * (S_x.transpose() * Om * S_x).inverse() * S_x.transpose() * Om;
    t.seif.sparsify({m0});
    const Eigen::MatrixXd got = dense(t.seif);
    EXPECT_LT(rel_diff(got, expected), 1e-10) << "deactivating " << m0;
    EXPECT_LT(rel_diff(t.seif.information_vector(), xi + (expected - Om) * mu), 1e-10);
    // The pose is no longer linked to m0, and Ω stays positive definite.
    EXPECT_EQ(got.block(0, cols_of(m0), 3, 3).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_GT(min_eigenvalue(got), 0.0);
    EXPECT_EQ(t.seif.active_ids(), keep);
    // The filter's mean is unchanged by sparsification.
    EXPECT_EQ(t.seif.mean_vector(), mu);
  }
}

TEST(SeifSteps, CoordinateDescentStepAndConvergence) {
  TwoLandmarks t(step_options());
  Control u;
  u.v = 0.5;
  u.w = 0.2;
  u.dt = 0.5;
  t.seif.predict(u);
  t.seif.observe(t.o1);  // μ is now stale (refinement off)
  Eigen::MatrixXd Om = dense(t.seif);
  Eigen::VectorXd xi = t.seif.information_vector();
  Eigen::VectorXd mu = t.seif.mean_vector();
  ASSERT_GT((Om.ldlt().solve(xi) - mu).norm(), 1e-6);
  // One sweep = pose then the active landmarks (1, 2), each μ_i = Ω_ii⁻¹ (ξ_i − Σ_{k≠i} Ω_ik μ_k).
  Eigen::VectorXd expect = mu;
  for (long off : {0L, 3L, 6L}) {
    const Eigen::VectorXd rhs =
        xi.segment(off, 3) - Om.middleRows(off, 3) * expect + Om.block(off, off, 3, 3) * expect.segment(off, 3);
    expect.segment(off, 3) = Om.block(off, off, 3, 3).inverse() * rhs;
  }
  t.seif.recover_mean_amortized(1, 0);
  EXPECT_LT((t.seif.mean_vector() - expect).cwiseAbs().maxCoeff(), 1e-12);
  // Repeated sweeps converge to the exact mean.
  t.seif.recover_mean_amortized(200, 2);
  EXPECT_LT((t.seif.mean_vector() - Om.ldlt().solve(xi)).cwiseAbs().maxCoeff(), 1e-10);
  // Exact recovery too.
  TwoLandmarks t2(step_options());
  t2.seif.predict(u);
  t2.seif.observe(t2.o1);
  ASSERT_TRUE(t2.seif.recover_mean_exact());
  EXPECT_LT((t2.seif.mean_vector() - Om.ldlt().solve(xi)).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SeifSteps, JointActiveSolveIsExactForTheActiveRows) {
  TwoLandmarks t(step_options());
  Observation o3;
  o3.landmark_id = 3;
  o3.z = Eigen::Vector3d(1.5, 2.0, 0.4);
  o3.R = Eigen::Vector3d(0.02, 0.02, 0.01).asDiagonal();
  t.seif.observe(o3);
  Control u;
  u.v = 0.5;
  u.w = 0.2;
  u.dt = 0.5;
  t.seif.predict(u);
  t.seif.sparsify({3});  // m3 passive, linked to m1 and m2
  t.seif.observe(t.o1);
  t.seif.observe(t.o2);
  const Eigen::MatrixXd Om = dense(t.seif);
  const Eigen::VectorXd xi = t.seif.information_vector();
  const Eigen::VectorXd before = t.seif.mean_vector();
  t.seif.recover_active_joint();
  const Eigen::VectorXd mu = t.seif.mean_vector();
  // Rows of the pose, m1, m2 solved exactly with m3 held; m3 untouched.
  EXPECT_LT((Om * mu - xi).head(9).cwiseAbs().maxCoeff(), 1e-9 * xi.cwiseAbs().maxCoeff());
  EXPECT_EQ(mu.tail(3), before.tail(3));
  const Eigen::VectorXd expect_head =
      Om.topLeftCorner(9, 9).ldlt().solve(xi.head(9) - Om.topRightCorner(9, 3) * before.tail(3));
  EXPECT_LT((mu.head(9) - expect_head).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(Seif, AmortizedRecoveryIsExactWhenEveryLandmarkIsActive) {
  // All landmarks active (A ≥ N, no sparsification): the joint pose + active solve is the exact mean,
  // so the amortized SEIF re-linearized after each observation is the EIF.
  auto model = range_bearing();
  const SimProblem p = make_problem(*model, 8, 80, 13);
  SeifOptions opt;
  opt.max_active = 100;
  opt.sparsify = false;
  opt.refine = SeifOptions::Refine::kJoint;
  Seif seif(model, {}, opt);
  Eif eif(model);
  seif.initialize(p.r0, p.P0);
  eif.initialize(p.r0, p.P0);
  double worst = 0;
  for (const auto& st : p.steps) {
    seif.predict(st.u);
    eif.predict(st.u);
    seif.update(st.obs);
    eif.update(st.obs);
    worst = std::max(worst, max_state_diff(seif.mean_vector(), eif.mean_vector()));
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(SeifSteps, ReactivatedPassiveLandmarkIsRefreshedBeforeLinearization) {
  TwoLandmarks t(step_options());
  Control u;
  u.v = 0.3;
  u.dt = 0.5;
  t.seif.predict(u);
  t.seif.sparsify({2});
  ASSERT_EQ(t.seif.active_ids(), (std::vector<std::uint64_t>{1}));
  t.seif.observe(t.o1);
  const Eigen::MatrixXd Om = dense(t.seif);
  const Eigen::VectorXd xi = t.seif.information_vector();
  Eigen::VectorXd mu = t.seif.mean_vector();
  // Expected: m2 gets one coordinate-descent step, then the update linearized there.
  const long o = 6;
  mu.segment(o, 3) = Om.block(o, o, 3, 3).inverse() *
                     (xi.segment(o, 3) - Om.middleRows(o, 3) * mu + Om.block(o, o, 3, 3) * mu.segment(o, 3));
  MatX3 Hr;
  MatX6 Hm;
  Observation ob = t.o2;
  ob.z(0) += 0.03;
  const auto zh = t.model->predict(t.seif.pose(), VecX6(mu.segment(o, 3)), &Hr, &Hm);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, mu.size());
  H.leftCols(3) = Hr;
  H.middleCols(o, 3) = Hm;
  const Eigen::MatrixXd Rinv = Eigen::MatrixXd(ob.R).inverse();
  t.seif.observe(ob);
  EXPECT_EQ(t.seif.active_ids(), (std::vector<std::uint64_t>{1, 2}));
  EXPECT_LT(rel_diff(dense(t.seif), Om + H.transpose() * Rinv * H), 1e-13);
  EXPECT_LT(rel_diff(t.seif.information_vector(), xi + H.transpose() * Rinv * (ob.z - *zh + H * mu)), 1e-13);
}

// ---------------------------------------------------------------------------------------------------
// Sparsification on longer runs: Ω stays positive definite, the active set stays bounded, the
// estimate stays close to the EIF and its pose covariance is not grossly overconfident.
// ---------------------------------------------------------------------------------------------------
TEST(Seif, SparsificationNeverMakesOmegaIndefinite) {
  for (auto model : {stereo(), range_bearing()}) {
    for (int A : {1, 2, 4}) {
      SeifOptions opt;
      opt.sparsification = SeifOptions::Sparsification::kPr;  // a hard bound on the active set (ESEIF: the test below)
      opt.max_active = A;
      const SimProblem p = make_problem(*model, 12, 150, 20 + A);
      Seif seif(model, {}, opt);
      seif.initialize(p.r0, p.P0);
      for (const auto& st : p.steps) {
        seif.predict(st.u);
        seif.update(st.obs);
        ASSERT_LE(seif.active_ids().size(), static_cast<std::size_t>(A));
        const Eigen::MatrixXd Om = dense(seif);
        // Relative to the scale of Ω: a clear margin, not just non-negative.
        ASSERT_GT(min_eigenvalue(Om) / Om.diagonal().maxCoeff(), 1e-14) << model->name() << " A=" << A;
      }
      EXPECT_GT(seif.stats().sparsifications, 0u);
    }
  }
}

struct SparsifiedRun {
  double rmse_seif{0}, rmse_eif{0}, anees{0};
};

// Ten small stereo worlds with A = 6, below the ~8 landmarks in view: sparsification at work every step.
SparsifiedRun run_sparsified(const std::string& sparsification) {
  auto model = stereo();
  double se_seif = 0, se_eif = 0, nees = 0;
  int count = 0;
  for (unsigned seed = 0; seed < 10; ++seed) {
    const SimProblem p = make_problem(*model, 14, 120, 100 + seed);
    SeifOptions opt;
    opt.max_active = 6;
    opt.sparsification = sparsification == "eseif" ? SeifOptions::Sparsification::kEseif : SeifOptions::Sparsification::kPr;
    Seif seif(model, {}, opt);
    Eif eif(model);
    seif.initialize(p.r0, p.P0);
    eif.initialize(p.r0, p.P0);
    for (const auto& st : p.steps) {
      seif.predict(st.u);
      eif.predict(st.u);
      seif.update(st.obs);
      eif.update(st.obs);
      const Eigen::Vector2d es(seif.pose().x - st.truth.x, seif.pose().y - st.truth.y);
      const Eigen::Vector2d ee(eif.pose().x - st.truth.x, eif.pose().y - st.truth.y);
      se_seif += es.squaredNorm();
      se_eif += ee.squaredNorm();
      Eigen::Vector3d e3(es.x(), es.y(), core::wrap_angle(seif.pose().theta - st.truth.theta));
      nees += e3.dot(seif.pose_covariance().ldlt().solve(e3));
      ++count;
    }
  }
  SparsifiedRun r;
  r.rmse_seif = std::sqrt(se_seif / count);
  r.rmse_eif = std::sqrt(se_eif / count);
  r.anees = nees / count;
  std::printf("small world, %s: position RMSE SEIF %.4f m, EIF %.4f m; SEIF pose ANEES %.2f (dof 3)\n",
              sparsification.c_str(), r.rmse_seif, r.rmse_eif, r.anees);
  return r;
}

TEST(Seif, SparsifiedEstimateStaysCloseToEifAndConsistent) {
  // PR's sparsification is known to make the estimate overconfident, more so the smaller A is relative
  // to what is in view (ANEES 5.7 at A = 6 when a step was linearized at one mean, 3.9 with the
  // per-observation refinement, against 3.1 for the EIF); the ESEIF discards information instead
  // (2.95 at A = 6, RMSE 1.33 × the EIF's).
  const SparsifiedRun pr = run_sparsified("pr");
  const SparsifiedRun es = run_sparsified("eseif");
  RecordProperty("anees_pr", std::to_string(pr.anees));
  RecordProperty("anees_eseif", std::to_string(es.anees));
  EXPECT_LT(pr.rmse_seif, 1.2 * pr.rmse_eif);
  EXPECT_LT(pr.anees, 3.0 * 3.0);  // not grossly overconfident
  EXPECT_LT(es.rmse_seif, 1.5 * es.rmse_eif);
  EXPECT_LT(es.anees, 4.0);            // consistent (3 expected)
  EXPECT_LT(es.anees, pr.anees - 0.5);  // and clearly less overconfident than PR's
}

// ESEIF: every relocalization leaves at most max_active landmarks active, Ω stays positive definite,
// and — because it only marginalizes and discards — its pose covariance is never below the EIF's
// (PR's sparsification, which invents independence, goes below it).
TEST(Seif, EseifIsConservativeAgainstTheEif) {
  for (auto model : {stereo(), range_bearing()}) {
    SCOPED_TRACE(model->name());
    double worst_eseif = 0, worst_pr = 0;  // most negative eigenvalue of P_seif − P_eif relative to P_eif
    std::uint64_t relocations = 0;
    for (const std::string kind : {"eseif", "pr"}) {
      SeifOptions opt = reference_options();
      opt.sparsify = true;
      opt.max_active = 4;
      opt.relocation_landmarks = 3;
      opt.sparsification = std::string(kind) == "eseif" ? SeifOptions::Sparsification::kEseif : SeifOptions::Sparsification::kPr;
      const SimProblem p = make_problem(*model, 12, 150, 77);
      Seif seif(model, {}, opt);
      Eif eif(model);
      seif.initialize(p.r0, p.P0);
      eif.initialize(p.r0, p.P0);
      double worst = 0;
      for (const auto& st : p.steps) {
        seif.predict(st.u);
        eif.predict(st.u);
        const std::uint64_t before = seif.stats().relocations;
        seif.update(st.obs);
        eif.update(st.obs);
        if (kind == "eseif" && seif.stats().relocations > before) {
          ASSERT_LE(seif.active_ids().size(), 3u);
        }
        const Eigen::MatrixXd Om = dense(seif);
        ASSERT_GT(min_eigenvalue(Om) / Om.diagonal().maxCoeff(), 1e-14) << kind;
        const Eigen::Matrix3d Pe = eif.pose_covariance();
        const Eigen::LLT<Eigen::Matrix3d> L(Pe);
        const Eigen::Matrix3d Li = L.matrixL().solve(Eigen::Matrix3d::Identity());
        // Whitened by the EIF's covariance: eigenvalues of Lᵢ (P_seif − P_eif) Lᵢᵀ ≥ −tol.
        const Eigen::Matrix3d W = Li * (seif.pose_covariance() - Pe) * Li.transpose();
        worst = std::min(worst, min_eigenvalue(0.5 * (W + W.transpose())));
      }
      if (kind == "eseif") {
        worst_eseif = worst;
        relocations = seif.stats().relocations;
      } else {
        worst_pr = worst;
      }
    }
    EXPECT_GT(relocations, 10u);
    // Linearization points differ slightly between the two filters: a small tolerance, far from PR's.
    EXPECT_GT(worst_eseif, -0.05);
    EXPECT_LT(worst_pr, -0.2);
    std::printf("%s: min eig of whitened P_seif - P_eif: eseif %.3f, pr %.3f (%llu relocations)\n",
                model->name().c_str(), worst_eseif, worst_pr, static_cast<unsigned long long>(relocations));
  }
}

// ---------------------------------------------------------------------------------------------------
// Queries: exact map, marginals, pose covariance.
// ---------------------------------------------------------------------------------------------------
TEST(Seif, MapOutputUsesExactRecoveryAndMarginals) {
  auto model = range_bearing();
  const SimProblem p = make_problem(*model, 10, 100, 31);
  SeifOptions opt;
  opt.max_active = 3;
  Seif seif(model, {}, opt);
  seif.initialize(p.r0, p.P0);
  run(seif, p, 0, 100);
  const Eigen::MatrixXd Om = dense(seif);
  const Eigen::VectorXd mu_exact = Om.ldlt().solve(seif.information_vector());
  const Eigen::MatrixXd P = Om.inverse();
  const Eigen::VectorXd mu_before = seif.mean_vector();
  const auto map = seif.landmarks();
  ASSERT_EQ(map.size(), 10u);
  for (std::size_t i = 0; i < map.size(); ++i) {
    EXPECT_LT((Eigen::VectorXd(map[i].mean) - mu_exact.segment(3 + 2 * i, 2)).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((Eigen::MatrixXd(map[i].covariance) - P.block(3 + 2 * i, 3 + 2 * i, 2, 2)).cwiseAbs().maxCoeff(), 1e-9);
    // The Markov-blanket marginal conditions on the rest: never larger than the exact marginal.
    const auto one = seif.landmark(map[i].id);
    ASSERT_TRUE(one);
    EXPECT_GE(min_eigenvalue(P.block(3 + 2 * i, 3 + 2 * i, 2, 2) - Eigen::MatrixXd(one->covariance)), -1e-12);
    EXPECT_GT(min_eigenvalue(Eigen::MatrixXd(one->covariance)), 0.0);
  }
  EXPECT_EQ(seif.mean_vector(), mu_before);  // landmarks() leaves the filter alone
  EXPECT_LT((seif.pose_covariance() - P.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-9);
  // Blanket covariances for the map above the threshold; blanket pose covariance is overconfident.
  SeifOptions ob = opt;
  ob.exact_map_covariance_max = 0;
  ob.pose_covariance = SeifOptions::PoseCovariance::kBlanket;
  Seif s2(model, {}, ob);
  s2.restore(seif.snapshot());
  const auto map2 = s2.landmarks();
  for (std::size_t i = 0; i < map2.size(); ++i)
    EXPECT_LT((Eigen::MatrixXd(map2[i].covariance) - Eigen::MatrixXd(seif.landmark(map2[i].id)->covariance)).norm(),
              1e-12);
  EXPECT_GE(min_eigenvalue(P.topLeftCorner<3, 3>() - s2.pose_covariance()), -1e-12);
  // recover_mean_exact() replaces the amortized mean.
  ASSERT_TRUE(seif.recover_mean_exact());
  EXPECT_LT(max_state_diff(seif.mean_vector(), mu_exact), 1e-9);
}

// ---------------------------------------------------------------------------------------------------
// Exact recovery by conjugate gradients (exact_cg_min_dim) on a sparsified 63-dimensional state.
// ---------------------------------------------------------------------------------------------------
namespace {

// 20 stereo points on a ring, A = 4 (most landmarks passive, their amortized means stale), 320 steps
// (more than a lap: the loop is closed), n = 3 + 3·N.
struct CgFixture {
  std::shared_ptr<const MeasurementModel> model = stereo();
  FilterSnapshot state;
  Eigen::VectorXd mu_dense;  // Ω⁻¹ ξ by a dense LDLT: a reference independent of both solvers
  CgFixture() {
    const SimProblem p = make_problem(*model, 20, 320, 71);
    SeifOptions o;
    o.max_active = 4;
    Seif s(model, {}, o);
    s.initialize(p.r0, p.P0);
    run(s, p, 0, 320);
    state = s.snapshot();
    mu_dense = dense(s).ldlt().solve(s.information_vector());
  }
  // A filter in the fixture's state with these CG options (exact_map_covariance_max 0: landmarks()
  // needs the means only).
  std::unique_ptr<Seif> make(int cg_min_dim, int cg_max_iterations = 0) const {
    SeifOptions o;
    o.max_active = 4;
    o.exact_map_covariance_max = 0;
    o.exact_cg_min_dim = cg_min_dim;
    o.exact_cg_max_iterations = cg_max_iterations;
    auto s = std::make_unique<Seif>(model, FilterOptions{}, o);
    s->restore(state);
    return s;
  }
};

}  // namespace

TEST(SeifExactCg, ConjugateGradientMeanEqualsTheCholeskyMean) {
  const CgFixture f;
  const auto n = f.state.mean.size();
  ASSERT_GE(n, 45);
  // Not a trivial solve: the warm start (the filter's amortized μ) is far from the exact mean.
  ASSERT_GT(max_state_diff(f.state.mean, f.mu_dense), 1e-4);
  auto cg = f.make(static_cast<int>(n) - 3), chol = f.make(0);
  // The map output.
  const auto map_cg = cg->landmarks(), map_chol = chol->landmarks();
  ASSERT_EQ(map_cg.size(), f.state.landmarks.size());
  ASSERT_EQ(map_chol.size(), f.state.landmarks.size());
  double worst = 0;
  for (std::size_t i = 0; i < map_cg.size(); ++i) {
    EXPECT_EQ(map_cg[i].id, map_chol[i].id);
    worst = std::max(worst, (map_cg[i].mean - map_chol[i].mean).cwiseAbs().maxCoeff());
    EXPECT_EQ(Eigen::MatrixXd(map_cg[i].covariance), Eigen::MatrixXd(map_chol[i].covariance));  // blanket, alike
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_EQ(cg->mean_vector(), f.state.mean);  // landmarks() leaves the filter alone
  // recover_mean_exact().
  ASSERT_TRUE(cg->recover_mean_exact());
  ASSERT_TRUE(chol->recover_mean_exact());
  EXPECT_LT(max_state_diff(cg->mean_vector(), chol->mean_vector()), 1e-9);
  EXPECT_LT(max_state_diff(cg->mean_vector(), f.mu_dense), 1e-9);
  // The solves really took the paths claimed.
  const SeifStats a = cg->stats(), b = chol->stats();
  EXPECT_EQ(a.exact_cg, 2u);
  EXPECT_EQ(a.exact_cg_failed, 0u);
  EXPECT_EQ(a.exact_cholesky, 0u);
  EXPECT_LE(a.exact_cg_last_residual, 1e-12);
  EXPECT_GT(a.exact_cg_last_iterations, 0);
  EXPECT_LE(a.exact_cg_last_iterations, n);
  EXPECT_EQ(b.exact_cg, 0u);
  EXPECT_EQ(b.exact_cholesky, 2u);
  // Warm start: from the exact mean now in the filter, (next to) no iteration is needed.
  cg->landmarks();
  EXPECT_LE(cg->stats().exact_cg_last_iterations, 1);
  // Below exact_cg_min_dim: Cholesky.
  auto small = f.make(static_cast<int>(n) + 1);
  small->landmarks();
  EXPECT_EQ(small->stats().exact_cg, 0u);
  EXPECT_EQ(small->stats().exact_cholesky, 1u);
}

// ---------------------------------------------------------------------------------------------------
// Archiving (the pipeline's active window): exact marginalization out of (Ω, ξ), re-insertion.
// ---------------------------------------------------------------------------------------------------
namespace {

/// Ω and ξ with the state entries of `drop` (landmark indices) marginalized out: the Schur complement.
std::pair<Eigen::MatrixXd, Eigen::VectorXd> marginalize_dense(const Eigen::MatrixXd& Om, const Eigen::VectorXd& xi,
                                                              const std::vector<long>& drop, int D) {
  std::vector<long> keep, gone;
  for (long r = 0; r < Om.rows(); ++r) {
    const long lm = r < 3 ? -1 : (r - 3) / D;
    (std::find(drop.begin(), drop.end(), lm) != drop.end() ? gone : keep).push_back(r);
  }
  auto sub = [](const Eigen::MatrixXd& M, const std::vector<long>& a, const std::vector<long>& b) {
    Eigen::MatrixXd S(static_cast<Eigen::Index>(a.size()), static_cast<Eigen::Index>(b.size()));
    for (std::size_t i = 0; i < a.size(); ++i)
      for (std::size_t j = 0; j < b.size(); ++j)
        S(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = M(a[i], b[j]);
    return S;
  };
  auto subv = [](const Eigen::VectorXd& v, const std::vector<long>& a) {
    Eigen::VectorXd S(static_cast<Eigen::Index>(a.size()));
    for (std::size_t i = 0; i < a.size(); ++i) S(static_cast<Eigen::Index>(i)) = v(a[i]);
    return S;
  };
  const Eigen::MatrixXd Okb = sub(Om, keep, gone);
  const Eigen::LLT<Eigen::MatrixXd> Obb(sub(Om, gone, gone));
  return {sub(Om, keep, keep) - Okb * Obb.solve(Okb.transpose()), subv(xi, keep) - Okb * Obb.solve(subv(xi, gone))};
}

std::unique_ptr<Seif> archiving_seif(const CgFixture& f, bool archiving = true) {
  SeifOptions o;
  o.max_active = 4;
  o.archiving = archiving;
  auto s = std::make_unique<Seif>(f.model, FilterOptions{}, o);
  s->restore(f.state);
  return s;
}

}  // namespace

TEST(SeifArchiving, RemovingLandmarksIsTheirExactMarginalization) {
  const CgFixture f;
  auto s = archiving_seif(f);
  ASSERT_TRUE(s->supports_archiving());
  const std::vector<std::uint64_t> ids = s->landmark_ids();
  const std::vector<std::uint64_t> active = s->active_ids();
  ASSERT_EQ(active.size(), 4u);
  // Two passive landmarks linked to each other (fill-in between their neighbours), one active one.
  std::vector<std::uint64_t> out;
  for (std::uint64_t id : ids)
    if (std::find(active.begin(), active.end(), id) == active.end() && out.size() < 2) out.push_back(id);
  out.push_back(active[1]);
  std::vector<long> drop;
  for (std::uint64_t id : out) drop.push_back(index_of(*s, id));
  const Eigen::MatrixXd Om0 = dense(*s);
  const Eigen::VectorXd xi0 = s->information_vector();
  const auto [Om_ref, xi_ref] = marginalize_dense(Om0, xi0, drop, 3);
  const Eigen::VectorXd mu_exact0 = Om0.ldlt().solve(xi0);
  const Eigen::VectorXd mu_amortized0 = s->mean_vector();
  const std::size_t links0 = s->stats().links;

  ASSERT_EQ(s->remove_landmarks(out), 3u);
  EXPECT_EQ(s->num_landmarks(), ids.size() - 3);
  for (std::uint64_t id : out) EXPECT_FALSE(s->has_landmark(id));
  // The others keep their order (state order = the reference's kept rows).
  std::vector<std::uint64_t> kept;
  for (std::uint64_t id : ids)
    if (std::find(out.begin(), out.end(), id) == out.end()) kept.push_back(id);
  EXPECT_EQ(s->landmark_ids(), kept);
  // (Ω, ξ) are the Schur complement of the dropped rows.
  EXPECT_LT(rel_diff(dense(*s), Om_ref), 1e-10);
  EXPECT_LT(rel_diff(s->information_vector(), xi_ref), 1e-10);
  EXPECT_GE(s->stats().links, links0 / 2);  // fill-in among the neighbours, not a dense matrix
  // So the exact means of the rest are unchanged, and so are the filter's amortized ones.
  const Eigen::VectorXd mu_exact1 = dense(*s).ldlt().solve(s->information_vector());
  std::vector<long> keep_rows;
  for (long r = 0; r < mu_exact0.size(); ++r)
    if (r < 3 || std::find(drop.begin(), drop.end(), (r - 3) / 3) == drop.end()) keep_rows.push_back(r);
  ASSERT_EQ(static_cast<long>(keep_rows.size()), mu_exact1.size());
  double worst_exact = 0, worst_amortized = 0;
  for (std::size_t k = 0; k < keep_rows.size(); ++k) {
    const auto kk = static_cast<Eigen::Index>(k);
    worst_exact = std::max(worst_exact, std::abs(mu_exact1(kk) - mu_exact0(keep_rows[k])));
    worst_amortized = std::max(worst_amortized, std::abs(s->mean_vector()(kk) - mu_amortized0(keep_rows[k])));
  }
  EXPECT_LT(worst_exact, 1e-9);
  EXPECT_EQ(worst_amortized, 0.0);
  // The active landmark's neighbours became active; the next update's sparsification bounds them again,
  // and the filter goes on (Ω stays PD; a removed id observed again starts a new landmark).
  EXPECT_GT(s->active_ids().size(), 3u);
  const SimProblem p = make_problem(*f.model, 20, 360, 71);
  run(*s, p, 320, 360);
  EXPECT_LE(s->active_ids().size(), 4u);
  EXPECT_EQ(Eigen::LLT<Eigen::MatrixXd>(dense(*s)).info(), Eigen::Success);
  EXPECT_TRUE(s->recover_mean_exact());
  EXPECT_LT(std::hypot(s->pose().x - p.steps[359].truth.x, s->pose().y - p.steps[359].truth.y), 0.5);
}

TEST(SeifArchiving, AnInsertedLandmarkCarriesItsMeanAndCovarianceAndNothingElse) {
  const CgFixture f;
  auto s = archiving_seif(f);
  const std::vector<std::uint64_t> active = s->active_ids();
  std::uint64_t id = 0;
  for (std::uint64_t c : s->landmark_ids())
    if (std::find(active.begin(), active.end(), c) == active.end()) id = c;
  const LandmarkEstimate est = *s->landmark(id);
  ASSERT_EQ(s->remove_landmarks({id}), 1u);
  const Eigen::VectorXd mu_before = dense(*s).ldlt().solve(s->information_vector());
  EXPECT_FALSE(s->insert_landmark(*s->landmark(s->landmark_ids().front())));  // already present
  LandmarkEstimate bad = est;
  bad.covariance = -bad.covariance;
  EXPECT_FALSE(s->insert_landmark(bad));  // not positive definite
  ASSERT_TRUE(s->insert_landmark(est));
  ASSERT_TRUE(s->has_landmark(id));
  const long i = index_of(*s, id);
  ASSERT_EQ(i, static_cast<long>(s->num_landmarks()) - 1);  // appended
  const Eigen::MatrixXd Om = dense(*s);
  const Eigen::Index o = 3 + 3 * i;
  EXPECT_LT(rel_diff(Om.block(o, o, 3, 3), Eigen::Matrix3d(est.covariance.topLeftCorner(3, 3)).inverse()), 1e-12);
  EXPECT_EQ(Om.block(o, 0, 3, o).cwiseAbs().maxCoeff(), 0.0);  // no links
  const Eigen::VectorXd mu = Om.ldlt().solve(s->information_vector());
  EXPECT_LT((mu.segment(o, 3) - est.mean.head(3)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(max_state_diff(mu.head(o), mu_before), 1e-9);
  EXPECT_LT((s->landmark(id)->mean - est.mean).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SeifArchiving, OffByDefault) {
  const CgFixture f;
  auto s = archiving_seif(f, false);
  EXPECT_FALSE(s->supports_archiving());
  const std::uint64_t id = s->landmark_ids().front();
  const LandmarkEstimate est = *s->landmark(id);
  EXPECT_EQ(s->remove_landmarks({id}), 0u);
  EXPECT_TRUE(s->has_landmark(id));
  LandmarkEstimate other = est;
  other.id = 987654321;
  EXPECT_FALSE(s->insert_landmark(other));
  EXPECT_EQ(s->num_landmarks(), f.state.landmarks.size());
}

TEST(SeifExactCg, FallsBackToCholeskyWhenCgDoesNotConverge) {
  const CgFixture f;
  // Two iterations cannot reach a relative residual of 1e-12 on this state: CG fails, the Cholesky
  // answer is returned.
  auto cg = f.make(static_cast<int>(f.state.mean.size()) - 3, 2), chol = f.make(0);
  const auto map_cg = cg->landmarks(), map_chol = chol->landmarks();
  ASSERT_EQ(map_cg.size(), map_chol.size());
  for (std::size_t i = 0; i < map_cg.size(); ++i) EXPECT_EQ(map_cg[i].mean, map_chol[i].mean);
  ASSERT_TRUE(cg->recover_mean_exact());
  ASSERT_TRUE(chol->recover_mean_exact());
  EXPECT_EQ(cg->mean_vector(), chol->mean_vector());
  EXPECT_LT(max_state_diff(cg->mean_vector(), f.mu_dense), 1e-9);
  const SeifStats st = cg->stats();
  EXPECT_EQ(st.exact_cg, 0u);
  EXPECT_EQ(st.exact_cg_failed, 2u);
  EXPECT_EQ(st.exact_cholesky, 2u);
  EXPECT_EQ(st.exact_cg_last_iterations, 2);
  EXPECT_GT(st.exact_cg_last_residual, 1e-12);
}

TEST(SeifExactCg, IndefiniteOmegaIsRejectedByBothSolvers) {
  const CgFixture f;
  // A landmark–landmark block far larger than the diagonal blocks it couples: Ω is indefinite (its
  // diagonal blocks, the preconditioner, stay positive definite). CG breaks down (pᵀΩp ≤ 0) or does not
  // converge, the Cholesky factorization fails, and nothing is changed.
  FilterSnapshot bad = f.state;
  const Eigen::Index o1 = 3 + 3 * 1, o2 = 3 + 3 * 2;
  bool linked = false;
  for (auto& t : bad.sparse_triplets) {
    const bool fwd = t.row() >= o1 && t.row() < o1 + 3 && t.col() >= o2 && t.col() < o2 + 3;
    const bool back = t.row() >= o2 && t.row() < o2 + 3 && t.col() >= o1 && t.col() < o1 + 3;
    if (fwd || back) linked = true;
  }
  if (!linked) {  // link them (both blocks: the structure must stay symmetric)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        bad.sparse_triplets.emplace_back(o1 + r, o2 + c, 0.0);
        bad.sparse_triplets.emplace_back(o2 + c, o1 + r, 0.0);
      }
  }
  double big = 0;
  for (const auto& t : bad.sparse_triplets)
    if (t.row() == t.col()) big = std::max(big, std::abs(t.value()));
  std::vector<Eigen::Triplet<double>> mod;
  for (const auto& t : bad.sparse_triplets) {
    const bool fwd = t.row() >= o1 && t.row() < o1 + 3 && t.col() >= o2 && t.col() < o2 + 3;
    const bool back = t.row() >= o2 && t.row() < o2 + 3 && t.col() >= o1 && t.col() < o1 + 3;
    const bool diag_entry = (t.row() - (fwd ? o1 : o2)) == (t.col() - (fwd ? o2 : o1));
    mod.emplace_back(t.row(), t.col(), (fwd || back) && diag_entry ? 10 * big : t.value());
  }
  bad.sparse_triplets = mod;
  auto make = [&](int cg_min_dim) {
    SeifOptions o;
    o.max_active = 4;
    o.exact_map_covariance_max = 0;
    o.exact_cg_min_dim = cg_min_dim;
    auto s = std::make_unique<Seif>(f.model, FilterOptions{}, o);
    s->restore(bad);
    return s;
  };
  auto s = make(static_cast<int>(bad.mean.size()) - 3);
  Eigen::MatrixXd Om = dense(*s);
  ASSERT_LT(min_eigenvalue(Om), 0.0);
  EXPECT_FALSE(s->recover_mean_exact());
  EXPECT_EQ(s->mean_vector(), bad.mean);
  const auto map = s->landmarks();  // the filter's own means
  for (std::size_t i = 0; i < map.size(); ++i)
    EXPECT_EQ(Eigen::VectorXd(map[i].mean), bad.mean.segment(3 + 3 * static_cast<Eigen::Index>(i), 3));
  EXPECT_EQ(s->stats().exact_cg, 0u);
  EXPECT_EQ(s->stats().exact_cg_failed, 2u);
  EXPECT_EQ(s->stats().exact_cholesky, 2u);
}

TEST(Seif, AssociatesIdLessObservationsThroughTheGrid) {
  auto model = stereo();
  const SimProblem p = make_problem(*model, 10, 100, 41);
  SeifOptions opt;
  opt.max_active = 4;
  Seif seif(model, {}, opt);
  seif.initialize(p.r0, p.P0);
  std::unordered_map<std::uint64_t, std::uint64_t> assigned;
  int wrong = 0, total = 0;
  for (const auto& st : p.steps) {
    seif.predict(st.u);
    auto anon = st.obs;
    for (auto& o : anon) o.landmark_id = 0;
    const auto rep = seif.update(anon);
    EXPECT_EQ(rep.rejected, 0);
    for (std::size_t k = 0; k < anon.size(); ++k) {
      auto [it, fresh] = assigned.emplace(st.obs[k].landmark_id, rep.associated_ids[k]);
      if (!fresh && it->second != rep.associated_ids[k]) ++wrong;
      ++total;
    }
    if (rep.updates > 0) {
      EXPECT_GT(rep.nis_sum, 0.0);
    }
  }
  EXPECT_EQ(seif.num_landmarks(), observed_landmarks(p));
  EXPECT_LE(wrong, total / 100);
}

TEST(Seif, GatesKnownIdsWhenAsked) {
  auto model = stereo();
  SeifOptions opt = step_options();
  FilterOptions gated;
  gated.gate_known_ids = true;
  TwoLandmarks t(opt, gated);
  Observation far = t.o1;
  far.z(0) += 5.0;  // 5 m off with σ = 0.1 m
  EXPECT_EQ(t.seif.observe(far), 0u);
  EXPECT_EQ(t.seif.observe(t.o1), 1u);
}

// ---------------------------------------------------------------------------------------------------
// Snapshots.
// ---------------------------------------------------------------------------------------------------
TEST(Seif, SnapshotRestoreReproducesTheFilterBitForBit) {
  for (auto model : {stereo(), range_bearing()}) {
    const SimProblem p = make_problem(*model, 12, 120, 51);
    SeifOptions opt;
    opt.max_active = 3;
    opt.recovery_batch = 2;
    Seif a(model, {}, opt);
    a.initialize(p.r0, p.P0);
    run(a, p, 0, 60);
    const FilterSnapshot s = a.snapshot();
    EXPECT_EQ(s.filter, "seif");
    EXPECT_TRUE(s.dense.size() == 0);
    EXPECT_FALSE(s.sparse_triplets.empty());
    Seif b(model, {}, opt);
    b.restore(s);
    EXPECT_EQ(b.mean_vector(), a.mean_vector());
    EXPECT_EQ(b.active_ids(), a.active_ids());
    run(a, p, 60, 120);
    run(b, p, 60, 120);
    EXPECT_EQ(a.mean_vector(), b.mean_vector()) << model->name();
    EXPECT_EQ(a.information_vector(), b.information_vector());
    EXPECT_EQ(dense(a), dense(b));
    EXPECT_EQ(a.active_ids(), b.active_ids());
    EXPECT_EQ(a.snapshot().sparse_triplets.size(), b.snapshot().sparse_triplets.size());
  }
}

TEST(Seif, RestoreRejectsInconsistentSnapshots) {
  auto model = stereo();
  const SimProblem p = make_problem(*model, 8, 60, 61);
  SeifOptions opt;
  opt.max_active = 2;
  Seif a(model, {}, opt);
  a.initialize(p.r0, p.P0);
  run(a, p, 0, 60);
  const FilterSnapshot s = a.snapshot();
  Seif b(model, {}, opt);
  auto expect_reject = [&](FilterSnapshot bad, const char* what) {
    EXPECT_THROW(b.restore(bad), std::invalid_argument) << what;
  };
  FilterSnapshot bad = s;
  bad.filter = "eif";
  expect_reject(bad, "filter name");
  bad = s;
  bad.xi.conservativeResize(bad.xi.size() - 1);
  expect_reject(bad, "xi size");
  bad = s;
  bad.sparse_triplets.emplace_back(0, 1000, 1.0);
  expect_reject(bad, "entry outside the state");
  bad = s;
  bad.sparse_triplets.emplace_back(3 + 3 * 5, 3 + 3 * 6, 1.0);  // a link without its mirror
  bad.sparse_triplets.emplace_back(3 + 3 * 7, 3 + 3 * 0, 1.0);
  expect_reject(bad, "asymmetric");
  bad = s;
  for (auto& sl : bad.landmarks) sl.active = !sl.active;
  expect_reject(bad, "active flags");
  bad = s;
  bad.extra.pop_back();
  expect_reject(bad, "extra");
  bad = s;
  bad.landmarks[0].kind = LandmarkKind::kPoint2;
  expect_reject(bad, "kind");
  bad = s;
  bad.mean(4) = std::nan("");
  expect_reject(bad, "nan");
  // After the failed attempts the filter still restores the good snapshot.
  b.restore(s);
  EXPECT_EQ(b.mean_vector(), a.mean_vector());
}

TEST(SeifOptions, LoadsAndValidates) {
  auto n = core::ConfigNode::from_string(
      "max_active: 7\nsparsify: false\nmean_recovery: exact\nrecovery_batch: 5\nrecovery_sweeps: 3\n"
      "recovery_block: coordinate\nrefine: joint\ndeactivation: weakest\nblanket_max: 4\nnis: true\npose_covariance: "
      "blanket\n"
      "exact_map_covariance_max: 10\nassociation_cell: 1.5\nassociation_radius: 2.5\n"
      "exact_cg_min_dim: 40\nexact_cg_tolerance: 1e-10\nexact_cg_max_iterations: 25\narchiving: true\n");
  SeifOptions o;
  o.load(n);
  n.finish();
  o.validate();
  EXPECT_EQ(o.max_active, 7);
  EXPECT_FALSE(o.sparsify);
  EXPECT_EQ(o.mean_recovery, SeifOptions::MeanRecovery::kExact);
  EXPECT_EQ(o.recovery_batch, 5);
  EXPECT_EQ(o.recovery_sweeps, 3);
  EXPECT_EQ(o.recovery_block, SeifOptions::RecoveryBlock::kCoordinate);
  EXPECT_EQ(o.refine, SeifOptions::Refine::kJoint);
  EXPECT_EQ(o.deactivation, SeifOptions::Deactivation::kWeakest);
  EXPECT_EQ(o.blanket_max, 4);
  EXPECT_TRUE(o.nis);
  EXPECT_EQ(o.pose_covariance, SeifOptions::PoseCovariance::kBlanket);
  EXPECT_EQ(o.exact_map_covariance_max, 10);
  EXPECT_DOUBLE_EQ(o.association_cell, 1.5);
  EXPECT_DOUBLE_EQ(o.association_radius, 2.5);
  EXPECT_EQ(o.exact_cg_min_dim, 40);
  EXPECT_DOUBLE_EQ(o.exact_cg_tolerance, 1e-10);
  EXPECT_EQ(o.exact_cg_max_iterations, 25);
  EXPECT_TRUE(o.archiving);
  for (const char* bad : {"max_active: 0\n", "mean_recovery: fast\n", "association_cell: 0\n", "max_active: 2.5\n",
                          "pose_covariance: approx\n", "refine: true\n", "recovery_block: all\n",
                          "deactivation: random\n", "exact_cg_min_dim: -1\n", "exact_cg_tolerance: 0\n",
                          "exact_cg_tolerance: 1\n", "exact_cg_max_iterations: -3\n"}) {
    auto b = core::ConfigNode::from_string(bad);
    SeifOptions ob;
    EXPECT_THROW(ob.load(b), core::ConfigError) << bad;
  }
  SeifOptions invalid;
  invalid.max_active = 0;
  EXPECT_THROW(invalid.validate(), core::ConfigError);
  EXPECT_THROW(Seif(stereo(), {}, invalid), core::ConfigError);
  EXPECT_THROW(Seif(nullptr), std::invalid_argument);
}

// The landmark random walk (the pipeline's landmark_drift) in information form equals Σ_bb += Q on the
// covariance, with the means unchanged: for an active and a passive landmark.
TEST(Seif, LandmarkNoiseAddsQToTheCovarianceAndKeepsTheMeans) {
  auto model = stereo();
  SeifOptions opt = reference_options();
  opt.sparsify = true;
  opt.sparsification = SeifOptions::Sparsification::kPr;  // leaves passive landmarks with landmark–landmark links
  opt.max_active = 3;
  opt.landmark_noise = true;
  const SimProblem p = make_problem(*model, 10, 60, 5);
  Seif seif(model, {}, opt);
  seif.initialize(p.r0, p.P0);
  run(seif, p, 0, 60);
  const auto active = seif.active_ids();
  std::uint64_t passive = 0;
  for (std::uint64_t id : seif.landmark_ids())
    if (std::find(active.begin(), active.end(), id) == active.end()) passive = id;
  ASSERT_FALSE(active.empty());
  ASSERT_NE(passive, 0u);
  Eigen::Matrix3d Q;
  Q << 0.02, 0.005, 0, 0.005, 0.03, 0.001, 0, 0.001, 0.01;
  for (std::uint64_t id : {active.front(), passive}) {
    const Eigen::MatrixXd Om0 = dense(seif);
    const Eigen::VectorXd xi0 = seif.information_vector();
    const Eigen::MatrixXd S0 = Om0.inverse();
    ASSERT_TRUE(seif.add_landmark_noise(id, Q));
    const Eigen::MatrixXd Om1 = dense(seif);
    const Eigen::MatrixXd S1 = Om1.inverse();
    const long b = 3 + 3 * index_of(seif, id);
    Eigen::MatrixXd expected = S0;
    expected.block(b, b, 3, 3) += Q;
    EXPECT_LT((S1 - expected).cwiseAbs().maxCoeff(), 1e-8 * std::max(1.0, S0.cwiseAbs().maxCoeff())) << id;
    EXPECT_LT((Om1.ldlt().solve(seif.information_vector()) - Om0.ldlt().solve(xi0)).cwiseAbs().maxCoeff(), 1e-8) << id;
    EXPECT_LT((Om1 - Om1.transpose()).cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_FALSE(seif.add_landmark_noise(987654321u, Q));
  opt.landmark_noise = false;  // the default: refused, nothing changed
  Seif off(model, {}, opt);
  off.initialize(p.r0, p.P0);
  run(off, p, 0, 60);
  const Eigen::MatrixXd before = dense(off);
  EXPECT_FALSE(off.add_landmark_noise(active.front(), Q));
  EXPECT_EQ((dense(off) - before).cwiseAbs().maxCoeff(), 0.0);
}
