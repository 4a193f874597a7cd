// dvslam-world: synthetic stereo worlds with ground truth (issue #5).
//
//   dvslam-world list
//   dvslam-world show    --world NAME
//   dvslam-world preview --world NAME --out FILE.png
//   dvslam-world frame   --world NAME --t 12.5 --out PREFIX [--depth] [--noise 2] [--blur 0.01]
//   dvslam-world render  --world NAME --seconds S --out DIR --format euroc|kitti [--rate HZ] ...
//   dvslam-world bench   [--world NAME] [--frames N] [--json FILE]
//
// NAME is a built-in world (office_loop, twin_loops) or a path to a YAML world description.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/log.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/euroc.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/datasets/odometry_csv.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/preview.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/world.hpp"

namespace fs = std::filesystem;
using namespace dvslam;
using json = nlohmann::json;

namespace {

struct WorldArgs {
  std::string world{sim::World::default_name()};
  bool no_moving_objects{false};
  std::int64_t seed{-1};
  int laps{0};

  void add(CLI::App* app) {
    app->add_option("--world,-w", world, "built-in world name or YAML file")->capture_default_str();
    app->add_flag("--no-moving-objects", no_moving_objects, "disable the world's moving objects");
    app->add_option("--seed", seed, "override the world's seed (textures, posters)");
    app->add_option("--laps", laps, "override the number of laps of the trajectory")->check(CLI::NonNegativeNumber);
  }
  std::shared_ptr<const sim::World> load(double rate_hz = 0) const {
    sim::WorldOverrides ov;
    if (no_moving_objects) ov.moving_objects = false;
    if (seed >= 0) ov.seed = static_cast<std::uint64_t>(seed);
    if (laps > 0) ov.laps = laps;
    if (rate_hz > 0) ov.camera_rate_hz = rate_hz;
    return sim::World::load(world, ov);
  }
};

/// CPU time of the calling thread (ms): unlike wall time, not inflated while other processes hold
/// the core (cache and SMT contention still show).
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

json stats_json(const std::vector<double>& v) {
  return {{"median", core::median(v)}, {"p99", core::percentile(v, 0.99)}, {"mean", core::mean(v)},
          {"min", *std::min_element(v.begin(), v.end())}, {"samples", v.size()}};
}

cv::Mat depth_mm(const cv::Mat& depth) {
  cv::Mat out(depth.size(), CV_16UC1);
  for (int y = 0; y < depth.rows; ++y) {
    const float* d = depth.ptr<float>(y);
    auto* o = out.ptr<std::uint16_t>(y);
    for (int x = 0; x < depth.cols; ++x) o[x] = static_cast<std::uint16_t>(std::clamp(std::lround(d[x] * 1000.0), 0L, 65535L));
  }
  return out;
}

json rig_json(const sim::World& w) {
  const auto& r = w.rig();
  const core::Isometry3& T = r.T_B_C;
  std::vector<double> m(T.matrix().data(), T.matrix().data() + 16);
  json Tj = json::array();
  for (int i = 0; i < 4; ++i) Tj.push_back({T(i, 0), T(i, 1), T(i, 2), T(i, 3)});
  return {{"width", r.left.width}, {"height", r.left.height}, {"fx", r.left.fx}, {"fy", r.left.fy}, {"cx", r.left.cx},
          {"cy", r.left.cy}, {"baseline", r.baseline}, {"T_B_C", Tj}, {"rate_hz", w.camera_rate_hz()}};
}

// ---------------------------------------------------------------------------------------------

int cmd_list() {
  for (const auto& n : sim::World::builtin_names()) {
    const auto yaml = sim::World::builtin_yaml(n);
    std::string desc;
    for (std::size_t p = yaml->find("description:"); p != std::string::npos;) {
      const std::size_t e = yaml->find('\n', p);
      desc = yaml->substr(p + 12, e - p - 12);
      break;
    }
    std::printf("%-14s%s%s\n", n.c_str(), desc.c_str(), n == sim::World::default_name() ? "  [default]" : "");
  }
  return 0;
}

int cmd_show(const WorldArgs& wa) {
  if (auto y = sim::World::builtin_yaml(wa.world)) {
    std::cout << *y;
    return 0;
  }
  const auto world = wa.load();
  std::cout << world->yaml_text();
  return 0;
}

int cmd_preview(const WorldArgs& wa, const std::string& out, double scale) {
  const auto world = wa.load();
  sim::PreviewOptions po;
  po.pixels_per_metre = scale;
  const cv::Mat img = sim::render_preview(*world, po);
  if (!cv::imwrite(out, img)) {
    std::fprintf(stderr, "dvslam-world: cannot write %s\n", out.c_str());
    return 1;
  }
  std::fprintf(stderr, "dvslam-world: wrote %s (%dx%d): %zu posters, %zu landmarks, route %.1f m per lap, clearance %.2f m\n",
               out.c_str(), img.cols, img.rows, world->posters().size(), world->landmarks().size(), world->trajectory().lap_length(),
               world->trajectory_clearance());
  return 0;
}

int cmd_frame(const WorldArgs& wa, double t, const std::string& prefix, bool depth, double noise, double blur) {
  const auto world = wa.load();
  sim::StereoRenderer renderer(world);
  sim::RenderOptions o;
  o.depth = depth;
  o.object_ids = true;
  o.noise_sigma = noise;
  o.exposure_s = blur;
  const auto t0 = std::chrono::steady_clock::now();
  const sim::StereoFrame f = renderer.render(core::from_seconds(t), o);
  const double ms = ms_since(t0);
  bool ok = cv::imwrite(prefix + "_left.png", f.left) && cv::imwrite(prefix + "_right.png", f.right);
  if (depth) ok = ok && cv::imwrite(prefix + "_depth_mm.png", depth_mm(f.depth_left));
  if (!ok) {
    std::fprintf(stderr, "dvslam-world: cannot write %s_*.png\n", prefix.c_str());
    return 1;
  }
  int object_px = cv::countNonZero(f.objects_left);
  std::fprintf(stderr, "dvslam-world: t=%.3f s pose (%.3f, %.3f, %.3f) rendered in %.1f ms; %d moving-object pixels; wrote %s_*.png\n", t,
               f.pose.x, f.pose.y, f.pose.theta, ms, object_px, prefix.c_str());
  return 0;
}

struct RenderArgs {
  std::string out;
  std::string format{"euroc"};
  double seconds{0};
  double start{0};
  double rate{0};
  double odom_rate{0};
  double noise{0};
  double blur{0};
  bool depth{false};
  bool object_ids{false};
  bool odom_noise_free{false};
  bool quiet{false};
};

/// render's sequence writer: EuRoC or KITTI (--format).
struct SequenceWriter {
  std::optional<datasets::EurocWriter> euroc;
  std::optional<datasets::KittiWriter> kitti;
};

/// Creates the writer of ra.format in ra.out; false (after the message) when it cannot.
bool open_writer(const sim::World& world, const RenderArgs& ra, double rate, SequenceWriter& out) {
  const auto& rig = world.rig();
  if (ra.format == "euroc") {
    datasets::EurocCamera c0, c1;
    c0.name = "cam0";
    c1.name = "cam1";
    c0.camera = c1.camera = rig.left;
    c0.rate_hz = c1.rate_hz = rate;
    c0.T_B_S = rig.T_B_C;
    c1.T_B_S = world.T_B_C_right();
    c0.comment = "dvslam synthetic left camera (world " + world.name() + ")";
    c1.comment = "dvslam synthetic right camera (world " + world.name() + ")";
    auto w = datasets::EurocWriter::create(ra.out, c0, c1);
    if (!w) {
      std::fprintf(stderr, "dvslam-world: %s\n", w.error().detail.c_str());
      return false;
    }
    out.euroc.emplace(std::move(*w));
  } else {
    auto w = datasets::KittiWriter::create(ra.out, rig);
    if (!w) {
      std::fprintf(stderr, "dvslam-world: %s\n", w.error().detail.c_str());
      return false;
    }
    out.kitti.emplace(std::move(*w));
  }
  return true;
}

/// Frame `i` with its depth and object-id maps when asked.
core::Status write_frame(SequenceWriter& out, const sim::StereoFrame& f, std::size_t i, const RenderArgs& ra) {
  core::Status st = core::Ok{};
  if (out.euroc) {
    st = out.euroc->add_stereo(f.t_ns, f.left, f.right);
    if (st && ra.depth) st = out.euroc->add_extra("depth0", f.t_ns, depth_mm(f.depth_left));
    if (st && ra.object_ids) st = out.euroc->add_extra("objects0", f.t_ns, f.objects_left);
  } else {
    st = out.kitti->add_stereo(f.t_ns, f.left, f.right, f.T_W_CL);
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.png", i);
    if (st && ra.depth) {
      fs::create_directories(fs::path(ra.out) / "depth_0");
      if (!cv::imwrite((fs::path(ra.out) / "depth_0" / name).string(), depth_mm(f.depth_left))) st = core::make_error("io", "depth");
    }
    if (st && ra.object_ids) {
      fs::create_directories(fs::path(ra.out) / "objects_0");
      if (!cv::imwrite((fs::path(ra.out) / "objects_0" / name).string(), f.objects_left)) st = core::make_error("io", "objects");
    }
  }
  return st;
}

/// Renders and writes a frame per stamp; `times_ms` receives the render times. False (after the
/// message) on a write error.
bool render_frames(sim::StereoRenderer& renderer, const sim::RenderOptions& o, const std::vector<core::TimeNs>& stamps,
                   const RenderArgs& ra, SequenceWriter& out, std::vector<double>& times_ms) {
  std::size_t next_report = 0;
  for (std::size_t i = 0; i < stamps.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const sim::StereoFrame f = renderer.render(stamps[i], o);
    times_ms.push_back(ms_since(t0));
    const core::Status st = write_frame(out, f, i, ra);
    if (!st) {
      std::fprintf(stderr, "dvslam-world: %s\n", st.error().detail.c_str());
      return false;
    }
    if (!ra.quiet && (i >= next_report || i + 1 == stamps.size())) {
      std::fprintf(stderr, "dvslam-world: frame %zu/%zu t=%.1f s (%.1f ms/frame)\n", i + 1, stamps.size(), core::to_seconds(stamps[i]),
                   core::mean(times_ms));
      next_report = i + std::max<std::size_t>(1, stamps.size() / 10);
    }
  }
  return true;
}

/// The odometry of a rendered sequence and the ground truth at every odometry and image stamp.
struct SequenceTruth {
  sim::OdometryOptions oo;
  std::size_t samples{0};
  std::vector<datasets::OdometryRecord> odom;
  std::vector<datasets::Pose2Record> gt2;
  std::vector<datasets::EurocGroundTruth> gt3;
};

SequenceTruth simulate_truth(const sim::World& world, const RenderArgs& ra, const std::vector<core::TimeNs>& stamps,
                             core::TimeNs t_begin, core::TimeNs t_end) {
  const sim::Trajectory& traj = world.trajectory();
  SequenceTruth truth;
  // Odometry and ground truth at every odometry and image stamp.
  sim::OdometryOptions& oo = truth.oo;
  oo = world.odometry_options();
  if (ra.odom_rate > 0) oo.rate_hz = ra.odom_rate;
  if (ra.odom_noise_free) oo = sim::OdometryOptions::noise_free(oo.rate_hz);
  sim::OdometrySimulator odo(traj, oo, t_begin, t_end);
  const auto samples = odo.generate_all();
  truth.samples = samples.size();
  std::set<core::TimeNs> gt_stamps(stamps.begin(), stamps.end());
  for (const auto& s : samples) {
    truth.odom.push_back({s.t_ns, s.v, s.w});
    gt_stamps.insert(s.t_ns);
  }
  for (core::TimeNs t : gt_stamps) {
    const sim::TrajectoryState st = traj.state(t);
    truth.gt2.push_back({t, st.pose, st.v, st.w});
    datasets::EurocGroundTruth g;
    g.t_ns = t;
    g.T_W_B = core::to_isometry(st.pose);
    g.v_W = Eigen::Vector3d(st.v * std::cos(st.pose.theta), st.v * std::sin(st.pose.theta), 0.0);
    truth.gt3.push_back(g);
  }
  return truth;
}

/// odometry.csv, groundtruth.csv, then the writer's own files.
core::Status write_truth(SequenceWriter& out, const RenderArgs& ra, const SequenceTruth& truth) {
  core::Status st = datasets::write_odometry_csv((fs::path(ra.out) / "odometry.csv").string(), truth.odom);
  if (st) st = datasets::write_pose2_csv((fs::path(ra.out) / "groundtruth.csv").string(), truth.gt2);
  if (st) st = out.euroc ? out.euroc->finish(truth.gt3) : out.kitti->finish();
  return st;
}

/// A rendered sequence's stamps: the first and last ones and every frame's.
struct SequenceSpan {
  core::TimeNs t_begin{0}, t_end{0};
  std::vector<core::TimeNs> stamps;
};

/// render.json: what was rendered, with which camera and odometry, and the render times.
json render_meta(const sim::World& world, const RenderArgs& ra, const SequenceSpan& span, const SequenceTruth& truth,
                 const std::vector<double>& times_ms, std::chrono::steady_clock::time_point t_all,
                 const SequenceWriter& out) {
  const sim::OdometryOptions& oo = truth.oo;
  json meta = {{"tool", "dvslam-world render"},
               {"world", world.name()},
               {"world_source", world.source()},
               {"seed", world.seed()},
               {"format", ra.format},
               {"frames", span.stamps.size()},
               {"start_s", core::to_seconds(span.t_begin)},
               {"end_s", core::to_seconds(span.t_end)},
               {"camera", rig_json(world)},
               {"odometry", {{"rate_hz", oo.rate_hz}, {"sigma_v", oo.sigma_v}, {"sigma_w", oo.sigma_w}, {"bias_v", oo.bias_v},
                             {"bias_w", oo.bias_w}, {"seed", oo.seed}, {"samples", truth.samples}}},
               {"moving_objects", world.moving_objects_enabled() ? world.moving_objects().size() : 0},
               {"noise_sigma", ra.noise},
               {"exposure_s", ra.blur},
               {"render_ms", stats_json(times_ms)},
               {"total_s", ms_since(t_all) / 1000.0}};
  if (out.kitti) {
    const core::Isometry3& T0 = out.kitti->first_camera_pose();
    json Tj = json::array();
    for (int i = 0; i < 4; ++i) Tj.push_back({T0(i, 0), T0(i, 1), T0(i, 2), T0(i, 3)});
    meta["T_W_C0_first"] = Tj;  // poses.txt is relative to this camera pose
  }
  return meta;
}

int cmd_render(const WorldArgs& wa, const RenderArgs& ra) {
  const auto world = wa.load(ra.rate);
  const sim::Trajectory& traj = world->trajectory();
  const double rate = world->camera_rate_hz();
  SequenceSpan span;
  span.t_begin = core::from_seconds(ra.start);
  span.t_end =
      ra.seconds > 0 ? std::min(traj.duration_ns(), core::from_seconds(ra.start + ra.seconds)) : traj.duration_ns();
  if (span.t_begin > span.t_end) {
    std::fprintf(stderr, "dvslam-world: --start %.3f is after the end of the trajectory (%.3f s)\n", ra.start, traj.duration_s());
    return 2;
  }
  span.stamps = sim::frame_times(span.t_begin, span.t_end, rate);
  const std::vector<core::TimeNs>& stamps = span.stamps;
  std::error_code ec;
  fs::create_directories(ra.out, ec);
  if (ec) {
    std::fprintf(stderr, "dvslam-world: cannot create %s: %s\n", ra.out.c_str(), ec.message().c_str());
    return 1;
  }
  SequenceWriter out;
  if (!open_writer(*world, ra, rate, out)) return 1;
  sim::StereoRenderer renderer(world);
  sim::RenderOptions o;
  o.depth = ra.depth;
  o.object_ids = ra.object_ids;
  o.noise_sigma = ra.noise;
  o.exposure_s = ra.blur;
  std::fprintf(stderr, "dvslam-world: rendering %zu stereo frames of '%s' (%.1f-%.1f s at %.1f Hz) into %s (%s)\n",
               stamps.size(), world->name().c_str(), core::to_seconds(span.t_begin), core::to_seconds(span.t_end), rate,
               ra.out.c_str(), ra.format.c_str());
  std::vector<double> times_ms;
  const auto t_all = std::chrono::steady_clock::now();
  if (!render_frames(renderer, o, stamps, ra, out, times_ms)) return 1;
  const SequenceTruth truth = simulate_truth(*world, ra, stamps, span.t_begin, span.t_end);
  if (const core::Status st = write_truth(out, ra, truth); !st) {
    std::fprintf(stderr, "dvslam-world: %s\n", st.error().detail.c_str());
    return 1;
  }
  {
    std::ofstream y(fs::path(ra.out) / "world.yaml");
    y << world->yaml_text();
  }
  const json meta = render_meta(*world, ra, span, truth, times_ms, t_all, out);
  std::ofstream(fs::path(ra.out) / "render.json") << meta.dump(2) << "\n";
  std::fprintf(stderr, "dvslam-world: wrote %zu frames, %zu odometry samples, %zu ground-truth poses in %.1f s (median %.1f ms/frame)\n",
               stamps.size(), truth.odom.size(), truth.gt2.size(), ms_since(t_all) / 1000.0, core::median(times_ms));
  return 0;
}

// ---------------------------------------------------------------------------------------------

int cmd_bench(const WorldArgs& wa, int frames, const std::string& json_path) {
  cv::setNumThreads(1);
  const auto t_load = std::chrono::steady_clock::now();
  const auto world = wa.load();
  const double load_ms = ms_since(t_load);
  sim::StereoRenderer renderer(world);
  const auto& traj = world->trajectory();
  // Frames spread over one lap (after the start ramp), so every kind of view is represented.
  std::vector<core::TimeNs> stamps;
  const double t0 = traj.options().ramp_s, span = std::min(traj.lap_duration_s(), traj.duration_s() - t0);
  for (int k = 0; k < frames; ++k) stamps.push_back(core::from_seconds(t0 + span * k / frames));
  std::vector<double> cpu_plain;
  auto run = [&](const sim::RenderOptions& o, std::vector<double>* cpu = nullptr) {
    std::vector<double> ms;
    for (int k = 0; k < 3; ++k) renderer.render(stamps[static_cast<std::size_t>(k) % stamps.size()], o);  // warm-up
    for (core::TimeNs t : stamps) {
      const double c = thread_cpu_ms();
      const auto a = std::chrono::steady_clock::now();
      const sim::StereoFrame f = renderer.render(t, o);
      ms.push_back(ms_since(a));
      if (cpu) cpu->push_back(thread_cpu_ms() - c);
      if (f.left.empty()) std::abort();
    }
    return ms;
  };
  std::fprintf(stderr, "dvslam-world bench: %d stereo frames of '%s' at %dx%d, 1 thread\n", frames, world->name().c_str(),
               world->rig().left.width, world->rig().left.height);
  const std::vector<double> plain = run(sim::RenderOptions{}, &cpu_plain);
  sim::RenderOptions nb;
  nb.noise_sigma = 2.0;
  nb.exposure_s = 0.01;
  const std::vector<double> noisy = run(nb);
  sim::RenderOptions gt;
  gt.depth = true;
  gt.object_ids = true;
  const std::vector<double> with_gt = run(gt);
  // Baselines in the same run: OpenCV remapping two full frames through a perspective map (bilinear),
  // and warping one full-frame plane per image with warpPerspective.
  const int W = world->rig().left.width, H = world->rig().left.height;
  const sim::StereoFrame ref = renderer.render(stamps.front());
  cv::Mat map(H, W, CV_32FC2);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double w = 1.0 + 1e-4 * x + 2e-4 * y;
      map.at<cv::Vec2f>(y, x) = cv::Vec2f(static_cast<float>((0.9 * x + 0.05 * y + 7) / w), static_cast<float>((0.02 * x + 0.95 * y + 3) / w));
    }
  const cv::Matx33d Hm(0.9, 0.05, 7, 0.02, 0.95, 3, 1e-4, 2e-4, 1);
  std::vector<double> remap_ms, warp_ms, remap_cpu;
  cv::Mat a, b;
  for (int k = 0; k < frames + 3; ++k) {
    const double c = thread_cpu_ms();
    auto s = std::chrono::steady_clock::now();
    cv::remap(ref.left, a, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::remap(ref.right, b, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    if (k >= 3) {
      remap_ms.push_back(ms_since(s));
      remap_cpu.push_back(thread_cpu_ms() - c);
    }
    s = std::chrono::steady_clock::now();
    cv::warpPerspective(ref.left, a, Hm, ref.left.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
    cv::warpPerspective(ref.right, b, Hm, ref.right.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
    if (k >= 3) warp_ms.push_back(ms_since(s));
  }
  std::size_t tex_bytes = 0;
  for (const auto& t : world->textures()) tex_bytes += t.bytes();
  const double med = core::median(plain);
  json j = {{"benchmark", "world_render"},
            {"world", world->name()},
            {"width", W},
            {"height", H},
            {"threads", 1},
            {"frames", frames},
            {"world_load_ms", load_ms},
            {"texture_mb", tex_bytes / 1e6},
            {"surfaces", world->surfaces().size()},
            {"stereo_pair_ms", stats_json(plain)},
            {"stereo_pair_thread_cpu_ms", stats_json(cpu_plain)},
            {"stereo_pair_noise_blur_ms", stats_json(noisy)},
            {"stereo_pair_with_depth_ids_ms", stats_json(with_gt)},
            {"baseline_remap_pair_ms", stats_json(remap_ms)},
            {"baseline_remap_pair_thread_cpu_ms", stats_json(remap_cpu)},
            {"baseline_warp_perspective_pair_ms", stats_json(warp_ms)},
            {"ratio_render_to_remap", med / core::median(remap_ms)},
            {"ratio_render_to_remap_cpu", core::median(cpu_plain) / core::median(remap_cpu)},
            {"ratio_render_to_warp_perspective", med / core::median(warp_ms)},
            {"ratio_noise_blur_to_plain", core::median(noisy) / med},
            {"target_ms", 20.0},
            {"meets_target", med <= 20.0},
            {"meets_target_cpu", core::median(cpu_plain) <= 20.0},
            {"notes", "median/p99 per 640x480 stereo pair on one core (wall time, and the thread's CPU time, which is not "
                      "inflated by time slicing when other processes share the machine, though still by cache/SMT contention); "
                      "noise sigma 2, exposure 10 ms; baselines: cv::remap "
                      "(bilinear, CV_32FC2 map) and cv::warpPerspective of both images, same run, cv::setNumThreads(1)"}};
  const std::string text = j.dump(2);
  if (!json_path.empty()) {
    fs::create_directories(fs::path(json_path).parent_path().empty() ? fs::path(".") : fs::path(json_path).parent_path());
    std::ofstream out(json_path);
    out << text << "\n";
    if (!out) {
      std::fprintf(stderr, "dvslam-world: cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  std::cout << text << "\n";
  std::fprintf(stderr, "dvslam-world bench: render median %.2f ms (p99 %.2f), noise+blur %.2f ms, remap baseline %.2f ms (ratio %.2f)\n", med,
               core::percentile(plain, 0.99), core::median(noisy), core::median(remap_ms), med / core::median(remap_ms));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dvslam-world: synthetic indoor stereo worlds with exact ground truth (render sequences in EuRoC/KITTI layout, "
               "previews, renderer benchmark). Worlds: built-in names (see 'list') or YAML files."};
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error")->capture_default_str();

  WorldArgs wa;
  app.add_subcommand("list", "list the built-in worlds");
  auto* show = app.add_subcommand("show", "print a world's YAML description");
  show->add_option("--world,-w", wa.world, "built-in world name or YAML file")->capture_default_str();

  auto* preview = app.add_subcommand("preview", "top view of a world: walls, pillars, posters, landmarks, route (PNG)");
  wa.add(preview);
  std::string preview_out;
  double scale = 50;
  preview->add_option("--out,-o", preview_out, "output PNG")->required();
  preview->add_option("--scale", scale, "pixels per metre")->capture_default_str()->check(CLI::Range(5.0, 500.0));

  auto* frame = app.add_subcommand("frame", "render one stereo pair at time t (PREFIX_left.png, PREFIX_right.png)");
  wa.add(frame);
  double frame_t = 0, frame_noise = 0, frame_blur = 0;
  std::string frame_out;
  bool frame_depth = false;
  frame->add_option("--t", frame_t, "time along the trajectory (s)")->capture_default_str();
  frame->add_option("--out,-o", frame_out, "output prefix")->required();
  frame->add_flag("--depth", frame_depth, "also write PREFIX_depth_mm.png (16-bit, mm)");
  frame->add_option("--noise", frame_noise, "pixel noise sigma (gray levels)")->check(CLI::Range(0.0, 100.0));
  frame->add_option("--blur", frame_blur, "motion-blur exposure (s)")->check(CLI::Range(0.0, 1.0));

  auto* render = app.add_subcommand("render", "render a sequence on disk in the EuRoC or KITTI layout, with odometry and ground truth");
  wa.add(render);
  RenderArgs ra;
  render->add_option("--out,-o", ra.out, "output folder")->required();
  render->add_option("--format", ra.format, "euroc | kitti")->capture_default_str()->check(CLI::IsMember({"euroc", "kitti"}));
  render->add_option("--seconds", ra.seconds, "duration to render (s; default: the whole trajectory)")->check(CLI::NonNegativeNumber);
  render->add_option("--start", ra.start, "start time along the trajectory (s)")->check(CLI::NonNegativeNumber);
  render->add_option("--rate", ra.rate, "camera frame rate (Hz; default: the world's)")->check(CLI::Range(0.01, 1000.0));
  render->add_option("--odom-rate", ra.odom_rate, "odometry rate (Hz; default: the world's)")->check(CLI::Range(0.01, 10000.0));
  render->add_flag("--odom-noise-free", ra.odom_noise_free, "write the true (v, w) as odometry");
  render->add_option("--noise", ra.noise, "pixel noise sigma (gray levels)")->check(CLI::Range(0.0, 100.0));
  render->add_option("--blur", ra.blur, "motion-blur exposure (s)")->check(CLI::Range(0.0, 1.0));
  render->add_flag("--depth", ra.depth, "also write left depth maps (16-bit PNG, mm)");
  render->add_flag("--object-ids", ra.object_ids, "also write left moving-object id maps (16-bit PNG, 0 = static)");
  render->add_flag("--quiet,-q", ra.quiet, "no progress lines");

  auto* bench = app.add_subcommand("bench", "benchmark the renderer (640x480 stereo pairs, one thread) against OpenCV warps; JSON");
  wa.add(bench);
  int bench_frames = 200;
  std::string bench_json;
  bench->add_option("--frames", bench_frames, "stereo frames to time")->capture_default_str()->check(CLI::Range(5, 100000));
  bench->add_option("--json", bench_json, "also write the JSON to this file");

  CLI11_PARSE(app, argc, argv);
  try {
    core::set_log_level(log_level);
    if (app.got_subcommand("list")) return cmd_list();
    if (app.got_subcommand("show")) return cmd_show(wa);
    if (app.got_subcommand("preview")) return cmd_preview(wa, preview_out, scale);
    if (app.got_subcommand("frame")) return cmd_frame(wa, frame_t, frame_out, frame_depth, frame_noise, frame_blur);
    if (app.got_subcommand("render")) return cmd_render(wa, ra);
    if (app.got_subcommand("bench")) return cmd_bench(wa, bench_frames, bench_json);
  } catch (const core::ConfigError& e) {
    std::fprintf(stderr, "dvslam-world: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvslam-world: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
