// SURF (ALGORITHMS.md §7), constants of Bay et al. 2008 — see surf.hpp for where OpenSURF and OpenCV
// differ. Speed notes: responses are computed only at the sampled positions of each octave, each
// searched filter size once at the finest step that searches it (octaves share sizes), from row
// pointers and constant offsets into the uint32 integral image, so the step-1 rows vectorize (steps 2
// and 4 use the step-1 kernel and keep every 2nd / 4th value); sizes only needed as an octave's bottom
// or top are evaluated around the candidates only; the non-maximum suppression first marks the
// in-layer maxima branch-free; descriptors use precomputed Gaussian weights, and at small scales
// interpolate the integral image row by row.
#include "dvslam/vision/surf.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <string>

#include "dvslam/vision/thread_pool.hpp"

namespace dvslam::vision {

void SurfOptions::load(core::ConfigNode& n) {
  n.get("hessian_threshold", hessian_threshold, core::Range{0.0, 1e9});
  n.get("octaves", octaves, core::Range{1, 6});
  n.get("intervals", intervals, core::Range{3, 8});
  n.get("initial_step", initial_step, core::Range{1, 8});
  n.get("max_features", max_features, core::Range{0, 1e7});
  n.get("grid_cols", grid_cols, core::Range{1, 256});
  n.get("grid_rows", grid_rows, core::Range{1, 256});
  n.get("upright", upright);
  n.get("threads", threads, core::Range{1, 256});
  n.get("fine_layer", fine_layer);
  std::string layout = descriptor == Layout::kModified ? "msurf" : "bay";
  n.get("descriptor", layout, {"msurf", "bay"});
  descriptor = layout == "msurf" ? Layout::kModified : Layout::kBay;
  n.get("subpixel_descriptor", subpixel_descriptor);
  n.get("interpolation_moves", interpolation_moves, core::Range{0, 5});
  n.get("extended", extended);
  n.get("max_peak_width", max_peak_width, core::Range{0.0, 1e6});
  n.get("upsample", upsample, core::Range{1.0, 4.0});
}

int surf_filter_size(int octave, int interval) {
  // first(0) = 9, first(o) = first(o−1) + 6·2^(o−1) (the second size of the previous octave).
  int first = 9;
  for (int o = 1; o <= octave; ++o) first += 6 << (o - 1);
  return first + interval * (6 << octave);
}

namespace {

/// Offsets (in table entries) of the corners of the box-filter lobes relative to the table entry of
/// the filter centre (x, y); see box_hessian for the geometry.
struct LobeOffsets {
  std::ptrdiff_t xx_o[4], xx_m[4], yy_o[4], yy_m[4], tl[4], tr[4], bl[4], br[4];
};

/// Corner offsets of the pixel box [x + x0, x + x1) × [y + y0, y + y1): S(x1,y1), S(x0,y1), S(x1,y0), S(x0,y0).
void box_offsets(std::ptrdiff_t stride, int x0, int y0, int x1, int y1, std::ptrdiff_t out[4]) {
  out[0] = y1 * stride + x1;
  out[1] = y1 * stride + x0;
  out[2] = y0 * stride + x1;
  out[3] = y0 * stride + x0;
}

/// The lobes of the 9×9-style filters for size L = 3l (l odd), b = (L−1)/2 (Bay et al. 2008, Fig. 1):
/// Dxx: outer L×(2l−1) box minus 3 × the middle l×(2l−1) lobe (weights +1 −2 +1); Dyy transposed;
/// Dxy: four l×l boxes around the centre with a one-pixel gap, + on the (−,−) and (+,+) quadrants.
LobeOffsets lobe_offsets(std::ptrdiff_t stride, int L) {
  const int l = L / 3, b = (L - 1) / 2, h = (l - 1) / 2;
  LobeOffsets o{};
  box_offsets(stride, -b, -l + 1, b + 1, l, o.xx_o);
  box_offsets(stride, -h, -l + 1, h + 1, l, o.xx_m);
  box_offsets(stride, -l + 1, -b, l, b + 1, o.yy_o);
  box_offsets(stride, -l + 1, -h, l, h + 1, o.yy_m);
  box_offsets(stride, -l, -l, 0, 0, o.tl);
  box_offsets(stride, 1, -l, l + 1, 0, o.tr);
  box_offsets(stride, -l, 1, 0, l + 1, o.bl);
  box_offsets(stride, 1, 1, l + 1, l + 1, o.br);
  return o;
}

inline std::uint32_t box4(const std::uint32_t* p, const std::ptrdiff_t o[4]) {
  return p[o[0]] - p[o[1]] - p[o[2]] + p[o[3]];
}

/// The det of one sample, with the arithmetic of the row kernels below (so the same float value).
inline float det_at(const std::uint32_t* p, const LobeOffsets& o, float inv_area) {
  const std::uint32_t xx = box4(p, o.xx_o) - 3u * box4(p, o.xx_m);
  const std::uint32_t yy = box4(p, o.yy_o) - 3u * box4(p, o.yy_m);
  const std::uint32_t xy = box4(p, o.tl) + box4(p, o.br) - box4(p, o.tr) - box4(p, o.bl);
  const float dxx = static_cast<float>(static_cast<std::int32_t>(xx)) * inv_area;
  const float dyy = static_cast<float>(static_cast<std::int32_t>(yy)) * inv_area;
  const float dxy = static_cast<float>(static_cast<std::int32_t>(xy)) * inv_area;
  return dxx * dyy - 0.81f * dxy * dxy;
}

// The row kernels. Written with the offsets hoisted into locals so that the step-1 variant compiles to
// contiguous (vectorized) loads; modular uint32 sums, converted to int32 (exact, C++20) then float.
#define DVSLAM_SURF_ROW_BODY(INDEX)                                                                  \
  for (int c = c0; c <= c1; ++c) {                                                                   \
    const std::uint32_t* p = prow + (INDEX);                                                         \
    const std::uint32_t xx = (p[a0] - p[a1] - p[a2] + p[a3]) - 3u * (p[b0] - p[b1] - p[b2] + p[b3]); \
    const std::uint32_t yy = (p[e0] - p[e1] - p[e2] + p[e3]) - 3u * (p[f0] - p[f1] - p[f2] + p[f3]); \
    const std::uint32_t xy = (p[g0] - p[g1] - p[g2] + p[g3]) + (p[h0] - p[h1] - p[h2] + p[h3]) -     \
                             (p[i0] - p[i1] - p[i2] + p[i3]) - (p[j0] - p[j1] - p[j2] + p[j3]);      \
    const float dxx = static_cast<float>(static_cast<std::int32_t>(xx)) * inv_area;                  \
    const float dyy = static_cast<float>(static_cast<std::int32_t>(yy)) * inv_area;                  \
    const float dxy = static_cast<float>(static_cast<std::int32_t>(xy)) * inv_area;                  \
    out[c] = dxx * dyy - 0.81f * dxy * dxy;                                                          \
  }

#define DVSLAM_SURF_ROW_LOCALS                                                         \
  const std::ptrdiff_t a0 = o.xx_o[0], a1 = o.xx_o[1], a2 = o.xx_o[2], a3 = o.xx_o[3]; \
  const std::ptrdiff_t b0 = o.xx_m[0], b1 = o.xx_m[1], b2 = o.xx_m[2], b3 = o.xx_m[3]; \
  const std::ptrdiff_t e0 = o.yy_o[0], e1 = o.yy_o[1], e2 = o.yy_o[2], e3 = o.yy_o[3]; \
  const std::ptrdiff_t f0 = o.yy_m[0], f1 = o.yy_m[1], f2 = o.yy_m[2], f3 = o.yy_m[3]; \
  const std::ptrdiff_t g0 = o.tl[0], g1 = o.tl[1], g2 = o.tl[2], g3 = o.tl[3];         \
  const std::ptrdiff_t h0 = o.br[0], h1 = o.br[1], h2 = o.br[2], h3 = o.br[3];         \
  const std::ptrdiff_t i0 = o.tr[0], i1 = o.tr[1], i2 = o.tr[2], i3 = o.tr[3];         \
  const std::ptrdiff_t j0 = o.bl[0], j1 = o.bl[1], j2 = o.bl[2], j3 = o.bl[3];

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define DVSLAM_TARGET_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define DVSLAM_TARGET_CLONES
#endif

DVSLAM_TARGET_CLONES
void response_row_step1(const std::uint32_t* prow, int c0, int c1, const LobeOffsets& o, float inv_area, float* out) {
  DVSLAM_SURF_ROW_LOCALS
  DVSLAM_SURF_ROW_BODY(c)
}

void response_row_strided(const std::uint32_t* prow, int c0, int c1, int step, const LobeOffsets& o, float inv_area,
                          float* out) {
  DVSLAM_SURF_ROW_LOCALS
  DVSLAM_SURF_ROW_BODY(static_cast<std::ptrdiff_t>(c) * step)
}

#undef DVSLAM_SURF_ROW_BODY
#undef DVSLAM_SURF_ROW_LOCALS

}  // namespace

void compute_response_map(const IntegralImage& ii, int L, int step, ResponseMap& m, ThreadPool* pool) {
  m.L = L;
  m.step = std::max(1, step);
  const int W = ii.width(), H = ii.height(), s = m.step, b = (L - 1) / 2;
  m.cols = (W - 1) / s + 1;
  m.rows = (H - 1) / s + 1;
  const std::size_t n = static_cast<std::size_t>(m.cols) * static_cast<std::size_t>(m.rows);
  // The filter fits when b ≤ x and x + b + 1 ≤ W (table indices x − b … x + b + 1).
  const int c0 = (b + s - 1) / s, c1 = (W - b - 1) / s;
  const int r0 = (b + s - 1) / s, r1 = (H - b - 1) / s;
  if (L < 3 || L % 3 != 0 || (L / 3) % 2 == 0 || c1 < c0 || r1 < r0) {  // not a box-Hessian size, or no room
    m.det.assign(n, 0.0f);
    return;
  }
  // Only the border where the filter does not fit is zeroed (the buffer is reused across images).
  m.det.resize(n);
  float* det = m.det.data();
  const auto cols = static_cast<std::size_t>(m.cols);
  std::fill(det, det + static_cast<std::size_t>(r0) * cols, 0.0f);
  std::fill(det + static_cast<std::size_t>(r1 + 1) * cols, det + n, 0.0f);
  for (int r = r0; r <= r1; ++r) {
    float* row = det + static_cast<std::size_t>(r) * cols;
    std::fill(row, row + c0, 0.0f);
    std::fill(row + c1 + 1, row + cols, 0.0f);
  }
  const LobeOffsets o = lobe_offsets(ii.stride(), L);
  const float inv_area = 1.0f / static_cast<float>(L * L);
  // Steps 2 and 4: the vectorized step-1 kernel over the row's pixel span, then every s-th value (same
  // arithmetic, so the same values); 2–4× the evaluations but several times cheaper than the scalar
  // strided loop. Coarser steps keep the strided loop.
  const bool via_step1 = s == 2 || s == 4;
  auto rows_fn = [&](int ra, int rb) {
    std::vector<float> tmp(via_step1 ? static_cast<std::size_t>((c1 - c0) * s + 1) : 0);
    for (int r = ra; r < rb; ++r) {
      const std::uint32_t* prow = ii.row(r * s);
      float* out = det + static_cast<std::size_t>(r) * cols;
      if (s == 1) {
        response_row_step1(prow, c0, c1, o, inv_area, out);
      } else if (via_step1) {
        response_row_step1(prow + static_cast<std::ptrdiff_t>(c0) * s, 0, (c1 - c0) * s, o, inv_area, tmp.data());
        for (int c = c0; c <= c1; ++c) out[c] = tmp[static_cast<std::size_t>((c - c0) * s)];
      } else {
        response_row_strided(prow, c0, c1, s, o, inv_area, out);
      }
    }
  };
  if (pool != nullptr)
    pool->parallel_for(r0, r1 + 1, rows_fn);
  else
    rows_fn(r0, r1 + 1);
}

namespace {

/// A layer of an octave read from a map computed at a finer (or equal) step: factor k = octave step /
/// map step.
/// Or, for a layer that is only ever the bottom or top of an octave (never searched at that step), no
/// map: its values are evaluated at the few samples the non-maximum suppression and the interpolation
/// read (map == nullptr), equal to what compute_response_map would store there.
struct LayerView {
  const ResponseMap* map{nullptr};
  int k{1};
  int L{0};
  // On-demand evaluation (map == nullptr): at pixel (c·step, r·step) of `ii`.
  const IntegralImage* ii{nullptr};
  int step{1};
  LobeOffsets lobes{};
  float inv_area{0};
  /// Map-backed layers only.
  const float* row(int r) const {
    return map->det.data() +
           static_cast<std::size_t>(r) * static_cast<std::size_t>(k) * static_cast<std::size_t>(map->cols);
  }
  float at(const float* prow, int c) const { return prow[static_cast<std::ptrdiff_t>(c) * k]; }
  /// Sample (r, c) of the octave, either way (0 where the filter does not fit, as in a map).
  float value(int r, int c) const {
    if (map != nullptr) return at(row(r), c);
    const int x = c * step, y = r * step, b = (L - 1) / 2;
    if (x < b || y < b || x + b + 1 > ii->width() || y + b + 1 > ii->height()) return 0.0f;
    return det_at(ii->row(y) + x, lobes, inv_area);
  }
};

struct SampleBounds {
  int c_lo, c_hi, r_lo, r_hi;
};

/// The interpolated extremum of the det-of-Hessian around sample (r, c) of inner layer l.
struct Extremum {
  double off[3]{0, 0, 0};  ///< (x, y, interval) offsets in samples / intervals, each in (−0.5, 0.5)
  double value{0};         ///< interpolated response
  /// Second derivatives of the fit (samples, intervals).
  double hxx{0}, hyy{0}, hxy{0}, hss{0};
};

/// Quadratic interpolation x̂ = −H⁻¹∇ of the response over (x, y, interval) from the 3×3×3 central
/// differences at sample (r, c) of layer l (Brown & Lowe 2002, as Bay et al. 2008 §4.1 and OpenSURF).
/// An offset ≥ 0.5 means the extremum is closer to a neighbouring sample: with `max_moves` > 0 the fit
/// is re-centred there (Lowe 2004 §4, at most max_moves times, staying inside the layers' sample
/// bounds), else the point is dropped (Bay, OpenSURF). Returns false when dropped or singular.
template <class Bounds>
bool interpolate_extremum(const std::vector<LayerView>& layers, int nl, int& l, int& r, int& c, Bounds&& bounds_of,
                          int max_moves, Extremum& ex) {
  for (int move = 0;; ++move) {
    const LayerView& bot = layers[static_cast<std::size_t>(l - 1)];
    const LayerView& mid = layers[static_cast<std::size_t>(l)];
    const LayerView& top = layers[static_cast<std::size_t>(l + 1)];
    // The samples in float: the differences below are taken in float, then widened.
    auto M = [&](int dr, int dc) { return mid.value(r + dr, c + dc); };
    auto T = [&](int dr, int dc) { return top.value(r + dr, c + dc); };
    auto B = [&](int dr, int dc) { return bot.value(r + dr, c + dc); };
    const double v = M(0, 0);
    const double gx = 0.5 * (M(0, 1) - M(0, -1));
    const double gy = 0.5 * (M(1, 0) - M(-1, 0));
    const double gs = 0.5 * (T(0, 0) - B(0, 0));
    const double hxx = M(0, 1) + M(0, -1) - 2.0 * v;
    const double hyy = M(1, 0) + M(-1, 0) - 2.0 * v;
    const double hss = T(0, 0) + B(0, 0) - 2.0 * v;
    const double hxy = 0.25 * (M(1, 1) - M(1, -1) - M(-1, 1) + M(-1, -1));
    const double hxs = 0.25 * (T(0, 1) - T(0, -1) - B(0, 1) + B(0, -1));
    const double hys = 0.25 * (T(1, 0) - T(-1, 0) - B(1, 0) + B(-1, 0));
    // Solve H o = −g by the adjugate (H symmetric).
    const double a00 = hyy * hss - hys * hys, a01 = hxs * hys - hxy * hss, a02 = hxy * hys - hxs * hyy;
    const double a11 = hxx * hss - hxs * hxs, a12 = hxy * hxs - hxx * hys, a22 = hxx * hyy - hxy * hxy;
    const double det = hxx * a00 + hxy * a01 + hxs * a02;
    if (!(std::fabs(det) > 1e-30)) return false;
    ex.off[0] = -(a00 * gx + a01 * gy + a02 * gs) / det;
    ex.off[1] = -(a01 * gx + a11 * gy + a12 * gs) / det;
    ex.off[2] = -(a02 * gx + a12 * gy + a22 * gs) / det;
    if (std::fabs(ex.off[0]) < 0.5 && std::fabs(ex.off[1]) < 0.5 && std::fabs(ex.off[2]) < 0.5) {
      ex.value = v + 0.5 * (gx * ex.off[0] + gy * ex.off[1] + gs * ex.off[2]);
      ex.hxx = hxx;
      ex.hyy = hyy;
      ex.hxy = hxy;
      ex.hss = hss;
      return true;
    }
    if (move >= max_moves) return false;
    auto dir = [](double o) { return o >= 0.5 ? 1 : (o <= -0.5 ? -1 : 0); };
    const int nl_ = l + dir(ex.off[2]);
    if (nl_ < 1 || nl_ > nl - 2) return false;
    const SampleBounds sb = bounds_of(nl_);
    const int nc = c + dir(ex.off[0]), nr = r + dir(ex.off[1]);
    if (nc < sb.c_lo || nc > sb.c_hi || nr < sb.r_lo || nr > sb.r_hi) return false;
    l = nl_;
    c = nc;
    r = nr;
  }
}

/// cand[c] = 1 where row m1 of a response map exceeds `thr` and its 8 neighbours in rows m0, m1, m2
/// (c_lo ≤ c ≤ c_hi), else 0: the branch-free first pass of the non-maximum suppression.
DVSLAM_TARGET_CLONES
void candidates_row(const float* m0, const float* m1, const float* m2, int c_lo, int c_hi, float thr,
                    std::uint8_t* cand) {
  for (int c = c_lo; c <= c_hi; ++c) {
    const float v = m1[c];
    cand[c] = static_cast<std::uint8_t>((v > thr) & (v > m1[c - 1]) & (v > m1[c + 1]) & (v > m0[c - 1]) & (v > m0[c]) &
                                        (v > m0[c + 1]) & (v > m2[c - 1]) & (v > m2[c]) & (v > m2[c + 1]));
  }
}

/// Width (px) of the interpolated response peak along its flattest direction: the square root of the
/// largest eigenvalue of C = −v H⁻¹ (H the 2×2 spatial Hessian of the fit, samples), times the step.
/// For a peak v (1 − uᵀu / 2w²) it is w; a wide peak means an uncertain position. Infinite when the
/// spatial Hessian is not negative definite.
double peak_width_px(const Extremum& ex, int step) {
  const double dd = ex.hxx * ex.hyy - ex.hxy * ex.hxy;
  if (!(dd > 0) || !(ex.hxx < 0) || !(ex.value > 0)) return std::numeric_limits<double>::infinity();
  const double cxx = -ex.value * ex.hyy / dd, cyy = -ex.value * ex.hxx / dd, cxy = ex.value * ex.hxy / dd;
  const double half_diff = 0.5 * (cxx - cyy);
  const double lmax = 0.5 * (cxx + cyy) + std::sqrt(half_diff * half_diff + cxy * cxy);
  return std::sqrt(std::max(0.0, lmax)) * step;
}

// Precomputed Gaussian weights (in units of the scale s).
struct Tables {
  std::array<float, 20> desc_g{};  // σ = 3.3 (Bay 2008), sample k at (k − 9.5)
  struct OriSample {
    int i, j;
    float w;
  };
  std::vector<OriSample> ori;  // i² + j² < 36, σ = 2 (Bay 2008)
  std::array<float, 9> msurf_g1{};  // M-SURF: σ = 2.5 (s units) over a sub-region's 9 samples
  std::array<float, 4> msurf_g2{};  // M-SURF: σ = 1.5 (sub-region units) over the 4 sub-regions
  Tables() {
    for (int a = 0; a < 9; ++a)
      msurf_g1[static_cast<std::size_t>(a)] = static_cast<float>(std::exp(-(a - 4.0) * (a - 4.0) / (2.0 * 2.5 * 2.5)));
    for (int q = 0; q < 4; ++q)
      msurf_g2[static_cast<std::size_t>(q)] = static_cast<float>(std::exp(-(q - 1.5) * (q - 1.5) / (2.0 * 1.5 * 1.5)));
    for (int k = 0; k < 20; ++k) {
      const double u = k - 9.5;
      desc_g[static_cast<std::size_t>(k)] = static_cast<float>(std::exp(-u * u / (2.0 * 3.3 * 3.3)));
    }
    for (int i = -6; i <= 6; ++i)
      for (int j = -6; j <= 6; ++j)
        if (i * i + j * j < 36)
          ori.push_back({i, j, static_cast<float>(std::exp(-(i * i + j * j) / (2.0 * 2.0 * 2.0)))});
  }
};
const Tables& tables() {
  static const Tables t;  // immutable after construction (thread-safe static init)
  return t;
}

/// Round half away from zero (as std::lround) without the libm call: hot in the descriptor loops.
inline int round_int(double v) { return static_cast<int>(v >= 0 ? v + 0.5 : v - 0.5); }

/// atan2 by a minimax polynomial of atan on [0, 1] (|error| < 1e-5 rad): the orientation histogram
/// needs ~1e-3 rad, and std::atan2 dominated orientation assignment.
inline float fast_atan2(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.0f) return 0.0f;
  const float z = mn / mx, z2 = z * z;
  float a =
      z * (0.99997726f +
           z2 * (-0.33262347f + z2 * (0.19354346f + z2 * (-0.11643287f + z2 * (0.05265332f + z2 * -0.01172120f)))));
  if (ay > ax) a = static_cast<float>(std::numbers::pi / 2) - a;
  if (x < 0) a = static_cast<float>(std::numbers::pi) - a;
  return y < 0 ? -a : a;
}

/// Haar wavelet responses of size h (even) centred on (x, y): dx = right − left, dy = bottom − top.
inline void haar_clipped(const IntegralImage& ii, int x, int y, int h, float& dx, float& dy) {
  const int r = h / 2;
  dx = static_cast<float>(ii.box_clipped(x, y - r, x + r, y + r) - ii.box_clipped(x - r, y - r, x, y + r));
  dy = static_cast<float>(ii.box_clipped(x - r, y, x + r, y + r) - ii.box_clipped(x - r, y - r, x + r, y));
}

/// Same without clipping; requires r ≤ x ≤ W − r and r ≤ y ≤ H − r. Reads the 3×3 table corners
/// rows {y−r, y, y+r} × cols {x−r, x, x+r} (8 of them).
inline void haar_fast(const IntegralImage& ii, int x, int y, int r, float& dx, float& dy) {
  const std::uint32_t* t0 = ii.row(y - r);
  const std::uint32_t* t1 = ii.row(y);
  const std::uint32_t* t2 = ii.row(y + r);
  const std::uint32_t A00 = t0[x - r], A01 = t0[x], A02 = t0[x + r];
  const std::uint32_t A10 = t1[x - r], A12 = t1[x + r];
  const std::uint32_t A20 = t2[x - r], A21 = t2[x], A22 = t2[x + r];
  const std::uint32_t right = A22 - A21 - A02 + A01, left = A21 - A20 - A01 + A00;
  const std::uint32_t bottom = A22 - A20 - A12 + A10, top = A12 - A10 - A02 + A00;
  dx = static_cast<float>(static_cast<std::int32_t>(right - left));
  dy = static_cast<float>(static_cast<std::int32_t>(bottom - top));
}

template <std::size_t N>
void normalize(std::array<float, N>& d) {
  double n2 = 0;
  for (float v : d) n2 += static_cast<double>(v) * v;
  if (n2 <= 0) return;
  const float inv = static_cast<float>(1.0 / std::sqrt(n2));
  for (float& v : d) v *= inv;
}

/// Haar responses of size 2s at the N × N sub-pixel samples kp + ((k − (N−1)/2)·s, (m − (N−1)/2)·s)
/// (k, m = 0..N−1) without rounding, each box sum taken from the integral image interpolated
/// bilinearly (exact area weights for pixels partly inside). Every Haar corner lies on one
/// (N+2) × (N+2) grid g_j = kp + (j − (N+1)/2)·s, so the integral is interpolated once per grid node;
/// boxes leaving the image are clipped (corners clamped to the table). dx = right − left box (each s
/// wide, 2s tall), dy = bottom − top; row-major, m the row.
template <int N>
[[gnu::always_inline]] inline void subpixel_haar_grid(const IntegralImage& ii, const Keypoint& kp,
                                                      std::array<float, N * N>& DX, std::array<float, N * N>& DY) {
  constexpr int kG = N + 2;
  const double s = kp.scale;
  // Table coordinate of continuous image coordinate u is u + 0.5 (pixel centres at integers).
  struct Axis {
    int i0[kG], i1[kG];
    double f[kG];
  };
  auto axis = [&](double c, int size, Axis& a) {
    for (int j = 0; j < kG; ++j) {
      const double t = std::clamp(c + (j - 0.5 * (N + 1)) * s + 0.5, 0.0, static_cast<double>(size));
      const int i = std::min(static_cast<int>(t), size - 1);
      a.i0[j] = i;
      a.i1[j] = i + 1;
      a.f[j] = t - i;
    }
  };
  Axis ax, ay;
  axis(kp.x, ii.width(), ax);
  axis(kp.y, ii.height(), ay);
  // Sums relative to the table entry of the grid's first node (row by, column bx): exact as int32
  // (modular arithmetic on the uint32 table), so nothing is lost on large images.
  // T(row, c) = S(row, c) − S(by, c) − (S(row, bx) − S(by, bx)) = Σ over [bx, c) × [by, row).
  const int bx = ax.i0[0];
  const std::uint32_t* base_row = ii.row(ay.i0[0]);
  // The Haar responses from the grid values (rows m, m+1, m+2: top, centre, bottom of the boxes).
  auto haar_from = [&](const auto& G) {
    for (int m = 0; m < N; ++m) {
      const auto* g0 = G.data() + m * kG;
      const auto* g1 = g0 + kG;
      const auto* g2 = g1 + kG;
      for (int k = 0; k < N; ++k) {
        const auto dx = (g2[k + 2] - 2 * g2[k + 1] + g2[k]) - (g0[k + 2] - 2 * g0[k + 1] + g0[k]);
        const auto dy = (g2[k + 2] - g2[k]) - 2 * (g1[k + 2] - g1[k]) + (g0[k + 2] - g0[k]);
        DX[static_cast<std::size_t>(m * N + k)] = static_cast<float>(dx);
        DY[static_cast<std::size_t>(m * N + k)] = static_cast<float>(dy);
      }
    }
  };
  // The grid's columns span table columns bx … ax.i1[kG − 1]. When that span is short (small scales:
  // about N·s + 2 columns), each grid row is interpolated along y over the whole span first (contiguous,
  // vectorized), then each node along x from it, in float: the sums relative to the first node are
  // below (4·kG)²·255 < 2^22 there, so float keeps them to 1/4 and the Haar responses (boxes of ≥ 1 px,
  // sums of ~10²…10⁴) to ~10⁻⁴ relative. Else each node reads its four table entries, in double.
  const int span = ax.i1[kG - 1] - bx + 1;
  constexpr int kMaxSpan = 4 * kG;
  if (span <= kMaxSpan) {
    std::array<float, kG * kG> G;
    std::array<float, kMaxSpan> v;
    for (int jy = 0; jy < kG; ++jy) {
      const std::uint32_t* r0 = ii.row(ay.i0[jy]) + bx;
      const std::uint32_t* r1 = ii.row(ay.i1[jy]) + bx;
      const std::uint32_t* b = base_row + bx;
      const std::uint32_t rb0 = r0[0] - b[0], rb1 = r1[0] - b[0];
      const auto fy = static_cast<float>(ay.f[jy]);
      for (int i = 0; i < span; ++i) {
        const auto t0 = static_cast<float>(static_cast<std::int32_t>(r0[i] - b[i] - rb0));
        const auto t1 = static_cast<float>(static_cast<std::int32_t>(r1[i] - b[i] - rb1));
        v[static_cast<std::size_t>(i)] = t0 + fy * (t1 - t0);
      }
      float* out = G.data() + jy * kG;
      for (int jx = 0; jx < kG; ++jx) {
        const auto i = static_cast<std::size_t>(ax.i0[jx] - bx);
        out[jx] = v[i] + static_cast<float>(ax.f[jx]) * (v[i + 1] - v[i]);
      }
    }
    haar_from(G);
    return;
  }
  std::uint32_t cb0[kG], cb1[kG];
  for (int jx = 0; jx < kG; ++jx) {
    cb0[jx] = base_row[ax.i0[jx]];
    cb1[jx] = base_row[ax.i1[jx]];
  }
  std::array<double, kG * kG> G;
  for (int jy = 0; jy < kG; ++jy) {
    const std::uint32_t* r0 = ii.row(ay.i0[jy]);
    const std::uint32_t* r1 = ii.row(ay.i1[jy]);
    const std::uint32_t rb0 = r0[bx] - base_row[bx], rb1 = r1[bx] - base_row[bx];
    const double fy = ay.f[jy];
    double* out = G.data() + jy * kG;
    for (int jx = 0; jx < kG; ++jx) {
      const double fx = ax.f[jx];
      const int c0 = ax.i0[jx], c1 = ax.i1[jx];
      const double l00 = static_cast<std::int32_t>(r0[c0] - cb0[jx] - rb0);
      const double l01 = static_cast<std::int32_t>(r0[c1] - cb1[jx] - rb0);
      const double l10 = static_cast<std::int32_t>(r1[c0] - cb0[jx] - rb1);
      const double l11 = static_cast<std::int32_t>(r1[c1] - cb1[jx] - rb1);
      const double top = l00 + fx * (l01 - l00);
      const double bot = l10 + fx * (l11 - l10);
      out[jx] = top + fy * (bot - top);
    }
  }
  haar_from(G);
}

/// U-SURF descriptor of Bay et al. 2008 on sub-pixel samples (subpixel_haar_grid): 20s window, 4×4
/// sub-regions of 5×5 samples, one Gaussian σ = 3.3s centred on the keypoint.
void describe_upright_subpixel(const IntegralImage& ii, const Keypoint& kp, core::Descriptor& out) {
  const auto& g = tables().desc_g;
  std::array<float, 400> DX, DY;
  subpixel_haar_grid<20>(ii, kp, DX, DY);
  std::array<float, 64> acc{};
  for (int m = 0; m < 20; ++m) {
    const float gm = g[static_cast<std::size_t>(m)];
    float* sub_row = acc.data() + (m / 5) * 16;
    for (int k = 0; k < 20; ++k) {
      const float w = gm * g[static_cast<std::size_t>(k)];
      const float wx = w * DX[static_cast<std::size_t>(m * 20 + k)], wy = w * DY[static_cast<std::size_t>(m * 20 + k)];
      float* sub = sub_row + (k / 5) * 4;
      sub[0] += wx;
      sub[1] += wy;
      sub[2] += std::fabs(wx);
      sub[3] += std::fabs(wy);
    }
  }
  std::copy(acc.begin(), acc.end(), out.begin());
  normalize(out);
}

/// M-SURF (Agrawal, Konolige, Blas, "CenSurE", ECCV 2008; the descriptor of OpenSURF) from the 24 × 24
/// Haar responses (in the keypoint frame) at spacing s over a 24s window: 4×4 sub-regions of 9×9
/// samples whose centres are 5s apart (neighbours overlap by 4 samples), each sample weighted by a
/// Gaussian σ = 2.5s centred on its sub-region, each sub-region vector by a Gaussian σ = 1.5
/// (sub-region units) centred on the keypoint, then unit L2 norm (OpenSURF's constants). [choice] The
/// samples are symmetric about the keypoint (OpenSURF samples offsets −12..11 and centres its first
/// Gaussian one sample off the sub-region centre).
template <bool kExtended>
[[gnu::always_inline]] inline void accumulate_msurf_impl(const std::array<float, 576>& DX,
                                                         const std::array<float, 576>& DY, core::Descriptor& out,
                                                         ExtendedDescriptor* ext) {
  const auto& g1 = tables().msurf_g1;
  const auto& g2 = tables().msurf_g2;
  // The weights are separable and positive (Σ |w·d| = Σ w·|d|): filter each row over the 9 samples of
  // each sub-region column first, then the columns. 64-D: per sub-region Σdx, Σdy, Σ|dx|, Σ|dy|.
  // Extended (Bay et al. 2008 §4.2): Σdx, Σ|dx| over the samples with dy < 0, the same with dy ≥ 0,
  // then Σdy, Σ|dy| over dx < 0 and over dx ≥ 0; the 64-D values are their pairwise sums. The 64-D
  // values are accumulated exactly as without it (same results).
  constexpr int kV = kExtended ? 8 : 4;
  // Extended: NX = dx where dy < 0 (else 0), NY = dy where dx < 0; the row filter then treats them as
  // two more channels (elementwise selects vectorize, per-sample branches did not).
  std::array<float, kExtended ? 576 : 1> NX{}, NY{};
  if constexpr (kExtended)
    for (std::size_t i = 0; i < 576; ++i) {
      NX[i] = DY[i] < 0 ? DX[i] : 0.0f;
      NY[i] = DX[i] < 0 ? DY[i] : 0.0f;
    }
  std::array<float, 24 * 4 * kV> R{};  // [row m][qx][kV sums]
  for (int m = 0; m < 24; ++m) {
    const float* dxr = DX.data() + m * 24;
    const float* dyr = DY.data() + m * 24;
    for (int qx = 0; qx < 4; ++qx) {
      float* r = R.data() + (m * 4 + qx) * kV;
      float sx = 0, sy = 0, ax = 0, ay = 0;
      for (int b = 0; b < 9; ++b) {
        const float w = g1[static_cast<std::size_t>(b)];
        const float dx = dxr[5 * qx + b], dy = dyr[5 * qx + b];
        sx += w * dx;
        sy += w * dy;
        ax += w * std::fabs(dx);
        ay += w * std::fabs(dy);
      }
      r[0] = sx;
      r[1] = sy;
      r[2] = ax;
      r[3] = ay;
      if constexpr (kExtended) {
        const float* nxr = NX.data() + m * 24;
        const float* nyr = NY.data() + m * 24;
        float tx = 0, ty = 0, bx = 0, by = 0;
        for (int b = 0; b < 9; ++b) {
          const float w = g1[static_cast<std::size_t>(b)];
          const float nx = nxr[5 * qx + b], ny = nyr[5 * qx + b];
          tx += w * nx;
          ty += w * ny;
          bx += w * std::fabs(nx);
          by += w * std::fabs(ny);
        }
        r[4] = tx;  // Σdx over dy < 0
        r[5] = ty;  // Σdy over dx < 0
        r[6] = bx;  // Σ|dx| over dy < 0
        r[7] = by;  // Σ|dy| over dx < 0
      }
    }
  }
  std::array<float, 16 * kV> acc{};
  for (int qy = 0; qy < 4; ++qy) {
    float* sub = acc.data() + qy * 4 * kV;  // 4 sub-regions × kV values
    for (int a = 0; a < 9; ++a) {
      const float w = g1[static_cast<std::size_t>(a)];
      const float* r = R.data() + (5 * qy + a) * 4 * kV;
      for (int j = 0; j < 4 * kV; ++j) sub[j] += w * r[j];
    }
    for (int qx = 0; qx < 4; ++qx) {
      const float w2 = g2[static_cast<std::size_t>(qy)] * g2[static_cast<std::size_t>(qx)];
      for (int j = 0; j < kV; ++j) sub[qx * kV + j] *= w2;
    }
  }
  if constexpr (kExtended) {
    // acc per sub-region: Σdx, Σdy, Σ|dx|, Σ|dy| (all samples: the 64-D values), then Σdx, Σdy, Σ|dx|,
    // Σ|dy| over dy < 0 (for dx) and dx < 0 (for dy); the non-negative parts are the differences.
    // Extended layout: [Σdx, Σ|dx|]_{dy<0}, [Σdx, Σ|dx|]_{dy≥0}, [Σdy, Σ|dy|]_{dx<0}, [Σdy, Σ|dy|]_{dx≥0}.
    for (int q = 0; q < 16; ++q) {
      const float* a = acc.data() + q * kV;
      float* o = out.data() + q * 4;
      float* e = ext->data() + q * 8;
      for (int j = 0; j < 4; ++j) o[j] = a[j];
      e[0] = a[4];
      e[1] = a[6];
      e[2] = a[0] - a[4];
      e[3] = a[2] - a[6];
      e[4] = a[5];
      e[5] = a[7];
      e[6] = a[1] - a[5];
      e[7] = a[3] - a[7];
    }
    normalize(*ext);
  } else {
    std::copy(acc.begin(), acc.end(), out.begin());
  }
  normalize(out);
}

[[gnu::always_inline]] inline void accumulate_msurf(const std::array<float, 576>& DX, const std::array<float, 576>& DY,
                                                    core::Descriptor& out, ExtendedDescriptor* ext) {
  if (ext != nullptr)
    accumulate_msurf_impl<true>(DX, DY, out, ext);
  else
    accumulate_msurf_impl<false>(DX, DY, out, nullptr);
}

/// Upright M-SURF on exact sub-pixel samples (subpixel_haar_grid).
DVSLAM_TARGET_CLONES
void describe_upright_msurf(const IntegralImage& ii, const Keypoint& kp, core::Descriptor& out,
                            ExtendedDescriptor* ext) {
  std::array<float, 576> DX, DY;
  subpixel_haar_grid<24>(ii, kp, DX, DY);
  accumulate_msurf(DX, DY, out, ext);
}

/// M-SURF with the samples rounded to pixels and Haar size 2·round(s) (OpenSURF's sampling): the
/// oriented descriptor (responses rotated into the keypoint frame), or U-SURF without
/// subpixel_descriptor.
void describe_msurf_rounded(const IntegralImage& ii, const Keypoint& kp, bool upright, core::Descriptor& out,
                            ExtendedDescriptor* extended) {
  const double s = kp.scale;
  const int h = std::max(2, 2 * round_int(s));  // Haar size 2s, even
  const int r = h / 2;
  const float co = upright ? 1.0f : std::cos(kp.orientation), si = upright ? 0.0f : std::sin(kp.orientation);
  const double ext = 11.5 * std::numbers::sqrt2 * s + r + 1;
  const bool inside = kp.x - ext >= 0 && kp.y - ext >= 0 && kp.x + ext <= ii.width() && kp.y + ext <= ii.height();
  const float fs = static_cast<float>(s);
  std::array<float, 576> DX, DY;
  for (int m = 0; m < 24; ++m) {
    const float b = (static_cast<float>(m) - 11.5f) * fs;
    // Sample (a, b) of the keypoint frame (x along the orientation) in the image, stepping a.
    float px = kp.x - 11.5f * fs * co - b * si, py = kp.y - 11.5f * fs * si + b * co;
    const float sx = fs * co, sy = fs * si;
    for (int k = 0; k < 24; ++k, px += sx, py += sy) {
      const int x = round_int(px), y = round_int(py);
      float dx, dy;
      if (inside)
        haar_fast(ii, x, y, r, dx, dy);
      else
        haar_clipped(ii, x, y, h, dx, dy);
      DX[static_cast<std::size_t>(m * 24 + k)] = co * dx + si * dy;
      DY[static_cast<std::size_t>(m * 24 + k)] = -si * dx + co * dy;
    }
  }
  accumulate_msurf(DX, DY, out, extended);
}

void describe_one(const IntegralImage& ii, const Keypoint& kp, bool upright, core::Descriptor& out) {
  const auto& g = tables().desc_g;
  const double s = kp.scale;
  const int h = std::max(2, 2 * round_int(s));  // Haar size 2s, even
  const int r = h / 2;
  std::array<float, 64> acc{};
  if (upright) {
    std::array<int, 20> xs{}, ys{};
    for (int k = 0; k < 20; ++k) {
      xs[static_cast<std::size_t>(k)] = round_int(kp.x + (k - 9.5) * s);
      ys[static_cast<std::size_t>(k)] = round_int(kp.y + (k - 9.5) * s);
    }
    const bool inside = xs[0] - r >= 0 && ys[0] - r >= 0 && xs[19] + r <= ii.width() && ys[19] + r <= ii.height();
    for (int m = 0; m < 20; ++m) {
      const int y = ys[static_cast<std::size_t>(m)];
      const float gm = g[static_cast<std::size_t>(m)];
      float* sub_row = acc.data() + (m / 5) * 16;
      for (int k = 0; k < 20; ++k) {
        const int x = xs[static_cast<std::size_t>(k)];
        float dx, dy;
        if (inside)
          haar_fast(ii, x, y, r, dx, dy);
        else
          haar_clipped(ii, x, y, h, dx, dy);
        const float w = gm * g[static_cast<std::size_t>(k)];
        dx *= w;
        dy *= w;
        float* sub = sub_row + (k / 5) * 4;
        sub[0] += dx;
        sub[1] += dy;
        sub[2] += std::fabs(dx);
        sub[3] += std::fabs(dy);
      }
    }
  } else {
    const float co = std::cos(kp.orientation), si = std::sin(kp.orientation);
    // Conservative bound of the rotated window: radius 9.5·√2·s + r.
    const double ext = 9.5 * std::numbers::sqrt2 * s + r + 1;
    const bool inside = kp.x - ext >= 0 && kp.y - ext >= 0 && kp.x + ext <= ii.width() && kp.y + ext <= ii.height();
    const float fs = static_cast<float>(s);
    for (int m = 0; m < 20; ++m) {
      const float b = (static_cast<float>(m) - 9.5f) * fs;
      const float gm = g[static_cast<std::size_t>(m)];
      float* sub_row = acc.data() + (m / 5) * 16;
      // Sample (a, b) of the keypoint frame (x along the orientation) in the image, stepping a.
      float px = kp.x - 9.5f * fs * co - b * si, py = kp.y - 9.5f * fs * si + b * co;
      const float sx = fs * co, sy = fs * si;
      for (int k = 0; k < 20; ++k, px += sx, py += sy) {
        const int x = round_int(px), y = round_int(py);
        float dx, dy;
        if (inside)
          haar_fast(ii, x, y, r, dx, dy);
        else
          haar_clipped(ii, x, y, h, dx, dy);
        const float w = gm * g[static_cast<std::size_t>(k)];
        // Responses in image axes rotated into the keypoint frame.
        const float rx = w * (co * dx + si * dy);
        const float ry = w * (-si * dx + co * dy);
        float* sub = sub_row + (k / 5) * 4;
        sub[0] += rx;
        sub[1] += ry;
        sub[2] += std::fabs(rx);
        sub[3] += std::fabs(ry);
      }
    }
  }
  std::copy(acc.begin(), acc.end(), out.begin());
  normalize(out);
}

float orientation_of(const IntegralImage& ii, const Keypoint& kp) {
  const auto& ori = tables().ori;
  const double s = kp.scale;
  const int h = std::max(2, 2 * round_int(2.0 * s));  // Haar size 4s, even
  const int r = h / 2;
  // The responses are accumulated in 2.5° bins and the π/3 window slides bin by bin over the circle
  // (24 bins): the window edges are quantized to 2.5° (OpenCV slides in 5° steps, OpenSURF in 0.15 rad)
  // but every sample counts, and it costs O(samples + bins) instead of a sort.
  constexpr int kBins = 144, kWindowBins = 24;
  std::array<float, kBins> bx{}, by{};
  const double ext = 6.0 * s + r + 1;
  const bool inside = kp.x - ext >= 0 && kp.y - ext >= 0 && kp.x + ext <= ii.width() && kp.y + ext <= ii.height();
  constexpr float kToBin = static_cast<float>(kBins / (2.0 * std::numbers::pi));
  for (const auto& o : ori) {
    const int x = round_int(kp.x + o.i * s), y = round_int(kp.y + o.j * s);
    float dx, dy;
    if (inside)
      haar_fast(ii, x, y, r, dx, dy);
    else
      haar_clipped(ii, x, y, h, dx, dy);
    if (dx == 0 && dy == 0) continue;
    dx *= o.w;
    dy *= o.w;
    float a = fast_atan2(dy, dx);
    if (a < 0) a += static_cast<float>(2.0 * std::numbers::pi);
    const int bin = std::min(kBins - 1, static_cast<int>(a * kToBin));
    bx[static_cast<std::size_t>(bin)] += dx;
    by[static_cast<std::size_t>(bin)] += dy;
  }
  double sx = 0, sy = 0;
  for (int k = 0; k < kWindowBins; ++k) {
    sx += bx[static_cast<std::size_t>(k)];
    sy += by[static_cast<std::size_t>(k)];
  }
  double best = sx * sx + sy * sy, best_x = sx, best_y = sy;
  for (int start = 1; start < kBins; ++start) {
    const auto out = static_cast<std::size_t>(start - 1),
               in = static_cast<std::size_t>((start + kWindowBins - 1) % kBins);
    sx += bx[in] - bx[out];
    sy += by[in] - by[out];
    const double mag = sx * sx + sy * sy;
    if (mag > best) {
      best = mag;
      best_x = sx;
      best_y = sy;
    }
  }
  if (best <= 0) return 0.0f;
  return static_cast<float>(std::atan2(best_y, best_x));
}

}  // namespace

BoxHessian box_hessian(const IntegralImage& ii, int x, int y, int L) {
  BoxHessian out;
  const int b = (L - 1) / 2;
  if (L < 3 || L % 3 != 0 || (L / 3) % 2 == 0) return out;
  if (x < b || y < b || x + b + 1 > ii.width() || y + b + 1 > ii.height()) return out;
  const LobeOffsets o = lobe_offsets(ii.stride(), L);
  const std::uint32_t* p = ii.row(y) + x;
  const double inv_area = 1.0 / (static_cast<double>(L) * L);
  const std::uint32_t xx = box4(p, o.xx_o) - 3u * box4(p, o.xx_m);
  const std::uint32_t yy = box4(p, o.yy_o) - 3u * box4(p, o.yy_m);
  const std::uint32_t xy = box4(p, o.tl) + box4(p, o.br) - box4(p, o.tr) - box4(p, o.bl);
  out.Dxx = static_cast<std::int32_t>(xx) * inv_area;
  out.Dyy = static_cast<std::int32_t>(yy) * inv_area;
  out.Dxy = static_cast<std::int32_t>(xy) * inv_area;
  return out;
}

void select_spread(std::vector<Keypoint>& kps, int max_features, int cols, int rows, int width, int height) {
  auto stronger = [](const Keypoint& a, const Keypoint& b) { return a.response > b.response; };
  if (max_features <= 0 || static_cast<int>(kps.size()) <= max_features) {
    std::sort(kps.begin(), kps.end(), stronger);
    return;
  }
  cols = std::max(1, cols);
  rows = std::max(1, rows);
  std::stable_sort(kps.begin(), kps.end(), stronger);
  const int cells = cols * rows;
  const int quota = (max_features + cells - 1) / cells;
  std::vector<int> count(static_cast<std::size_t>(cells), 0);
  std::vector<Keypoint> chosen, rest;
  chosen.reserve(static_cast<std::size_t>(max_features));
  for (const auto& k : kps) {
    const int cx = std::clamp(static_cast<int>(k.x * cols / std::max(1, width)), 0, cols - 1);
    const int cy = std::clamp(static_cast<int>(k.y * rows / std::max(1, height)), 0, rows - 1);
    int& c = count[static_cast<std::size_t>(cy * cols + cx)];
    if (c < quota && static_cast<int>(chosen.size()) < max_features) {
      ++c;
      chosen.push_back(k);
    } else {
      rest.push_back(k);
    }
  }
  for (std::size_t i = 0; i < rest.size() && static_cast<int>(chosen.size()) < max_features; ++i)
    chosen.push_back(rest[i]);
  std::stable_sort(chosen.begin(), chosen.end(), stronger);
  kps = std::move(chosen);
}

struct Surf::Workspace {
  std::vector<ResponseMap> maps;
};

Surf::Surf(SurfOptions options) : options_(options), ws_(std::make_unique<Workspace>()) {
  auto bad = [](const std::string& key, const std::string& why) { throw core::ConfigError("<SurfOptions>", key, why); };
  if (!(options_.hessian_threshold >= 0)) bad("hessian_threshold", "must be ≥ 0");
  if (options_.octaves < 1 || options_.octaves > 6) bad("octaves", "must be in [1, 6]");
  if (options_.intervals < 3 || options_.intervals > 8) bad("intervals", "must be in [3, 8]");
  if (options_.initial_step < 1 || options_.initial_step > 8) bad("initial_step", "must be in [1, 8]");
  if (options_.max_features < 0) bad("max_features", "must be ≥ 0");
  if (options_.grid_cols < 1 || options_.grid_rows < 1) bad("grid_cols", "grid must be at least 1×1");
  if (options_.threads < 1) bad("threads", "must be ≥ 1");
  if (options_.interpolation_moves < 0 || options_.interpolation_moves > 5) bad("interpolation_moves", "must be in [0, 5]");
  if (!(options_.max_peak_width >= 0)) bad("max_peak_width", "must be ≥ 0");
  if (!(options_.upsample >= 1.0 && options_.upsample <= 4.0)) bad("upsample", "must be in [1, 4]");
  if (options_.threads > 1) pool_ = std::make_unique<ThreadPool>(options_.threads);
}

Surf::~Surf() = default;
Surf::Surf(Surf&&) noexcept = default;
Surf& Surf::operator=(Surf&&) noexcept = default;

core::Status Surf::prepare(const cv::Mat& image) {
  if (image.empty()) return core::make_error("bad_image", "SURF: empty image");
  const cv::Mat* gray = &image;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, gray_, cv::COLOR_BGR2GRAY);
    gray = &gray_;
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, gray_, cv::COLOR_BGRA2GRAY);
    gray = &gray_;
  } else if (image.type() != CV_8UC1) {
    return core::make_error("bad_image", "SURF: unsupported image type " + std::to_string(image.type()) +
                                             " (expected 8-bit gray, BGR or BGRA)");
  }
  if (image.cols < 16 || image.rows < 16)
    return core::make_error(
        "bad_image", "SURF: image too small (" + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ")");
  if (auto st = ii_.compute(*gray); !st) return st;
  if (options_.upsample > 1.0) {
    cv::resize(*gray, up_, cv::Size(), options_.upsample, options_.upsample, cv::INTER_LINEAR);
    return ii_up_.compute(up_);
  }
  return core::Ok{};
}

std::vector<Keypoint> Surf::detect_on_integral() {
  const bool up = options_.upsample > 1.0;
  const IntegralImage& ii = up ? ii_up_ : ii_;
  const int W = ii.width(), H = ii.height();
  const int n = options_.intervals;
  const float thr = static_cast<float>(options_.hessian_threshold);
  const int recentre = options_.interpolation_moves;
  const double max_width = options_.max_peak_width;
  // Filter sizes of octave o; with fine_layer, octave 0 is extended down by one step of 6 to L = 3.
  auto sizes_of = [&](int o) {
    std::vector<int> s;
    if (o == 0 && options_.fine_layer) s.push_back(3);
    for (int i = 0; i < n; ++i) s.push_back(surf_filter_size(o, i));
    return s;
  };
  // A map for each filter size that some octave searches (an inner layer), at the finest step of the
  // octaves that search it; an octave reads it at a coarser step too. Sizes only ever used as an
  // octave's bottom or top at a step no map serves are evaluated on demand (LayerView): they are read
  // only around the candidates, a few thousand samples instead of a full map (octave 0's L = 3 and
  // its top, L = 27, which octave 1 searches at step 2).
  std::map<int, int> step_of;  // L → step
  int octaves = 0;
  for (int o = 0; o < options_.octaves; ++o) {
    const int step = options_.initial_step << o;
    const int L_top = surf_filter_size(o, n - 1);
    // The octave needs room for its largest filter plus one sample of NMS neighbourhood on each side.
    if (L_top + 2 * step >= std::min(W, H)) break;
    ++octaves;
    const std::vector<int> sizes = sizes_of(o);
    for (std::size_t i = 1; i + 1 < sizes.size(); ++i)
      if (!step_of.count(sizes[i])) step_of[sizes[i]] = step;
  }
  auto& maps = ws_->maps;
  maps.resize(step_of.size());
  std::map<int, const ResponseMap*> by_L;
  {
    std::size_t i = 0;
    for (const auto& [L, step] : step_of) {
      compute_response_map(ii, L, step, maps[i], pool_.get());
      by_L[L] = &maps[i];
      ++i;
    }
  }

  std::vector<Keypoint> kps;
  std::vector<LayerView> layers;
  std::vector<std::uint8_t> candidate;
  for (int o = 0; o < octaves; ++o) {
    const int step = options_.initial_step << o;
    const int dL = 6 << o;
    const std::vector<int> sizes = sizes_of(o);
    const int nl = static_cast<int>(sizes.size());
    layers.resize(sizes.size());
    for (int i = 0; i < nl; ++i) {
      const int L = sizes[static_cast<std::size_t>(i)];
      LayerView& lv = layers[static_cast<std::size_t>(i)];
      lv = LayerView{};
      lv.L = L;
      const auto it = by_L.find(L);
      if (it != by_L.end() && step % it->second->step == 0) {
        lv.map = it->second;
        lv.k = step / it->second->step;
      } else {
        lv.ii = &ii;
        lv.step = step;
        lv.lobes = lobe_offsets(ii.stride(), L);
        lv.inv_area = 1.0f / static_cast<float>(L * L);
      }
    }
    const int cols = (W - 1) / step + 1, rows = (H - 1) / step + 1;
    // Sample range of inner layer l where all 27 neighbours are valid: the filter of layer l + 1 fits
    // at c ± 1, r ± 1.
    auto bounds_of = [&](int l) {
      const int b_top = (layers[static_cast<std::size_t>(l + 1)].L - 1) / 2;
      SampleBounds sb;
      sb.c_lo = (b_top + step - 1) / step + 1;
      sb.c_hi = std::min(cols - 2, (W - b_top - 1) / step - 1);
      sb.r_lo = (b_top + step - 1) / step + 1;
      sb.r_hi = std::min(rows - 2, (H - b_top - 1) / step - 1);
      return sb;
    };
    for (int i = 1; i + 1 < nl; ++i) {
      const LayerView& bot = layers[static_cast<std::size_t>(i - 1)];
      const LayerView& mid = layers[static_cast<std::size_t>(i)];
      const LayerView& top = layers[static_cast<std::size_t>(i + 1)];
      const SampleBounds sb = bounds_of(i);
      const int c_lo = sb.c_lo, c_hi = sb.c_hi, r_lo = sb.r_lo, r_hi = sb.r_hi;
      for (int r = r_lo; r <= r_hi; ++r) {
        const float* m0 = mid.row(r - 1);
        const float* m1 = mid.row(r);
        const float* m2 = mid.row(r + 1);
        // Candidates first, branch-free (vectorized when the layer is read at its own step): above the
        // threshold and above both row neighbours (all 8 in-layer neighbours at the layer's own step);
        // the rest of the test runs on the few that pass.
        if (c_hi < c_lo) continue;
        candidate.resize(static_cast<std::size_t>(c_hi - c_lo + 1));
        std::uint8_t* cand = candidate.data() - c_lo;
        if (mid.k == 1) {
          candidates_row(m0, m1, m2, c_lo, c_hi, thr, cand);
        } else {
          for (int c = c_lo; c <= c_hi; ++c) {
            const float v = mid.at(m1, c);
            cand[c] = static_cast<std::uint8_t>((v > thr) & (v > mid.at(m1, c - 1)) & (v > mid.at(m1, c + 1)));
          }
        }
        for (int c = c_lo; c <= c_hi; ++c) {
          if (c + 8 <= c_hi + 1) {  // skip runs of 8 non-candidates at once
            std::uint64_t word;
            std::memcpy(&word, cand + c, sizeof word);
            if (word == 0) {
              c += 7;
              continue;
            }
          }
          if (cand[c] == 0) continue;
          const float v = mid.at(m1, c);
          // 3×3×3 non-maximum suppression (strict maximum).
          bool is_max = v > mid.at(m1, c - 1) && v > mid.at(m1, c + 1) && v > mid.at(m0, c - 1) && v > mid.at(m0, c) &&
                        v > mid.at(m0, c + 1) && v > mid.at(m2, c - 1) && v > mid.at(m2, c) && v > mid.at(m2, c + 1);
          if (!is_max) continue;
          for (int dc = -1; dc <= 1 && is_max; ++dc) {
            is_max = v > top.value(r - 1, c + dc) && v > top.value(r, c + dc) && v > top.value(r + 1, c + dc) &&
                     v > bot.value(r - 1, c + dc) && v > bot.value(r, c + dc) && v > bot.value(r + 1, c + dc);
          }
          if (!is_max) continue;
          // Quadratic interpolation over (x, y, interval), re-centred on the neighbouring sample while
          // an offset is ≥ 0.5 (see interpolate_extremum).
          int ri = r, ci = c, li = i;
          Extremum ex;
          if (!interpolate_extremum(layers, nl, li, ri, ci, [&](int l) { return bounds_of(l); }, recentre, ex))
            continue;
          if ((ri != r || ci != c || li != i) && ex.value <= thr) continue;  // moved: re-check the threshold
          const double off[3] = {ex.off[0], ex.off[1], ex.off[2]};
          const LayerView& lay = layers[static_cast<std::size_t>(li)];
          // [choice] The paper's octaves overlap in scale (octave o starts at the second size of o−1), so
          // a blob near the top of octave o−1's range is found again by octave o at a coarser step.
          // Each octave owns the filter-size interval of its inner layers ± half a step; octave o ≥ 1
          // drops what lies in octave o−1's interval (found there, with the finer sampling).
          const double L_interp = lay.L + off[2] * dL;
          if (o > 0 && L_interp < surf_filter_size(o - 1, n - 2) + 0.5 * (6 << (o - 1))) continue;
          if (max_width > 0 && !(peak_width_px(ex, step) <= max_width)) continue;
          Keypoint kp;
          kp.x = static_cast<float>((ci + off[0]) * step);
          kp.y = static_cast<float>((ri + off[1]) * step);
          kp.scale = static_cast<float>(1.2 / 9.0 * L_interp);
          kp.response = static_cast<float>(ex.value);
          const BoxHessian hes = box_hessian(ii, ci * step, ri * step, lay.L);
          kp.laplacian = hes.trace() >= 0 ? 1 : -1;
          kp.octave = static_cast<std::uint8_t>(o);
          kps.push_back(kp);
        }
      }
    }
  }
  if (up) {
    // Back to the input image: pixel centres at integers in both, so x = (x' + ½) / f − ½.
    const float f = static_cast<float>(options_.upsample);
    for (auto& k : kps) {
      k.x = (k.x + 0.5f) / f - 0.5f;
      k.y = (k.y + 0.5f) / f - 0.5f;
      k.scale /= f;
    }
  }
  select_spread(kps, options_.max_features, options_.grid_cols, options_.grid_rows, ii_.width(), ii_.height());
  if (!options_.upright) assign_orientations(ii_, kps);
  return kps;
}

void Surf::assign_orientations(const IntegralImage& ii, std::vector<Keypoint>& kps) {
  auto fn = [&](int a, int b) {
    for (int i = a; i < b; ++i)
      kps[static_cast<std::size_t>(i)].orientation = orientation_of(ii, kps[static_cast<std::size_t>(i)]);
  };
  if (pool_)
    pool_->parallel_for(0, static_cast<int>(kps.size()), fn);
  else
    fn(0, static_cast<int>(kps.size()));
}

void Surf::describe(const IntegralImage& ii, const std::vector<Keypoint>& kps, std::vector<core::Descriptor>& out,
                    std::vector<ExtendedDescriptor>* extended) {
  out.resize(kps.size());
  const bool ext = extended != nullptr && options_.extended && options_.descriptor == SurfOptions::Layout::kModified;
  if (extended != nullptr) extended->resize(ext ? kps.size() : 0);
  const bool upright = options_.upright;
  const bool subpix = options_.subpixel_descriptor;
  const bool msurf = options_.descriptor == SurfOptions::Layout::kModified;
  auto fn = [&](int a, int b) {
    for (int i = a; i < b; ++i) {
      const Keypoint& kp = kps[static_cast<std::size_t>(i)];
      core::Descriptor& d = out[static_cast<std::size_t>(i)];
      ExtendedDescriptor* e = ext ? &(*extended)[static_cast<std::size_t>(i)] : nullptr;
      if (msurf && upright && subpix)
        describe_upright_msurf(ii, kp, d, e);
      else if (msurf)
        describe_msurf_rounded(ii, kp, upright, d, e);
      else if (upright && subpix)
        describe_upright_subpixel(ii, kp, d);
      else
        describe_one(ii, kp, upright, d);
    }
  };
  if (pool_)
    pool_->parallel_for(0, static_cast<int>(kps.size()), fn);
  else
    fn(0, static_cast<int>(kps.size()));
}

core::Result<std::vector<Keypoint>> Surf::detect(const cv::Mat& image) {
  if (auto st = prepare(image); !st) return st.error();
  return detect_on_integral();
}

core::Result<FeatureSet> Surf::detect_and_describe(const cv::Mat& image) {
  if (auto st = prepare(image); !st) return st.error();
  FeatureSet fs;
  fs.keypoints = detect_on_integral();
  describe(ii_, fs.keypoints, fs.descriptors, &fs.extended);
  return fs;
}

}  // namespace dvslam::vision
