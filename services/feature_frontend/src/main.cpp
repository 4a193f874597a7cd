#include "dvslam/feature_frontend/feature_frontend.hpp"

int main(int argc, char** argv) {
  using namespace dvslam;
  service::ServiceInfo info;
  info.kind = "feature_frontend";
  info.description = "stereo images → SURF features, 3D points with covariance, tracks (FeatureFrame on rt/dvslam/features)";
  info.help_epilog =
      "Config section `feature_frontend:` — calibration: camera_info | <file>, T_B_L (12 numbers),\n"
      "queue_depth, pair_timeout_s, odometry_history_s, max_odometry_wait_s, features_topic,\n"
      "frontend_config (file), frontend: {surf, stereo, triangulation, tracker, rectify, keep_unmatched, track,\n"
      "camera_id, bootstrap_search_scale}, T_B_L_from: camera|config (camera: rt/dvslam/camera/extrinsics),\n"
      "motion_prior: auto|odometry|visual (auto: odometry where it covers the pair, else the front-end's own\n"
      "constant-velocity prior), publish_visual_odom (rt/dvslam/visual_odom), visual: {min_points, max_range_m, ...}.";
  info.make = [](core::ConfigNode& section, core::ConfigNode&, service::Context& ctx) {
    feature_frontend::Options opt;
    opt.load(section);
    return std::make_unique<feature_frontend::FeatureFrontend>(opt, ctx);
  };
  return service::run_main(argc, argv, info);
}
