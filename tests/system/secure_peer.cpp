// A DDS participant for the security tests, in its own process so that samples cross the network:
//   --publish-odom N   publish N odometry samples whose child_frame_id is --marker
//   --listen-odom S    subscribe to rt/dvslam/odom for S seconds, print "received K"
//   --listen-pose S    subscribe to --pose-topic (default rt/dvslam/ekf/pose) for S seconds, print
//                      "pose received K max_matched M" (M: most writers matched at any time)
// Security comes from --security-dir/--identity (empty --security-dir: a plain participant).
// It prints the transports it runs ("transports udp U shm S builtin B") and, when secure, at the end
// how many discovered participants never completed authentication ("unauthenticated N").
#include <CLI/CLI.hpp>
#include <algorithm>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <iostream>
#include <thread>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

using namespace dvslam;
using namespace dvslam::transport;

int main(int argc, char** argv) {
  CLI::App app{"dvslam security test peer"};
  int domain = 0, publish = 0;
  double listen_s = 0, wait_match_s = 10, listen_pose_s = 0;
  std::string pose_topic = topics::estimator_pose("ekf");
  std::string dir, identity, marker = "DVSLAM-PLAINTEXT-MARKER", profile = "dvslam_loopback";
  app.add_option("--domain", domain)->required();
  app.add_option("--security-dir", dir);
  app.add_option("--identity", identity);
  app.add_option("--publish-odom", publish);
  app.add_option("--listen-odom", listen_s);
  app.add_option("--marker", marker);
  app.add_option("--listen-pose", listen_pose_s);
  app.add_option("--pose-topic", pose_topic);
  app.add_option("--profile", profile);
  app.add_option("--wait-match", wait_match_s);
  bool verbose = false;
  app.add_flag("--verbose", verbose, "Fast DDS info logs");
  CLI11_PARSE(app, argc, argv);
  core::set_log_level("warn");
  if (verbose) eprosima::fastdds::dds::Log::SetVerbosity(eprosima::fastdds::dds::Log::Kind::Info);
  try {
    ParticipantOptions po;
    po.domain_id = domain;
    po.profile = profile;
    po.name = identity.empty() ? "plain" : identity;
    po.security_dir = dir;
    po.security_identity = identity;
    if (dir.empty()) ::unsetenv("DVSLAM_SECURITY_DIR");
    Participant p(po);
    {
      // Which transports the participant really runs (with DDS Security: UDP, never shared memory).
      int udp = 0, shm = 0;
      const auto tq = p.dds()->get_qos().transport();
      for (const auto& t : tq.user_transports) {
        udp += std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(t) != nullptr;
        shm += std::dynamic_pointer_cast<eprosima::fastdds::rtps::SharedMemTransportDescriptor>(t) != nullptr;
      }
      std::cout << "transports udp " << udp << " shm " << shm << " builtin " << (tq.use_builtin_transports ? 1 : 0) << std::endl;
    }
    if (publish > 0) {
      std::unique_ptr<Publisher<core::Odometry>> pub;
      try {
        pub = std::make_unique<Publisher<core::Odometry>>(p, topics::kOdometry, topics::qos::kOdometry);
      } catch (const TransportError& e) {
        std::cout << "writer refused: " << e.what() << std::endl;
        return 10;
      }
      const bool matched = pub->wait_for_readers(1, std::chrono::milliseconds(static_cast<int>(wait_match_s * 1000)));
      std::cout << "matched " << (matched ? 1 : 0) << std::endl;
      for (int i = 0; i < publish; ++i) {
        core::Odometry o;
        o.header.stamp_ns = 1'000'000'000LL * (10 + i);
        o.header.frame_id = "odom";
        o.child_frame_id = marker;
        o.position = Eigen::Vector3d(i, 2 * i, 0);
        pub->publish(o);
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      std::cout << "published " << publish << std::endl;
    }
    if (listen_s > 0) {
      Subscriber<core::Odometry> sub(p, topics::kOdometry, topics::qos::kOdometry);
      std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(listen_s * 1000)));
      std::size_t k = 0, marked = 0;
      while (auto r = sub.take()) {
        ++k;
        marked += r->msg.child_frame_id == marker;
      }
      std::cout << "received " << k << " marked " << marked << std::endl;
    }
    if (listen_pose_s > 0) {
      Subscriber<core::PoseWithCovarianceStamped> sub(p, pose_topic, topics::qos::kPose);
      int max_matched = 0;
      const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(listen_pose_s * 1000));
      while (std::chrono::steady_clock::now() < until) {
        max_matched = std::max(max_matched, sub.matched());
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      std::cout << "pose received " << sub.accepted() << " max_matched " << max_matched << std::endl;
    }
    if (!dir.empty())
      std::cout << "unauthenticated " << p.unauthenticated_participants(std::chrono::seconds(0)).size() << " plain "
                << p.plain_participants() << std::endl;
  } catch (const std::exception& e) {
    std::cout << "participant refused: " << e.what() << std::endl;
    eprosima::fastdds::dds::Log::Flush();
    return 11;
  }
  return 0;
}
