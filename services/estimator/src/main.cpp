#include "dvslam/estimator/estimator.hpp"

int main(int argc, char** argv) {
  using namespace dvslam;
  service::ServiceInfo info;
  info.kind = "estimator";
  info.description = "SLAM filter (ekf|eif|seif|svsf|asvsf) on odometry + features + place matches";
  info.help_epilog =
      "Config section `estimator:` — filter, instance (topic part: rt/dvslam/<instance>/pose|map|diagnostics),\n"
      "initial_pose [x,y,theta], initial_sigma, initial_pose_from_ground_truth, map_every, use_place_matches,\n"
      "features_topic (default rt/dvslam/features),\n"
      "common: {association_gate_probability, gate_known_ids, motion: {...}}, pipeline: {...}, filter_options: {...}.\n"
      "pipeline.odometry: wheel|visual|none — wheel: rt/dvslam/odom; visual: the frames' own visual motion from the\n"
      "tracks the filter does not update with (no wheel odometry needed); none: constant velocity;\n"
      "pipeline.visual_fallback: frames the wheel odometry does not cover (a dropout) use the visual motion.\n"
      "checkpoint: {dir, every_s, keep, resume}; map: {save_on_exit, file, frame_id} — the map file written at shutdown\n"
      "(default <checkpoint folder>/<instance>.map; dvslam-map info FILE says what is in it).";
  info.make = [](core::ConfigNode& section, core::ConfigNode&, service::Context& ctx) {
    estimator::Options opt;
    opt.load(section);
    auto fo = section.child("filter_options");
    return std::make_unique<estimator::Estimator>(opt, fo, ctx);
  };
  return service::run_main(argc, argv, info);
}
