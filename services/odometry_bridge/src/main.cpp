#include "dvslam/odometry_bridge/odometry_bridge.hpp"

int main(int argc, char** argv) {
  using namespace dvslam;
  service::ServiceInfo info;
  info.kind = "odometry_bridge";
  info.description = "publishes dead-reckoned wheel odometry (nav_msgs/Odometry) on rt/dvslam/odom";
  info.help_epilog =
      "Config section `odometry_bridge:` — source: synthetic|csv|mrclam|udp|kitti_oxts, file, world, seconds, laps, seed,\n"
      "udp_bind, udp_port, rate (1 = real time), start_delay_s, sigma_v, sigma_w, exact_arc, max_gap_s,\n"
      "oxts: {scale_v, scale_w, bias_w, sigma_v, sigma_w, seed} (kitti_oxts: the errors added to the GPS/INS speed and\n"
      "yaw rate; file = the KITTI raw drive folder, or DVSLAM_SEQUENCE_DIR), dropout_s: [begin, end, ...] (withheld).\n"
      "UDP line protocol: datagrams of 't_ns v w' lines (int64 ns, m/s, rad/s).";
  info.make = [](core::ConfigNode& section, core::ConfigNode&, service::Context& ctx) {
    odometry_bridge::Options opt;
    opt.load(section);
    return std::make_unique<odometry_bridge::OdometryBridge>(opt, ctx);
  };
  return service::run_main(argc, argv, info);
}
