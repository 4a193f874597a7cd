// SURF unit tests (ALGORITHMS.md §7).
#include <gtest/gtest.h>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <functional>
#include <numbers>
#include <optional>
#include <random>
#include <set>

#include "dvslam/core/config.hpp"
#include "dvslam/vision/integral_image.hpp"
#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/surf.hpp"
#include "dvslam/vision/thread_pool.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

/// Direct (non-integral) evaluation of Bay et al.'s box filters from their definition (Fig. 1 of the
/// 2008 paper): weights on an L×L support, L = 3l.
BoxHessian direct_box_hessian(const cv::Mat& im, int x, int y, int L) {
  const int l = L / 3, b = (L - 1) / 2, h = (l - 1) / 2;
  double sxx = 0, syy = 0, sxy = 0;
  for (int dy = -b; dy <= b; ++dy)
    for (int dx = -b; dx <= b; ++dx) {
      const double I = im.at<std::uint8_t>(y + dy, x + dx);
      // Dxx: three lobes along x (+1, −2, +1), each l wide, 2l − 1 tall.
      if (std::abs(dy) <= l - 1) sxx += I * (std::abs(dx) <= h ? -2.0 : 1.0);
      if (std::abs(dx) <= l - 1) syy += I * (std::abs(dy) <= h ? -2.0 : 1.0);
      // Dxy: four l×l quadrant boxes with a one-pixel gap on the axes.
      if (dx != 0 && dy != 0 && std::abs(dx) <= l && std::abs(dy) <= l) sxy += I * ((dx > 0) == (dy > 0) ? 1.0 : -1.0);
    }
  const double a = static_cast<double>(L) * L;
  return {sxx / a, syy / a, sxy / a};
}

/// Bright/dark blob: the continuum box-filter response at the centre of a Gaussian blob of std σ,
/// for a (continuous) filter size L, normalized by L² as the detector does. Pixels are unit squares:
/// outer lobe half-width 3l/2, middle lobe half-width l/2, lobe half-height l − 1/2 (2l − 1 pixels).
double box_dxx_on_blob(double L, double sigma) {
  const double l = L / 3.0;
  auto F = [&](double a) { return std::erf(a / (std::numbers::sqrt2 * sigma)); };  // ∫_{−a}^{a} g / (√(2π) σ)·…
  const double xs = F(1.5 * l) - 3.0 * F(0.5 * l);
  const double ys = F(l - 0.5);
  return xs * ys / (L * L);
}

/// The filter size maximizing |det| = Dxx² at the blob centre (Dxy = 0 there by symmetry), found by a
/// dense scan then golden-section refinement; returns the SURF scale s* = 1.2 L*/9.
double predicted_blob_scale(double sigma) {
  double bestL = 9, best = 0;
  for (double L = 6; L < 60 * sigma; L += 0.05) {
    const double v = std::fabs(box_dxx_on_blob(L, sigma));
    if (v > best) {
      best = v;
      bestL = L;
    }
  }
  return 1.2 * bestL / 9.0;
}

struct Correspondence {
  int total{0}, found{0};
  double rate() const { return total ? static_cast<double>(found) / total : 0.0; }
};

/// Fraction of keypoints of A whose mapped position (and scale) is re-detected in B.
Correspondence repeatability(const std::vector<Keypoint>& a, const std::vector<Keypoint>& b,
                             const std::function<cv::Point2d(cv::Point2d)>& map, double scale_factor, cv::Size size_b,
                             double pos_tol, double scale_tol) {
  Correspondence c;
  for (const auto& ka : a) {
    const cv::Point2d p = map({ka.x, ka.y});
    const double margin = 10 + 10 * ka.scale * scale_factor;
    if (p.x < margin || p.y < margin || p.x > size_b.width - margin || p.y > size_b.height - margin) continue;
    ++c.total;
    for (const auto& kb : b) {
      const double dpos = std::hypot(kb.x - p.x, kb.y - p.y);
      const double sr = kb.scale / (ka.scale * scale_factor);
      if (dpos <= pos_tol * std::max(1.0, ka.scale * scale_factor / 2.0) && sr < scale_tol && sr > 1.0 / scale_tol) {
        ++c.found;
        break;
      }
    }
  }
  return c;
}

SurfOptions all_features() {
  SurfOptions o;
  o.max_features = 0;
  return o;
}

}  // namespace

TEST(IntegralImage, BoxSumsMatchDirectSums) {
  const cv::Mat im = random_image(37, 23, 1);
  IntegralImage ii;
  ASSERT_TRUE(ii.compute(im).ok());
  EXPECT_EQ(ii.width(), 37);
  EXPECT_EQ(ii.height(), 23);
  std::mt19937 rng(2);
  for (int t = 0; t < 300; ++t) {
    std::uniform_int_distribution<int> ux(-5, 42), uy(-5, 28);
    int x0 = ux(rng), x1 = ux(rng), y0 = uy(rng), y1 = uy(rng);
    if (x1 < x0) std::swap(x0, x1);
    if (y1 < y0) std::swap(y0, y1);
    std::int64_t direct = 0;
    for (int y = std::max(0, y0); y < std::min(23, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(37, x1); ++x) direct += im.at<std::uint8_t>(y, x);
    EXPECT_EQ(ii.box_clipped(x0, y0, x1, y1), direct);
    if (x0 >= 0 && y0 >= 0 && x1 <= 37 && y1 <= 23) {
      EXPECT_EQ(ii.box(x0, y0, x1, y1), direct);
    }
  }
}

TEST(IntegralImage, ExactOnLargeImagesDespiteWrapAround) {
  // 4000×3000 of 255 sums to 3.06e9 > 2^31: the modular uint32 table still gives exact box sums.
  cv::Mat im(3000, 4000, CV_8UC1, cv::Scalar(255));
  IntegralImage ii;
  ASSERT_TRUE(ii.compute(im).ok());
  EXPECT_EQ(ii.box(3990, 2990, 4000, 3000), 100 * 255);
  EXPECT_EQ(ii.box(0, 0, 4000, 3000), 4000LL * 3000 * 255);
}

TEST(IntegralImage, RejectsBadImages) {
  IntegralImage ii;
  EXPECT_EQ(ii.compute(cv::Mat()).error().kind, "bad_image");
  EXPECT_EQ(ii.compute(cv::Mat(10, 10, CV_16UC1)).error().kind, "bad_image");
}

TEST(SurfFilters, FilterSizesFollowThePaper) {
  const int expected[4][4] = {{9, 15, 21, 27}, {15, 27, 39, 51}, {27, 51, 75, 99}, {51, 99, 147, 195}};
  for (int o = 0; o < 4; ++o)
    for (int i = 0; i < 4; ++i) EXPECT_EQ(surf_filter_size(o, i), expected[o][i]) << o << "," << i;
}

TEST(SurfFilters, BoxHessianEqualsDirectConvolution) {
  const cv::Mat im = random_image(80, 70, 3);
  IntegralImage ii;
  ASSERT_TRUE(ii.compute(im).ok());
  for (int L : {3, 9, 15, 21, 27, 39, 51}) {
    const int b = (L - 1) / 2;
    int checked = 0;
    for (int y = b; y + b < im.rows; y += 3)
      for (int x = b; x + b < im.cols; x += 2) {
        const BoxHessian a = box_hessian(ii, x, y, L), d = direct_box_hessian(im, x, y, L);
        ASSERT_NEAR(a.Dxx, d.Dxx, 1e-9) << "L=" << L << " at " << x << "," << y;
        ASSERT_NEAR(a.Dyy, d.Dyy, 1e-9);
        ASSERT_NEAR(a.Dxy, d.Dxy, 1e-9);
        ++checked;
      }
    EXPECT_GT(checked, 0) << L;
  }
}

TEST(SurfFilters, ResponseMapEqualsPointwiseHessianAtEveryStep) {
  const cv::Mat im = random_image(97, 61, 4);
  IntegralImage ii;
  ASSERT_TRUE(ii.compute(im).ok());
  // A map buffer reused from a larger image (as Surf reuses its workspace): only the border where the
  // filter does not fit is zeroed, so a stale value left there would show as a difference.
  IntegralImage big;
  ASSERT_TRUE(big.compute(random_image(131, 90, 5)).ok());
  ThreadPool pool(3);
  for (int L : {3, 9, 15, 27, 51})
    for (int step : {1, 2, 3, 4}) {
      ResponseMap m, mp, reused;
      compute_response_map(big, 3, 1, reused);
      compute_response_map(ii, L, step, m);
      compute_response_map(ii, L, step, mp, &pool);
      compute_response_map(ii, L, step, reused);
      ASSERT_EQ(m.cols, (97 - 1) / step + 1);
      ASSERT_EQ(m.rows, (61 - 1) / step + 1);
      ASSERT_EQ(m.det, mp.det) << "thread pool changed the result";
      ASSERT_EQ(m.det, reused.det) << "a reused buffer kept stale values, L=" << L << " step=" << step;
      const int b = (L - 1) / 2;
      for (int r = 0; r < m.rows; ++r)
        for (int c = 0; c < m.cols; ++c) {
          const int x = c * step, y = r * step;
          const bool fits = x >= b && y >= b && x + b + 1 <= 97 && y + b + 1 <= 61;
          const double expect = fits ? box_hessian(ii, x, y, L).det() : 0.0;
          ASSERT_NEAR(m.at(r, c), expect, 1e-4 * (1.0 + std::fabs(expect)))
              << "L=" << L << " step=" << step << " r=" << r << " c=" << c;
        }
    }
}

TEST(SurfDetector, GaussianBlobDetectedAtDerivedScale) {
  // Derivation: for a Gaussian blob of std σ the scale-normalized Gaussian det-of-Hessian peaks at
  // σ_filter = σ. SURF replaces the Gaussian derivatives by box lobes; its area-normalized response at
  // the blob centre is (box_dxx_on_blob)², which peaks at L* ≈ 5.0 σ (continuum: exactly 5.05 σ), i.e.
  // s* = 1.2 L*/9 ≈ 0.67 σ (0.70 σ for small blobs, where the 2l − 1 lobe height matters). The
  // detector, interpolating between its discrete sizes, must find s* and the centre.
  // On the image itself (upsample = 1: the octaves' filter sizes and steps in input pixels; the
  // σ values avoid the scale-grid positions where the fit is ~10 % off, see the sweep below).
  const double k_continuum = predicted_blob_scale(1000.0) / 1000.0;
  EXPECT_NEAR(k_continuum, 0.673, 0.005);
  SurfOptions o;
  o.upsample = 1.0;
  o.hessian_threshold = 5;
  o.octaves = 5;
  for (double sigma : {3.0, 4.0, 6.0, 8.0, 12.0}) {
    const int S = std::max(128, static_cast<int>(sigma * 30));
    const double x0 = S / 2 + 0.3, y0 = S / 2 - 0.2;
    for (int polarity : {+1, -1}) {
      const cv::Mat im = gaussian_blob(S, S, x0, y0, sigma, polarity > 0 ? 20 : 235, polarity * 200.0);
      Surf surf(o);
      auto kps = surf.detect(im);
      ASSERT_TRUE(kps.ok());
      ASSERT_FALSE(kps->empty()) << "sigma " << sigma;
      const Keypoint& k = kps->front();  // strongest
      const double s_star = predicted_blob_scale(sigma);
      EXPECT_NEAR(k.x, x0, 0.1) << "sigma " << sigma;
      EXPECT_NEAR(k.y, y0, 0.1) << "sigma " << sigma;
      EXPECT_NEAR(k.scale / s_star, 1.0, 0.05) << "sigma " << sigma << ": s=" << k.scale << " s*=" << s_star;
      // Laplacian sign: trace < 0 at an intensity maximum (bright blob), > 0 at a minimum.
      EXPECT_EQ(k.laplacian, polarity > 0 ? -1 : +1) << "sigma " << sigma;
    }
  }
}

TEST(SurfDetector, FineLayerFindsBlobsBelowThePaperScaleRange) {
  // σ = 2 peaks at L* ≈ 10 (s* ≈ 1.4): below octave 0's inner sizes 15, 21, so only the optional
  // L = 3 layer makes L = 9 searchable.
  const double sigma = 2.0;
  // On the image itself (upsample = 1; at 1.5× the blob is σ = 3 and octave 0 finds it anyway).
  const cv::Mat im = gaussian_blob(96, 96, 48.3, 47.6, sigma, 20, 200);
  SurfOptions o;
  o.upsample = 1.0;
  o.hessian_threshold = 5;
  o.fine_layer = false;
  Surf plain(o);
  auto a = plain.detect(im);
  ASSERT_TRUE(a.ok());
  for (const auto& k : *a) EXPECT_GT(std::hypot(k.x - 48.3, k.y - 47.6), 1.0) << "found without the fine layer";
  o.fine_layer = true;
  Surf fine(o);
  auto b = fine.detect(im);
  ASSERT_TRUE(b.ok());
  ASSERT_FALSE(b->empty());
  EXPECT_NEAR(b->front().x, 48.3, 0.1);
  EXPECT_NEAR(b->front().y, 47.6, 0.1);
  EXPECT_NEAR(b->front().scale / predicted_blob_scale(sigma), 1.0, 0.08);
}

TEST(SurfDetector, UpsampledDetectionIsInInputPixelsAndReachesFinerBlobs) {
  // SurfOptions::upsample (default 1.5): detection on the enlarged image, keypoints reported in the
  // input image's pixels and scales. A sweep of Gaussian blobs σ = 1…14 px (every 0.25) at an
  // off-grid centre: the blob's keypoint (the strongest within σ of the centre) is found at all but
  // at most 3 of the 53 σ (measured: 2 missed, σ = 7.25 and 7.75; without upsampling 1, σ = 6.25),
  // within 0.2 px of the centre (measured ≤ 0.16; fails if the ½-pixel convention of the mapping
  // x = (x' + ½)/f − ½ is dropped: error 1/6 px, or if x' is not divided by f), and its scale within
  // [0.97, 1.15] × the box-filter optimum s* for σ ≥ 1.25 (measured 1.00…1.13; fails if the scale is
  // not divided by f). Without upsampling the finest searched filter is L = 9 (s = 1.2): a σ = 1 blob
  // (s* = 0.84) comes out at 1.44 s*; at 1.5× the finest is s = 0.8 and it comes out within 13 %.
  auto blob_keypoint = [](double up, double sigma, double x0, double y0, int S) -> std::optional<Keypoint> {
    SurfOptions o;
    o.upsample = up;
    o.hessian_threshold = 5;
    o.octaves = 5;
    o.max_features = 0;
    Surf surf(o);
    auto kps = surf.detect(gaussian_blob(S, S, x0, y0, sigma, 20, 200.0));
    if (!kps.ok()) return std::nullopt;
    std::optional<Keypoint> best;
    for (const auto& q : *kps)
      if (std::hypot(q.x - x0, q.y - y0) < std::max(1.0, sigma) && (!best || q.response > best->response)) best = q;
    return best;
  };
  int swept = 0, missed = 0;
  for (double sigma = 1.0; sigma <= 14.0; sigma += 0.25) {
    const int S = std::max(96, static_cast<int>(sigma * 30));
    const double x0 = S / 2 + 0.3, y0 = S / 2 - 0.2;
    const auto k = blob_keypoint(1.5, sigma, x0, y0, S);
    ++swept;
    if (!k) {
      // The known gap of the coarse octaves (see SubPixelLocalisationAtCoarseOctaves): where the
      // blob's centre falls between two step-4 samples the fit's offset reaches ½ and the paper's
      // rule drops it (σ = 7.25: offset 0.50 in y at octave 2).
      ++missed;
      std::printf("sigma %.2f: blob centre not detected\n", sigma);
      continue;
    }
    EXPECT_NEAR(k->x, x0, 0.2) << "sigma " << sigma;
    EXPECT_NEAR(k->y, y0, 0.2) << "sigma " << sigma;
    const double ratio = k->scale / predicted_blob_scale(sigma);
    if (sigma >= 1.25) {
      EXPECT_GT(ratio, 0.97) << "sigma " << sigma;
      EXPECT_LT(ratio, 1.15) << "sigma " << sigma;
    }
  }
  EXPECT_LE(missed, 3) << "of " << swept;
  const double s_star = predicted_blob_scale(1.0);
  const auto native = blob_keypoint(1.0, 1.0, 48.3, 47.8, 96);
  const auto enlarged = blob_keypoint(1.5, 1.0, 48.3, 47.8, 96);
  ASSERT_TRUE(native.has_value() && enlarged.has_value());
  EXPECT_GT(native->scale / s_star, 1.3) << "native detection cannot go below s = 1.2";
  EXPECT_LT(enlarged->scale / s_star, 1.15);
}

TEST(SurfDetector, NmsKeepsOneResponsePerBlobAndSeparatesNeighbours) {
  // Two blobs of different scales side by side: each gives exactly one strong keypoint at its centre.
  cv::Mat a = gaussian_blob(200, 120, 60.0, 60.0, 4.0, 0, 200);
  cv::Mat b = gaussian_blob(200, 120, 140.0, 60.0, 7.0, 0, 200);
  cv::Mat im = a + b;
  SurfOptions o;
  o.hessian_threshold = 200;
  Surf surf(o);
  auto kps = surf.detect(im);
  ASSERT_TRUE(kps.ok());
  int near_a = 0, near_b = 0;
  for (const auto& k : *kps) {
    if (std::hypot(k.x - 60, k.y - 60) < 3) ++near_a;
    if (std::hypot(k.x - 140, k.y - 60) < 3) ++near_b;
  }
  EXPECT_EQ(near_a, 1);
  EXPECT_EQ(near_b, 1);
}

TEST(SurfDetector, RepeatableUnderImageShift) {
  const cv::Mat im = euroc_image(0);
  ASSERT_FALSE(im.empty());
  // Odd shifts move the sampling grid of every octave above the first.
  const int dx = 13, dy = 7;
  const cv::Mat A = im(cv::Rect(0, 0, im.cols - dx, im.rows - dy)).clone();
  const cv::Mat B = im(cv::Rect(dx, dy, im.cols - dx, im.rows - dy)).clone();
  Surf surf(all_features());
  auto ka = surf.detect(A);
  auto kb = surf.detect(B);
  ASSERT_TRUE(ka.ok() && kb.ok());
  ASSERT_GT(ka->size(), 300u);
  const auto c = repeatability(
      *ka, *kb, [&](cv::Point2d p) { return cv::Point2d(p.x - dx, p.y - dy); }, 1.0, B.size(), 1.0, 1.25);
  std::printf("shift repeatability: %d / %d = %.3f\n", c.found, c.total, c.rate());
  EXPECT_GT(c.rate(), 0.80);
}

TEST(SurfDetector, RepeatableUnderScaling) {
  const cv::Mat im = euroc_image(0);
  ASSERT_FALSE(im.empty());
  for (double f : {0.8, 1.25}) {
    cv::Mat B;
    cv::resize(im, B, cv::Size(), f, f, f < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    Surf surf(all_features());
    auto ka = surf.detect(im);
    auto kb = surf.detect(B);
    ASSERT_TRUE(ka.ok() && kb.ok());
    // OpenCV resize maps pixel centres: x' = (x + 0.5) f − 0.5.
    const auto c = repeatability(
        *ka, *kb, [&](cv::Point2d p) { return cv::Point2d((p.x + 0.5) * f - 0.5, (p.y + 0.5) * f - 0.5); }, f, B.size(),
        1.5, 1.3);
    std::printf("scale %.2f repeatability: %d / %d = %.3f\n", f, c.found, c.total, c.rate());
    EXPECT_GT(c.rate(), 0.55) << "scale factor " << f;
  }
}

TEST(SurfDescriptor, MatchesAShiftedNoisyCopy) {
  const cv::Mat im = euroc_image(3);
  ASSERT_FALSE(im.empty());
  const int dx = 21, dy = -9;
  cv::Mat B;
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::warpAffine(im, B, M, im.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  B = add_noise(B, 3.0, 7);
  Surf surf;
  auto fa = surf.detect_and_describe(im);
  auto fb = surf.detect_and_describe(B);
  ASSERT_TRUE(fa.ok() && fb.ok());
  MatchOptions mo;
  mo.ratio = 0.7;  // the low end of §6's 0.7-0.8: EuRoC's room has repetitive texture
  const auto matches = match_brute_force(*fa, *fb, mo);
  // Only keypoints whose descriptor window stays inside the shifted image have a true correspondence.
  auto has_twin = [&](const Keypoint& a) {
    const double m = 10 * a.scale + 2;
    return a.x + dx > m && a.y + dy > m && a.x + dx < B.cols - m && a.y + dy < B.rows - m;
  };
  int correct = 0, considered = 0, twins = 0;
  for (const auto& a : fa->keypoints) twins += has_twin(a);
  for (const auto& m : matches) {
    const auto& a = fa->keypoints[static_cast<std::size_t>(m.query)];
    const auto& b = fb->keypoints[static_cast<std::size_t>(m.train)];
    if (!has_twin(a)) continue;
    ++considered;
    // Localization error grows with the octave's sampling step: tolerate 2 px + s/2.
    if (std::hypot(b.x - (a.x + dx), b.y - (a.y + dy)) < 2.0 + 0.5 * a.scale) ++correct;
  }
  std::printf("shifted copy: %zu keypoints (%d with a twin), %d matches among them, %d correct\n", fa->size(), twins,
              considered, correct);
  EXPECT_GT(considered, twins * 2 / 3);
  EXPECT_GT(static_cast<double>(correct) / considered, 0.95);
  // Descriptors are unit vectors.
  for (const auto& d : fa->descriptors) {
    double n = 0;
    for (float v : d) n += static_cast<double>(v) * v;
    ASSERT_NEAR(n, 1.0, 1e-5);
  }
}

TEST(SurfDescriptor, OrientedSurfFollowsRotationUprightDoesNot) {
  const cv::Mat im = euroc_image(5);
  ASSERT_FALSE(im.empty());
  const double angle_deg = 40.0;
  const cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(im.cols / 2.0f, im.rows / 2.0f), angle_deg, 1.0);
  cv::Mat B;
  cv::warpAffine(im, B, M, im.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  auto map = [&](const Keypoint& k) {
    return cv::Point2d(M.at<double>(0, 0) * k.x + M.at<double>(0, 1) * k.y + M.at<double>(0, 2),
                       M.at<double>(1, 0) * k.x + M.at<double>(1, 1) * k.y + M.at<double>(1, 2));
  };
  // The image-frame angle of a direction after the warp (convention-free).
  const double expected_rot = std::atan2(M.at<double>(1, 0), M.at<double>(0, 0));
  double correct_rate[2] = {0, 0};
  for (int upright = 0; upright <= 1; ++upright) {
    SurfOptions o;
    o.upright = upright == 1;
    Surf surf(o);
    auto fa = surf.detect_and_describe(im);
    auto fb = surf.detect_and_describe(B);
    ASSERT_TRUE(fa.ok() && fb.ok());
    MatchOptions mo;
    mo.ratio = 0.7;
    const auto matches = match_brute_force(*fa, *fb, mo);
    int correct = 0, considered = 0;
    std::vector<double> dtheta;
    for (const auto& m : matches) {
      const auto& a = fa->keypoints[static_cast<std::size_t>(m.query)];
      const auto& b = fb->keypoints[static_cast<std::size_t>(m.train)];
      const cv::Point2d p = map(a);
      const double margin = 15 * a.scale + 2;  // the rotated descriptor window must stay inside B
      if (p.x < margin || p.y < margin || p.x > B.cols - margin || p.y > B.rows - margin) continue;
      ++considered;
      if (std::hypot(b.x - p.x, b.y - p.y) < 2.0 + 0.5 * a.scale) {
        ++correct;
        dtheta.push_back(std::fabs(std::remainder(b.orientation - a.orientation - expected_rot, 2 * std::numbers::pi)));
      }
    }
    correct_rate[upright] = considered == 0 ? 0 : static_cast<double>(correct) / considered;
    std::printf("rotation %.0f deg, %s: %d matches inside, %d correct\n", angle_deg, o.upright ? "U-SURF" : "SURF",
                considered, correct);
    if (!o.upright) {
      ASSERT_GT(dtheta.size(), 30u);
      std::sort(dtheta.begin(), dtheta.end());
      EXPECT_LT(dtheta[dtheta.size() / 2], 5.0 * std::numbers::pi / 180.0) << "median orientation error";
      EXPECT_GT(correct, 100);
    }
  }
  EXPECT_GT(correct_rate[0], 0.85);
  EXPECT_GT(correct_rate[0], correct_rate[1] + 0.2);
}

TEST(SurfDescriptor, LaplacianSignsAreMixedOnRealImages) {
  Surf surf;
  auto f = surf.detect_and_describe(euroc_image(0));
  ASSERT_TRUE(f.ok());
  int neg = 0;
  for (const auto& k : f->keypoints) neg += k.laplacian < 0;
  const double share = static_cast<double>(neg) / static_cast<double>(f->size());
  EXPECT_GT(share, 0.2);
  EXPECT_LT(share, 0.8);
}

TEST(SurfDetector, MaxFeaturesKeepsTheStrongestSpreadOverTheGrid) {
  std::vector<Keypoint> kps;
  // 1000 strong keypoints crowded in the top-left corner, 160 weaker ones spread everywhere.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> corner(0, 90), ux(0, 639), uy(0, 479), resp(0, 1);
  for (int i = 0; i < 1000; ++i) kps.push_back({corner(rng), corner(rng), 2, 0, 100 + resp(rng), 1, 0});
  for (int i = 0; i < 160; ++i) kps.push_back({ux(rng), uy(rng), 2, 0, resp(rng), 1, 0});
  const float strongest =
      std::max_element(kps.begin(), kps.end(), [](auto& a, auto& b) { return a.response < b.response; })->response;
  select_spread(kps, 200, 4, 4, 640, 480);
  ASSERT_EQ(kps.size(), 200u);
  EXPECT_EQ(kps.front().response, strongest);
  for (std::size_t i = 1; i < kps.size(); ++i) EXPECT_GE(kps[i - 1].response, kps[i].response);
  std::set<int> cells;
  int crowded = 0;
  for (const auto& k : kps) {
    cells.insert(static_cast<int>(k.x * 4 / 640) + 4 * static_cast<int>(k.y * 4 / 480));
    crowded += k.x < 90 && k.y < 90;
  }
  EXPECT_GE(cells.size(), 14u);
  EXPECT_LT(crowded, 200);  // the corner does not take everything
  // Fewer than the cap: all kept.
  std::vector<Keypoint> few(kps.begin(), kps.begin() + 10);
  select_spread(few, 200, 4, 4, 640, 480);
  EXPECT_EQ(few.size(), 10u);
}

TEST(SurfDetector, ThreadPoolGivesIdenticalResults) {
  const cv::Mat im = euroc_image(1);
  SurfOptions o1, o3;
  o3.threads = 3;
  o1.upright = o3.upright = false;
  Surf s1(o1), s3(o3);
  auto a = s1.detect_and_describe(im);
  auto b = s3.detect_and_describe(im);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    EXPECT_EQ(a->keypoints[i].x, b->keypoints[i].x);
    EXPECT_EQ(a->keypoints[i].orientation, b->keypoints[i].orientation);
    EXPECT_EQ(a->descriptors[i], b->descriptors[i]);
  }
}

TEST(SurfDetector, MaxFeaturesAndThresholdAreHonoured) {
  const cv::Mat im = euroc_image(2);
  SurfOptions o;
  o.max_features = 300;
  Surf s(o);
  auto f = s.detect_and_describe(im);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->size(), 300u);
  EXPECT_EQ(f->descriptors.size(), 300u);
  SurfOptions hi = all_features();
  hi.hessian_threshold = 500;
  Surf sh(hi);
  auto g = sh.detect(im);
  ASSERT_TRUE(g.ok());
  for (const auto& k : *g) EXPECT_GT(k.response, 400.0f);  // interpolation may lower it slightly below the sample
  for (const auto& k : *g) {
    EXPECT_GE(k.x, 0);
    EXPECT_GE(k.y, 0);
    EXPECT_LE(k.x, im.cols - 1);
    EXPECT_LE(k.y, im.rows - 1);
  }
}

TEST(SurfDetector, RejectsBadImagesAndAcceptsColour) {
  Surf s;
  EXPECT_EQ(s.detect_and_describe(cv::Mat()).error().kind, "bad_image");
  EXPECT_EQ(s.detect_and_describe(cv::Mat(100, 100, CV_16UC1, cv::Scalar(0))).error().kind, "bad_image");
  EXPECT_EQ(s.detect_and_describe(cv::Mat(8, 8, CV_8UC1, cv::Scalar(0))).error().kind, "bad_image");
  const cv::Mat gray = euroc_image(0);
  cv::Mat bgr;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  auto a = s.detect_and_describe(gray);
  auto b = s.detect_and_describe(bgr);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->size(), b->size());
  // A flat image has no features (and does not crash).
  auto flat = s.detect_and_describe(cv::Mat(100, 100, CV_8UC1, cv::Scalar(128)));
  ASSERT_TRUE(flat.ok());
  EXPECT_TRUE(flat->empty());
}

TEST(SurfDetector, SubPixelLocalisationAtCoarseOctaves) {
  // Gaussian blobs whose scale falls in octave 0, 1, 2 (sampling step 1, 2, 4 px) at positions between
  // the octave's samples (phases 0.2…0.8 of a step in x and y): the 3×3×3 quadratic interpolation,
  // done in samples of the octave's step, must put the keypoint within 0.2·step (in fact ≲ 0.1 px)
  // of the true centre. Fails if the interpolation is skipped (error up to step/2), uses the wrong
  // step scaling, or a wrong derivative. On the image itself (upsample = 1), where the octaves' steps
  // are 1, 2, 4 input pixels.
  SurfOptions o;
  o.upsample = 1.0;
  o.hessian_threshold = 5;
  o.max_features = 0;
  const struct {
    int octave;
    double sigma;
  } cases[] = {{0, 3.0}, {1, 6.0}, {2, 10.0}};
  // (Not σ = 12: its L* ≈ 61 lies midway between octave 2's inner layers 51 and 75, where the scale
  // offset reaches 0.5 and the paper's rejection drops the blob at some phases — a known gap.)
  for (const auto& cs : cases) {
    const int step = 1 << cs.octave;
    for (double phase : {0.2, 0.4, 0.65, 0.8}) {
      const int S = std::max(128, static_cast<int>(cs.sigma * 24)) / 8 * 8;
      const double x0 = S / 2 + phase * step, y0 = S / 2 + (1.0 - phase) * 0.9 * step;
      const cv::Mat im = gaussian_blob(S, S, x0, y0, cs.sigma, 20, 200.0);
      Surf surf(o);
      auto kps = surf.detect(im);
      ASSERT_TRUE(kps.ok());
      // The keypoint of the blob: the strongest within σ of its centre (the blob's rim also responds
      // at coarser scales).
      const Keypoint* best = nullptr;
      for (const auto& q : *kps)
        if (std::hypot(q.x - x0, q.y - y0) < cs.sigma && (best == nullptr || q.response > best->response)) best = &q;
      ASSERT_NE(best, nullptr) << "sigma " << cs.sigma << " phase " << phase;
      const Keypoint& k = *best;
      EXPECT_EQ(static_cast<int>(k.octave), cs.octave) << "sigma " << cs.sigma;
      EXPECT_LT(std::fabs(k.x - x0), 0.2 * step) << "sigma " << cs.sigma << " phase " << phase << " x " << k.x;
      EXPECT_LT(std::fabs(k.y - y0), 0.2 * step) << "sigma " << cs.sigma << " phase " << phase << " y " << k.y;
    }
  }
}

TEST(SurfDetector, RecentringKeepsOffCentreExtremaAndAgreesWhereBothKeep) {
  // With interpolation_moves the fit moves to the neighbouring sample instead of dropping the point:
  // never fewer keypoints, and the points found both ways are identical.
  const cv::Mat im = euroc_image(1);
  ASSERT_FALSE(im.empty());
  SurfOptions a = all_features(), b = all_features();
  b.interpolation_moves = 3;
  Surf sa(a), sb(b);
  auto ka = sa.detect(im);
  auto kb = sb.detect(im);
  ASSERT_TRUE(ka.ok() && kb.ok());
  EXPECT_GE(kb->size(), ka->size());
  int same = 0;
  for (const auto& p : *ka)
    for (const auto& q : *kb)
      if (p.x == q.x && p.y == q.y && p.scale == q.scale) {
        ++same;
        break;
      }
  EXPECT_GE(same, static_cast<int>(ka->size()) * 99 / 100);
}

TEST(SurfDescriptor, SubPixelUprightDescriptorIsContinuousInPosition) {
  // The sub-pixel U-SURF descriptor samples the Haar wavelets at exact positions, so moving the
  // keypoint by δ changes it smoothly: d(δ) = |desc(x + δ) − desc(x)| grows roughly linearly, and
  // an exact integer shift of the image with the keypoint gives the same descriptor. The rounded
  // sampling instead is piecewise constant in δ and jumps where a sample position rounds the other way.
  const cv::Mat im = euroc_image(2);
  ASSERT_FALSE(im.empty());
  for (auto layout : {SurfOptions::Layout::kModified, SurfOptions::Layout::kBay}) {
    SurfOptions o;
    o.descriptor = layout;
    Surf surf(o);
    auto fs = surf.detect_and_describe(im);
    ASSERT_TRUE(fs.ok());
    ASSERT_GT(fs->size(), 200u);
    std::vector<Keypoint> kps(fs->keypoints.begin(), fs->keypoints.begin() + 200);
    auto dist_at = [&](double delta) {
      std::vector<Keypoint> moved = kps;
      for (auto& k : moved) k.x += static_cast<float>(delta);
      std::vector<core::Descriptor> d0, d1;
      surf.describe(surf.integral(), kps, d0);
      surf.describe(surf.integral(), moved, d1);
      double sum = 0;
      for (std::size_t i = 0; i < kps.size(); ++i) sum += std::sqrt(descriptor_distance_sq(d0[i], d1[i]));
      return sum / static_cast<double>(kps.size());
    };
    const double d01 = dist_at(0.1), d02 = dist_at(0.2), d04 = dist_at(0.4);
    std::printf("layout %d: mean |Δdesc| at δ = 0.1, 0.2, 0.4 px: %.4f %.4f %.4f\n", static_cast<int>(layout), d01,
                d02, d04);
    EXPECT_GT(d01, 0.0);  // it does move with a sub-pixel position (the rounded one mostly does not)
    EXPECT_NEAR(d02 / d01, 2.0, 0.6);
    EXPECT_NEAR(d04 / d02, 2.0, 0.6);
    // Exact integer shift of image and keypoints: identical descriptors (away from the border).
    const cv::Mat shifted = im(cv::Rect(3, 2, im.cols - 3, im.rows - 2)).clone();
    Surf s2(o);
    ASSERT_TRUE(s2.detect(shifted).ok());
    std::vector<Keypoint> inner, inner_shifted;
    for (const auto& k : kps)
      if (k.x > 40 && k.y > 40 && k.x < im.cols - 40 && k.y < im.rows - 40 && k.scale < 2.5) {
        inner.push_back(k);
        Keypoint ks = k;
        ks.x -= 3;
        ks.y -= 2;
        inner_shifted.push_back(ks);
      }
    ASSERT_GT(inner.size(), 50u);
    std::vector<core::Descriptor> da, db;
    surf.describe(surf.integral(), inner, da);
    s2.describe(s2.integral(), inner_shifted, db);
    for (std::size_t i = 0; i < inner.size(); ++i) EXPECT_LT(descriptor_distance_sq(da[i], db[i]), 1e-8) << i;
  }
}

TEST(SurfDescriptor, KittiStereoInlierRatioCloseToSift) {
  // The bench's stereo inlier ratio (dvslam-features bench): ratio-test matches left → right that lie
  // within 1 px of the same row with positive disparity, on the two rectified KITTI pairs, for U-SURF
  // (L2 + ratio 0.8 + Laplacian sign) and OpenCV SIFT (L2 + ratio 0.8, uncapped). Two U-SURF settings,
  // both with the default detection on the 1.5× image:
  // - the defaults (≤ 1000 keypoints, 64-D): measured 0.745 / 0.795 (pooled 0.90 × SIFT);
  // - uncapped as SIFT with the 128-D descriptor (the bench's usurf128): 0.842 / 0.836 with
  //   4930 / 4053 left keypoints = 0.972 / 0.992 × SIFT's 0.866 / 0.843 on the same pair: issue #6's
  //   bound is ≥ 0.95 × on each. Detecting on the image itself it was 0.802 / 0.808 = 0.926 / 0.958 ×
  //   (fails the bound on seq 00): the coarser keypoints' row error, not the matching.
  const std::pair<std::string, std::string> pairs[] = {
      {kitti("seq00_slambook2/left.png"), kitti("seq00_slambook2/right.png")},
      {kitti("seq06_pyslam/kitti06-12.png"), kitti("seq06_pyslam/kitti06-12-R.png")}};
  auto inlier = [](cv::Point2f l, cv::Point2f r) { return std::fabs(l.y - r.y) <= 1.0f && l.x - r.x > 0.0f; };
  SurfOptions wide;
  wide.max_features = 0;
  wide.extended = true;
  const SurfOptions configs[] = {SurfOptions{}, wide};
  std::size_t surf_in[2] = {0, 0}, surf_all[2] = {0, 0}, sift_in = 0, sift_all = 0;
  auto sift = cv::SIFT::create();
  for (const auto& [lf, rf] : pairs) {
    const cv::Mat L = load_gray(lf), R = load_gray(rf);
    ASSERT_FALSE(L.empty() || R.empty());
    std::vector<cv::KeyPoint> kl, kr;
    cv::Mat dl, dr;
    sift->detectAndCompute(L, cv::noArray(), kl, dl);
    sift->detectAndCompute(R, cv::noArray(), kr, dr);
    std::vector<std::vector<cv::DMatch>> knn;
    cv::BFMatcher(cv::NORM_L2).knnMatch(dl, dr, knn, 2);
    std::size_t pair_sift_in = 0, pair_sift_all = 0;
    for (const auto& k : knn)
      if (k.size() == 2 && k[0].distance < 0.8f * k[1].distance) {
        ++pair_sift_all;
        pair_sift_in +=
            inlier(kl[static_cast<std::size_t>(k[0].queryIdx)].pt, kr[static_cast<std::size_t>(k[0].trainIdx)].pt);
      }
    sift_in += pair_sift_in;
    sift_all += pair_sift_all;
    const double pair_sift = static_cast<double>(pair_sift_in) / static_cast<double>(pair_sift_all);
    for (int c = 0; c < 2; ++c) {
      Surf surf(configs[c]);
      auto fl = surf.detect_and_describe(L);
      auto fr = surf.detect_and_describe(R);
      ASSERT_TRUE(fl.ok() && fr.ok());
      EXPECT_EQ(fl->extended.size(), c == 1 ? fl->size() : 0u);
      std::size_t in = 0;
      const auto m = match_brute_force(*fl, *fr);
      for (const auto& x : m) {
        const auto& a = fl->keypoints[static_cast<std::size_t>(x.query)];
        const auto& b = fr->keypoints[static_cast<std::size_t>(x.train)];
        in += inlier({a.x, a.y}, {b.x, b.y});
      }
      ASSERT_GT(m.size(), 300u);
      const double ratio = static_cast<double>(in) / static_cast<double>(m.size());
      EXPECT_GT(ratio, c == 0 ? 0.72 : 0.82) << lf << " config " << c;
      if (c == 1) {
        EXPECT_GE(ratio / pair_sift, 0.95) << lf << ": issue #6's bound";
      }
      surf_in[c] += in;
      surf_all[c] += m.size();
      std::printf("%s: usurf[%s] %zu keypoints, %zu / %zu = %.3f (%.3f x sift's %.3f)\n", lf.c_str(),
                  c == 0 ? "defaults" : "uncapped, 128-D", fl->size(), in, m.size(), ratio, ratio / pair_sift,
                  pair_sift);
    }
  }
  const double theirs = static_cast<double>(sift_in) / static_cast<double>(sift_all);
  const double ours_default = static_cast<double>(surf_in[0]) / static_cast<double>(surf_all[0]);
  const double ours_wide = static_cast<double>(surf_in[1]) / static_cast<double>(surf_all[1]);
  std::printf("pooled stereo inlier ratio: sift %.3f; usurf defaults %.3f (%.3f x sift), 128-D %.3f (%.3f x sift)\n",
              theirs, ours_default, ours_default / theirs, ours_wide, ours_wide / theirs);
  EXPECT_GT(ours_default / theirs, 0.87);
  EXPECT_GT(ours_wide / theirs, 0.96);
}

TEST(SurfDescriptor, ExtendedDescriptorSplitsTheSumsBySign) {
  // The 128-D descriptor (Bay et al. 2008 §4.2) holds per sub-region Σdx, Σ|dx| for dy < 0 and dy ≥ 0,
  // then Σdy, Σ|dy| for dx < 0 and dx ≥ 0: its pairwise sums are the 64-D values (Σdx, Σdy, Σ|dx|,
  // Σ|dy|), so the 64-D descriptors are those computed without it, up to the norm.
  const cv::Mat im = load_gray(kitti("seq06_pyslam/kitti06-12.png"));
  ASSERT_FALSE(im.empty());
  for (bool upright : {true, false}) {
    SurfOptions o;
    o.upright = upright;
    o.max_features = 200;
    Surf plain(o);
    o.extended = true;
    Surf ext(o);
    auto a = plain.detect_and_describe(im);
    auto b = ext.detect_and_describe(im);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->size(), b->size());
    EXPECT_TRUE(a->extended.empty());
    ASSERT_EQ(b->extended.size(), b->size());
    for (std::size_t i = 0; i < a->size(); ++i) {
      double n2 = 0, sum_abs_neg = 0;
      for (float v : b->extended[i]) n2 += static_cast<double>(v) * v;
      EXPECT_NEAR(n2, 1.0, 1e-4);
      core::Descriptor folded;
      for (int q = 0; q < 16; ++q) {
        const float* e = b->extended[i].data() + q * 8;
        folded[static_cast<std::size_t>(q * 4 + 0)] = e[0] + e[2];
        folded[static_cast<std::size_t>(q * 4 + 1)] = e[4] + e[6];
        folded[static_cast<std::size_t>(q * 4 + 2)] = e[1] + e[3];
        folded[static_cast<std::size_t>(q * 4 + 3)] = e[5] + e[7];
        // |Σ d| ≤ Σ |d| within each half.
        for (int j : {0, 2, 4, 6}) EXPECT_LE(std::fabs(e[j]), e[j + 1] + 1e-6f);
        sum_abs_neg += std::min(0.0f, e[1]) + std::min(0.0f, e[3]) + std::min(0.0f, e[5]) + std::min(0.0f, e[7]);
      }
      EXPECT_GT(sum_abs_neg, -1e-5);  // Σ|·| parts are non-negative (up to rounding)
      double fn = 0;
      for (float v : folded) fn += static_cast<double>(v) * v;
      fn = std::sqrt(fn);
      ASSERT_GT(fn, 0);
      for (std::size_t j = 0; j < 64; ++j) {
        EXPECT_NEAR(folded[j] / fn, a->descriptors[i][j], 1e-4) << i << "," << j;
        EXPECT_NEAR(b->descriptors[i][j], a->descriptors[i][j], 1e-5) << i << "," << j;
      }
    }
    // Matching uses the 128-D descriptors when both sets have them: the reported distance is theirs.
    const auto m = match_brute_force(*b, *b);
    ASSERT_FALSE(m.empty());
    for (const auto& x : m) {
      EXPECT_EQ(x.query, x.train);
      EXPECT_NEAR(x.distance, 0.0f, 1e-3f);
    }
    FeatureSet half = *b;
    half.extended.clear();  // one set without: the 64-D descriptors are compared
    const auto m64 = match_brute_force(*b, half, MatchOptions{});
    const auto m64ref = match_brute_force(*a, *a, MatchOptions{});
    EXPECT_EQ(m64.size(), m64ref.size());
  }
}

TEST(SurfDetector, MaxPeakWidthDropsPoorlyLocalizedLargeBlobs) {
  // A Gaussian blob's det-of-Hessian peak is about as wide as the blob: with max_peak_width = 4 px a
  // σ = 2 blob is kept and a σ = 12 blob (its peak ~σ wide) is dropped; 0 keeps both.
  SurfOptions o;
  o.hessian_threshold = 5;
  o.octaves = 5;
  for (double sigma : {2.0, 12.0}) {
    const int S = std::max(128, static_cast<int>(sigma * 30));
    const cv::Mat im = gaussian_blob(S, S, S / 2 + 0.3, S / 2 - 0.2, sigma, 20, 200.0);
    for (double w : {0.0, 4.0}) {
      o.max_peak_width = w;
      Surf surf(o);
      auto kps = surf.detect(im);
      ASSERT_TRUE(kps.ok());
      bool found = false;
      for (const auto& k : *kps) found |= std::hypot(k.x - (S / 2 + 0.3), k.y - (S / 2 - 0.2)) < 1.0;
      EXPECT_EQ(found, w == 0.0 || sigma < 5) << "sigma " << sigma << " max_peak_width " << w;
    }
  }
}

TEST(SurfOptions, LoadsFromYamlAndRejectsBadValues) {
  auto n = core::ConfigNode::from_string(
      "hessian_threshold: 50\noctaves: 3\nintervals: 4\ninitial_step: 2\nmax_features: 500\n"
      "grid_cols: 4\ngrid_rows: 3\nupright: false\nthreads: 2\ndescriptor: bay\nsubpixel_descriptor: false\n"
      "fine_layer: false\ninterpolation_moves: 2\nextended: true\nmax_peak_width: 3.5\nupsample: 2\n");
  SurfOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.hessian_threshold, 50);
  EXPECT_EQ(o.octaves, 3);
  EXPECT_EQ(o.initial_step, 2);
  EXPECT_EQ(o.max_features, 500);
  EXPECT_FALSE(o.upright);
  EXPECT_EQ(o.threads, 2);
  EXPECT_EQ(o.descriptor, SurfOptions::Layout::kBay);
  EXPECT_FALSE(o.subpixel_descriptor);
  EXPECT_FALSE(o.fine_layer);
  EXPECT_EQ(o.interpolation_moves, 2);
  EXPECT_TRUE(o.extended);
  EXPECT_EQ(o.max_peak_width, 3.5);
  EXPECT_EQ(o.upsample, 2.0);
  for (const char* v : {"upsample: 0.5\n", "upsample: 5\n"}) {
    auto bad_up = core::ConfigNode::from_string(v, "surf.yaml");
    SurfOptions bu;
    EXPECT_THROW(bu.load(bad_up), core::ConfigError) << v;
  }
  SurfOptions inv_up;
  inv_up.upsample = 0.9;
  EXPECT_THROW(Surf{inv_up}, core::ConfigError);
  auto bad_layout = core::ConfigNode::from_string("descriptor: sift\n", "surf.yaml");
  SurfOptions bl;
  EXPECT_THROW(bl.load(bad_layout), core::ConfigError);
  auto bad = core::ConfigNode::from_string("octaves: 9\n", "surf.yaml");
  SurfOptions b;
  EXPECT_THROW(b.load(bad), core::ConfigError);
  auto unknown = core::ConfigNode::from_string("octave: 3\n", "surf.yaml");
  SurfOptions u;
  u.load(unknown);
  EXPECT_THROW(unknown.finish(), core::ConfigError);
  SurfOptions inv;
  inv.intervals = 2;
  EXPECT_THROW(Surf{inv}, core::ConfigError);
}
