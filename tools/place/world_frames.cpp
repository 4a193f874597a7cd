#include "world_frames.hpp"

#include <algorithm>
#include <chrono>

#include "dvslam/core/se3.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/trajectory.hpp"

namespace dvslam::place::tool {
namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
}  // namespace

vision::StereoCalibration calibration_of(const core::StereoRig& rig) {
  vision::StereoCalibration c;
  c.left = rig.left;
  c.left.distortion = {};
  c.right = c.left;
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(-rig.baseline, 0, 0);
  c.T_B_L = rig.T_B_C;
  c.rectified = true;
  c.source = "sim rig";
  return c;
}

std::vector<core::TimeNs> world_frame_times(const sim::World& world, double rate_hz) {
  const double rate = rate_hz > 0 ? rate_hz : world.camera_rate_hz();
  return sim::frame_times(0, world.trajectory().duration_ns(), rate);
}

core::Status for_each_world_frame(const WorldFrameOptions& o, const std::function<bool(WorldFrame&)>& on_frame,
                                  std::shared_ptr<const sim::World>* world_out) {
  std::shared_ptr<const sim::World> world;
  try {
    sim::WorldOverrides ov;
    ov.laps = o.laps;
    ov.moving_objects = o.moving_objects;
    world = sim::World::load(o.world, ov);
  } catch (const std::exception& e) {
    return core::make_error("config", e.what());
  }
  if (world_out) *world_out = world;
  sim::StereoRenderer renderer(world);
  sim::RenderOptions ro;
  ro.right = o.frontend;
  ro.noise_sigma = o.noise_sigma;
  std::unique_ptr<vision::StereoFrontend> fe;
  if (o.frontend) {
    try {
      fe = std::make_unique<vision::StereoFrontend>(o.frontend_options, calibration_of(world->rig()));
    } catch (const std::exception& e) {
      return core::make_error("config", std::string("stereo front-end: ") + e.what());
    }
  }
  // The tracker's motion prior: the world's simulated wheel odometry, dead-reckoned between frames.
  sim::OdometryOptions odo = o.odometry ? *o.odometry : world->odometry_options();
  try {
    odo.validate();
  } catch (const std::exception& e) {
    return core::make_error("config", std::string("odometry: ") + e.what());
  }
  const auto samples = sim::OdometrySimulator(world->trajectory(), odo).generate_all();
  if (samples.empty()) return core::make_error("config", "the world's odometry has no samples");
  std::size_t next_sample = 0;
  const auto dr = sim::dead_reckon(samples, world->trajectory().pose(0));
  auto odom_pose_at = [&](core::TimeNs t) {
    // the last sample at or before t (samples are sorted), advanced with its (v, ω) to t
    auto it = std::upper_bound(samples.begin(), samples.end(), t,
                               [](core::TimeNs a, const sim::OdometrySample& s) { return a < s.t_ns; });
    if (it == samples.begin()) return dr.front();
    const std::size_t k = static_cast<std::size_t>(it - samples.begin()) - 1;
    const double dt = core::to_seconds(t - samples[k].t_ns);
    const core::Pose2& p = dr[k];
    return core::Pose2{p.x + dt * samples[k].v * std::cos(p.theta), p.y + dt * samples[k].v * std::sin(p.theta),
                       core::wrap_angle(p.theta + dt * samples[k].w)};
  };
  const auto times = world_frame_times(*world, o.rate_hz);
  std::optional<core::Pose2> prev_odom;
  for (std::size_t i = 0; i < times.size(); ++i) {
    if (o.max_frames > 0 && i >= static_cast<std::size_t>(o.max_frames)) break;
    WorldFrame wf;
    wf.index = i;
    wf.t_ns = times[i];
    const auto st = world->trajectory().state(times[i]);
    wf.truth = st.pose;
    wf.lap = st.lap;
    auto t0 = Clock::now();
    sim::StereoFrame sf = renderer.render(times[i], ro);
    wf.render_ms = ms_since(t0);
    const core::Pose2 od = odom_pose_at(times[i]);
    wf.odometry = od;
    while (next_sample < samples.size()) {
      wf.odometry_samples.push_back(samples[next_sample++]);
      if (wf.odometry_samples.back().t_ns >= times[i]) break;
    }
    if (fe) {
      const core::Isometry3 T_prev_curr =
          prev_odom ? core::Isometry3(core::to_isometry(*prev_odom).inverse() * core::to_isometry(od))
                    : core::Isometry3::Identity();
      prev_odom = od;
      t0 = Clock::now();
      auto fr = fe->process(sf.left, sf.right, times[i], T_prev_curr);
      wf.frontend_ms = ms_since(t0);
      if (!fr) return core::make_error("frontend", "frame " + std::to_string(i) + ": " + fr.error().detail);
      wf.frame = std::move(fr).value();
    }
    if (o.keep_images || !fe) wf.left = sf.left;
    if (!on_frame(wf)) break;
  }
  return core::Ok{};
}

}  // namespace dvslam::place::tool
