// The offline runner (tools/offline, issue #6): renderer → front-end → SlamPipeline per filter →
// metrics, on the first seconds of the default world; the PlaceSource hook and the frame observer;
// offline = live (the live services' classes on the runner's inputs give the same frames and poses).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <spdlog/sinks/null_sink.h>

#include "dvslam/estimation/pipeline_assembly.hpp"
#include "dvslam/estimation/types.hpp"
#include "dvslam/offline/offline_run.hpp"
#include "dvslam/runtime/estimator_session.hpp"
#include "dvslam/runtime/frontend_session.hpp"
#include "dvslam/service/camera_info.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/image.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(OfflineRunner, StereoRunFeedsEveryFilterTheSameFramesAndCallsThePlaceSource) {
  offline::OfflineOptions o;
  o.filters = {"odometry", "ekf"};
  o.seconds = 3.0;
  offline::OfflineRunner runner(o);
  std::size_t place_calls = 0, observed = 0;
  runner.set_place_source([&](const core::FeatureFrame& f, const estimation::FrameResult&) {
    ++place_calls;
    EXPECT_FALSE(f.features.empty());
    return std::optional<core::PlaceMatch>{};
  });
  runner.set_frame_observer([&](const offline::FrameContext& c) {
    ++observed;
    EXPECT_EQ(c.results.size(), 2u);
    EXPECT_NE(c.images, nullptr);
  });
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 2u);
  const std::size_t n = res->frontend.size();
  EXPECT_GE(n, 25u);
  EXPECT_EQ(place_calls, n);
  EXPECT_EQ(observed, n);
  for (const auto& f : res->filters) EXPECT_EQ(f.frames.size(), n) << f.filter;
  const auto& ekf = res->filters[1];
  EXPECT_EQ(ekf.filter, "ekf");
  EXPECT_GT(ekf.final_map.size(), 50u);
  EXPECT_LT(ekf.metrics.rmse_position, 0.05);
  EXPECT_TRUE(runner.options().filter.gate_known_ids);  // the visual default
  const auto rows = offline::summaries(*res);
  EXPECT_EQ(rows.size(), 2u);
}

TEST(OfflineRunner, MonocularRunBuildsInverseDepthLandmarks) {
  offline::OfflineOptions o;
  o.filters = {"ekf"};
  o.mono = true;
  o.seconds = 3.0;
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  ASSERT_EQ(res->filters.size(), 1u);
  std::size_t inverse_depth = 0;
  for (const auto& l : res->filters[0].final_map) inverse_depth += l.kind == estimation::LandmarkKind::kInverseDepth;
  EXPECT_GT(res->filters[0].final_map.size(), 20u);
  EXPECT_GT(inverse_depth, 0u);
  EXPECT_LT(res->filters[0].metrics.rmse_position, 0.1);
}

TEST(OfflineRunner, RejectsAnUnknownWorld) {
  offline::OfflineOptions o;
  o.world = "no_such_world";
  // Either the construction throws (documented) or the run reports the error; never a crash.
  try {
    offline::OfflineRunner runner(o);
    EXPECT_FALSE(runner.run().ok());
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_world"), std::string::npos) << e.what();
  }
}

namespace {
namespace fs = std::filesystem;
/// The first `n` frames of KITTI 06 as a folder of symlinks (+ the calibration, times, poses).
std::string kitti06_excerpt(const std::string& dir, int n, bool poses = true) {
  const std::string src = dvslam::test::data_path("kitti_odometry_06_first51");
  fs::remove_all(dir);
  fs::create_directories(dir + "/image_0");
  fs::create_directories(dir + "/image_1");
  for (int i = 0; i < n; ++i) {
    char name[16];
    std::snprintf(name, sizeof name, "%06d.png", i);
    fs::create_symlink(src + "/image_0/" + name, dir + "/image_0/" + name);
    fs::create_symlink(src + "/image_1/" + name, dir + "/image_1/" + name);
  }
  fs::copy_file(src + "/calib.txt", dir + "/calib.txt");
  fs::copy_file(src + "/times.txt", dir + "/times.txt");
  if (poses) fs::copy_file(src + "/poses.txt", dir + "/poses.txt");
  return dir;
}
}  // namespace

TEST(OfflineRunner, KittiVisualOnlyRunCountsBrokenFramesAndKeepsOneLinePerFrame) {
  const std::string dir = kitti06_excerpt(fs::temp_directory_path().string() + "/dvslam-kitti06-" + std::to_string(::getpid()), 14);
  // Frame 9: a corrupt left image; frame 12: no right image.
  fs::remove(dir + "/image_0/000009.png");
  std::ofstream(dir + "/image_0/000009.png") << "not a png";
  fs::remove(dir + "/image_1/000012.png");
  offline::OfflineOptions o;
  o.kitti = dir;
  o.filters = {"odometry", "ekf"};
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res) << res.error().detail;
  EXPECT_TRUE(res->kitti);
  EXPECT_EQ(res->odometry, "visual");
  EXPECT_NE(res->extrinsics.find("ground plane"), std::string::npos) << res->extrinsics;
  EXPECT_EQ(res->input_frames, 13u);  // 14 minus the unpaired one
  EXPECT_EQ(res->frames_skipped, 1u);  // the corrupt PNG
  ASSERT_EQ(res->skipped.size(), 1u);
  EXPECT_NE(res->skipped.front().find("frame 9"), std::string::npos) << res->skipped.front();
  ASSERT_EQ(res->filters.size(), 2u);
  for (const auto& f : res->filters) {
    EXPECT_EQ(f.camera_poses.size(), 13u) << f.filter;  // one line per input frame
    EXPECT_EQ(f.frames.size(), 12u) << f.filter;
    ASSERT_TRUE(f.trajectory) << f.filter;
    EXPECT_LT(f.trajectory->final_err_m, 0.5) << f.filter;  // 15.6 m driven, visual motion only
    for (const auto& r : f.frames) {
      if (r.frame_index > 0) {
        EXPECT_EQ(r.motion, "visual") << f.filter;
      }
    }
  }
  // Without poses: the trajectory, no metrics.
  fs::remove(dir + "/poses.txt");
  offline::OfflineRunner blind(o);
  res = blind.run();
  ASSERT_TRUE(res) << res.error().detail;
  EXPECT_FALSE(res->filters.front().trajectory);
  EXPECT_EQ(res->filters.front().camera_poses.size(), 13u);
  EXPECT_TRUE(res->truth_camera.empty());
  const std::string out = dir + "/out";
  ASSERT_TRUE(offline::write_report(*res, out, {false, ""}).ok());
  EXPECT_TRUE(fs::exists(out + "/trajectory_ekf.txt"));
  // An odometry source KITTI odometry does not have is refused.
  o.odometry_source = "oxts";
  offline::OfflineRunner oxts(o);
  const auto e = oxts.run().error();
  EXPECT_EQ(e.kind, "layout");
  EXPECT_NE(e.detail.find("needs oxts/"), std::string::npos) << e.detail;
  o.odometry_source = "wheel";
  offline::OfflineRunner wheel(o);
  EXPECT_EQ(wheel.run().error().kind, "config");
  fs::remove_all(dir);
}

TEST(OfflineRunner, PointErrorsAreTheStereoPointsAgainstTheirTrueSurfacePoints) {
  // The data behind the landmark drift (SlamPipelineOptions::landmark_drift): one line per stereo point
  // of a static landmark with its error in B against the rendered truth; and the analysis script's
  // summary of it. Errors against the truth are small (cm at a few m) and correlated along a track.
  const auto dir = test::scratch_dir("point-errors");
  offline::OfflineOptions o;
  o.filters = {"odometry"};
  o.seconds = 3.0;
  o.point_errors_csv = dir + "/points.csv";
  offline::OfflineRunner runner(o);
  auto res = runner.run();
  ASSERT_TRUE(res.ok()) << res.error().detail;
  std::ifstream in(o.point_errors_csv);
  std::string header, line;
  ASSERT_TRUE(std::getline(in, header));
  EXPECT_EQ(header, "t_ns,track,track_length,ex,ey,ez,cxx,cxy,cxz,cyy,cyz,czz,qx,qy,qz,u,v");
  std::size_t rows = 0, small = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 17u) << line;
    ++rows;
    const double e = std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]);
    const double q = std::sqrt(v[12] * v[12] + v[13] * v[13] + v[14] * v[14]);
    small += e < 0.05 * q;  // within 5 % of the range
    EXPECT_GT(v[6], 0.0);   // a variance
  }
  EXPECT_GT(rows, 5000u);
  EXPECT_GT(static_cast<double>(small), 0.8 * static_cast<double>(rows));
  const std::string json = dir + "/summary.json";
  const std::string cmd = "python3 " + test::source_dir() + "/tools/sim/point_error_correlation.py --json " +
                          o.point_errors_csv + " > " + json;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream js(json);
  const std::string text((std::istreambuf_iterator<char>(js)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"rho\""), std::string::npos);
  EXPECT_NE(text.find("\"inflation\""), std::string::npos);
  // Correlated along a track: rho(1) well above 0 (0.91 measured over one lap).
  const auto at = text.find("\"1\":", text.find("\"rho\""));
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stod(text.substr(at + 4)), 0.5);
}

// Offline = live: the runner's inputs (its rendered pairs and the odometry messages its pipelines
// received) go through the live services' classes in the live order — the camera's calibration over
// camera_info, runtime::StereoPairer and PairProcessor (the feature_frontend), runtime::EstimatorSession
// (the estimator) — and every feature frame and every pose comes out bit for bit as the runner's.
TEST(OfflineRunner, TheLiveFrontEndAndEstimatorGiveEveryFrameAndPoseBitForBit) {
  offline::OfflineOptions o;
  o.filters = {"ekf"};
  o.seconds = 4.0;
  offline::OfflineRunner runner(o);
  std::vector<core::Odometry> odometry;  // as the pipelines received them
  std::vector<std::size_t> odometry_before;
  std::vector<std::pair<cv::Mat, cv::Mat>> images;
  std::vector<core::FeatureFrame> frames;
  std::vector<estimation::FrameResult> results;
  runner.set_odometry_observer([&](const core::Odometry& m) { odometry.push_back(m); });
  runner.set_frame_observer([&](const offline::FrameContext& c) {
    ASSERT_NE(c.images, nullptr);
    images.emplace_back(c.images->left.clone(), c.images->right.clone());
    frames.push_back(c.frame);
    results.push_back(c.results.front());
    odometry_before.push_back(odometry.size());
  });
  auto res = runner.run();
  ASSERT_TRUE(res) << res.error().detail;
  ASSERT_GE(frames.size(), 30u);
  ASSERT_FALSE(odometry.empty());

  // The camera: the world's calibration as camera_capture publishes it and the front-end reads it.
  const auto world = sim::World::load(o.world);
  const auto [info_left, info_right] = service::camera_infos(vision::rectified_calibration(world->rig(), "world"));
  auto wire = service::calibration_from_camera_infos(info_left, info_right, world->rig().T_B_C);
  ASSERT_TRUE(wire) << wire.error().detail;
  vision::StereoFrontend frontend(o.frontend, *wire);
  runtime::PairingPolicy policy;
  runtime::StereoPairer pairer(policy);
  runtime::OdometryHistory history(runtime::odometry_history_options(10.0));
  runtime::PairProcessor processor(frontend, policy.motion_prior, false, 0);
  // The estimator: started where the runner starts (the truth at the first odometry sample).
  runtime::SessionOptions so;
  so.initial_pose = world->trajectory().pose(odometry.front().header.stamp_ns);
  so.initial_covariance = o.P0;
  so.map_every = 0;
  core::ServiceCounters counters;
  runtime::EstimatorSession session(
      so,
      [&]() -> std::unique_ptr<estimation::SlamPipeline> {
        estimation::PipelineSpec spec;
        spec.filter = "ekf";
        spec.pipeline = o.pipeline;
        spec.common = o.filter;
        auto p = estimation::assemble_pipeline(spec);
        return p ? std::move(*p) : nullptr;
      },
      counters, std::make_shared<spdlog::logger>("live", std::make_shared<spdlog::sinks::null_sink_mt>()), 0);
  session.start("");

  std::size_t fed = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const core::TimeNs t = frames[k].header.stamp_ns;
    for (; fed < odometry_before[k]; ++fed) {  // odometry first (the front-end waits for it to cover the pair)
      history.add(odometry[fed].header.stamp_ns, odometry[fed].pose2());
      session.add_odometry(odometry[fed]);
    }
    for (bool left : {true, false}) {
      auto img = vision::to_image(left ? images[k].first : images[k].second, {t, "camera"});
      ASSERT_TRUE(img);
      pairer.add(left, {std::move(*img), 0, t});
    }
    auto taken = pairer.take(history.newest(), t);
    ASSERT_TRUE(taken.pair) << "frame " << k << ": the odometry covers it, the pair is ready";
    auto frame = processor.process(taken.pair->first, taken.pair->second, history, counters);
    ASSERT_TRUE(frame) << frame.error().detail;
    ASSERT_EQ(frame->features.size(), frames[k].features.size()) << "frame " << k;
    for (std::size_t i = 0; i < frame->features.size(); ++i) {
      const auto &a = frame->features[i], &b = frames[k].features[i];
      ASSERT_EQ(a.track_id, b.track_id) << "frame " << k << " feature " << i;
      ASSERT_EQ(a.u, b.u);
      ASSERT_EQ(a.v, b.v);
      ASSERT_EQ(a.point_B, b.point_B);
      ASSERT_EQ(a.cov_B, b.cov_B);
      ASSERT_EQ(a.descriptor, b.descriptor);
    }
    frame->frame_index = frames[k].frame_index;
    const auto out = session.step(std::move(*frame), t);
    ASSERT_EQ(out.poses.size(), 1u) << "frame " << k;
    const auto pose = session.pipeline().filter().pose();  // (the message carries it as a quaternion)
    EXPECT_EQ(pose.x, results[k].pose.x) << "frame " << k;
    EXPECT_EQ(pose.y, results[k].pose.y) << "frame " << k;
    EXPECT_EQ(pose.theta, results[k].pose.theta) << "frame " << k;
    EXPECT_EQ(session.pipeline().filter().pose_covariance(), results[k].P_rr) << "frame " << k;
  }
  EXPECT_EQ(counters.get("rejected"), 0u);
  EXPECT_EQ(session.frames(), frames.size());
}
