#pragma once
/// Unicycle motion model of a planar robot (ALGORITHMS.md §2, the paper's eq. 8).
#include "dvslam/core/options.hpp"
#include <Eigen/Core>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

struct MotionModelOptions {
  /// false: Euler form x += T v cos θ (the paper's eq. 8, default); true: exact arc (PR table 5.3).
  bool exact_arc{false};
  /// Diagonal floor added to Q (m², m², rad²) so that a standing robot keeps a non-singular Q.
  double q_floor_xy{1e-10};
  double q_floor_theta{1e-10};
  /// YAML keys (the `motion:` section of the common filter options): exact_arc, q_floor_xy, q_floor_theta.
  template <class V>
  void fields(V& v) {
    v("exact_arc", exact_arc);
    v("q_floor_xy", q_floor_xy, core::Range{0.0, 1.0});
    v("q_floor_theta", q_floor_theta, core::Range{0.0, 1.0});
  }
};

class UnicycleModel {
 public:
  explicit UnicycleModel(MotionModelOptions options = {}) : opt_(options) {}

  /// r_k+1 = f(r_k, u). Optional Jacobians: F_r = ∂f/∂r (3×3), F_u = ∂f/∂(v, ω) (3×2). A lateral
  /// velocity u.vy adds T vy (−sin θ, cos θ) to the position (Euler, in both forms).
  core::Pose2 predict(const core::Pose2& r, const Control& u, Eigen::Matrix3d* F_r = nullptr,
                      Eigen::Matrix<double, 3, 2>* F_u = nullptr) const;

  /// Process noise in state space: Q = F_u M F_uᵀ + floor (§2).
  Eigen::Matrix3d process_noise(const Eigen::Matrix<double, 3, 2>& F_u, const Eigen::Matrix2d& M) const;
  /// The same plus the lateral velocity's: Q += F_vy var_vy F_vyᵀ, F_vy = T (−sin θ, cos θ, 0), θ the
  /// heading before the step (bitwise the above when var_vy = 0).
  Eigen::Matrix3d process_noise(const Eigen::Matrix<double, 3, 2>& F_u, const Control& u, double theta) const;

  const MotionModelOptions& options() const { return opt_; }

 private:
  MotionModelOptions opt_;
};

}  // namespace dvslam::estimation
