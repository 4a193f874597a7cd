#pragma once
/// Procedural, seeded surface textures with mipmaps.
///
/// Textures are 8-bit grayscale images attached to world surfaces at a fixed density (texels per
/// metre). The generator draws a "dead leaves" pattern (random occluding disks, ellipses, rotated
/// rectangles and triangles with power-law sizes over multi-octave value noise): blob-like and corner
/// structure at every scale between `min_size` and `max_size`, no periodicity, so every place looks
/// different (SURF / SIFT / ORB find features at all distances, stereo matching is unambiguous and
/// place recognition sees distinct revisits). Posters are painted into wall textures.
///
/// Texel convention: continuous texture coordinate S = s·tpm (s in metres along the surface), texel i
/// of level 0 covers [i, i+1), texel i of level l covers [i·2^l, (i+1)·2^l): level l is sampled at
/// x_l = S·2^-l − 0.5 (texel centres at integers). The mip filter ([1 3 3 1]/8, separable) is centred
/// on each coarse texel, so all levels stay registered (no half-texel drift).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"

namespace dvslam::sim {

struct TextureStyle {
  std::string style{"dead_leaves"};  ///< dead_leaves | plain
  double texels_per_metre{160};      ///< texture density (texels/m)
  double mean{128};                  ///< average gray level (0..255)
  double contrast{1.0};              ///< spread of the shapes' gray levels (1 ≈ ±90 around the mean)
  double min_size{0.015};            ///< smallest shape radius (m)
  double max_size{0.30};             ///< largest shape radius (m)
  double coverage{1.5};              ///< expected number of shape layers over a point
  double noise{14};                  ///< amplitude of the multi-octave value-noise base (gray levels)
  double variation{0.3};             ///< regional (≈ 3-4 m) modulation of brightness, contrast and shape size (fraction)
  double grain{3};                   ///< per-texel noise (gray levels, 1σ) so flat areas are not perfectly flat

  void load(core::ConfigNode& n);
};

/// One mip level, as raw pointers for the renderer's inner loop.
struct MipLevel {
  const std::uint8_t* data{nullptr};
  int width{0}, height{0};
  std::size_t step{0};  ///< bytes per row
};

/// Bilinear lookup at texel-centre coordinates (x, y) of one level, clamped at the borders.
inline float sample_bilinear(const MipLevel& L, float x, float y) {
  x = std::clamp(x, 0.0f, static_cast<float>(L.width - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(L.height - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, L.width - 1), y1 = std::min(y0 + 1, L.height - 1);
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  const std::uint8_t* r0 = L.data + static_cast<std::size_t>(y0) * L.step;
  const std::uint8_t* r1 = L.data + static_cast<std::size_t>(y1) * L.step;
  const float a = static_cast<float>(r0[x0]) + fx * (static_cast<float>(r0[x1]) - static_cast<float>(r0[x0]));
  const float b = static_cast<float>(r1[x0]) + fx * (static_cast<float>(r1[x1]) - static_cast<float>(r1[x0]));
  return a + fy * (b - a);
}

/// An immutable texture: level 0 plus its mip pyramid.
class Texture {
 public:
  /// `level0`: CV_8UC1. Builds levels down to ≤ 4 texels on the short side (at most 14 levels).
  Texture(cv::Mat level0, double texels_per_metre);

  int levels() const { return static_cast<int>(levels_.size()); }
  const cv::Mat& level(int l) const { return levels_[static_cast<std::size_t>(l)]; }
  const MipLevel& mip(int l) const { return mips_[static_cast<std::size_t>(l)]; }
  double texels_per_metre() const { return tpm_; }
  int width() const { return levels_.front().cols; }
  int height() const { return levels_.front().rows; }
  std::size_t bytes() const;

  /// Trilinear sample at continuous level-0 coordinates (S, T) = (s·tpm, t·tpm) with level of detail
  /// `lod` = log2(footprint in level-0 texels). The renderer's inner loop does the same computation.
  float sample(float S, float T, float lod) const {
    const int max_level = levels() - 1;
    if (!(lod > 0.0f)) return sample_bilinear(mips_[0], S - 0.5f, T - 0.5f);
    if (lod >= static_cast<float>(max_level)) {
      const float sc = kPow2Neg[max_level];
      return sample_bilinear(mips_[static_cast<std::size_t>(max_level)], S * sc - 0.5f, T * sc - 0.5f);
    }
    const int l = static_cast<int>(lod);
    const float f = lod - static_cast<float>(l);
    const float sc0 = kPow2Neg[l], sc1 = sc0 * 0.5f;
    const float a = sample_bilinear(mips_[static_cast<std::size_t>(l)], S * sc0 - 0.5f, T * sc0 - 0.5f);
    const float b = sample_bilinear(mips_[static_cast<std::size_t>(l) + 1], S * sc1 - 0.5f, T * sc1 - 0.5f);
    return a + f * (b - a);
  }

 private:
  static constexpr float kPow2Neg[15] = {1.0f,          0.5f,          0.25f,        0.125f,        0.0625f,
                                         0.03125f,      0.015625f,     0.0078125f,   0.00390625f,   0.001953125f,
                                         0.0009765625f, 0.00048828125f, 0.000244140625f, 0.0001220703125f, 0.00006103515625f};
  std::vector<cv::Mat> levels_;
  std::vector<MipLevel> mips_;
  double tpm_;
};

/// A CV_8UC1 texture of `width` × `height` texels in the given style, deterministic for `seed`.
cv::Mat generate_texture(int width, int height, const TextureStyle& style, std::uint64_t seed);

/// Paints a poster into `texture` (CV_8UC1, density `tpm`): the rectangle [s0, s0+w] × [t0, t0+h]
/// (metres in texture coordinates). Styles: "random" (distinctive high-contrast shapes, bars like
/// text, a frame: different for every seed) and "dot" (one dark disk of radius `dot_radius` m centred
/// on a light background, anti-aliased: a geometric test target).
void paint_poster(cv::Mat& texture, double tpm, double s0, double t0, double w, double h, const std::string& style,
                  double dot_radius, std::uint64_t seed);

}  // namespace dvslam::sim
