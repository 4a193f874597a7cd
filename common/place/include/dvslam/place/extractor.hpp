#pragma once
/// Pluggable descriptor sources for training and tests: a function from an 8-bit grayscale image to
/// keypoints + 64-D float descriptors. The default is the project's SURF (common/vision, `vision::Surf`,
/// U-SURF: upright, as the stereo front-end runs it, §7), descriptor type "surf64". The phase-1
/// stand-ins remain for comparison: OpenCV's KAZE with extended = false (64-D float, unit-norm, built
/// like SURF's M-SURF: Σdx, Σdy, Σ|dx|, Σ|dy| over 4×4 sub-regions, on a nonlinear scale space) and the
/// same descriptor on AKAZE's detector. A vocabulary records its descriptor type, so a KAZE tree is
/// never mistaken for a SURF one.
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/vision/surf.hpp"

namespace dvslam::place {

struct ExtractedFeatures {
  std::vector<cv::KeyPoint> keypoints;        ///< pixel coordinates (px), size = scale (px), response
  std::vector<core::Descriptor> descriptors;  ///< unit-norm 64-D
  std::vector<std::int8_t> laplacian;         ///< per feature ±1 (SURF: sign of the Hessian trace); empty: unknown
};

/// Image (CV_8UC1) → features. Must not throw on valid 8-bit input; an empty image gives no features.
using DescriptorExtractor = std::function<ExtractedFeatures(const cv::Mat& gray)>;

struct KazeOptions {
  float threshold{0.001f};  ///< detector response threshold (OpenCV's default)
  int max_features{1000};   ///< strongest kept (0 = all)
  int octaves{4};
};

/// KAZE (extended = false, upright = true: a ground robot does not roll, like U-SURF) → 64-D float.
/// About 1 s per 752×480 frame on this machine.
DescriptorExtractor make_kaze_extractor(const KazeOptions& options = {});

/// AKAZE's detector (fast explicit diffusion) with the same upright 64-D float M-SURF descriptor
/// (cv::AKAZE::DESCRIPTOR_KAZE_UPRIGHT): 5-10× faster than KAZE, used by the tests and the benchmark.
DescriptorExtractor make_akaze_msurf_extractor(const KazeOptions& options = {});

/// Our SURF (vision::Surf) with the given options (default: U-SURF, the front-end's settings). The
/// keypoints carry the SURF scale as `size`, the response, and the octave; `laplacian` is filled.
/// A vision::Surf is created per call (it keeps per-image buffers), so the extractor is reentrant.
DescriptorExtractor make_surf_extractor(const vision::SurfOptions& options = {});

/// The default extractor name ("surf").
inline const char* default_extractor() { return "surf"; }
/// Names make_extractor accepts.
std::vector<std::string> extractor_names();

/// By name: "surf" (default; U-SURF with max_features), "kaze", "akaze". Errors: "unknown_detector".
core::Result<DescriptorExtractor> make_extractor(const std::string& name, int max_features);
/// The descriptor_type string a vocabulary trained with extractor `name` records ("kaze" → "kaze64",
/// "akaze" → "msurf64": both give M-SURF descriptors, on different detectors; "surf" → "surf64").
std::string descriptor_type_of(const std::string& extractor_name);

/// Image files (.png .jpg .jpeg .pgm .ppm .bmp .tif .tiff) under each directory (recursively) or given
/// directly, sorted by path within each argument. Errors: "io" for a path that does not exist.
core::Result<std::vector<std::string>> list_images(const std::vector<std::string>& paths);

/// A FeatureFrame of 2D features (no 3D points) from extracted features, for retrieval-only use.
core::FeatureFrame to_feature_frame(const ExtractedFeatures& f, std::uint64_t frame_index, core::TimeNs stamp_ns);

}  // namespace dvslam::place
