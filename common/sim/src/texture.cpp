#include "dvslam/sim/texture.hpp"

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "dvslam/sim/random.hpp"

namespace dvslam::sim {

namespace {

constexpr int kShift = 4;  // fixed-point bits for the drawing calls (sub-texel shape positions)
constexpr double kOne = 1 << kShift;

cv::Point fp(double x, double y) { return {static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne))}; }

/// Catmull–Rom weights for the 4 taps around a fractional position f ∈ [0, 1).
inline void cubic_weights(double f, double w[4]) {
  const double f2 = f * f, f3 = f2 * f;
  w[0] = 0.5 * (-f3 + 2 * f2 - f);
  w[1] = 0.5 * (3 * f3 - 5 * f2 + 2);
  w[2] = 0.5 * (-3 * f3 + 4 * f2 + f);
  w[3] = 0.5 * (f3 - f2);
}

/// Smooth random field in [-1, 1]-ish with features of `cell` texels: separable cubic interpolation
/// of a random grid, evaluated one output row at a time (no large intermediate images: allocating
/// and faulting in big buffers costs more than the arithmetic).
class NoiseField {
 public:
  NoiseField(int W, double cell, int H, Rng& rng) : W_(W), cell_(std::max(cell, 1.0)) {
    gw_ = static_cast<int>(std::ceil(W / cell_)) + 4;
    gh_ = static_cast<int>(std::ceil(H / cell_)) + 4;
    g_.resize(static_cast<std::size_t>(gw_) * gh_);
    for (auto& v : g_) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    x0_.resize(static_cast<std::size_t>(W));
    wx_.resize(static_cast<std::size_t>(W) * 4);
    for (int x = 0; x < W; ++x) {
      const double gx = x / cell_ + 1.0;
      const int i = static_cast<int>(gx);
      double w[4];
      cubic_weights(gx - i, w);
      x0_[static_cast<std::size_t>(x)] = i - 1;
      for (int k = 0; k < 4; ++k) wx_[static_cast<std::size_t>(x) * 4 + k] = static_cast<float>(w[k]);
    }
    row_.resize(static_cast<std::size_t>(gw_));
  }
  /// out[x] += amp · field(x, y) for one row.
  void add_row(int y, float amp, float* out) {
    const double gy = y / cell_ + 1.0;
    const int j = static_cast<int>(gy);
    double w[4];
    cubic_weights(gy - j, w);
    for (int i = 0; i < gw_; ++i) {
      double acc = 0;
      for (int k = 0; k < 4; ++k) acc += w[k] * g_[static_cast<std::size_t>(j - 1 + k) * gw_ + i];
      row_[static_cast<std::size_t>(i)] = static_cast<float>(acc) * amp;
    }
    for (int x = 0; x < W_; ++x) {
      const float* r = row_.data() + x0_[static_cast<std::size_t>(x)];
      const float* ww = wx_.data() + static_cast<std::size_t>(x) * 4;
      out[x] += ww[0] * r[0] + ww[1] * r[1] + ww[2] * r[2] + ww[3] * r[3];
    }
  }

 private:
  static void cubic_weights(double f, double w[4]) {  // Catmull–Rom
    const double f2 = f * f, f3 = f2 * f;
    w[0] = 0.5 * (-f3 + 2 * f2 - f);
    w[1] = 0.5 * (3 * f3 - 5 * f2 + 2);
    w[2] = 0.5 * (-3 * f3 + 4 * f2 + f);
    w[3] = 0.5 * (f3 - f2);
  }
  int W_;
  double cell_;
  int gw_{0}, gh_{0};
  std::vector<float> g_;
  std::vector<int> x0_;
  std::vector<float> wx_;
  std::vector<float> row_;
};

/// Mip reduction with the separable [1 3 3 1]/8 filter centred on each coarse texel.
cv::Mat reduce(const cv::Mat& in) {
  const int W = in.cols, H = in.rows;
  const int w = (W + 1) / 2, h = (H + 1) / 2;
  cv::Mat tmp(H, w, CV_32F);
  auto cx = [W](int i) { return std::clamp(i, 0, W - 1); };
  auto cy = [H](int i) { return std::clamp(i, 0, H - 1); };
  for (int y = 0; y < H; ++y) {
    const std::uint8_t* r = in.ptr<std::uint8_t>(y);
    float* o = tmp.ptr<float>(y);
    for (int i = 0; i < w; ++i) {
      const int x = 2 * i;
      o[i] = (static_cast<float>(r[cx(x - 1)]) + 3.0f * r[cx(x)] + 3.0f * r[cx(x + 1)] + r[cx(x + 2)]) * 0.125f;
    }
  }
  cv::Mat out(h, w, CV_8U);
  for (int j = 0; j < h; ++j) {
    const int y = 2 * j;
    const float* a = tmp.ptr<float>(cy(y - 1));
    const float* b = tmp.ptr<float>(cy(y));
    const float* c = tmp.ptr<float>(cy(y + 1));
    const float* d = tmp.ptr<float>(cy(y + 2));
    std::uint8_t* o = out.ptr<std::uint8_t>(j);
    for (int i = 0; i < w; ++i) {
      const float v = (a[i] + 3.0f * b[i] + 3.0f * c[i] + d[i]) * 0.125f;
      o[i] = static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
    }
  }
  return out;
}

/// In-place separable Gaussian blur (σ = 0.6 texel, 5 taps, replicated borders) in fixed point:
/// deterministic and single-threaded (the anti-aliasing of the hard-edged shapes).
void blur_aa(cv::Mat& img) {
  // Weights exp(−k²/(2·0.6²)) for k = 0, 1, 2, normalized, in units of 1/1024.
  constexpr int w0 = 680, w1 = 169, w2 = 3;  // exp(−k²/(2·0.6²)) for k = 0, 1, 2 in 1/1024: 680 + 2·169 + 2·3
  const int W = img.cols, H = img.rows;
  std::vector<std::uint16_t> tmp(static_cast<std::size_t>(W) * H);
  auto cx = [W](int i) { return std::clamp(i, 0, W - 1); };
  for (int y = 0; y < H; ++y) {
    const std::uint8_t* r = img.ptr<std::uint8_t>(y);
    std::uint16_t* t = tmp.data() + static_cast<std::size_t>(y) * W;
    for (int x = 0; x < W; ++x) {
      const int v = w0 * r[x] + w1 * (r[cx(x - 1)] + r[cx(x + 1)]) + w2 * (r[cx(x - 2)] + r[cx(x + 2)]);
      t[x] = static_cast<std::uint16_t>((v + 8) >> 4);  // 6 fractional bits kept
    }
  }
  auto row = [&](int y) { return tmp.data() + static_cast<std::size_t>(std::clamp(y, 0, H - 1)) * W; };
  for (int y = 0; y < H; ++y) {
    const std::uint16_t *a = row(y - 2), *b = row(y - 1), *c = row(y), *d = row(y + 1), *e = row(y + 2);
    std::uint8_t* o = img.ptr<std::uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      const int v = w0 * c[x] + w1 * (b[x] + d[x]) + w2 * (a[x] + e[x]);
      o[x] = static_cast<std::uint8_t>(std::min(255, (v + (1 << 15)) >> 16));
    }
  }
}

std::uint8_t gray(double v) { return static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0) + 0.5); }

/// One random shape of radius r (texels) at (x, y) on an 8-bit canvas.
void draw_shape(cv::Mat& img, double x, double y, double r, int color, Rng& rng) {
  const cv::Scalar c(color);
  const double kind = rng.uniform();
  const double ang = rng.uniform(0.0, std::numbers::pi);
  if (kind < 0.30) {
    cv::circle(img, fp(x, y), static_cast<int>(std::lround(r * kOne)), c, cv::FILLED, cv::LINE_8, kShift);
  } else if (kind < 0.45) {
    const double ratio = rng.uniform(0.35, 0.9);
    cv::ellipse(img, fp(x, y), cv::Size(static_cast<int>(r * kOne), static_cast<int>(r * ratio * kOne)), ang * 180 / std::numbers::pi, 0,
                360, c, cv::FILLED, cv::LINE_8, kShift);
  } else if (kind < 0.75) {
    const double ratio = rng.uniform(0.3, 1.0);
    const double ca = std::cos(ang), sa = std::sin(ang);
    const double hx = r, hy = r * ratio;
    cv::Point pts[4];
    const double sx[4] = {-1, 1, 1, -1}, sy[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) pts[k] = fp(x + ca * sx[k] * hx - sa * sy[k] * hy, y + sa * sx[k] * hx + ca * sy[k] * hy);
    cv::fillConvexPoly(img, pts, 4, c, cv::LINE_8, kShift);
  } else if (kind < 0.92) {
    cv::Point pts[3];
    for (int k = 0; k < 3; ++k) {
      const double a = ang + k * 2.0 * std::numbers::pi / 3.0 + rng.uniform(-0.5, 0.5);
      const double rr = r * rng.uniform(0.7, 1.25);
      pts[k] = fp(x + rr * std::cos(a), y + rr * std::sin(a));
    }
    cv::fillConvexPoly(img, pts, 3, c, cv::LINE_8, kShift);
  } else {
    const int thick = std::max(1, static_cast<int>(std::lround(r * rng.uniform(0.25, 0.5))));
    cv::circle(img, fp(x, y), static_cast<int>(std::lround(r * 0.8 * kOne)), c, thick, cv::LINE_8, kShift);
  }
}

}  // namespace

void TextureStyle::load(core::ConfigNode& n) {
  n.get("style", style, {"dead_leaves", "plain"});
  n.get("texels_per_metre", texels_per_metre, core::Range{4.0, 2000.0});
  n.get("mean", mean, core::Range{0.0, 255.0});
  n.get("contrast", contrast, core::Range{0.0, 3.0});
  n.get("min_size", min_size, core::Range{0.001, 10.0});
  n.get("max_size", max_size, core::Range{0.001, 10.0});
  n.get("coverage", coverage, core::Range{0.0, 10.0});
  n.get("noise", noise, core::Range{0.0, 128.0});
  n.get("variation", variation, core::Range{0.0, 1.0});
  n.get("grain", grain, core::Range{0.0, 64.0});
  if (max_size < min_size) n.fail("max_size", "must be ≥ min_size");
}

Texture::Texture(cv::Mat level0, double texels_per_metre) : tpm_(texels_per_metre) {
  if (level0.empty() || level0.type() != CV_8UC1) throw std::invalid_argument("texture: level 0 must be a non-empty CV_8UC1 image");
  if (!(texels_per_metre > 0)) throw std::invalid_argument("texture: texels_per_metre must be > 0");
  levels_.push_back(level0.isContinuous() ? level0 : level0.clone());
  while (levels_.size() < 14 && std::min(levels_.back().cols, levels_.back().rows) > 4) levels_.push_back(reduce(levels_.back()));
  for (const auto& m : levels_) mips_.push_back(MipLevel{m.ptr<std::uint8_t>(0), m.cols, m.rows, m.step[0]});
}

std::size_t Texture::bytes() const {
  std::size_t b = 0;
  for (const auto& m : levels_) b += m.total();
  return b;
}

cv::Mat generate_texture(int W, int H, const TextureStyle& st, std::uint64_t seed) {
  if (W <= 0 || H <= 0) throw std::invalid_argument("texture: size must be positive");
  Rng rng(derive_seed(seed, 0x7E47));
  const double tpm = st.texels_per_metre;
  if (st.style == "plain") {
    cv::Mat img(H, W, CV_8U, cv::Scalar(gray(st.mean)));
    if (st.grain > 0) {
      for (int y = 0; y < H; ++y) {
        auto* r = img.ptr<std::uint8_t>(y);
        for (int x = 0; x < W; ++x) r[x] = gray(st.mean + st.grain * rng.normal());
      }
    }
    return img;
  }
  // Base: multi-octave value noise around 128 (the canvas is in "deviation" space centred at 128).
  std::vector<NoiseField> octaves;
  std::vector<float> amps;
  double amp = 1.0, norm = 0.0;
  for (double cell_m : {1.2, 0.4, 0.13, 0.045}) {
    octaves.emplace_back(W, cell_m * tpm, H, rng);
    amps.push_back(static_cast<float>(amp));
    norm += amp;
    amp *= 0.7;
  }
  cv::Mat canvas(H, W, CV_8U);
  std::vector<float> acc(static_cast<std::size_t>(W));
  const float base_gain = static_cast<float>(st.noise / norm * 1.6);
  for (int y = 0; y < H; ++y) {
    std::fill(acc.begin(), acc.end(), 0.0f);
    for (std::size_t k = 0; k < octaves.size(); ++k) octaves[k].add_row(y, amps[k] * base_gain, acc.data());
    auto* c = canvas.ptr<std::uint8_t>(y);
    for (int x = 0; x < W; ++x) c[x] = static_cast<std::uint8_t>(std::clamp(128.0f + acc[static_cast<std::size_t>(x)] + 0.5f, 0.0f, 255.0f));
  }

  // Dead leaves: N shapes with radius density ∝ r^-3 on [r_min, r_max] (scale invariant).
  const double rmin = st.min_size * tpm, rmax = st.max_size * tpm;
  const double a = 1.0 / (rmin * rmin), b = 1.0 / (rmax * rmax);
  const double mean_r2 = (rmax > rmin * 1.0001) ? 2.0 * std::log(rmax / rmin) / (a - b) : rmin * rmin;
  const double area = static_cast<double>(W) * H;
  const auto n_shapes = static_cast<long>(st.coverage * area / (std::numbers::pi * mean_r2));
  // Regional character: a smooth field (≈ 4 m cells) scales the shape sizes by up to ±(2·variation)
  // octaves, thinning the larger shapes to keep the coverage, so that walls differ from place to place.
  const double cell = 4.0 * tpm;
  const int gw = static_cast<int>(std::ceil(W / cell)) + 2, gh = static_cast<int>(std::ceil(H / cell)) + 2;
  std::vector<double> region(static_cast<std::size_t>(gw) * gh);
  for (auto& v : region) v = rng.uniform(-1.0, 1.0);
  auto region_at = [&](double x, double y) {
    const double gx = std::clamp(x / cell, 0.0, gw - 1.001), gy = std::clamp(y / cell, 0.0, gh - 1.001);
    const int i = static_cast<int>(gx), j = static_cast<int>(gy);
    const double fx = gx - i, fy = gy - j;
    auto g = [&](int ii, int jj) { return region[static_cast<std::size_t>(jj) * gw + ii]; };
    return (1 - fy) * ((1 - fx) * g(i, j) + fx * g(i + 1, j)) + fy * ((1 - fx) * g(i, j + 1) + fx * g(i + 1, j + 1));
  };
  for (long k = 0; k < n_shapes; ++k) {
    const double r0 = (rmax > rmin * 1.0001) ? 1.0 / std::sqrt(a - rng.uniform() * (a - b)) : rmin;
    const double x = rng.uniform(-r0, W + r0), y = rng.uniform(-r0, H + r0);
    const int color = static_cast<int>(std::clamp(128.0 + st.contrast * rng.uniform(-95.0, 95.0), 0.0, 255.0));
    const double scale = std::exp2(2.0 * st.variation * region_at(x, y));
    const double keep = rng.uniform();
    if (scale > 1.0 && keep * scale * scale > 1.0) continue;
    draw_shape(canvas, x, y, r0 * scale, color, rng);
  }

  // Large-scale modulation (≈ 3 m) of brightness and contrast, per-texel grain, then a light blur
  // (σ 0.6 texel) as the anti-aliasing of the hard-edged shapes.
  NoiseField mod_b(W, 3.0 * tpm, H, rng), mod_c(W, 2.5 * tpm, H, rng);
  std::vector<float> mb(static_cast<std::size_t>(W)), mc(static_cast<std::size_t>(W));
  cv::Mat out(H, W, CV_8U);
  for (int y = 0; y < H; ++y) {
    std::fill(mb.begin(), mb.end(), 0.0f);
    std::fill(mc.begin(), mc.end(), 0.0f);
    mod_b.add_row(y, 1.0f, mb.data());
    mod_c.add_row(y, 1.0f, mc.data());
    const auto* c = canvas.ptr<std::uint8_t>(y);
    auto* o = out.ptr<std::uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      const double dev = static_cast<double>(c[x]) - 128.0;
      const double g = st.grain > 0 ? st.grain * rng.fast_normal() : 0.0;
      o[x] = gray(st.mean + st.variation * 45.0 * mb[static_cast<std::size_t>(x)] + (1.0 + st.variation * mc[static_cast<std::size_t>(x)]) * dev + g);
    }
  }
  blur_aa(out);
  return out;
}

void paint_poster(cv::Mat& tex, double tpm, double s0, double t0, double w, double h, const std::string& style,
                  double dot_radius, std::uint64_t seed) {
  if (tex.type() != CV_8UC1) throw std::invalid_argument("poster: texture must be CV_8UC1");
  const double x0 = s0 * tpm, y0 = t0 * tpm, pw = w * tpm, ph = h * tpm;
  const cv::Rect rect(static_cast<int>(std::floor(x0)), static_cast<int>(std::floor(y0)), static_cast<int>(std::ceil(pw)),
                      static_cast<int>(std::ceil(ph)));
  const cv::Rect clipped = rect & cv::Rect(0, 0, tex.cols, tex.rows);
  if (clipped.area() <= 0) return;
  Rng rng(derive_seed(seed, 0x9057E2));
  if (style == "dot") {
    // Light background, one dark disk, coverage computed by 4×4 supersampling per texel so the
    // rendered centroid is the disk's centre.
    const double cxm = x0 + 0.5 * pw, cym = y0 + 0.5 * ph, r = dot_radius * tpm;
    for (int y = clipped.y; y < clipped.y + clipped.height; ++y) {
      auto* row = tex.ptr<std::uint8_t>(y);
      for (int x = clipped.x; x < clipped.x + clipped.width; ++x) {
        int inside = 0;
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const double px = x + (sx + 0.5) / 4.0 - cxm, py = y + (sy + 0.5) / 4.0 - cym;
            inside += (px * px + py * py <= r * r) ? 1 : 0;
          }
        const double cov = inside / 16.0;
        row[x] = gray(230.0 * (1.0 - cov) + 20.0 * cov);
      }
    }
    return;
  }
  // "random": a distinctive composition. Background tone, a few big bold shapes, a block of "text"
  // bars, a small dead-leaves "photo", and a dark frame. Drawn into the poster's ROI only (OpenCV
  // clips to it), in ROI coordinates.
  cv::Mat roi = tex(clipped);
  const double ox = x0 - clipped.x, oy = y0 - clipped.y;  // poster origin in ROI coordinates
  const bool dark_bg = rng.uniform() < 0.3;
  roi.setTo(cv::Scalar(dark_bg ? rng.uniform(25, 70) : rng.uniform(185, 240)));
  const double unit = std::min(pw, ph);
  const int n_big = 3 + static_cast<int>(rng.below(5));
  for (int k = 0; k < n_big; ++k) {
    const double r = unit * rng.uniform(0.08, 0.25);
    const int color = dark_bg ? static_cast<int>(rng.uniform(150, 255)) : static_cast<int>(rng.uniform(0, 110));
    draw_shape(roi, ox + rng.uniform(0.15, 0.85) * pw, oy + rng.uniform(0.15, 0.85) * ph, r, color, rng);
  }
  // Text-like bars: rows of short bars of random lengths in a random band of the poster.
  const double line_h = unit * rng.uniform(0.035, 0.06);
  const int lines = 3 + static_cast<int>(rng.below(5));
  const double band_y = oy + ph * rng.uniform(0.08, 0.45);
  const int text_color = dark_bg ? 235 : 15;
  for (int l = 0; l < lines; ++l) {
    double x = ox + pw * 0.1;
    const double y = band_y + l * line_h * 1.9;
    const double x_end = ox + pw * rng.uniform(0.55, 0.9);
    while (x < x_end) {
      const double len = line_h * rng.uniform(0.6, 4.0);
      cv::rectangle(roi, fp(x, y), fp(std::min(x + len, x_end), y + line_h), cv::Scalar(text_color), cv::FILLED, cv::LINE_8,
                    kShift);
      x += len + line_h * rng.uniform(0.5, 1.2);
    }
  }
  // A small "photo": dense shapes in a box.
  const double bw = pw * rng.uniform(0.25, 0.4), bh = ph * rng.uniform(0.25, 0.4);
  const double bx = ox + pw * rng.uniform(0.08, 0.9) - bw * 0.5, by = oy + ph * rng.uniform(0.55, 0.85) - bh * 0.5;
  for (int k = 0; k < 40; ++k) {
    const double r = std::min(bw, bh) * rng.uniform(0.04, 0.18);
    draw_shape(roi, bx + rng.uniform(0, bw), by + rng.uniform(0, bh), r, static_cast<int>(rng.uniform(0, 255)), rng);
  }
  const int frame = std::max(2, static_cast<int>(std::lround(0.025 * tpm)));
  cv::rectangle(roi, cv::Rect(0, 0, roi.cols, roi.rows), cv::Scalar(dark_bg ? 220 : 25), frame, cv::LINE_8);
  // The same light anti-aliasing blur as the generated textures.
  cv::Mat poster = roi.clone();
  blur_aa(poster);
  poster.copyTo(roi);
}

}  // namespace dvslam::sim
