#include <gtest/gtest.h>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/seif.hpp"
#include "test_seif_support.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using namespace dvslam::estimation::testing;

namespace {

std::shared_ptr<const MeasurementModel> stereo() { return std::make_shared<StereoPointModel>(); }
std::shared_ptr<const MeasurementModel> range_bearing() { return std::make_shared<RangeBearingModel>(); }

// The EIF is the EKF in information form: same sequential updates, same linearization points.
void expect_eif_equals_dense_ekf(std::shared_ptr<const MeasurementModel> model, unsigned seed) {
  const SimProblem p = make_problem(*model, 8, 80, seed);
  Eif eif(model);
  DenseEkf ekf(*model);
  eif.initialize(p.r0, p.P0);
  ekf.initialize(p.r0, p.P0);
  double worst_mu = 0, worst_P = 0;
  for (const auto& st : p.steps) {
    eif.predict(st.u);
    ekf.predict(st.u);
    const auto rep = eif.update(st.obs);
    ekf.update(st.obs);
    EXPECT_EQ(rep.rejected, 0);
    ASSERT_EQ(eif.mean_vector().size(), ekf.X().size());
    worst_mu = std::max(worst_mu, max_state_diff(eif.mean_vector(), ekf.X()));
    worst_P = std::max(worst_P, (eif.covariance() - ekf.P()).cwiseAbs().maxCoeff());
    // ξ = Ω μ is an invariant of the EIF.
    EXPECT_LT((eif.information_matrix() * eif.mean_vector() - eif.information_vector()).cwiseAbs().maxCoeff(),
              1e-6 * std::max(1.0, eif.information_vector().cwiseAbs().maxCoeff()));
  }
  EXPECT_EQ(eif.num_landmarks(), observed_landmarks(p));
  EXPECT_GE(eif.num_landmarks(), 6u);
  EXPECT_LT(worst_mu, 1e-9) << model->name();
  EXPECT_LT(worst_P, 1e-9) << model->name();
  const Eigen::Matrix3d Pr = eif.pose_covariance();
  EXPECT_LT((Pr - ekf.P().topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace

TEST(Eif, EqualsDenseEkfStereoPoint) { expect_eif_equals_dense_ekf(stereo(), 1); }

TEST(Eif, EqualsDenseEkfRangeBearingAcrossHeadingWrap) {
  // Heading starts at 2.8 rad and turns left: θ crosses π several times.
  expect_eif_equals_dense_ekf(range_bearing(), 2);
}

TEST(Eif, LandmarkMarginalsAndInnovation) {
  auto model = stereo();
  const SimProblem p = make_problem(*model, 6, 40, 3);
  Eif eif(model);
  eif.initialize(p.r0, p.P0);
  for (const auto& st : p.steps) {
    eif.predict(st.u);
    eif.update(st.obs);
  }
  const Eigen::MatrixXd P = eif.covariance();
  const auto all = eif.landmarks();
  ASSERT_EQ(all.size(), eif.num_landmarks());
  for (std::size_t i = 0; i < all.size(); ++i) {
    const auto one = eif.landmark(all[i].id);
    ASSERT_TRUE(one);
    EXPECT_LT((one->mean - all[i].mean).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((Eigen::MatrixXd(one->covariance) - P.block(3 + 3 * i, 3 + 3 * i, 3, 3)).cwiseAbs().maxCoeff(), 1e-12);
  }
  // innovation() of the last observation against its landmark: S = H P Hᵀ + R by hand.
  const Observation& o = p.steps.back().obs.front();
  const auto inn = eif.innovation(o, o.landmark_id);
  ASSERT_TRUE(inn);
  const auto ids = eif.landmark_ids();
  const long i = std::find(ids.begin(), ids.end(), o.landmark_id) - ids.begin();
  MatX3 Hr;
  MatX6 Hm;
  const auto zh = model->predict(eif.pose(), VecX6(eif.mean_vector().segment(3 + 3 * i, 3)), &Hr, &Hm);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, P.rows());
  H.leftCols(3) = Hr;
  H.middleCols(3 + 3 * i, 3) = Hm;
  const Eigen::MatrixXd S = H * P * H.transpose() + Eigen::MatrixXd(o.R);
  EXPECT_LT((Eigen::MatrixXd(inn->S) - S).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((Eigen::VectorXd(inn->e) - Eigen::VectorXd(o.z - *zh)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_FALSE(eif.innovation(o, 999999));
}

TEST(Eif, AssociatesIdLessObservations) {
  auto model = stereo();
  const SimProblem p = make_problem(*model, 8, 80, 4);
  Eif with_ids(model), without(model);
  with_ids.initialize(p.r0, p.P0);
  without.initialize(p.r0, p.P0);
  std::unordered_map<std::uint64_t, std::uint64_t> assigned;  // true id → auto id
  int wrong = 0;
  for (const auto& st : p.steps) {
    with_ids.predict(st.u);
    without.predict(st.u);
    with_ids.update(st.obs);
    auto anon = st.obs;
    for (auto& o : anon) o.landmark_id = 0;
    const auto rep = without.update(anon);
    ASSERT_EQ(rep.associated_ids.size(), anon.size());
    for (std::size_t k = 0; k < anon.size(); ++k) {
      const auto got = rep.associated_ids[k];
      ASSERT_NE(got, 0u);
      EXPECT_GE(got, FilterOptions{}.auto_id_base);
      auto [it, fresh] = assigned.emplace(st.obs[k].landmark_id, got);
      if (!fresh && it->second != got) ++wrong;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(without.num_landmarks(), with_ids.num_landmarks());
  EXPECT_LT(max_state_diff(without.mean_vector(), with_ids.mean_vector()), 1e-9);
}

TEST(Eif, SnapshotRestoreReproducesTheFilter) {
  auto model = range_bearing();
  const SimProblem p = make_problem(*model, 6, 60, 5);
  Eif a(model);
  a.initialize(p.r0, p.P0);
  for (int k = 0; k < 30; ++k) {
    a.predict(p.steps[k].u);
    a.update(p.steps[k].obs);
  }
  const FilterSnapshot s = a.snapshot();
  EXPECT_EQ(s.filter, "eif");
  Eif b(model);
  b.restore(s);
  for (int k = 30; k < 60; ++k) {
    a.predict(p.steps[k].u);
    b.predict(p.steps[k].u);
    a.update(p.steps[k].obs);
    b.update(p.steps[k].obs);
  }
  EXPECT_EQ(a.mean_vector(), b.mean_vector());
  EXPECT_EQ(a.information_matrix(), b.information_matrix());
  EXPECT_EQ(a.landmark_ids(), b.landmark_ids());

  FilterSnapshot bad = s;
  bad.filter = "ekf";
  EXPECT_THROW(b.restore(bad), std::invalid_argument);
  bad = s;
  bad.mean.conservativeResize(bad.mean.size() - 1);
  EXPECT_THROW(b.restore(bad), std::invalid_argument);
  bad = s;
  bad.landmarks[1].id = bad.landmarks[0].id;
  EXPECT_THROW(b.restore(bad), std::invalid_argument);
  bad = s;
  bad.landmarks[0].kind = LandmarkKind::kPoint3;
  EXPECT_THROW(b.restore(bad), std::invalid_argument);
}

TEST(Eif, RejectsMalformedObservations) {
  auto model = stereo();
  Eif eif(model);
  eif.initialize(core::Pose2{}, Eigen::Matrix3d::Identity() * 1e-4);
  Observation bad;
  bad.landmark_id = 5;
  bad.z = VecX6::Zero(2);  // wrong dimension
  bad.R = MatX6::Identity(2, 2);
  Observation nan;
  nan.landmark_id = 6;
  nan.z = VecX6::Constant(3, std::nan(""));
  nan.R = MatX6::Identity(3, 3);
  Observation singular;
  singular.landmark_id = 7;
  singular.z = VecX6::Ones(3);
  singular.R = MatX6::Zero(3, 3);
  const auto rep = eif.update({bad, nan, singular});
  EXPECT_EQ(rep.rejected, 3);
  EXPECT_EQ(eif.num_landmarks(), 0u);
}

TEST(EifOptions, LoadsAndValidates) {
  // The EIF has no keys of its own; the common ones go through load_filter_options.
  auto n = core::ConfigNode::from_string("max_active: 3\n");
  EifOptions o;
  o.load(n);
  EXPECT_THROW(n.finish(), core::ConfigError);
  auto c = core::ConfigNode::from_string("association_gate_probability: 0.99\ngate_known_ids: false\n");
  FilterOptions common;
  load_filter_options(c, common);
  c.finish();
  EXPECT_DOUBLE_EQ(common.association_gate_probability, 0.99);
  EXPECT_FALSE(common.gate_known_ids);
  Eif ok(stereo(), common, o);
  EXPECT_DOUBLE_EQ(ok.common_options().association_gate_probability, 0.99);
  common.association_gate_probability = 1.0;
  EXPECT_THROW(validate_filter_options(common, "eif"), core::ConfigError);
  EXPECT_THROW(Eif(stereo(), common, o), core::ConfigError);
  EXPECT_THROW(Eif(nullptr), std::invalid_argument);
}

TEST(EifFactory, BuildsEifAndSeifByName) {
  const auto reg = builtin_filters();
  ASSERT_TRUE(reg.contains("eif"));
  ASSERT_TRUE(reg.contains("seif"));
  EXPECT_EQ(make_filter("eif", stereo())->kind(), "eif");
  auto node = core::ConfigNode::from_string("max_active: 7\nsparsify: false\n");
  FilterOptions common;
  common.gate_known_ids = false;
  auto f = make_filter("seif", range_bearing(), common, &node);
  node.finish();
  ASSERT_EQ(f->kind(), "seif");
  const auto* s = dynamic_cast<const Seif*>(f.get());
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->options().max_active, 7);
  EXPECT_FALSE(s->options().sparsify);
  EXPECT_FALSE(s->common_options().gate_known_ids);
  auto bad = core::ConfigNode::from_string("max_active: -1\n");
  EXPECT_THROW(make_filter("seif", stereo(), {}, &bad), core::ConfigError);
}

// ---------------------------------------------------------------------------------------------------
// The EIF equals the project's EKF (covariance form, ekf.hpp) on a small problem, with known ids and
// with id-less observations (both use the same per-frame nearest-neighbour association).
// ---------------------------------------------------------------------------------------------------
namespace {

void expect_eif_equals_ekf(std::shared_ptr<const MeasurementModel> model, unsigned seed, bool id_less) {
  const SimProblem p = make_problem(*model, 8, 80, seed);
  // The EIF is the information form of the standard EKF: Jacobians at the latest estimate (the
  // covariance filters' first-estimate Jacobians, on by default, are not in the information forms).
  FilterOptions standard;
  standard.first_estimate_jacobians = false;
  auto ekf = make_filter("ekf", model, standard);
  auto eif = make_filter("eif", model);
  ekf->initialize(p.r0, p.P0);
  eif->initialize(p.r0, p.P0);
  double worst_mu = 0, worst_P = 0;
  for (const auto& st : p.steps) {
    ekf->predict(st.u);
    eif->predict(st.u);
    auto obs = st.obs;
    if (id_less)
      for (auto& o : obs) o.landmark_id = 0;
    const auto rk = ekf->update(obs);
    const auto ri = eif->update(obs);
    ASSERT_EQ(rk.associated_ids, ri.associated_ids);
    EXPECT_EQ(rk.updates, ri.updates);
    EXPECT_EQ(rk.new_landmarks, ri.new_landmarks);
    EXPECT_NEAR(rk.nis_sum, ri.nis_sum, 1e-6 * std::max(1.0, rk.nis_sum));
    const FilterSnapshot sk = ekf->snapshot();
    const auto& e = dynamic_cast<const Eif&>(*eif);
    ASSERT_EQ(sk.mean.size(), e.mean_vector().size());
    worst_mu = std::max(worst_mu, max_state_diff(e.mean_vector(), sk.mean));
    worst_P = std::max(worst_P, (e.covariance() - sk.dense).cwiseAbs().maxCoeff());
  }
  EXPECT_EQ(eif->landmark_ids(), ekf->landmark_ids());
  EXPECT_GE(eif->num_landmarks(), 6u);
  EXPECT_LT(worst_mu, 1e-9) << model->name();
  EXPECT_LT(worst_P, 1e-9) << model->name();
  EXPECT_LT((eif->pose_covariance() - ekf->pose_covariance()).cwiseAbs().maxCoeff(), 1e-9);
  const auto me = eif->landmarks(), mk = ekf->landmarks();
  ASSERT_EQ(me.size(), mk.size());
  for (std::size_t i = 0; i < me.size(); ++i) {
    EXPECT_LT((me[i].mean - mk[i].mean).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((Eigen::MatrixXd(me[i].covariance) - Eigen::MatrixXd(mk[i].covariance)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

}  // namespace

TEST(Eif, EqualsEkfStereoPoint) { expect_eif_equals_ekf(stereo(), 71, false); }
TEST(Eif, EqualsEkfRangeBearing) { expect_eif_equals_ekf(range_bearing(), 72, false); }
TEST(Eif, EqualsEkfWithIdLessAssociation) { expect_eif_equals_ekf(stereo(), 73, true); }
