#pragma once
/// SURF: Fast-Hessian detector, orientation (optional), 64-D descriptor and Laplacian sign
/// (ALGORITHMS.md §7; Bay, Ess, Tuytelaars, Van Gool, "SURF: Speeded Up Robust Features", CVIU 2008).
///
/// Constants: Bay et al. 2008 throughout. Where the two common implementations differ from it:
/// - filter sizes per octave: 9,15,21,27 | 15,27,39,51 | 27,51,75,99 | 51,99,147,195 (paper, as
///   OpenSURF). OpenCV's nonfree SURF doubles the sizes per octave instead ((9 + 6 i)·2^o: 9..27 |
///   18..54 | 36..108), so its octaves do not share filters.
/// - sampling step 2^o × initial_step, initial step 1 (OpenCV: 1; OpenSURF: 2).
/// - box responses normalized by the filter area L², det = Dxx Dyy − (0.9 Dxy)² (all three).
/// - interpolation: 3×3×3 quadratic fit in (x, y, interval) at every octave, derivatives in samples of
///   the octave's step (positions = (c + offset)·step), offsets ≥ 0.5 rejected (paper, OpenSURF; OpenCV
///   accepts up to 1); optionally re-centred on the neighbouring sample first (Lowe 2004,
///   SurfOptions::interpolation_moves; off by default: no measurable effect on the KITTI pairs).
/// - scale s = 1.2 L / 9 (all three).
/// - orientation: Haar 4s at step s within radius 6s, Gaussian σ = 2s (OpenSURF and OpenCV use 2.5s),
///   sliding window π/3 moved in 2.5° steps over 2.5° bins (OpenSURF: 0.15 rad steps, OpenCV 5°).
/// - descriptor (SurfOptions::descriptor): default M-SURF (Agrawal et al., ECCV 2008, as OpenSURF: 24s
///   window, 4×4 overlapping sub-regions of 9×9 samples at spacing s, Haar 2s, Gaussian σ = 2.5s per
///   sub-region and σ = 1.5 sub-regions over them); or the paper's (20s window, 4×4 sub-regions of 5×5
///   samples, Gaussian σ = 3.3s centred on the keypoint). OpenCV resamples a 20×20 patch and takes
///   pixel differences.
/// - [choice] U-SURF samples the Haar wavelets at exact sub-pixel positions and sizes (bilinear
///   interpolation of the integral image, SurfOptions::subpixel_descriptor); the paper, OpenSURF and
///   the oriented descriptor here round sample positions and sizes to pixels, which at s ≈ 1.2…2
///   makes the 1.2-px sample spacing irregular and the descriptor jump with the sub-pixel position.
/// - optional extended 128-D descriptor (paper §4.2, OpenCV `extended`; SurfOptions::extended), from
///   the same samples and weights as the 64-D one.
/// - [choice] detection on the image enlarged 1.5× (SurfOptions::upsample; SIFT doubles its input for
///   the same reason, Lowe 2004 §3.3): the finest searched filter then stands for s = 0.8 input px and
///   every octave samples 1.5× finer. KITTI stereo inlier ratio (the bench's 1-px row test, uncapped,
///   128-D): the gap to SIFT was localization, not matching. Detecting on the image itself, U-SURF's
///   row error on correct matches was twice SIFT's at the same scale (rms 0.45 vs 0.28 px at
///   s ≈ 1.2, after removing the pairs' own position-dependent rectification offset of −0.6…+1.0 px)
///   and ~11 % of its matches lay 1–2 px off the row; 0.802 / 0.808 (0.926 / 0.958 × SIFT, seq
///   00 / 06). At 1.5×: 0.842 / 0.836 (0.972 / 0.992 ×), at 1.25× 0.950 ×, at 2× no better than 1.5×.
///   What did not help: pre-smoothing (σ 0.5–1 px), refining coarse positions on the step-1 response,
///   a 5×5×3 least-squares fit, suppressing coarse points near finer ones, re-centring
///   (interpolation_moves), max_peak_width. Cost on a 752×480 frame: ~2.2× the detector time; the
///   descriptors are computed on the input image, so their cost is unchanged.
/// - thresholds are in units of the det of the L²-normalized responses on 0..255 intensities (as
///   OpenSURF, whose 0.0004 on [0,1] images is 26 here). OpenCV normalizes each lobe by its own area
///   l(2l−1) instead of L², so its det is (9l/(2l−1))² ≈ 20…29 × ours: its hessianThreshold 400 ≈
///   14…20 here.
/// - [choice] the overlapping octaves each own a filter-size interval (see detect_on_integral), so a
///   blob is not reported twice by two octaves (OpenSURF and the paper do not say; OpenCV's octaves do
///   not overlap).
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/vision/integral_image.hpp"

namespace dvslam::vision {

class ThreadPool;

struct SurfOptions {
  /// Minimum det of the area-normalized box Hessian (0..255 intensity units, squared).
  double hessian_threshold{20.0};
  int octaves{4};          ///< number of octaves (1..6)
  int intervals{4};        ///< filter sizes per octave (≥ 3); NMS runs on the inner intervals − 2
  int initial_step{1};     ///< sampling step of octave 0 (px); octave o samples every initial_step·2^o
  int max_features{1000};  ///< keep at most this many (strongest, spread over the grid); 0 = all
  int grid_cols{8};        ///< spreading grid for max_features
  int grid_rows{6};
  bool upright{true};  ///< U-SURF (no orientation): the default for a ground robot
  /// [choice, on by default] Extend octave 0 down by one filter step (L = 3: the 3-pixel
  /// finite-difference Hessian) so that L = 9 (s = 1.2, the paper's finest filter) is also searched
  /// for maxima. Finer, better-localized features: with the sub-pixel descriptor it raised the KITTI
  /// stereo inlier ratio of U-SURF from 0.69/0.70 to 0.73/0.78 (seq 00/06; without it the rounded
  /// descriptor lost what the finer features gained).
  bool fine_layer{true};
  /// Descriptor layout (both 64-D, unit norm): M-SURF (default) or the paper's.
  enum class Layout { kBay, kModified };
  Layout descriptor{Layout::kModified};
  /// U-SURF only: Haar wavelets at exact sub-pixel positions and sizes (see the header comment).
  bool subpixel_descriptor{true};
  /// Re-centre the quadratic fit on the neighbouring sample up to this many times while an offset
  /// is ≥ 0.5 (0 = drop such points, as the paper).
  int interpolation_moves{0};
  /// Also compute the extended 128-D descriptor (Bay et al. 2008 §4.2, OpenCV's `extended`) into
  /// FeatureSet::extended; M-SURF layout only (ignored with kBay). The 64-D descriptors are unchanged
  /// (their values are the pairwise sums of the 128-D ones). More distinctive: on the two KITTI pairs,
  /// uncapped, the stereo inlier ratio rose from 0.787/0.789 to 0.802/0.808 (seq 00/06, detection on
  /// the image itself) with fewer, better ratio-test matches (2034/1785 → 1932/1654); with the 1.5×
  /// detection from 0.823/0.819 to 0.842/0.836. Off by default: the front-end, the tracker, the
  /// place database and FLANN use the 64-D descriptors only; match_brute_force uses the 128-D ones
  /// when both sets have them.
  bool extended{false};
  /// [choice, off by default] Drop keypoints whose interpolated response peak is wider than this (px)
  /// along its flattest direction (√ of the largest eigenvalue of −v H⁻¹ from the 3×3×3 fit, H the
  /// spatial Hessian): a localization-uncertainty test (0 = off). It keeps the well-localized points
  /// and in practice removes most of octaves ≥ 1 (their peaks are several px wide), i.e. it trades
  /// scale range for position accuracy: on the KITTI pairs (uncapped, extended, detection on the image
  /// itself) 4 px raised the stereo inlier ratio from 0.802/0.808 to 0.817/0.838 and dropped every octave-2/3 point (3741 → 3465
  /// keypoints on seq 00). Relative to the scale (width / s) it did not help.
  double max_peak_width{0.0};
  /// [choice] Detect on the image enlarged by this factor (bilinear; 1 = off), as SIFT doubles its
  /// input (Lowe 2004 §3.3): the finest box filter L = 9 then stands for s = 1.2 / factor and every
  /// octave samples 1 / factor times finer. Keypoints are reported in the input image's pixels and
  /// scales, and orientations and descriptors are computed on the input image.
  double upsample{1.5};
  int threads{1};  ///< 1 = single-threaded; > 1 owns a thread pool of that size

  /// Reads the keys above (snake_case names); throws core::ConfigError for bad values.
  static inline const core::EnumNames<Layout> kLayoutNames{{"msurf", Layout::kModified}, {"bay", Layout::kBay}};
  template <class V>
  void fields(V& v) {
    v("hessian_threshold", hessian_threshold, core::Range{0.0, 1e9});
    v("octaves", octaves, core::Range{1, 6});
    v("intervals", intervals, core::Range{3, 8});
    v("initial_step", initial_step, core::Range{1, 8});
    v("max_features", max_features, core::Range{0, 1e7});
    v("grid_cols", grid_cols, core::Range{1, 256});
    v("grid_rows", grid_rows, core::Range{1, 256});
    v("upright", upright);
    v("threads", threads, core::Range{1, 256});
    v("fine_layer", fine_layer);
    v("descriptor", descriptor, kLayoutNames);
    v("subpixel_descriptor", subpixel_descriptor);
    v("interpolation_moves", interpolation_moves, core::Range{0, 5});
    v("extended", extended);
    v("max_peak_width", max_peak_width, core::Range{0.0, 1e6});
    v("upsample", upsample, core::Range{1.0, 4.0});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
};

/// A SURF interest point.
struct Keypoint {
  float x{0}, y{0};          ///< px, image frame (pixel centres at integers)
  float scale{0};            ///< s = 1.2 L / 9 (px), L the interpolated filter size
  float orientation{0};      ///< rad in (−π, π], image axes (x right, y down); 0 for U-SURF
  float response{0};         ///< interpolated det of the normalized Hessian
  std::int8_t laplacian{1};  ///< sign of Dxx + Dyy: −1 bright blob on dark, +1 dark blob on bright
  std::uint8_t octave{0};
};

/// The extended SURF descriptor (Bay et al. 2008 §4.2): per sub-region Σdx, Σ|dx| split by the sign
/// of dy and Σdy, Σ|dy| split by the sign of dx; unit L2 norm.
using ExtendedDescriptor = std::array<float, 128>;

/// Keypoints with their descriptors (same order; descriptors have unit L2 norm).
struct FeatureSet {
  std::vector<Keypoint> keypoints;
  std::vector<core::Descriptor> descriptors;
  /// Empty unless SurfOptions::extended: the 128-D descriptors (same order), which
  /// match_brute_force uses instead of the 64-D ones when both sets have them.
  std::vector<ExtendedDescriptor> extended;
  std::size_t size() const { return keypoints.size(); }
  bool empty() const { return keypoints.empty(); }
};

/// The normalized box-filter Hessian at one pixel for filter size L (odd multiple of 3).
struct BoxHessian {
  double Dxx{0}, Dyy{0}, Dxy{0};  ///< box sums / L² (intensity units)
  double det() const { return Dxx * Dyy - 0.81 * Dxy * Dxy; }
  double trace() const { return Dxx + Dyy; }
};
/// Requires the filter to fit: (L−1)/2 ≤ x ≤ W − (L+1)/2, same for y (else all zero).
BoxHessian box_hessian(const IntegralImage& ii, int x, int y, int L);

/// The det-of-Hessian map the detector computes for one filter size L at sampling step `step`: entry
/// (r, c) equals box_hessian(ii, c·step, r·step, L).det() in float (0 where the filter does not fit);
/// cols = (W − 1)/step + 1, rows = (H − 1)/step + 1.
struct ResponseMap {
  int L{0}, step{1}, cols{0}, rows{0};
  std::vector<float> det;
  float at(int r, int c) const {
    return det[static_cast<std::size_t>(r) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(c)];
  }
};
void compute_response_map(const IntegralImage& ii, int L, int step, ResponseMap& out, ThreadPool* pool = nullptr);

/// Filter size L of interval i in octave o (paper scheme: octave o starts at the second size of
/// octave o−1, steps of 6·2^o).
int surf_filter_size(int octave, int interval);

/// Keep the `max_features` strongest keypoints spread over a cols × rows grid of the image: each cell
/// first gets up to ⌈max/cells⌉ of its strongest, the remainder goes to the strongest left over.
/// The result is sorted by decreasing response.
void select_spread(std::vector<Keypoint>& kps, int max_features, int cols, int rows, int width, int height);

/// The SURF detector/descriptor. Holds reusable buffers (and optionally a thread pool): use one object
/// per thread.
class Surf {
 public:
  explicit Surf(SurfOptions options = {});
  ~Surf();
  Surf(Surf&&) noexcept;
  Surf& operator=(Surf&&) noexcept;

  /// Detect and describe. Accepts CV_8UC1 (or CV_8UC3/CV_8UC4, converted to gray); error "bad_image"
  /// for anything else.
  core::Result<FeatureSet> detect_and_describe(const cv::Mat& image);
  /// Detect only (orientation assigned unless upright); descriptors of the result can then be
  /// computed with describe() on integral().
  core::Result<std::vector<Keypoint>> detect(const cv::Mat& image);
  /// Descriptors for keypoints on an integral image (uses each keypoint's orientation unless upright).
  void describe(const IntegralImage& ii, const std::vector<Keypoint>& kps, std::vector<core::Descriptor>& out,
                std::vector<ExtendedDescriptor>* extended = nullptr);
  /// Assign the dominant orientation to each keypoint (§7): what detect() does when !upright.
  void assign_orientations(const IntegralImage& ii, std::vector<Keypoint>& kps);

  const SurfOptions& options() const { return options_; }
  /// The integral image of the last detected image (at its own size, whatever SurfOptions::upsample).
  const IntegralImage& integral() const { return ii_; }

 private:
  struct Workspace;
  core::Status prepare(const cv::Mat& image);
  std::vector<Keypoint> detect_on_integral();

  SurfOptions options_;
  IntegralImage ii_;
  IntegralImage ii_up_;  ///< of the enlarged image (SurfOptions::upsample > 1)
  cv::Mat gray_, up_;
  std::unique_ptr<Workspace> ws_;
  std::unique_ptr<ThreadPool> pool_;
};

}  // namespace dvslam::vision
