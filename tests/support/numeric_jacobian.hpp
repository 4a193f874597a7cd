#pragma once
/// Central-difference Jacobians for the tests that check analytic ones (measurement and motion models,
/// inverse depth).
#include <Eigen/Core>

namespace dvslam::test {

/// ∂f/∂x at x by central differences with step h: f maps R^n → R^m (any callable returning an
/// Eigen vector), the result is m×n.
template <class F>
Eigen::MatrixXd numeric_jacobian(F f, const Eigen::VectorXd& x, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (int i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    J.col(i) = (f(xp) - f(xm)) / (2 * h);
  }
  return J;
}

}  // namespace dvslam::test
