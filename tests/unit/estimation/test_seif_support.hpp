#pragma once
// Small simulated SLAM problems and a textbook dense EKF (covariance form, §5.1) used as independent
// references by the EIF / SEIF tests.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <unordered_map>
#include <vector>

#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/motion_model.hpp"

namespace dvslam::estimation::testing {

/// One time step: a control, then the observations made at the new pose.
struct SimStep {
  Control u;
  std::vector<Observation> obs;
  core::Pose2 truth;  // pose after the control
};

struct SimProblem {
  std::vector<Eigen::VectorXd> landmarks;  // true positions (model dimension)
  std::vector<SimStep> steps;
  core::Pose2 r0;
  Eigen::Matrix3d P0{Eigen::Matrix3d::Identity() * 1e-6};
};

/// A robot driving a circle of radius ~v/w through landmarks on a ring; observations within
/// `range` (and in front for the stereo model) with Gaussian noise of covariance R.
inline SimProblem make_problem(const MeasurementModel& model, int n_landmarks, int n_steps, unsigned seed,
                               double range = 6.0, double heading0 = 2.8) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> N01(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  SimProblem p;
  const int d = model.landmark_dim();
  for (int i = 0; i < n_landmarks; ++i) {
    const double a = 2.0 * M_PI * (i + 0.5 * U(rng)) / n_landmarks;
    const double rad = 3.0 + 2.5 * (U(rng) - 0.5);
    Eigen::VectorXd m(d);
    m(0) = rad * std::cos(a);
    m(1) = rad * std::sin(a);
    if (d == 3) m(2) = 0.3 + 1.2 * U(rng);
    p.landmarks.push_back(m);
  }
  p.r0 = core::Pose2(3.0, 0.0, heading0);
  UnicycleModel motion;
  core::Pose2 truth = p.r0;
  const int zd = model.z_dim();
  MatX6 R = MatX6::Zero(zd, zd);
  if (zd == 3) {
    R.diagonal() << 0.04 * 0.04, 0.03 * 0.03, 0.02 * 0.02;
    R(0, 1) = R(1, 0) = 0.3 * 0.04 * 0.03;
  } else {
    R.diagonal() << 0.05 * 0.05, 0.02 * 0.02;
  }
  Eigen::LLT<Eigen::MatrixXd> Rl{Eigen::MatrixXd(R)};
  const Eigen::MatrixXd Lr = Rl.matrixL();
  for (int k = 0; k < n_steps; ++k) {
    SimStep st;
    st.u.dt = 0.1;
    const double v = 0.6, w = 0.2 + 0.1 * std::sin(0.05 * k);
    st.u.M = Eigen::Vector2d(0.05 * 0.05, 0.03 * 0.03).asDiagonal();
    Control true_u = st.u;
    true_u.v = v;
    true_u.w = w;
    truth = motion.predict(truth, true_u);
    st.u.v = v + 0.05 * N01(rng);
    st.u.w = w + 0.03 * N01(rng);
    st.truth = truth;
    for (int i = 0; i < n_landmarks; ++i) {
      const auto z = model.predict(truth, VecX6(p.landmarks[i]), nullptr, nullptr);
      if (!z) continue;
      const double dx = p.landmarks[i](0) - truth.x, dy = p.landmarks[i](1) - truth.y;
      if (std::hypot(dx, dy) > range) continue;
      if (zd == 3 && (*z)(0) < 0.2) continue;  // stereo: in front
      Eigen::VectorXd noise(zd);
      for (int j = 0; j < zd; ++j) noise(j) = N01(rng);
      Observation o;
      o.landmark_id = static_cast<std::uint64_t>(100 + i);
      o.z = *z + Lr * noise;
      if (zd == 2) o.z(1) = core::wrap_angle(o.z(1));
      o.R = R;
      st.obs.push_back(o);
    }
    p.steps.push_back(std::move(st));
  }
  return p;
}

/// The number of distinct landmarks observed over the problem.
inline std::size_t observed_landmarks(const SimProblem& p) {
  std::vector<std::uint64_t> ids;
  for (const auto& st : p.steps)
    for (const auto& o : st.obs) ids.push_back(o.landmark_id);
  std::sort(ids.begin(), ids.end());
  return static_cast<std::size_t>(std::unique(ids.begin(), ids.end()) - ids.begin());
}

/// Textbook EKF-SLAM (§5.1) with full covariance, sequential updates, Joseph form; landmarks are
/// initialized from their first observation exactly as §3.1 says. Independent of the information form.
class DenseEkf {
 public:
  explicit DenseEkf(const MeasurementModel& model) : model_(model), d_(model.landmark_dim()) {}
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
    X_ = r0.vector();
    P_ = P0;
  }
  void predict(const Control& u) {
    Eigen::Matrix3d F;
    Eigen::Matrix<double, 3, 2> Fu;
    const core::Pose2 r1 = motion_.predict(pose(), u, &F, &Fu);
    const Eigen::Matrix3d Q = motion_.process_noise(Fu, u.M);
    X_.head<3>() = r1.vector();
    const long n = X_.size();
    P_.topRightCorner(3, n - 3) = (F * P_.topRightCorner(3, n - 3)).eval();
    P_.bottomLeftCorner(n - 3, 3) = P_.topRightCorner(3, n - 3).transpose();
    P_.topLeftCorner<3, 3>() = F * P_.topLeftCorner<3, 3>() * F.transpose() + Q;
  }
  void update(const std::vector<Observation>& obs) {
    for (const auto& o : obs) {
      auto it = index_.find(o.landmark_id);
      if (it == index_.end()) {
        augment(o);
        continue;
      }
      const long off = 3 + static_cast<long>(it->second) * d_;
      MatX3 Hr;
      MatX6 Hm;
      const auto zh = model_.predict(pose(), VecX6(X_.segment(off, d_)), &Hr, &Hm);
      if (!zh) continue;
      const long n = X_.size();
      Eigen::MatrixXd H = Eigen::MatrixXd::Zero(o.z.size(), n);
      H.leftCols(3) = Hr;
      H.middleCols(off, d_) = Hm;
      const Eigen::VectorXd e = model_.residual(o.z, *zh);
      const Eigen::MatrixXd S = H * P_ * H.transpose() + Eigen::MatrixXd(o.R);
      const Eigen::MatrixXd K = P_ * H.transpose() * S.inverse();
      X_ += K * e;
      X_(2) = core::wrap_angle(X_(2));
      const Eigen::MatrixXd IKH = Eigen::MatrixXd::Identity(n, n) - K * H;
      P_ = IKH * P_ * IKH.transpose() + K * Eigen::MatrixXd(o.R) * K.transpose();
      P_ = (0.5 * (P_ + P_.transpose())).eval();
    }
  }
  core::Pose2 pose() const { return {X_(0), X_(1), X_(2)}; }
  const Eigen::VectorXd& X() const { return X_; }
  const Eigen::MatrixXd& P() const { return P_; }

 private:
  void augment(const Observation& o) {
    const auto init = model_.initialize(pose(), o);
    if (!init) return;
    const long n = X_.size();
    X_.conservativeResize(n + d_);
    X_.tail(d_) = init->m;
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n + d_, n + d_);
    P.topLeftCorner(n, n) = P_;
    const Eigen::MatrixXd Gr = init->G_r;
    P.block(n, 0, d_, n) = Gr * P_.topRows(3);
    P.block(0, n, n, d_) = P.block(n, 0, d_, n).transpose();
    P.block(n, n, d_, d_) = Gr * P_.topLeftCorner<3, 3>() * Gr.transpose() +
                            Eigen::MatrixXd(init->G_z * o.R * init->G_z.transpose()) + Eigen::MatrixXd(init->P_extra);
    P_ = P;
    index_[o.landmark_id] = (n - 3) / d_;
  }
  const MeasurementModel& model_;
  UnicycleModel motion_;
  int d_;
  Eigen::VectorXd X_;
  Eigen::MatrixXd P_;
  std::unordered_map<std::uint64_t, std::size_t> index_;
};

/// Largest |a − b| with angle-aware difference at index 2 (θ).
inline double max_state_diff(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  Eigen::VectorXd d = a - b;
  d(2) = core::wrap_angle(d(2));
  return d.cwiseAbs().maxCoeff();
}

inline double min_eigenvalue(const Eigen::MatrixXd& M) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (M + M.transpose()), Eigen::EigenvaluesOnly);
  return es.eigenvalues().minCoeff();
}

}  // namespace dvslam::estimation::testing
