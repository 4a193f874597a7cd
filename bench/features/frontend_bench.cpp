// dvslam-bench-features frontend (dvslam-features frontend): per-frame cost of the whole stereo
// front-end on one core.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/frontend.hpp"
#include "bench.hpp"

namespace dvslam::tools::features {
namespace fs = std::filesystem;

namespace {

struct Source {
  std::string name;
  vision::StereoCalibration calib;
  std::vector<std::pair<cv::Mat, cv::Mat>> frames;  // cycled if fewer than requested
  std::vector<core::Isometry3> T_prev_curr;          // per frame (rendered worlds), else identity
  bool predicted{false};  ///< KITTI: the front-end's own motion prior (process_predicted), no odometry
  core::TimeNs period_ns{50'000'000};
};

/// Scale a rectified pair to the target height, centre-crop the width around the principal point, and
/// adjust the intrinsics the same way (the baseline is unchanged).
void resize_crop(Source& s, int W, int H) {
  auto& c = s.calib;
  if (!c.rectified) throw std::runtime_error("--size needs an already rectified pair (KITTI)");
  const double k = static_cast<double>(H) / c.left.height;
  const int scaled_w = static_cast<int>(std::lround(c.left.width * k));
  if (scaled_w < W) throw std::runtime_error("--size: the scaled image is narrower than the requested width");
  const int x0 = std::clamp(static_cast<int>(std::lround(c.left.cx * k - W / 2.0)), 0, scaled_w - W);
  for (auto& [l, r] : s.frames) {
    cv::Mat a, b;
    cv::resize(l, a, cv::Size(scaled_w, H), 0, 0, cv::INTER_LINEAR);
    cv::resize(r, b, cv::Size(scaled_w, H), 0, 0, cv::INTER_LINEAR);
    l = a(cv::Rect(x0, 0, W, H)).clone();
    r = b(cv::Rect(x0, 0, W, H)).clone();
  }
  for (auto* cam : {&c.left, &c.right}) {
    cam->fx *= k;
    cam->fy *= k;
    cam->cx = cam->cx * k - x0;
    cam->cy *= k;
    cam->width = W;
    cam->height = H;
  }
  s.name += " resized+cropped to " + std::to_string(W) + "x" + std::to_string(H);
}

nlohmann::json run(const Source& s, const vision::StereoFrontendOptions& opts, int frames) {
  vision::StereoFrontend fe(opts, s.calib);
  std::vector<double> total, cpu, rect, extract, stereo, tracking, nfeat, npts, ncont;
  const int warmup = 2;
  for (int k = 0; k < frames + warmup; ++k) {
    const auto& [l, r] = s.frames[static_cast<std::size_t>(k) % s.frames.size()];
    const double c0 = thread_cpu_ms();
    const std::size_t i = static_cast<std::size_t>(k) % s.frames.size();
    const core::Isometry3 T = i < s.T_prev_curr.size() && i > 0 ? s.T_prev_curr[i] : core::Isometry3::Identity();
    if (i == 0 && k > 0) fe.reset();  // cycling restarts the sequence
    const core::TimeNs stamp = static_cast<core::TimeNs>(k) * s.period_ns;
    auto f = s.predicted ? fe.process_predicted(l, r, stamp) : fe.process(l, r, stamp, T);
    const double cpu_ms = thread_cpu_ms() - c0;
    if (!f) throw std::runtime_error(f.error().kind + ": " + f.error().detail);
    if (k < warmup) continue;
    const auto& t = fe.last_timings();
    total.push_back(t.total_ms);
    cpu.push_back(cpu_ms);
    rect.push_back(t.rectify_ms);
    extract.push_back(t.extract_ms);
    stereo.push_back(t.stereo_ms);
    tracking.push_back(t.tracking_ms);
    std::size_t p = 0, c = 0;
    for (const auto& x : f->features) {
      p += x.has_point;
      c += x.track_length > 1;
    }
    nfeat.push_back(static_cast<double>(f->features.size()));
    npts.push_back(static_cast<double>(p));
    ncont.push_back(static_cast<double>(c));
  }
  nlohmann::json j;
  j["input"] = s.name;
  j["width"] = s.frames.front().first.cols;
  j["height"] = s.frames.front().first.rows;
  j["distinct_frames"] = s.frames.size();
  j["frames"] = frames;
  j["threads"] = opts.surf.threads;
  j["ms_median"] = core::median(total);
  j["ms_p90"] = core::percentile(total, 0.9);
  j["cpu_ms_median"] = core::median(cpu);  // thread CPU time of process(): one core's work
  j["cpu_ms_p90"] = core::percentile(cpu, 0.9);
  j["ms_median_by_stage"] = {{"rectify", core::median(rect)},
                             {"extract_both", core::median(extract)},
                             {"stereo_and_triangulation", core::median(stereo)},
                             {"tracking", core::median(tracking)}};
  j["ms_median_without_rectify"] = core::median(total) - core::median(rect);
  j["features_median"] = core::median(nfeat);
  j["stereo_points_median"] = core::median(npts);
  j["tracked_median"] = core::median(ncont);
  // Baseline in the same run: OpenCV SIFT (detect + describe) on both images of the same frames.
  cv::setNumThreads(0);
  auto sift = cv::SIFT::create();
  std::vector<double> sift_ms;
  for (std::size_t k = 0; k < s.frames.size() && k < 20; ++k) {
    std::vector<cv::KeyPoint> kp;
    cv::Mat d;
    const double c0 = thread_cpu_ms();
    sift->detectAndCompute(s.frames[k].first, cv::noArray(), kp, d);
    sift->detectAndCompute(s.frames[k].second, cv::noArray(), kp, d);
    sift_ms.push_back(thread_cpu_ms() - c0);
  }
  j["sift_both_images_cpu_ms_median"] = core::median(sift_ms);
  j["cpu_ratio_vs_sift_both_images"] = core::median(cpu) / core::median(sift_ms);
  return j;
}

}  // namespace

int run_frontend(const FrontendArgs& a) {
  vision::StereoFrontendOptions opts;
  if (!a.config.empty()) opts = vision::StereoFrontendOptions::from_file(a.config);
  nlohmann::json out = nlohmann::json::array();
  if (!a.left.empty()) {
    Source s;
    auto c = datasets::load_stereo_calibration(a.calib);
    if (!c) throw std::runtime_error(c.error().detail);
    s.calib = *c;
    s.name = fs::path(a.left).filename().string() + " + " + fs::path(a.right).filename().string();
    cv::Mat l = cv::imread(a.left, cv::IMREAD_GRAYSCALE), r = cv::imread(a.right, cv::IMREAD_GRAYSCALE);
    if (l.empty() || r.empty()) throw std::runtime_error("cannot read the pair");
    s.frames.emplace_back(l, r);
    if (!a.size.empty()) {
      int W = 0, H = 0;
      if (std::sscanf(a.size.c_str(), "%dx%d", &W, &H) != 2 || W <= 0 || H <= 0)
        throw std::runtime_error("--size must be WxH, e.g. 640x480");
      resize_crop(s, W, H);
    }
    std::cerr << "[features] front-end on " << s.name << ", " << a.frames << " frames ...\n";
    out.push_back(run(s, opts, a.frames));
    std::cerr << "[features]   " << out.back().dump() << "\n";
  }
  if (!a.euroc.empty()) {
    Source s;
    auto c = datasets::read_euroc_stereo(a.euroc);
    if (!c) throw std::runtime_error(c.error().detail);
    s.calib = *c;
    s.name =
        "EuRoC " + fs::path(a.euroc).parent_path().filename().string() + " stereo sequence (raw, rectified per frame)";
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(a.euroc + "/cam0/data"))
      if (e.path().extension() == ".png") files.push_back(e.path().filename().string());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      if (static_cast<int>(s.frames.size()) >= a.frames) break;
      cv::Mat l = cv::imread(a.euroc + "/cam0/data/" + f, cv::IMREAD_GRAYSCALE),
              r = cv::imread(a.euroc + "/cam1/data/" + f, cv::IMREAD_GRAYSCALE);
      if (l.empty() || r.empty()) continue;
      s.frames.emplace_back(l, r);
    }
    if (s.frames.empty()) throw std::runtime_error("no EuRoC stereo frames under " + a.euroc);
    std::cerr << "[features] front-end on " << s.name << ", " << a.frames << " frames ...\n";
    out.push_back(run(s, opts, a.frames));
    std::cerr << "[features]   " << out.back().dump() << "\n";
  }
  if (!a.world.empty()) {
    // Consecutive frames of a rendered world (already rectified), with the true motion between them.
    auto world = sim::World::load(a.world);
    sim::StereoRenderer ren(world);
    Source s;
    const auto& rig = world->rig();
    s.calib.left = rig.left;
    s.calib.right = rig.left;
    s.calib.T_R_L.translation() = Eigen::Vector3d(-rig.baseline, 0, 0);
    s.calib.T_B_L = rig.T_B_C;
    s.calib.rectified = true;
    s.name = "world " + world->name() + " rendered";
    const double dt = 1.0 / world->camera_rate_hz();
    core::Isometry3 T_W_B_prev = core::Isometry3::Identity();
    for (int k = 0; k < a.frames; ++k) {
      const auto f = ren.render(core::from_seconds(a.world_start_s + k * dt));
      s.frames.emplace_back(f.left, f.right);
      s.T_prev_curr.push_back(k == 0 ? core::Isometry3::Identity() : core::Isometry3(T_W_B_prev.inverse() * f.T_W_B));
      T_W_B_prev = f.T_W_B;
    }
    std::cerr << "[features] front-end on " << s.name << ", " << a.frames << " frames ...\n";
    out.push_back(run(s, opts, a.frames));
    std::cerr << "[features]   " << out.back().dump() << "\n";
  }
  for (const auto& dir : a.kitti) {
    // A real sequence at its full size, tracked without odometry (the KITTI runs' front-end path).
    auto seq = datasets::KittiSequence::open(dir);
    if (!seq) throw std::runtime_error(seq.error().detail);
    Source s;
    s.calib.left = s.calib.right = seq->calib().camera;
    s.calib.T_R_L.translation() = Eigen::Vector3d(-seq->calib().baseline, 0, 0);
    s.calib.T_B_L.linear() = core::R_B_C_forward();
    s.calib.rectified = true;
    s.predicted = true;
    s.period_ns = 100'000'000;
    s.name = "KITTI " + fs::path(dir).filename().string() + " (" + seq->layout() + " layout), consecutive pairs, own motion prior";
    for (std::size_t i = 0; i < seq->size() && static_cast<int>(s.frames.size()) < a.frames + 2; ++i) {
      auto pair = seq->load_stereo(i);
      if (pair) s.frames.emplace_back(pair->first, pair->second);
    }
    if (s.frames.empty()) throw std::runtime_error("no stereo pair in " + dir);
    std::cerr << "[features] front-end on " << s.name << ", " << a.frames << " frames ...\n";
    out.push_back(run(s, opts, a.frames));
    std::cerr << "[features]   " << out.back().dump() << "\n";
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
