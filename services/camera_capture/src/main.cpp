#include "dvslam/camera_capture/camera_capture.hpp"

int main(int argc, char** argv) {
  using namespace dvslam;
  service::ServiceInfo info;
  info.kind = "camera_capture";
  info.description = "publishes stereo/mono images + camera_info (and ground truth when the source has it)";
  info.help_epilog =
      "Config section `camera_capture:` — source: synthetic|euroc|kitti|folder|video|v4l2, world, laps, seconds,\n"
      "moving_objects, noise_sigma, frame_rate, path, right_path, calibration, device, layout: mono|side_by_side,\n"
      "rate (1 = real time), pace: realtime|consumer, start_delay_s, consumer_timeout_s, publish_ground_truth,\n"
      "extrinsics: ground|calibration (kitti: the mounting published on rt/dvslam/camera/extrinsics).\n"
      "kitti: path = a KITTI odometry (image_0/, image_1/) or raw (image_00/data/, image_01/data/) folder; the\n"
      "environment variable DVSLAM_SEQUENCE_DIR overrides it.";
  info.make = [](core::ConfigNode& section, core::ConfigNode&, service::Context& ctx) {
    camera_capture::Options opt;
    opt.load(section);
    return std::make_unique<camera_capture::CameraCapture>(opt, ctx);
  };
  return service::run_main(argc, argv, info);
}
