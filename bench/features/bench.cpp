// dvslam-bench-features detectors (dvslam-features bench): surf / usurf (ours) vs OpenCV sift / orb /
// akaze on the same real images.
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>

#include "dvslam/core/stats.hpp"
#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/surf.hpp"
#include "bench.hpp"

namespace dvslam::tools::features {
namespace fs = std::filesystem;

namespace {

struct ImageSet {
  std::string name;
  std::vector<std::string> images;                         // timed
  std::vector<std::pair<std::string, std::string>> pairs;  // rectified stereo pairs (left, right)
};

bool is_gray_png(const fs::path& p) {
  const std::string n = p.filename().string();
  return p.extension() == ".png" && n.find("color") == std::string::npos && n.find("disparity") == std::string::npos;
}

/// A readable name: the directory relative to a "data" ancestor when there is one, else its last parts.
std::string set_name(const fs::path& dir) {
  const fs::path d = fs::weakly_canonical(dir);
  std::vector<std::string> parts;
  for (const auto& p : d) parts.push_back(p.string());
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (parts[i] == "data" && i + 1 < parts.size()) {
      std::string s;
      for (std::size_t j = i + 1; j < parts.size(); ++j) s += (s.empty() ? "" : "/") + parts[j];
      return s;
    }
  return d.filename().string();
}

ImageSet scan(const std::string& dir, int max_images) {
  ImageSet set;
  set.name = set_name(dir);
  std::vector<std::string> all;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && is_gray_png(e.path())) all.push_back(e.path().string());
  std::sort(all.begin(), all.end());
  for (const auto& f : all) {
    const fs::path p(f);
    const std::string stem = p.stem().string();
    if (stem.size() > 2 && stem.substr(stem.size() - 2) == "-R") continue;  // right images: only in pairs
    if (stem == "right") continue;
    const fs::path r1 = p.parent_path() / (stem + "-R.png");
    if (fs::exists(r1)) set.pairs.emplace_back(f, r1.string());
    if (stem == "left" && fs::exists(p.parent_path() / "right.png"))
      set.pairs.emplace_back(f, (p.parent_path() / "right.png").string());
    if (static_cast<int>(set.images.size()) < max_images) set.images.push_back(f);
  }
  return set;
}

/// One detector+descriptor under test.
struct Detector {
  std::string name;
  std::function<void(const cv::Mat&, std::vector<cv::Point2f>&, vision::FeatureSet*, cv::Mat*)> run;
  bool binary{false};
};

/// Ours with the library defaults (at most 1000 keypoints, 64-D, detection on the 1.5× image), or
/// `uncapped_extended`: every keypoint above the threshold (as the SIFT baseline, which is not capped
/// either) with the 128-D descriptor (SurfOptions::extended), which the ratio-test matching then uses.
Detector make_ours(const std::string& name, bool upright, bool uncapped_extended = false) {
  vision::SurfOptions o;
  o.upright = upright;
  if (uncapped_extended) {
    o.max_features = 0;
    o.extended = true;
  }
  auto surf = std::make_shared<vision::Surf>(o);
  return {name,
          [surf](const cv::Mat& im, std::vector<cv::Point2f>& pts, vision::FeatureSet* fs, cv::Mat*) {
            auto r = surf->detect_and_describe(im);
            if (!r) throw std::runtime_error(r.error().detail);
            pts.clear();
            for (const auto& k : r->keypoints) pts.emplace_back(k.x, k.y);
            if (fs) *fs = std::move(*r);
          },
          false};
}

Detector make_cv(const std::string& name, cv::Ptr<cv::Feature2D> f, bool binary) {
  return {name,
          [f](const cv::Mat& im, std::vector<cv::Point2f>& pts, vision::FeatureSet*, cv::Mat* desc) {
            std::vector<cv::KeyPoint> kps;
            cv::Mat d;
            f->detectAndCompute(im, cv::noArray(), kps, d);
            pts.clear();
            for (const auto& k : kps) pts.push_back(k.pt);
            if (desc) *desc = d;
          },
          binary};
}

bool is_ours(const std::string& name) {
  return name == "surf" || name == "usurf" || name == "surf128" || name == "usurf128";
}

struct Inliers {
  std::size_t matches{0}, inliers{0};
};

/// Ratio-test matches left → right that lie within 1 px of the same row with positive disparity.
void count_inliers(const std::vector<cv::Point2f>& pl, const std::vector<cv::Point2f>& pr,
                   const std::vector<std::pair<int, int>>& m, Inliers& acc) {
  for (const auto& [a, b] : m) {
    ++acc.matches;
    const cv::Point2f& l = pl[static_cast<std::size_t>(a)];
    const cv::Point2f& r = pr[static_cast<std::size_t>(b)];
    if (std::fabs(l.y - r.y) <= 1.0f && l.x - r.x > 0.0f) ++acc.inliers;
  }
}

std::vector<Detector> make_detectors() {
  std::vector<Detector> dets;
  dets.push_back(make_ours("surf", false));
  dets.push_back(make_ours("usurf", true));
  dets.push_back(make_ours("surf128", false, true));
  dets.push_back(make_ours("usurf128", true, true));
  dets.push_back(make_cv("sift", cv::SIFT::create(), false));
  dets.push_back(make_cv("orb", cv::ORB::create(), true));
  dets.push_back(make_cv("akaze", cv::AKAZE::create(), true));
  return dets;
}

std::vector<cv::Mat> read_images(const ImageSet& set) {
  std::vector<cv::Mat> images;
  for (const auto& f : set.images) {
    cv::Mat im = cv::imread(f, cv::IMREAD_GRAYSCALE);
    if (im.empty()) throw std::runtime_error("cannot read " + f);
    images.push_back(im);
  }
  return images;
}

/// The detector's row: median wall and CPU time and keypoints over the images (`repeats` timed runs
/// each, after a warm-up).
nlohmann::json time_detector(const Detector& det, const ImageSet& set, const std::vector<cv::Mat>& images,
                             int repeats) {
  std::vector<double> times, cpu, counts;
  std::vector<cv::Point2f> pts;
  for (const auto& im : images) {
    det.run(im, pts, nullptr, nullptr);  // warm-up (allocations, lazy initialization)
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      det.run(im, pts, nullptr, nullptr);
      cpu.push_back(thread_cpu_ms() - c0);
      times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    counts.push_back(static_cast<double>(pts.size()));
  }
  nlohmann::json row;
  row["detector"] = det.name;
  row["image_set"] = set.name;
  row["ms_median"] = core::median(times);
  row["cpu_ms_median"] = core::median(cpu);
  row["keypoints"] = core::median(counts);
  row["images"] = images.size();
  row["width"] = images.front().cols;
  row["height"] = images.front().rows;
  row["threads"] = 1;
  return row;
}

// Stereo inlier ratio on the set's rectified pairs.
void add_stereo_inliers(const Detector& det, const ImageSet& set, double ratio, nlohmann::json& row) {
  if (set.pairs.empty()) {
    row["stereo_inlier_ratio"] = nullptr;
    return;
  }
  Inliers acc, acc_nosign;
  for (const auto& [lf, rf] : set.pairs) {
    const cv::Mat L = cv::imread(lf, cv::IMREAD_GRAYSCALE), R = cv::imread(rf, cv::IMREAD_GRAYSCALE);
    std::vector<cv::Point2f> pl, pr;
    vision::FeatureSet fl, fr;
    cv::Mat dl, dr;
    det.run(L, pl, &fl, &dl);
    det.run(R, pr, &fr, &dr);
    std::vector<std::pair<int, int>> m;
    if (is_ours(det.name)) {
      // SURF matching as specified: L2 + ratio + Laplacian-sign rejection (also reported without the sign test).
      vision::MatchOptions mo;
      mo.ratio = ratio;
      for (const auto& x : vision::match_brute_force(fl, fr, mo)) m.emplace_back(x.query, x.train);
      count_inliers(pl, pr, m, acc);
      m.clear();
      mo.check_laplacian = false;
      for (const auto& x : vision::match_brute_force(fl, fr, mo)) m.emplace_back(x.query, x.train);
      count_inliers(pl, pr, m, acc_nosign);
    } else if (!dl.empty() && !dr.empty()) {
      cv::BFMatcher bf(det.binary ? cv::NORM_HAMMING : cv::NORM_L2);
      std::vector<std::vector<cv::DMatch>> knn;
      bf.knnMatch(dl, dr, knn, 2);
      for (const auto& k : knn)
        if (k.size() == 2 && k[0].distance < ratio * k[1].distance)
          m.emplace_back(k[0].queryIdx, k[0].trainIdx);
      count_inliers(pl, pr, m, acc);
    }
  }
  row["stereo_pairs"] = set.pairs.size();
  row["stereo_matches"] = acc.matches;
  row["stereo_inlier_ratio"] =
      acc.matches ? static_cast<double>(acc.inliers) / static_cast<double>(acc.matches) : 0.0;
  if (is_ours(det.name))
    row["stereo_inlier_ratio_without_sign_test"] =
        acc_nosign.matches ? static_cast<double>(acc_nosign.inliers) / static_cast<double>(acc_nosign.matches)
                           : 0.0;
}

/// Every detector on one image set, appended to `out`.
void bench_set(const std::vector<Detector>& dets, const ImageSet& set, const BenchArgs& a, nlohmann::json& out) {
  const std::vector<cv::Mat> images = read_images(set);
  std::map<std::string, double> ms_of;
  std::vector<nlohmann::json> rows;
  for (const auto& det : dets) {
    std::cerr << "[features] " << set.name << ": " << det.name << " on " << images.size() << " images x " << a.repeats
              << " ...\n";
    nlohmann::json row = time_detector(det, set, images, a.repeats);
    ms_of[det.name] = row["ms_median"].get<double>();
    ms_of[det.name + ":cpu"] = row["cpu_ms_median"].get<double>();
    add_stereo_inliers(det, set, a.ratio, row);
    rows.push_back(row);
  }
  // Ratios against the baseline measured in the same run.
  for (auto& row : rows) {
    const double sift = ms_of.count("sift") ? ms_of["sift"] : 0.0;
    row["speedup_vs_sift"] = sift > 0 ? sift / row["ms_median"].get<double>() : 0.0;
    const double sift_cpu = ms_of.count("sift:cpu") ? ms_of["sift:cpu"] : 0.0;
    row["cpu_speedup_vs_sift"] = sift_cpu > 0 ? sift_cpu / row["cpu_ms_median"].get<double>() : 0.0;
    out.push_back(row);
    std::cerr << "[features]   " << row.dump() << "\n";
  }
  // SURF's stereo inlier ratio relative to SIFT's.
  if (!set.pairs.empty()) {
    double sift_ratio = 0;
    for (const auto& row : out)
      if (row["image_set"] == set.name && row["detector"] == "sift")
        sift_ratio = row["stereo_inlier_ratio"].get<double>();
    for (auto& row : out)
      if (row["image_set"] == set.name && sift_ratio > 0)
        row["stereo_inlier_ratio_vs_sift"] = row["stereo_inlier_ratio"].get<double>() / sift_ratio;
  }
}

}  // namespace

int run_bench(const BenchArgs& a) {
  const std::vector<Detector> dets = make_detectors();
  nlohmann::json out = nlohmann::json::array();
  for (const auto& dir : a.image_dirs) {
    const ImageSet set = scan(dir, a.max_images);
    if (set.images.empty()) {
      std::cerr << "[features] " << dir << ": no grayscale .png images, skipped\n";
      continue;
    }
    bench_set(dets, set, a, out);
  }
  const fs::path p(a.out);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  std::ofstream o(a.out);
  if (!o) throw std::runtime_error("cannot write " + a.out);
  o << out.dump(2) << "\n";
  std::cerr << "[features] wrote " << a.out << "\n";
  return 0;
}

}  // namespace dvslam::tools::features
