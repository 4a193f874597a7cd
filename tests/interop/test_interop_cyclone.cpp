// Interoperability: Fast DDS (our transport) publishes PoseWithCovarianceStamped on
// rt/dvslam/ekf/pose and Odometry on rt/dvslam/odom over loopback; a Cyclone DDS process built with
// its own idlc from our IDL decodes them; every printed value must equal what we sent.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <future>
#include <sstream>
#include <thread>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "sample_messages.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::transport;

TEST(InteropCyclone, CycloneDecodesOurPoseAndOdometry) {
  const int domain = test::unique_domain();
  const int n = 5;
  ParticipantOptions po;
  po.domain_id = domain;
  po.profile = "dvslam_loopback";
  Participant p(po);
  Publisher<core::PoseWithCovarianceStamped> pose_pub(p, topics::estimator_pose("ekf"), topics::qos::kPose);
  Publisher<core::Odometry> odom_pub(p, topics::kOdometry, topics::qos::kOdometry);

  const std::string cmd = "CYCLONEDDS_URI=file://" + std::string(CYCLONE_CONFIG) + " " + test::binary_dir() +
                          "/tests/cyclone_echo --domain " + std::to_string(domain) + " --count " + std::to_string(n) +
                          " --timeout 40 2>&1";
  FILE* child = popen(cmd.c_str(), "r");
  ASSERT_NE(child, nullptr);
  auto output = std::async(std::launch::async, [child] {
    std::string all;
    char buf[4096];
    while (std::fgets(buf, sizeof(buf), child)) all += buf;
    const int rc = pclose(child);
    return std::make_pair(all, rc);
  });
  ASSERT_TRUE(pose_pub.wait_for_readers(1, std::chrono::seconds(30))) << "Cyclone reader never matched the pose writer";
  ASSERT_TRUE(odom_pub.wait_for_readers(1, std::chrono::seconds(30))) << "Cyclone reader never matched the odometry writer";

  test::SampleFactory f(99);
  std::vector<core::PoseWithCovarianceStamped> poses;
  std::vector<core::Odometry> odoms;
  for (int i = 0; i < n; ++i) {
    poses.push_back(f.pose());
    poses.back().header.stamp_ns = 1'000'000'000LL * (100 + i) + 123;
    odoms.push_back(f.odometry());
    odoms.back().header.stamp_ns = 1'000'000'000LL * (100 + i) + 456;
    ASSERT_TRUE(pose_pub.publish(poses.back()));
    ASSERT_TRUE(odom_pub.publish(odoms.back()));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const auto [text, rc] = output.get();
  ASSERT_EQ(rc, 0) << text;
  std::istringstream lines(text);
  std::string line;
  int pi = 0, oi = 0;
  while (std::getline(lines, line)) {
    std::istringstream ss(line);
    std::string kind;
    ss >> kind;
    if (kind == "pose") {
      ASSERT_LT(pi, n);
      long long sec;
      unsigned long long nsec;
      double x, y, z, qx, qy, qz, qw, c0, c35;
      ss >> sec >> nsec >> x >> y >> z >> qx >> qy >> qz >> qw >> c0 >> c35;
      const auto& e = poses[static_cast<std::size_t>(pi++)];
      EXPECT_EQ(sec * 1'000'000'000LL + static_cast<long long>(nsec), e.header.stamp_ns);
      EXPECT_EQ(x, e.position.x());
      EXPECT_EQ(y, e.position.y());
      EXPECT_EQ(z, e.position.z());
      EXPECT_EQ(qx, e.orientation.x());
      EXPECT_EQ(qw, e.orientation.w());
      EXPECT_EQ(c0, e.covariance(0, 0));
      EXPECT_EQ(c35, e.covariance(5, 5));
    } else if (kind == "odom") {
      ASSERT_LT(oi, n);
      long long sec;
      unsigned long long nsec;
      std::string child_frame;
      double x, y, vx, wz, c0;
      ss >> sec >> nsec >> child_frame >> x >> y >> vx >> wz >> c0;
      const auto& e = odoms[static_cast<std::size_t>(oi++)];
      EXPECT_EQ(sec * 1'000'000'000LL + static_cast<long long>(nsec), e.header.stamp_ns);
      EXPECT_EQ(child_frame, e.child_frame_id);
      EXPECT_EQ(x, e.position.x());
      EXPECT_EQ(y, e.position.y());
      EXPECT_EQ(vx, e.linear.x());
      EXPECT_EQ(wz, e.angular.z());
      EXPECT_EQ(c0, e.pose_covariance(0, 0));
    }
  }
  EXPECT_EQ(pi, n) << text;
  EXPECT_EQ(oi, n) << text;
  std::cout << "[interop] Cyclone DDS decoded " << pi << " poses and " << oi << " odometry samples from Fast DDS\n";
}
