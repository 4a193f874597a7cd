#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cstring>
#include <map>
#include <random>

#include "dvslam/estimation/asvsf.hpp"
#include "dvslam/estimation/data_association.hpp"
#include "dvslam/estimation/dead_reckoning.hpp"
#include "dvslam/estimation/ekf.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/sequence.hpp"
#include "dvslam/estimation/svsf.hpp"
#include "dvslam/sim/paper_scenario.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

/// A linear measurement model h = A_r r + A_m m (3-D landmarks), for the linear-Gaussian test.
class LinearTestModel final : public MeasurementModel {
 public:
  LinearTestModel(const Eigen::Matrix3d& A_r, const Eigen::Matrix3d& A_m) : A_r_(A_r), A_m_(A_m) {}
  std::string name() const override { return "linear_test"; }
  LandmarkKind landmark_kind() const override { return LandmarkKind::kPoint3; }
  int z_dim() const override { return 3; }
  std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r, MatX6* J_z_m) const override {
    if (J_z_r) *J_z_r = A_r_;
    if (J_z_m) *J_z_m = A_m_;
    return VecX6(A_r_ * r.vector() + A_m_ * Eigen::Vector3d(m));
  }
  std::optional<LandmarkInit> initialize(const core::Pose2& r, const Observation& obs) const override {
    LandmarkInit init;
    const Eigen::Matrix3d Ai = A_m_.inverse();
    init.m = Ai * (Eigen::Vector3d(obs.z) - A_r_ * r.vector());
    init.G_r = -Ai * A_r_;
    init.G_z = Ai;
    init.P_extra = MatX6::Zero(3, 3);
    return init;
  }
  Eigen::Matrix3d A_r_, A_m_;
};

Eigen::Matrix3d random_matrix(std::mt19937& rng, double diag) {
  std::normal_distribution<double> N(0, 0.3);
  Eigen::Matrix3d A;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) A(i, j) = N(rng) + (i == j ? diag : 0.0);
  return A;
}

/// A short paper-scenario sequence (stereo points, true ids).
Sequence short_paper_sequence(std::uint64_t seed, int laps = 1, bool mismatch = false) {
  auto o = mismatch ? sim::PaperScenarioOptions::paper_mismatch() : sim::PaperScenarioOptions::paper();
  o.laps = laps;
  return sim::generate_paper_run(o, seed).sequence;
}

bool bit_equal(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

}  // namespace

TEST(EkfSlam, EqualsALinearKalmanFilterOnALinearGaussianProblem) {
  // θ is deterministic (zero variance, ω = 0, no θ floor) so the whole problem is linear-Gaussian in
  // (x, y, m_1..m_N): the EKF must reproduce the textbook dense Kalman filter.
  std::mt19937 rng(11);
  std::normal_distribution<double> N(0, 1);
  const Eigen::Matrix3d A_r = random_matrix(rng, -1.0), A_m = random_matrix(rng, 1.0);
  auto model = std::make_shared<LinearTestModel>(A_r, A_m);
  FilterOptions fo;
  fo.motion.q_floor_xy = 0;
  fo.motion.q_floor_theta = 0;
  fo.gate_known_ids = false;  // random measurements: the linear Kalman filter uses every one
  EkfSlam ekf(model, fo);
  const double th0 = 0.4;
  Eigen::Matrix3d P0 = Eigen::Matrix3d::Zero();
  P0(0, 0) = 0.02, P0(1, 1) = 0.03, P0(0, 1) = P0(1, 0) = 0.005;
  ekf.initialize(core::Pose2(1.0, -2.0, th0), P0);
  // Dense reference.
  Eigen::VectorXd X(3);
  X << 1.0, -2.0, th0;
  Eigen::MatrixXd P = P0;
  std::vector<std::uint64_t> ids;
  for (int step = 0; step < 30; ++step) {
    Control u;
    u.v = 0.5 + 0.1 * N(rng);
    u.w = 0.0;
    u.dt = 0.1;
    u.M = Eigen::Vector2d(0.01, 0.0).asDiagonal();
    ekf.predict(u);
    const int n = static_cast<int>(X.size());
    Eigen::MatrixXd F = Eigen::MatrixXd::Identity(n, n);
    F(0, 2) = -u.dt * u.v * std::sin(th0);
    F(1, 2) = u.dt * u.v * std::cos(th0);
    Eigen::Matrix<double, 3, 2> F_u;
    F_u << u.dt * std::cos(th0), 0, u.dt * std::sin(th0), 0, 0, u.dt;
    Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n);
    Q.topLeftCorner(3, 3) = F_u * u.M * F_u.transpose();
    X(0) += u.dt * u.v * std::cos(th0);
    X(1) += u.dt * u.v * std::sin(th0);
    P = F * P * F.transpose() + Q;
    // Observations: two known landmarks + one new landmark every 5 steps.
    std::vector<Observation> obs;
    std::vector<std::uint64_t> use = ids;
    if (use.size() > 2) use.erase(use.begin(), use.end() - 2);
    if (step % 5 == 0) use.push_back(100 + static_cast<std::uint64_t>(step));
    for (auto id : use) {
      Observation o;
      o.landmark_id = id;
      o.z = VecX6(3);
      for (int i = 0; i < 3; ++i) o.z(i) = 2.0 * N(rng);
      o.R = (Eigen::Vector3d(0.01, 0.02, 0.015)).asDiagonal();
      obs.push_back(o);
    }
    const UpdateReport rep = ekf.update(obs);
    EXPECT_EQ(rep.rejected, 0);
    for (const auto& o : obs) {
      const auto it = std::find(ids.begin(), ids.end(), o.landmark_id);
      const int nn = static_cast<int>(X.size());
      if (it == ids.end()) {
        // Augment: m = A_m⁻¹ (z − A_r r).
        const Eigen::Matrix3d Ai = A_m.inverse();
        Eigen::MatrixXd J = Eigen::MatrixXd::Zero(nn + 3, nn + 3);
        J.topLeftCorner(nn, nn).setIdentity();
        J.block(nn, 0, 3, 3) = -Ai * A_r;
        J.block(nn, nn, 3, 3) = Ai;
        Eigen::MatrixXd big = Eigen::MatrixXd::Zero(nn + 3, nn + 3);
        big.topLeftCorner(nn, nn) = P;
        big.bottomRightCorner(3, 3) = o.R;
        P = J * big * J.transpose();
        X.conservativeResize(nn + 3);
        X.tail(3) = Ai * (Eigen::Vector3d(o.z) - A_r * X.head(3));
        ids.push_back(o.landmark_id);
      } else {
        const int off = 3 + 3 * static_cast<int>(it - ids.begin());
        Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, nn);
        H.leftCols(3) = A_r;
        H.middleCols(off, 3) = A_m;
        const Eigen::MatrixXd S = H * P * H.transpose() + Eigen::MatrixXd(o.R);
        const Eigen::MatrixXd K = P * H.transpose() * S.inverse();
        X += K * (Eigen::VectorXd(o.z) - H * X);
        const Eigen::MatrixXd IKH = Eigen::MatrixXd::Identity(nn, nn) - K * H;
        P = IKH * P * IKH.transpose() + K * Eigen::MatrixXd(o.R) * K.transpose();
      }
    }
    ASSERT_EQ(ekf.state().dim(), X.size());
    EXPECT_LT((Eigen::VectorXd(ekf.state().X()) - X).norm(), 1e-9 * (1.0 + X.norm())) << "step " << step;
    EXPECT_LT((Eigen::MatrixXd(ekf.state().P()) - P).norm(), 1e-9 * (1.0 + P.norm())) << "step " << step;
  }
  EXPECT_GT(ekf.num_landmarks(), 5u);
}

TEST(CovarianceFilters, ZeroInnovationChangesNothing) {
  auto model = std::make_shared<StereoPointModel>();
  for (const std::string kind : {"ekf", "svsf", "asvsf"}) {
    auto f = make_filter(kind, model);
    f->initialize(core::Pose2(0.5, -0.2, 0.3), Eigen::Matrix3d::Identity() * 0.01);
    Observation o;
    o.landmark_id = 7;
    o.z = Eigen::Vector3d(3.0, 0.5, 1.0);
    o.R = Eigen::Matrix3d::Identity() * 0.01;
    f->update({o});
    Control u{0.5, 0.1, 0.1, Eigen::Matrix2d::Identity() * 1e-3};
    f->predict(u);
    const auto snap = f->snapshot();
    // The exact prediction: e = 0 in every component.
    const auto lm = f->landmark(7);
    ASSERT_TRUE(lm);
    o.z = *model->predict(f->pose(), lm->mean, nullptr, nullptr);
    const auto rep = f->update({o});
    EXPECT_EQ(rep.updates, 1) << kind;
    const auto after = f->snapshot();
    EXPECT_TRUE(after.mean.allFinite() && after.dense.allFinite()) << kind;
    EXPECT_LT((after.mean - snap.mean).norm(), 1e-12) << kind;
    if (kind != "ekf") {
      // SVSF/ASVSF: a = |e| + γ|ē| = 0 (no memory yet) ⇒ zero gain ⇒ P unchanged too.
      EXPECT_LT((after.dense - snap.dense).norm(), 1e-15) << kind;
    }
  }
}

TEST(CovarianceFilters, AsvsfWithTheCovariancePseudoInverseIsTheEkfInsideTheLayer) {
  // §5.3 with H⁺_P = P Hᵀ (H P Hᵀ)⁻¹: inside the boundary layer (every |w_i| ≤ 1) the ASVSF's
  // correction and gain are the EKF's, also when Ψ has negative diagonal entries. The covariances are
  // those of an update of office_loop (stereo point, metres, uncertain along the viewing ray: x/y/z
  // correlated); ASVSF and EKF from the same state, one update. The preconditions (a negative Ψ_ii, no
  // saturation) are checked on the filter's own innovation.
  auto model = std::make_shared<StereoPointModel>();
  auto node = core::ConfigNode::from_string("pinv: covariance\ngamma: 0\n");
  MatX6 P_m(3, 3), R(3, 3);
  P_m << 0.004346, -0.002934, 0.000947, -0.002934, 0.001991, -0.0006386, 0.000947, -0.0006386, 0.0002126;
  R << 0.004822, -0.003135, 0.001088, -0.003135, 0.002043, -0.0007074, 0.001088, -0.0007074, 0.0002532;
  const Eigen::Vector3d point(2.5, -1.6, 0.5), e(-0.005726, 0.003405, -0.001124);
  auto ekf = make_filter("ekf", model);
  auto asvsf = make_filter("asvsf", model, {}, &node);
  for (auto* f : {ekf.get(), asvsf.get()}) {
    f->initialize(core::Pose2(), Eigen::Vector3d(2e-7, 1e-7, 1e-8).asDiagonal());
    Observation o;
    o.landmark_id = 1;
    o.z = point;
    o.R = P_m;
    f->update({o});
  }
  Observation o;
  o.landmark_id = 1;
  o.z = point + e;
  o.R = R;
  const auto inn = asvsf->innovation(o, 1);
  ASSERT_TRUE(inn);
  const AdaptiveGain g = asvsf_gain(inn->e, inn->e.cwiseAbs(), inn->S - R, inn->S, {});
  ASSERT_LT(g.Psi.diagonal().minCoeff(), 0.0);
  ASSERT_LT(g.w.cwiseAbs().maxCoeff(), 1.0);
  const auto before = ekf->snapshot();
  ASSERT_EQ(ekf->update({o}).updates, 1);
  ASSERT_EQ(asvsf->update({o}).updates, 1);
  const auto a = ekf->snapshot(), b = asvsf->snapshot();
  const double moved = (a.mean - before.mean).norm(), shrunk = (before.dense - a.dense).norm();
  EXPECT_GT(moved, 1e-3);
  EXPECT_LT((b.mean - a.mean).norm(), 1e-8 * moved);
  EXPECT_LT((b.dense - a.dense).norm(), 1e-8 * shrunk);
  std::printf("ASVSF vs EKF after one update: mean %.3g m (EKF moved %.3g m), covariance %.3g (EKF changed it by %.3g)\n",
              (b.mean - a.mean).norm(), moved, (b.dense - a.dense).norm(), shrunk);
}

TEST(CovarianceFilters, TinyInnovationComponentsStayFinite) {
  auto model = std::make_shared<StereoPointModel>();
  for (const std::string kind : {"svsf", "asvsf"}) {
    for (const std::string pinv : {"basic", "covariance"}) {
      for (const std::string gain : {"diagonal", "matrix"}) {
        if (kind == "svsf" && gain == "matrix") continue;
        auto node = core::ConfigNode::from_string("pinv: " + pinv + (kind == "asvsf" ? "\ngain: " + gain : std::string()));
        auto f = make_filter(kind, model, {}, &node);
        f->initialize(core::Pose2(), Eigen::Matrix3d::Identity() * 0.01);
        Observation o;
        o.landmark_id = 3;
        o.z = Eigen::Vector3d(2.0, 0.0, 0.5);
        o.R = Eigen::Matrix3d::Identity() * 0.01;
        f->update({o});
        for (int k = 0; k < 20; ++k) {
          f->predict(Control{0.2, 0.05, 0.1, Eigen::Matrix2d::Identity() * 1e-3});
          const auto lm = f->landmark(3);
          VecX6 z = *model->predict(f->pose(), lm->mean, nullptr, nullptr);
          // One component exactly zero, one tiny, one normal.
          z(0) += 0.0;
          z(1) += (k % 2 ? 1e-300 : 1e-12);
          z(2) += 0.05;
          o.z = z;
          f->update({o});
        }
        const auto s = f->snapshot();
        EXPECT_TRUE(s.mean.allFinite() && s.dense.allFinite()) << kind << " " << pinv << " " << gain;
        EXPECT_LT(s.dense.norm(), 10.0) << kind << " " << pinv << " " << gain;
      }
    }
  }
}

TEST(CovarianceFilters, SnapshotRestoreResumesBitExactly) {
  const Sequence seq = short_paper_sequence(5);
  auto model = std::make_shared<StereoPointModel>();
  for (const std::string kind : {"ekf", "svsf", "asvsf"}) {
    auto a = make_filter(kind, model);
    a->initialize(seq.start_pose, seq.start_covariance);
    const std::size_t half = seq.frames.size() / 2;
    auto step = [&](SlamFilter& f, std::size_t k) {
      const auto& c = seq.controls[k];
      Control u{c.v, c.w, 0.1, c.M_density / 0.1};
      f.predict(u);
      f.update(seq.frames[k].observations);
    };
    for (std::size_t k = 0; k < half; ++k) step(*a, k);
    auto b = make_filter(kind, model);
    b->restore(a->snapshot());
    for (std::size_t k = half; k < seq.frames.size(); ++k) {
      step(*a, k);
      step(*b, k);
    }
    const auto sa = a->snapshot(), sb = b->snapshot();
    EXPECT_TRUE(bit_equal(sa.mean, sb.mean)) << kind;
    EXPECT_TRUE(bit_equal(sa.dense, sb.dense)) << kind;
    EXPECT_EQ(sa.extra, sb.extra) << kind;
    ASSERT_EQ(sa.landmarks.size(), sb.landmarks.size());
    for (std::size_t i = 0; i < sa.landmarks.size(); ++i) {
      EXPECT_EQ(sa.landmarks[i].id, sb.landmarks[i].id);
      EXPECT_EQ(sa.landmarks[i].observations, sb.landmarks[i].observations);
      EXPECT_TRUE(bit_equal(sa.landmarks[i].posterior_error, sb.landmarks[i].posterior_error));
    }
  }
  // A snapshot of another kind is refused.
  auto e = make_filter("ekf", model);
  auto s = make_filter("svsf", model);
  EXPECT_THROW(s->restore(e->snapshot()), std::invalid_argument);
}

TEST(CovarianceFilters, AngleWrappingAtPiIsInvisible) {
  // The same world rotated by π/2: the run with the heading crossing ±π must equal the rotated run
  // without crossing (rotation equivariance), for both measurement models.
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> U(-4, 4);
  for (bool planar : {true, false}) {
    std::shared_ptr<const MeasurementModel> model;
    if (planar) model = std::make_shared<RangeBearingModel>();
    else model = std::make_shared<StereoPointModel>();
    std::vector<Eigen::Vector3d> lms;
    for (int i = 0; i < 12; ++i) lms.emplace_back(U(rng), U(rng), 0.5);
    const double rot = M_PI / 2;
    // (ASVSF with the paper's diagonal covariance gain g_i = a_i sat(w_i)/e_i is left out: dividing by
    // small innovation components amplifies rounding differences step after step, see
    // AsvsfOptions::gain_form; its default matrix form is tested.)
    for (const std::string kind : {"ekf", "svsf", "asvsf", "asvsf-covariance"}) {
      auto node = core::ConfigNode::from_string(kind == "asvsf-covariance" ? "pinv: covariance" : "{}");
      const std::string k0 = kind == "asvsf-covariance" ? "asvsf" : kind;
      auto a = make_filter(k0, model, {}, &node), b = make_filter(k0, model, {}, &node);
      const core::Pose2 ra(0.3, 0.1, M_PI - 0.3), rb(ra.x * std::cos(-rot) - ra.y * std::sin(-rot),
                                                     ra.x * std::sin(-rot) + ra.y * std::cos(-rot), ra.theta - rot);
      Eigen::Matrix3d P0 = Eigen::Matrix3d::Identity() * 1e-4;
      a->initialize(ra, P0);
      b->initialize(rb, P0);
      core::Pose2 truth = ra;
      bool crossed = false;
      for (int k = 0; k < 60; ++k) {
        const Control u{0.3, 0.2, 0.1, Eigen::Vector2d(1e-3, 1e-3).asDiagonal()};
        a->predict(u);
        b->predict(u);
        truth = core::Pose2(truth.x + 0.03 * std::cos(truth.theta), truth.y + 0.03 * std::sin(truth.theta), truth.theta + 0.02);
        crossed |= truth.theta < 0;
        std::vector<Observation> obs;
        for (std::size_t i = 0; i < lms.size(); ++i) {
          VecX6 m = planar ? VecX6(lms[i].head<2>()) : VecX6(lms[i]);
          auto z = model->predict(truth, m, nullptr, nullptr);
          if (!z) continue;
          Observation o;
          o.landmark_id = i + 1;
          o.z = *z;
          for (int j = 0; j < o.z.size(); ++j) o.z(j) += 0.01 * std::sin(3.0 * k + 1.7 * j + static_cast<double>(i));  // deterministic "noise"
          o.R = MatX6::Identity(o.z.size(), o.z.size()) * 0.01;
          obs.push_back(o);
        }
        a->update(obs);
        b->update(obs);
      }
      ASSERT_TRUE(crossed);
      const core::Pose2 pa = a->pose(), pb = b->pose();
      const double c = std::cos(rot), s = std::sin(rot);
      EXPECT_NEAR(pa.x, c * pb.x - s * pb.y, 1e-8) << kind << planar;
      EXPECT_NEAR(pa.y, s * pb.x + c * pb.y, 1e-8) << kind << planar;
      EXPECT_NEAR(core::wrap_angle(pa.theta - (pb.theta + rot)), 0.0, 1e-9) << kind << planar;
      EXPECT_GT(pa.theta, -M_PI);
      EXPECT_LE(pa.theta, M_PI);
      Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
      T.topLeftCorner<2, 2>() << c, -s, s, c;
      EXPECT_LT((a->pose_covariance() - T * b->pose_covariance() * T.transpose()).norm(), 1e-9) << kind << planar;
    }
  }
}

TEST(CovarianceFilters, KnownIdGateRejectsOutliers) {
  auto model = std::make_shared<StereoPointModel>();
  for (bool gate : {false, true}) {
    FilterOptions fo;
    fo.gate_known_ids = gate;
    EkfSlam f(model, fo);
    f.initialize(core::Pose2(), Eigen::Matrix3d::Identity() * 1e-4);
    Observation o{5, Eigen::Vector3d(3, 1, 0.5), Eigen::Matrix3d::Identity() * 0.01};
    f.update({o});
    const auto before = f.snapshot();
    o.z = Eigen::Vector3d(8, -3, 0.5);  // 6 m off
    const auto rep = f.update({o});
    EXPECT_EQ(rep.rejected, gate ? 1 : 0);
    EXPECT_EQ(rep.updates, gate ? 0 : 1);
    EXPECT_EQ(rep.associated_ids[0], gate ? 0u : 5u);
    EXPECT_EQ((f.snapshot().mean - before.mean).norm() == 0.0, gate);
  }
}

TEST(DataAssociation, NearestNeighbourRecoversTheIdsOfASimulation) {
  Sequence seq = short_paper_sequence(3);
  std::map<std::uint64_t, std::map<std::uint64_t, int>> votes;  // auto id → true id → count
  auto model = std::make_shared<StereoPointModel>();
  EkfSlam f(model);
  f.initialize(seq.start_pose, seq.start_covariance);
  int total = 0;
  for (std::size_t k = 0; k < seq.frames.size(); ++k) {
    const auto& c = seq.controls[k];
    f.predict(Control{c.v, c.w, 0.1, c.M_density / 0.1});
    std::vector<Observation> obs = seq.frames[k].observations;
    std::vector<std::uint64_t> truth;
    for (auto& o : obs) {
      truth.push_back(o.landmark_id);
      o.landmark_id = 0;
    }
    const auto rep = f.update(obs);
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (rep.associated_ids[i] == 0) continue;
      ++votes[rep.associated_ids[i]][truth[i]];
      ++total;
    }
  }
  int consistent = 0;
  for (const auto& [auto_id, m] : votes) {
    EXPECT_GE(auto_id, FilterOptions{}.auto_id_base);
    int best = 0;
    for (const auto& [tid, n] : m) best = std::max(best, n);
    consistent += best;
  }
  EXPECT_GT(consistent, 0.99 * total);
  EXPECT_LE(f.num_landmarks(), seq.landmarks.size() * 11 / 10);  // few duplicates from gate misses
  // Greedy uniqueness: two identical observations cannot both take the same landmark.
  const auto lm = f.landmarks().front();
  Observation o{0, *model->predict(f.pose(), lm.mean, nullptr, nullptr), Eigen::Matrix3d::Identity() * 0.01};
  const auto a = associate_nearest_neighbour(f, {o, o}, 0.999);
  EXPECT_EQ(a[0].landmark_id, lm.id);
  EXPECT_NE(a[1].landmark_id, lm.id);
}

TEST(DeadReckoning, IgnoresObservations) {
  auto f = make_filter("odometry", std::make_shared<StereoPointModel>());
  f->initialize(core::Pose2(), Eigen::Matrix3d::Identity() * 1e-6);
  f->predict(Control{1.0, 0.0, 1.0, Eigen::Matrix2d::Identity() * 1e-2});
  const auto rep = f->update({Observation{1, Eigen::Vector3d(1, 0, 0), Eigen::Matrix3d::Identity()}});
  EXPECT_EQ(rep.rejected, 1);
  EXPECT_EQ(f->num_landmarks(), 0u);
  EXPECT_NEAR(f->pose().x, 1.0, 1e-12);
  EXPECT_GT(f->pose_covariance()(0, 0), 1e-3);
}

TEST(FilterFactory, KindsOptionsAndErrors) {
  const auto reg = builtin_filters();
  for (const char* k : {"odometry", "ekf", "svsf", "asvsf"}) EXPECT_TRUE(reg.contains(k)) << k;
  auto model = std::make_shared<StereoPointModel>();
  EXPECT_THROW(make_filter("nope", model), std::invalid_argument);
  EXPECT_THROW(make_filter("ekf", nullptr), std::invalid_argument);
  auto node = core::ConfigNode::from_string("gamma: 0.3\npinv: covariance\npsi: [0.2, 0.2, 0.3]\n");
  auto f = make_filter("svsf", model, {}, &node);
  node.finish();
  const auto& o = dynamic_cast<SvsfSlam&>(*f).svsf_options();
  EXPECT_DOUBLE_EQ(o.gamma, 0.3);
  EXPECT_EQ(o.pinv, PseudoInverse::kCovariance);
  EXPECT_EQ(o.psi.size(), 3u);
  auto bad = core::ConfigNode::from_string("gamma: 1.5\n");
  EXPECT_THROW(make_filter("svsf", model, {}, &bad), core::ConfigError);
  auto bad2 = core::ConfigNode::from_string("pinv: magic\n");
  EXPECT_THROW(make_filter("asvsf", model, {}, &bad2), core::ConfigError);
  auto unknown = core::ConfigNode::from_string("gama: 0.2\n");
  make_filter("asvsf", model, {}, &unknown);
  EXPECT_THROW(unknown.finish(), core::ConfigError);
  AsvsfOptions ao;
  ao.psi_max = 0.0;
  EXPECT_THROW(ao.validate(), core::ConfigError);
  // psi_min = 0 (no floor, the default) is valid; a negative floor or a bound below it is not.
  auto no_floor = core::ConfigNode::from_string("psi_min: 0\npsi_max: 30\n");
  EXPECT_EQ(dynamic_cast<AsvsfSlam&>(*make_filter("asvsf", model, {}, &no_floor)).asvsf_options().psi_min, 0.0);
  for (const char* text : {"psi_min: -1e-3\n", "psi_min: 2\npsi_max: 1\n"}) {
    auto node_bad = core::ConfigNode::from_string(text);
    EXPECT_THROW(make_filter("asvsf", model, {}, &node_bad), core::ConfigError) << text;
  }
  auto common = core::ConfigNode::from_string("gate_known_ids: true\nmotion:\n  exact_arc: true\n");
  FilterOptions fo;
  load_filter_options(common, fo);
  common.finish();
  EXPECT_TRUE(fo.gate_known_ids);
  EXPECT_TRUE(fo.motion.exact_arc);
}

namespace {

/// Applies one fixed local gain through the local and the dense Joseph forms (test access).
class JosephProbe final : public CovarianceSlamFilter {
 public:
  explicit JosephProbe(std::shared_ptr<const MeasurementModel> m) : CovarianceSlamFilter(std::move(m), {}) {}
  std::string kind() const override { return "probe"; }
  bool dense{false};
  MatX6 K_r, K_m;
  Eigen::MatrixXd P_before, H;

 protected:
  bool correct(const Observation&, Linearization& lin, UpdateReport&) override {
    const int n = state_.dim(), off = state_.slot(lin.index).offset, d = static_cast<int>(lin.H_m.cols());
    P_before = state_.P();
    H = Eigen::MatrixXd::Zero(lin.e.size(), n);
    H.leftCols(3) = lin.H_r;
    H.middleCols(off, d) = lin.H_m;
    if (dense) {
      Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, lin.e.size());
      K.topRows(3) = K_r;
      K.middleRows(off, d) = K_m;
      joseph_update_dense(K, lin);
    } else {
      joseph_update_local(K_r, K_m, lin);
    }
    return true;
  }
};

}  // namespace

TEST(CovarianceFilters, LocalJosephEqualsTheDenseJosephProduct) {
  auto model = std::make_shared<StereoPointModel>();
  std::mt19937 rng(21);
  std::normal_distribution<double> N(0, 1);
  MatX6 K_r(3, 3), K_m(3, 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) K_r(i, j) = 0.3 * N(rng), K_m(i, j) = 0.3 * N(rng);
  Eigen::MatrixXd results[2];
  for (int dense = 0; dense < 2; ++dense) {
    JosephProbe f(model);
    f.dense = dense;
    f.K_r = K_r;
    f.K_m = K_m;
    f.initialize(core::Pose2(0.2, 0.1, 0.3), Eigen::Matrix3d::Identity() * 0.02);
    std::vector<Observation> init;
    for (int i = 0; i < 6; ++i) init.push_back({std::uint64_t(i + 1), Eigen::Vector3d(2.0 + i, 0.3 * i - 1.0, 0.5), Eigen::Matrix3d::Identity() * 0.01});
    f.update(init);
    f.predict(Control{0.5, 0.2, 0.1, Eigen::Matrix2d::Identity() * 1e-3});
    Observation o{4, Eigen::Vector3d(4.9, 0.1, 0.55), Eigen::Matrix3d(Eigen::Vector3d(0.01, 0.02, 0.03).asDiagonal())};
    f.update({o});
    results[dense] = f.state().P();
    // Reference: the Joseph product (I − K H) P (I − K H)ᵀ + K R Kᵀ with the full K.
    const int n = f.state().dim(), off = f.state().slot(f.state().find(4)).offset;
    Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, 3);
    K.topRows(3) = K_r;
    K.middleRows(off, 3) = K_m;
    const Eigen::MatrixXd IKH = Eigen::MatrixXd::Identity(n, n) - K * f.H;
    const Eigen::MatrixXd ref = IKH * f.P_before * IKH.transpose() + K * Eigen::MatrixXd(o.R) * K.transpose();
    EXPECT_LT((results[dense] - ref).norm(), 1e-12 * ref.norm()) << (dense ? "dense" : "local");
  }
}

// ---- First-estimate Jacobians (FEJ-EKF, Huang, Mourikis & Roumeliotis 2010) ----

namespace {

FilterOptions fej_options() {
  FilterOptions o;
  o.gate_known_ids = false;  // the observations are pulled away on purpose
  o.first_estimate_jacobians = true;
  return o;
}

Observation stereo_obs(std::uint64_t id, const Eigen::Vector3d& z, double sigma = 0.02) {
  Observation o;
  o.landmark_id = id;
  o.z = z;
  o.R = Eigen::Matrix3d::Identity() * sigma * sigma;
  return o;
}

/// S = H P Hᵀ + R with H = [H_r H_m] of `model` at (pose, landmark) and the filter's joint covariance.
MatX6 innovation_covariance_at(const CovarianceSlamFilter& f, const MeasurementModel& model, const core::Pose2& pose,
                               const VecX6& landmark, std::uint64_t id, const MatX6& R) {
  MatX3 H_r;
  MatX6 H_m;
  EXPECT_TRUE(model.predict(pose, landmark, &H_r, &H_m));
  const auto& st = f.state();
  const int idx = st.find(id);
  const auto& s = st.slot(idx);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(H_r.rows(), st.dim());
  H.leftCols(3) = H_r;
  H.middleCols(s.offset, s.dim) = H_m;
  return H * st.P() * H.transpose() + R;
}

/// An EKF with landmark 7 initialized, then pulled away from its first estimate by five frames of
/// observations that disagree with it, and predicted once more (the propagated pose = the current one).
struct MovedLandmark {
  std::unique_ptr<EkfSlam> f;
  VecX6 first_estimate;
  Observation next = stereo_obs(7, Eigen::Vector3d(2.6, -0.4, 0.35));
};
MovedLandmark moved_landmark(std::shared_ptr<const MeasurementModel> model, const FilterOptions& o) {
  MovedLandmark m;
  m.f = std::make_unique<EkfSlam>(std::move(model), o);
  m.f->initialize({0, 0, 0}, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
  m.f->update({stereo_obs(7, Eigen::Vector3d(3.0, 0.5, 0.3))});
  m.first_estimate = m.f->landmark(7)->mean;
  Control u{0.5, 0.3, 0.1, Eigen::Vector2d(1e-3, 1e-3).asDiagonal()};
  for (int k = 0; k < 5; ++k) {
    m.f->predict(u);
    m.f->update({stereo_obs(7, Eigen::Vector3d(2.9 - 0.05 * k, 0.2 - 0.1 * k, 0.35))});
  }
  m.f->predict(u);
  return m;
}

}  // namespace

TEST(FirstEstimateJacobians, MeasurementJacobiansAreEvaluatedAtTheFirstEstimate) {
  // A landmark is initialized, then pulled away from its first estimate by observations that
  // disagree with it. With FEJ the innovation covariance is that of H at (the propagated pose, the
  // first estimate); without, at the latest estimates. The test fails if FEJ used the latest ones.
  auto model = std::make_shared<StereoPointModel>();
  for (const bool fej : {false, true}) {
    FilterOptions standard;
    standard.gate_known_ids = false;
    standard.first_estimate_jacobians = false;
    const MovedLandmark m = moved_landmark(model, fej ? fej_options() : standard);
    const EkfSlam& f = *m.f;
    const VecX6& first_estimate = m.first_estimate;
    const Observation& next = m.next;
    const auto inn = f.innovation(next, 7);
    ASSERT_TRUE(inn);
    const VecX6 latest = f.landmark(7)->mean;
    ASSERT_GT((latest - first_estimate).norm(), 0.05) << "the test needs a landmark that moved";
    const MatX6 S_first = innovation_covariance_at(f, *model, f.pose(), first_estimate, 7, next.R);
    const MatX6 S_latest = innovation_covariance_at(f, *model, f.pose(), latest, 7, next.R);
    ASSERT_GT((S_first - S_latest).norm(), 1e-3 * S_latest.norm());
    const MatX6& expected = fej ? S_first : S_latest;
    EXPECT_LT((inn->S - expected).norm(), 1e-12 * expected.norm()) << (fej ? "fej" : "standard");
    // The residual is at the latest estimate in both.
    const auto z_hat = model->predict(f.pose(), latest, nullptr, nullptr);
    EXPECT_LT((inn->e - (next.z - *z_hat)).norm(), 1e-12);
  }
}

TEST(FirstEstimateJacobians, ObservabilityConstrainedJacobiansAreTheLatestOnesProjected) {
  // filter.observability_constrained: H = the Jacobians at the latest estimates, projected onto the
  // nullspace at (the propagated pose, the first estimate). The innovation covariance must be that
  // of the projected H: neither FEJ's nor the latest one's (the test fails if the option is ignored).
  auto model = std::make_shared<StereoPointModel>();
  FilterOptions oc = fej_options();
  oc.observability_constrained = true;
  const MovedLandmark m = moved_landmark(model, oc);
  const EkfSlam& f = *m.f;
  const VecX6& first_estimate = m.first_estimate;
  const Observation& next = m.next;
  const auto inn = f.innovation(next, 7);
  ASSERT_TRUE(inn);
  const VecX6 latest = f.landmark(7)->mean;
  ASSERT_GT((latest - first_estimate).norm(), 0.05);
  MatX3 H_r;
  MatX6 H_m;
  ASSERT_TRUE(model->predict(f.pose(), latest, &H_r, &H_m));
  constrain_to_observability(f.pose(), LandmarkKind::kPoint3, first_estimate, H_r, H_m);
  const auto& st = f.state();
  const auto& slot = st.slot(st.find(7));
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, st.dim());
  H.leftCols(3) = H_r;
  H.middleCols(slot.offset, slot.dim) = H_m;
  const MatX6 S_oc = H * st.P() * H.transpose() + next.R;
  const MatX6 S_fej = innovation_covariance_at(f, *model, f.pose(), first_estimate, 7, next.R);
  ASSERT_GT((S_oc - S_fej).norm(), 1e-4 * S_fej.norm()) << "the test needs OC and FEJ to differ";
  EXPECT_LT((inn->S - S_oc).norm(), 1e-12 * S_oc.norm());
}

TEST(FirstEstimateJacobians, MotionJacobianTakesTheHeadingColumnFromThePropagatedPoses) {
  // F_r[0:2, 2] = J (p_k+1|k − p_k|k−1): after an update moved the pose, the heading column of the
  // next prediction includes that correction; with no update in between it is the standard column.
  auto model = std::make_shared<StereoPointModel>();
  const Control u{0.8, 0.2, 0.1, Eigen::Vector2d(1e-3, 1e-3).asDiagonal()};
  EkfSlam f(model, fej_options());
  f.initialize({1, 2, 0.3}, Eigen::Vector3d(1e-2, 1e-2, 1e-3).asDiagonal());
  f.update({stereo_obs(1, Eigen::Vector3d(2.0, 0.4, 0.2)), stereo_obs(2, Eigen::Vector3d(3.0, -0.6, 0.1))});
  f.predict(u);
  const core::Pose2 propagated = f.pose();
  // Observations that disagree with the prediction move the pose.
  f.update({stereo_obs(1, Eigen::Vector3d(1.85, 0.5, 0.2)), stereo_obs(2, Eigen::Vector3d(2.9, -0.45, 0.1))});
  const core::Pose2 updated = f.pose();
  ASSERT_GT(std::hypot(updated.x - propagated.x, updated.y - propagated.y), 1e-3);
  const Eigen::MatrixXd P_before = f.state().P();
  f.predict(u);
  UnicycleModel motion(FilterOptions{}.motion);
  Eigen::Matrix3d F;
  Eigen::Matrix<double, 3, 2> F_u;
  const core::Pose2 r_new = motion.predict(updated, u, &F, &F_u);
  Eigen::Matrix3d F_fej = F;
  F_fej(0, 2) = -(r_new.y - propagated.y);
  F_fej(1, 2) = r_new.x - propagated.x;
  ASSERT_GT((F_fej - F).norm(), 1e-4);
  const Eigen::Matrix3d Q = motion.process_noise(F_u, u, updated.theta);
  const Eigen::Matrix3d expected = F_fej * P_before.topLeftCorner<3, 3>() * F_fej.transpose() + Q;
  EXPECT_LT((f.pose_covariance() - expected).norm(), 1e-12);
  // The pose-landmark cross-covariances go through the same F.
  const Eigen::MatrixXd cross = F_fej * P_before.topRows(3).rightCols(P_before.cols() - 3);
  EXPECT_LT((f.state().P().topRows(3).rightCols(P_before.cols() - 3) - cross).norm(), 1e-12);
  // A second prediction with no update in between: the standard column.
  const Eigen::Matrix3d P1 = f.pose_covariance();
  const core::Pose2 r1 = f.pose();
  f.predict(u);
  Eigen::Matrix3d F2;
  motion.predict(r1, u, &F2, &F_u);
  EXPECT_LT((f.pose_covariance() - (F2 * P1 * F2.transpose() + motion.process_noise(F_u, u, r1.theta))).norm(), 1e-12);
}

TEST(FirstEstimateJacobians, SnapshotsKeepTheFirstEstimatesAndFormatOneStillLoads) {
  const Sequence seq = short_paper_sequence(9);
  auto model = std::make_shared<StereoPointModel>();
  EkfSlam a(model, fej_options());
  a.initialize(seq.start_pose, seq.start_covariance);
  auto step = [&](SlamFilter& f, std::size_t k) {
    const auto& c = seq.controls[k];
    f.predict(Control{c.v, c.w, 0.1, c.M_density / 0.1});
    f.update(seq.frames[k].observations);
  };
  const std::size_t half = seq.frames.size() / 2;
  for (std::size_t k = 0; k < half; ++k) step(a, k);
  EkfSlam b(model, fej_options());
  b.restore(a.snapshot());
  for (std::size_t k = half; k < seq.frames.size(); ++k) {
    step(a, k);
    step(b, k);
  }
  EXPECT_TRUE(bit_equal(a.snapshot().mean, b.snapshot().mean));
  EXPECT_TRUE(bit_equal(a.snapshot().dense, b.snapshot().dense));
  // A format-1 snapshot (before FEJ): first estimates = the means, the propagated pose = the pose.
  FilterSnapshot old = a.snapshot();
  old.extra.resize(3 + old.landmarks.size());
  old.extra[0] = 1.0;
  EkfSlam c(model, fej_options());
  ASSERT_NO_THROW(c.restore(old));
  EXPECT_EQ(c.num_landmarks(), a.num_landmarks());
  ASSERT_GT(c.num_landmarks(), 0u);
  EXPECT_TRUE(bit_equal(VecX6(c.state().slot(0).first_estimate), VecX6(c.landmark(c.state().slot(0).id)->mean)));
}

TEST(CovarianceFilters, LandmarkNoiseGrowsOnlyThatLandmarksBlock) {
  auto model = std::make_shared<StereoPointModel>();
  EkfSlam f(model);
  f.initialize({0, 0, 0}, Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
  f.update({stereo_obs(1, Eigen::Vector3d(2.0, 0.4, 0.2)), stereo_obs(2, Eigen::Vector3d(3.0, -0.6, 0.1))});
  const Eigen::MatrixXd P = f.state().P();
  Eigen::Matrix3d Q;
  Q << 2e-3, 1e-4, 0, 1e-4, 1e-3, 0, 0, 0, 5e-4;
  ASSERT_TRUE(f.add_landmark_noise(2, Q));
  Eigen::MatrixXd expected = P;
  const auto& s = f.state().slot(f.state().find(2));
  expected.block(s.offset, s.offset, 3, 3) += Q;
  EXPECT_LT((f.state().P() - expected).norm(), 1e-15);
  EXPECT_FALSE(f.add_landmark_noise(99, Q));               // unknown
  EXPECT_FALSE(f.add_landmark_noise(1, MatX6::Zero(2, 2)));  // wrong size
}
