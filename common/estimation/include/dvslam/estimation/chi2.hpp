#pragma once
/// χ² distribution: CDF and quantiles for gating (§5.1) and NEES/ANEES consistency bounds (§10).

namespace dvslam::estimation {

/// P(X ≤ x) for X ~ χ²(dof), via the regularized lower incomplete gamma function.
double chi2_cdf(double x, double dof);

/// The p-quantile of χ²(dof) (0 < p < 1), by bisection on chi2_cdf (accurate to ~1e-10 relative).
double chi2_quantile(double p, double dof);

}  // namespace dvslam::estimation
