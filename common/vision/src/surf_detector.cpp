// SURF's Fast-Hessian detector (ALGORITHMS.md §7): box-filter Hessian responses on the integral image,
// the scale space of octaves, non-maximum suppression, quadratic interpolation, and the spreading of
// the strongest keypoints. Speed notes: responses are computed only at the sampled positions of each
// octave, each searched filter size once at the finest step that searches it (octaves share sizes), from
// row pointers and constant offsets into the uint32 integral image, so the step-1 rows vectorize (steps
// 2 and 4 use the step-1 kernel and keep every 2nd / 4th value); sizes only needed as an octave's bottom
// or top are evaluated around the candidates only; the non-maximum suppression first marks the
// in-layer maxima branch-free.
#include "dvslam/vision/surf.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <vector>

#include "dvslam/vision/thread_pool.hpp"
#include "surf_internal.hpp"

namespace dvslam::vision {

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

/// Filter sizes of octave o; with fine_layer, octave 0 is extended down by one step of 6 to L = 3.
std::vector<int> octave_filter_sizes(const SurfOptions& options, int o) {
  const int n = options.intervals;
  std::vector<int> s;
  if (o == 0 && options.fine_layer) s.push_back(3);
  for (int i = 0; i < n; ++i) s.push_back(surf_filter_size(o, i));
  return s;
}

/// The octaves that fit a W × H image (returns their number) and the response maps they need
/// (step_of: L → step). A map for each filter size that some octave searches (an inner layer), at the
/// finest step of the octaves that search it; an octave reads it at a coarser step too. Sizes only ever
/// used as an octave's bottom or top at a step no map serves are evaluated on demand (LayerView): they
/// are read only around the candidates, a few thousand samples instead of a full map (octave 0's L = 3
/// and its top, L = 27, which octave 1 searches at step 2).
int plan_octaves(const SurfOptions& options, int W, int H, std::map<int, int>& step_of) {
  const int n = options.intervals;
  int octaves = 0;
  for (int o = 0; o < options.octaves; ++o) {
    const int step = options.initial_step << o;
    const int L_top = surf_filter_size(o, n - 1);
    // The octave needs room for its largest filter plus one sample of NMS neighbourhood on each side.
    if (L_top + 2 * step >= std::min(W, H)) break;
    ++octaves;
    const std::vector<int> sizes = octave_filter_sizes(options, o);
    for (std::size_t i = 1; i + 1 < sizes.size(); ++i)
      if (!step_of.count(sizes[i])) step_of[sizes[i]] = step;
  }
  return octaves;
}

/// Computes the maps of plan_octaves into `maps` (buffers reused across images); returns them by L.
std::map<int, const ResponseMap*> compute_response_maps(const IntegralImage& ii, const std::map<int, int>& step_of,
                                                        std::vector<ResponseMap>& maps, ThreadPool* pool) {
  maps.resize(step_of.size());
  std::map<int, const ResponseMap*> by_L;
  std::size_t i = 0;
  for (const auto& [L, step] : step_of) {
    compute_response_map(ii, L, step, maps[i], pool);
    by_L[L] = &maps[i];
    ++i;
  }
  return by_L;
}

/// The layers of an octave sampled at `step`: read from the map of their size where one serves that
/// step, else evaluated on demand.
void octave_layers(const IntegralImage& ii, const std::map<int, const ResponseMap*>& by_L,
                   const std::vector<int>& sizes, int step, std::vector<LayerView>& layers) {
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
}

/// 3×3×3 non-maximum suppression (strict maximum) at candidate (r, c) of layer `mid`, whose rows
/// r − 1, r, r + 1 are m0, m1, m2, against its 8 in-layer neighbours and the 9 of each adjacent layer.
bool is_scale_space_maximum(const LayerView& bot, const LayerView& mid, const LayerView& top, const float* m0,
                            const float* m1, const float* m2, int r, int c) {
  const float v = mid.at(m1, c);
  // 3×3×3 non-maximum suppression (strict maximum).
  bool is_max = v > mid.at(m1, c - 1) && v > mid.at(m1, c + 1) && v > mid.at(m0, c - 1) && v > mid.at(m0, c) &&
                v > mid.at(m0, c + 1) && v > mid.at(m2, c - 1) && v > mid.at(m2, c) && v > mid.at(m2, c + 1);
  if (!is_max) return false;
  for (int dc = -1; dc <= 1 && is_max; ++dc) {
    is_max = v > top.value(r - 1, c + dc) && v > top.value(r, c + dc) && v > top.value(r + 1, c + dc) &&
             v > bot.value(r - 1, c + dc) && v > bot.value(r, c + dc) && v > bot.value(r + 1, c + dc);
  }
  return is_max;
}

/// The search of one octave (of a W × H integral image): non-maximum suppression over its inner
/// layers, then interpolation and the keypoint tests on the maxima.
struct OctaveSearch {
  const IntegralImage& ii;
  const std::vector<LayerView>& layers;
  int o;             ///< octave
  int step;          ///< sampling step (px)
  int dL;            ///< filter-size step between its layers
  int n;             ///< SurfOptions::intervals
  int W, H;          ///< image size (px)
  int cols, rows;    ///< samples
  float thr;         ///< SurfOptions::hessian_threshold
  int recentre;      ///< SurfOptions::interpolation_moves
  double max_width;  ///< SurfOptions::max_peak_width

  int layer_count() const { return static_cast<int>(layers.size()); }

  /// Sample range of inner layer l where all 27 neighbours are valid: the filter of layer l + 1 fits
  /// at c ± 1, r ± 1.
  SampleBounds bounds_of(int l) const {
    const int b_top = (layers[static_cast<std::size_t>(l + 1)].L - 1) / 2;
    SampleBounds sb;
    sb.c_lo = (b_top + step - 1) / step + 1;
    sb.c_hi = std::min(cols - 2, (W - b_top - 1) / step - 1);
    sb.r_lo = (b_top + step - 1) / step + 1;
    sb.r_hi = std::min(rows - 2, (H - b_top - 1) / step - 1);
    return sb;
  }

  /// Appends the keypoints of inner layer i to kps (`candidate`: a reused row buffer).
  void search_layer(int i, std::vector<std::uint8_t>& candidate, std::vector<Keypoint>& kps) const {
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
        if (!is_scale_space_maximum(bot, mid, top, m0, m1, m2, r, c)) continue;
        if (const auto kp = keypoint_at(i, r, c)) kps.push_back(*kp);
      }
    }
  }

  /// The keypoint of the maximum at sample (r, c) of inner layer i, or none when the interpolation or
  /// a test drops it.
  std::optional<Keypoint> keypoint_at(int i, int r, int c) const {
    // Quadratic interpolation over (x, y, interval), re-centred on the neighbouring sample while
    // an offset is ≥ 0.5 (see interpolate_extremum).
    int ri = r, ci = c, li = i;
    Extremum ex;
    const auto bounds = [&](int l) { return bounds_of(l); };
    if (!interpolate_extremum(layers, layer_count(), li, ri, ci, bounds, recentre, ex)) return std::nullopt;
    if ((ri != r || ci != c || li != i) && ex.value <= thr) return std::nullopt;  // moved: re-check the threshold
    const double off[3] = {ex.off[0], ex.off[1], ex.off[2]};
    const LayerView& lay = layers[static_cast<std::size_t>(li)];
    // [choice] The paper's octaves overlap in scale (octave o starts at the second size of o−1), so
    // a blob near the top of octave o−1's range is found again by octave o at a coarser step.
    // Each octave owns the filter-size interval of its inner layers ± half a step; octave o ≥ 1
    // drops what lies in octave o−1's interval (found there, with the finer sampling).
    const double L_interp = lay.L + off[2] * dL;
    if (o > 0 && L_interp < surf_filter_size(o - 1, n - 2) + 0.5 * (6 << (o - 1))) return std::nullopt;
    if (max_width > 0 && !(peak_width_px(ex, step) <= max_width)) return std::nullopt;
    Keypoint kp;
    kp.x = static_cast<float>((ci + off[0]) * step);
    kp.y = static_cast<float>((ri + off[1]) * step);
    kp.scale = static_cast<float>(1.2 / 9.0 * L_interp);
    kp.response = static_cast<float>(ex.value);
    const BoxHessian hes = box_hessian(ii, ci * step, ri * step, lay.L);
    kp.laplacian = hes.trace() >= 0 ? 1 : -1;
    kp.octave = static_cast<std::uint8_t>(o);
    return kp;
  }
};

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

std::vector<Keypoint> Surf::detect_on_integral() {
  const bool up = options_.upsample > 1.0;
  const IntegralImage& ii = up ? ii_up_ : ii_;
  const int W = ii.width(), H = ii.height();
  const float thr = static_cast<float>(options_.hessian_threshold);
  std::map<int, int> step_of;  // L → step
  const int octaves = plan_octaves(options_, W, H, step_of);
  const std::map<int, const ResponseMap*> by_L = compute_response_maps(ii, step_of, ws_->maps, pool_.get());

  std::vector<Keypoint> kps;
  std::vector<LayerView> layers;
  std::vector<std::uint8_t> candidate;
  for (int o = 0; o < octaves; ++o) {
    const int step = options_.initial_step << o;
    octave_layers(ii, by_L, octave_filter_sizes(options_, o), step, layers);
    const OctaveSearch search{.ii = ii,
                              .layers = layers,
                              .o = o,
                              .step = step,
                              .dL = 6 << o,
                              .n = options_.intervals,
                              .W = W,
                              .H = H,
                              .cols = (W - 1) / step + 1,
                              .rows = (H - 1) / step + 1,
                              .thr = thr,
                              .recentre = options_.interpolation_moves,
                              .max_width = options_.max_peak_width};
    for (int i = 1; i + 1 < search.layer_count(); ++i) search.search_layer(i, candidate, kps);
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

}  // namespace dvslam::vision
