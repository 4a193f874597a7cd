// SURF orientation assignment and descriptors (ALGORITHMS.md §7): U-SURF, oriented SURF and M-SURF,
// 64-D and the extended 128-D. Speed notes: descriptors use precomputed Gaussian weights, and at small
// scales interpolate the integral image row by row.
#include "dvslam/vision/surf.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "dvslam/vision/thread_pool.hpp"
#include "surf_internal.hpp"

namespace dvslam::vision {

namespace {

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

}  // namespace dvslam::vision
