#include "dvslam/place_recognition/place_recognition.hpp"

int main(int argc, char** argv) {
  using namespace dvslam;
  service::ServiceInfo info;
  info.kind = "place_recognition";
  info.description = "keyframe database: publishes verified loop closures (PlaceMatch) on rt/dvslam/place/match";
  info.help_epilog =
      "Config section `place_recognition:` — vocabulary (file, required), state_dir (snapshots + journal;\n"
      "relative to $DVSLAM_STATE_DIR, which dvslam-launch sets to <out>/state; unset: in memory), snapshot_every,\n"
      "snapshot_growth, compaction_step, keep_snapshots, journal_sync, snapshot_on_shutdown, keyframe_every, keyframe_travel_m, query_every_frame, database_options: {...}.";
  info.make = [](core::ConfigNode& section, core::ConfigNode&, service::Context& ctx) {
    place_recognition::Options opt;
    opt.load(section);
    return std::make_unique<place_recognition::PlaceRecognition>(opt, ctx);
  };
  return service::run_main(argc, argv, info);
}
