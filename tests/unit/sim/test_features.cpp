// Image content (issue #5 acceptance): OpenCV's ORB finds ≥ 300 features per frame on ≥ 95 % of the
// frames of a lap, and stereo matches on rendered pairs triangulate to the true surface within 3σ of
// the §3.2 noise model.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "dvslam/core/stats.hpp"
#include "dvslam/sim/renderer.hpp"

using namespace dvslam;

namespace {

/// Rectified-stereo matcher that does not know the truth: NCC over an 11×11 window along the row,
/// disparities 1..max_d, best score ≥ 0.9 and clearly better than any non-neighbouring candidate,
/// parabola sub-pixel refinement.
std::optional<double> match_row(const cv::Mat& L, const cv::Mat& R, int u, int v, int max_d) {
  constexpr int r = 5;
  if (u - r < 0 || v - r < 0 || u + r >= L.cols || v + r >= L.rows) return std::nullopt;
  const int n = (2 * r + 1) * (2 * r + 1);
  double sa = 0, saa = 0;
  for (int y = -r; y <= r; ++y)
    for (int x = -r; x <= r; ++x) {
      const double a = L.at<std::uint8_t>(v + y, u + x);
      sa += a;
      saa += a * a;
    }
  const double va = saa - sa * sa / n;
  if (va < 1e-6) return std::nullopt;
  std::vector<double> score(static_cast<std::size_t>(max_d + 2), -2.0);
  for (int d = 0; d <= max_d + 1; ++d) {
    if (u - d - r < 0) break;
    double sb = 0, sbb = 0, sab = 0;
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x) {
        const double a = L.at<std::uint8_t>(v + y, u + x), b = R.at<std::uint8_t>(v + y, u - d + x);
        sb += b;
        sbb += b * b;
        sab += a * b;
      }
    const double vb = sbb - sb * sb / n;
    if (vb > 1e-6) score[static_cast<std::size_t>(d)] = (sab - sa * sb / n) / std::sqrt(va * vb);
  }
  int best = -1;
  for (int d = 1; d <= max_d; ++d)
    if (best < 0 || score[static_cast<std::size_t>(d)] > score[static_cast<std::size_t>(best)]) best = d;
  if (best < 0 || score[static_cast<std::size_t>(best)] < 0.9) return std::nullopt;
  double second = -2;
  for (int d = 1; d <= max_d; ++d)
    if (std::abs(d - best) > 2) second = std::max(second, score[static_cast<std::size_t>(d)]);
  if (second > score[static_cast<std::size_t>(best)] - 0.1) return std::nullopt;  // ambiguous
  const double sm = score[static_cast<std::size_t>(best - 1)], s0 = score[static_cast<std::size_t>(best)],
               sp = score[static_cast<std::size_t>(best + 1)];
  const double den = sm - 2 * s0 + sp;
  const double off = std::abs(den) > 1e-12 ? 0.5 * (sm - sp) / den : 0.0;
  if (std::abs(off) > 1.0) return std::nullopt;
  return best + off;
}

/// Squared Mahalanobis distance of a triangulation error under §3.2 with pixel noise σ_px.
double mahalanobis2(const core::StereoRig& rig, double u, double v, double d, const Eigen::Vector3d& err, double sigma_px) {
  const double b = rig.baseline;
  const auto X = *rig.triangulate(u, v, d);
  Eigen::Matrix3d J;
  J << b / d, 0, -X.x() / d, 0, b / d, -X.y() / d, 0, 0, -X.z() / d;
  Eigen::Matrix3d S_in;
  S_in << 1, 0, 1, 0, 1, 0, 1, 0, 2;
  const Eigen::Matrix3d S = J * (sigma_px * sigma_px * S_in) * J.transpose();
  return err.dot(S.ldlt().solve(err));
}

}  // namespace

TEST(Features, OrbFindsAtLeast300FeaturesOnNearlyEveryFrameOfALap) {
  for (const std::string name : {"office_loop", "twin_loops"}) {
    const auto w = sim::World::load(name);
    sim::StereoRenderer r(w);
    auto orb = cv::ORB::create(20000);
    const auto& traj = w->trajectory();
    const double rate = name == "office_loop" ? 2.0 : 1.0;
    std::vector<double> counts;
    int ok = 0;
    // One full lap at cruise speed (skip the start ramp, where the view hardly changes).
    for (double t = traj.options().ramp_s; t < traj.options().ramp_s + traj.lap_duration_s(); t += 1.0 / rate) {
      sim::RenderOptions o;
      o.right = false;
      const auto f = r.render(core::from_seconds(t), o);
      std::vector<cv::KeyPoint> kp;
      orb->detect(f.left, kp);
      counts.push_back(static_cast<double>(kp.size()));
      ok += kp.size() >= 300;
    }
    const double frac = static_cast<double>(ok) / static_cast<double>(counts.size());
    std::printf("[ figures  ] %s: ORB on %zu frames of a lap: %.1f %% with >= 300 features, min %.0f, median %.0f\n", name.c_str(),
                counts.size(), 100 * frac, *std::min_element(counts.begin(), counts.end()), core::median(counts));
    EXPECT_GE(frac, 0.95) << name;
  }
}

TEST(Features, SiftFindsAtLeast300FeaturesOnSampledFramesOfALap) {
  const auto w = sim::World::load("office_loop");
  sim::StereoRenderer r(w);
  auto sift = cv::SIFT::create();
  const auto& traj = w->trajectory();
  std::vector<double> counts;
  int ok = 0;
  for (double t = traj.options().ramp_s; t < traj.options().ramp_s + traj.lap_duration_s(); t += 6.0) {
    sim::RenderOptions o;
    o.right = false;
    std::vector<cv::KeyPoint> kp;
    sift->detect(r.render(core::from_seconds(t), o).left, kp);
    counts.push_back(static_cast<double>(kp.size()));
    ok += kp.size() >= 300;
  }
  std::printf("[ figures  ] office_loop: SIFT on %zu frames of a lap: %d with >= 300 features, min %.0f, median %.0f\n", counts.size(), ok,
              *std::min_element(counts.begin(), counts.end()), core::median(counts));
  EXPECT_EQ(ok, static_cast<int>(counts.size()));
}

TEST(Features, StereoMatchesTriangulateWithinThreeSigmaOfTheTrueSurface) {
  const auto w = sim::World::load("office_loop");
  sim::StereoRenderer r(w);
  const auto& rig = w->rig();
  const double sigma_px = 0.5;  // §3.2 pixel noise used for the bound
  auto fast = cv::FastFeatureDetector::create(30);
  std::size_t matched = 0, within = 0, within_z = 0;
  std::vector<double> m_all;
  const auto& traj = w->trajectory();
  for (double t = traj.options().ramp_s; t < traj.options().ramp_s + traj.lap_duration_s(); t += 3.0) {
    sim::RenderOptions o;
    o.moving_objects = false;
    const auto f = r.render(core::from_seconds(t), o);
    std::vector<cv::KeyPoint> kp;
    fast->detect(f.left, kp);
    cv::KeyPointsFilter::retainBest(kp, 150);
    for (const auto& k : kp) {
      const int u = static_cast<int>(std::lround(k.pt.x)), v = static_cast<int>(std::lround(k.pt.y));
      const auto d = match_row(f.left, f.right, u, v, 90);
      if (!d || *d < 1.0) continue;
      const auto X = rig.triangulate(u, v, *d);
      const auto hit = r.surface_point(f.T_W_CL, f.t_ns, u, v, false);
      ASSERT_TRUE(X && hit);
      const Eigen::Vector3d truth_C = f.T_W_CL.inverse() * hit->point_W;
      const Eigen::Vector3d err = *X - truth_C;
      const double m2 = mahalanobis2(rig, u, v, *d, err, sigma_px);
      m_all.push_back(std::sqrt(m2));
      ++matched;
      within += m2 <= 9.0;
      const double sigma_z = truth_C.z() * truth_C.z() * std::sqrt(2.0) * sigma_px / (rig.left.fx * rig.baseline);
      within_z += std::abs(err.z()) <= 3.0 * sigma_z;
    }
  }
  ASSERT_GT(matched, 1000u);
  const double frac = static_cast<double>(within) / matched;
  std::printf("[ figures  ] stereo triangulation: %zu matches, %.1f %% within 3 sigma (Mahalanobis, sigma_px %.1f), %.1f %% |dZ| <= 3 sigma_Z, "
              "median Mahalanobis %.2f\n",
              matched, 100 * frac, sigma_px, 100.0 * within_z / matched, core::median(m_all));
  EXPECT_GE(frac, 0.95);
}
