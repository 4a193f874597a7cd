#include "dvslam/place/extractor.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>

namespace dvslam::place {

namespace {

ExtractedFeatures run(const cv::Ptr<cv::Feature2D>& kaze, const cv::Mat& gray, const KazeOptions& options) {
  ExtractedFeatures out;
  std::vector<cv::KeyPoint> kps;
  kaze->detect(gray, kps);
  if (options.max_features > 0 && static_cast<int>(kps.size()) > options.max_features) {
    std::stable_sort(kps.begin(), kps.end(),
                     [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    kps.resize(static_cast<std::size_t>(options.max_features));
  }
  cv::Mat desc;
  kaze->compute(gray, kps, desc);
  if (desc.empty() || desc.cols != 64 || desc.type() != CV_32F) return out;
  for (int r = 0; r < desc.rows; ++r) {
    core::Descriptor d;
    const float* p = desc.ptr<float>(r);
    double n2 = 0;
    for (int i = 0; i < 64; ++i) n2 += static_cast<double>(p[i]) * p[i];
    if (!(n2 > 0) || !std::isfinite(n2)) continue;
    const float inv = static_cast<float>(1.0 / std::sqrt(n2));
    for (int i = 0; i < 64; ++i) d[static_cast<std::size_t>(i)] = p[i] * inv;
    out.keypoints.push_back(kps[static_cast<std::size_t>(r)]);
    out.descriptors.push_back(d);
  }
  return out;
}

}  // namespace

DescriptorExtractor make_kaze_extractor(const KazeOptions& options) {
  return [options](const cv::Mat& gray) {
    if (gray.empty() || gray.type() != CV_8UC1) return ExtractedFeatures{};
    // Created per call: the detector keeps per-image state, and this keeps the extractor reentrant.
    return run(cv::KAZE::create(/*extended=*/false, /*upright=*/true, options.threshold, options.octaves), gray,
               options);
  };
}

DescriptorExtractor make_akaze_msurf_extractor(const KazeOptions& options) {
  return [options](const cv::Mat& gray) {
    if (gray.empty() || gray.type() != CV_8UC1) return ExtractedFeatures{};
    return run(cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_KAZE_UPRIGHT, 0, 3, options.threshold, options.octaves), gray,
               options);
  };
}

DescriptorExtractor make_surf_extractor(const vision::SurfOptions& options) {
  return [options](const cv::Mat& gray) {
    ExtractedFeatures out;
    if (gray.empty() || gray.type() != CV_8UC1) return out;
    vision::SurfOptions o = options;
    o.threads = 1;  // a tool that wants parallelism runs one extractor per thread
    vision::Surf surf(o);
    auto r = surf.detect_and_describe(gray);
    if (!r) return out;
    out.keypoints.reserve(r->size());
    out.descriptors.reserve(r->size());
    out.laplacian.reserve(r->size());
    for (std::size_t i = 0; i < r->size(); ++i) {
      const vision::Keypoint& k = r->keypoints[i];
      const core::Descriptor& d = r->descriptors[i];
      if (!std::all_of(d.begin(), d.end(), [](float x) { return std::isfinite(x); })) continue;
      out.keypoints.emplace_back(cv::Point2f(k.x, k.y), k.scale, k.orientation, k.response, k.octave);
      out.descriptors.push_back(d);
      out.laplacian.push_back(k.laplacian);
    }
    return out;
  };
}

std::vector<std::string> extractor_names() { return {"surf", "kaze", "akaze"}; }

core::Result<DescriptorExtractor> make_extractor(const std::string& name, int max_features) {
  if (name == "surf") {
    vision::SurfOptions o;
    o.max_features = max_features;
    o.upsample = 1.0;  // the place database was validated on detection at the image's own size
    return make_surf_extractor(o);
  }
  if (name == "kaze") {
    KazeOptions o;
    o.max_features = max_features;
    return make_kaze_extractor(o);
  }
  if (name == "akaze") {
    KazeOptions o;
    o.max_features = max_features;
    return make_akaze_msurf_extractor(o);
  }
  return core::make_error("unknown_detector", "unknown detector '" + name + "' (available: surf, kaze, akaze)");
}

std::string descriptor_type_of(const std::string& extractor_name) {
  if (extractor_name == "akaze") return "msurf64";
  return extractor_name + "64";
}

core::Result<std::vector<std::string>> list_images(const std::vector<std::string>& paths) {
  namespace fs = std::filesystem;
  auto is_image = [](const fs::path& p) {
    std::string e = p.extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".pgm" || e == ".ppm" || e == ".bmp" || e == ".tif" ||
           e == ".tiff";
  };
  std::vector<std::string> out;
  for (const auto& p : paths) {
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) {
      out.push_back(p);
      continue;
    }
    if (!fs::is_directory(p, ec)) return core::make_error("io", "no such file or directory: '" + p + "'");
    std::vector<std::string> here;
    for (auto it = fs::recursive_directory_iterator(p, fs::directory_options::skip_permission_denied, ec);
         it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (ec) break;
      if (it->is_regular_file(ec) && is_image(it->path())) here.push_back(it->path().string());
    }
    std::sort(here.begin(), here.end());
    out.insert(out.end(), here.begin(), here.end());
  }
  return out;
}

core::FeatureFrame to_feature_frame(const ExtractedFeatures& f, std::uint64_t frame_index, core::TimeNs stamp_ns) {
  core::FeatureFrame fr;
  fr.header.stamp_ns = stamp_ns;
  fr.header.frame_id = "base_link";
  fr.frame_index = frame_index;
  for (std::size_t i = 0; i < f.descriptors.size(); ++i) {
    core::Feature x;
    x.u = f.keypoints[i].pt.x;
    x.v = f.keypoints[i].pt.y;
    x.scale = f.keypoints[i].size;
    x.response = f.keypoints[i].response;
    x.laplacian = f.laplacian.size() == f.descriptors.size() ? f.laplacian[i] : 0;  // KAZE gives no sign
    x.descriptor = f.descriptors[i];
    x.track_id = frame_index * 100000 + i;
    fr.features.push_back(x);
  }
  return fr;
}

}  // namespace dvslam::place
