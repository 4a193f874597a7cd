// Two processes exchange every wire type over loopback through common/transport: this process
// subscribes, a child (transport_peer) publishes. Every sample is compared field by field with what
// the publisher built from the same seed; the invalid samples that follow are rejected, counted by
// kind, and never delivered.
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "test_support.hpp"
#include "transport_samples.hpp"

extern char** environ;

using namespace dvslam;
using namespace dvslam::transport;
namespace tp = dvslam::transport::topics;

namespace {

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  return pid;
}

int wait_exit(pid_t pid, int timeout_s) {
  for (int i = 0; i < timeout_s * 10; ++i) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

// Each received sample must equal the next not-yet-matched expected one (a subsequence, in order).
template <class T>
void expect_subsequence(const std::vector<T>& got, const std::vector<T>& expected, const char* what) {
  std::size_t j = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    std::string last_diff;
    while (j < expected.size() && !(last_diff = test::diff(expected[j], got[i])).empty()) ++j;
    ASSERT_LT(j, expected.size()) << what << " sample " << i << " matches no expected sample (first diff vs the last candidate: "
                                  << last_diff << ")";
    ++j;
  }
}

template <class T>
struct Collector {
  Collector(Participant& p, const std::string& topic, const std::string& stream, std::shared_ptr<ServiceCounters> c)
      : counters(std::move(c)), sub(p, topic, stream, counters, nullptr, SubscriberOptions{}) {}
  std::vector<T> drain() {
    while (auto r = sub.take()) got.push_back(std::move(r->msg));
    return got;
  }
  std::shared_ptr<ServiceCounters> counters;
  Subscriber<T> sub;
  std::vector<T> got;
};

}  // namespace

TEST(TransportTwoProcess, EveryWireTypeArrivesIntactAndInvalidSamplesAreRejected) {
  const int domain = test::unique_domain();
  const int n = 5;
  const unsigned seed = 20261213;
  ParticipantOptions po;
  po.domain_id = domain;
  po.profile = "dvslam_loopback";
  po.name = "transport_test";
  Participant p(po);
  auto c = [] { return std::make_shared<ServiceCounters>(); };
  Collector<core::Image> img(p, tp::kLeftImage, tp::qos::kImage, c());
  Collector<core::CameraInfo> info(p, tp::kLeftCameraInfo, tp::qos::kCameraInfo, c());
  Collector<core::Odometry> odom(p, tp::kOdometry, tp::qos::kOdometry, c());
  Collector<core::PoseWithCovarianceStamped> pose(p, tp::estimator_pose("ekf"), tp::qos::kPose, c());
  Collector<core::FeatureFrame> feat(p, tp::kFeatures, tp::qos::kFeatures, c());
  Collector<core::LandmarkArray> map(p, tp::estimator_map("ekf"), tp::qos::kMap, c());
  Collector<core::PlaceMatch> place(p, tp::kPlaceMatch, tp::qos::kPlaceMatch, c());
  Collector<core::ServiceStatus> status(p, tp::kStatus, tp::qos::kStatus, c());
  Collector<core::EstimatorDiagnostics> diag(p, tp::estimator_diagnostics("ekf"), tp::qos::kDiagnostics, c());

  const pid_t peer = spawn({test::binary_dir() + "/tests/transport_peer", "--domain", std::to_string(domain), "--seed",
                            std::to_string(seed), "--count", std::to_string(n)});
  ASSERT_GT(peer, 0) << "cannot start transport_peer";
  const int rc = wait_exit(peer, 60);
  ASSERT_EQ(rc, 0) << "transport_peer failed";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  const auto expected = test::make_valid_set(seed, n);
  // Deep-history streams deliver every valid sample; KEEP_LAST 1 streams (camera info, map, status)
  // may legitimately skip superseded ones.
  EXPECT_EQ(img.drain().size(), static_cast<std::size_t>(n));
  EXPECT_EQ(odom.drain().size(), static_cast<std::size_t>(n));
  EXPECT_EQ(pose.drain().size(), static_cast<std::size_t>(n));
  EXPECT_EQ(feat.drain().size(), static_cast<std::size_t>(n));
  EXPECT_EQ(place.drain().size(), static_cast<std::size_t>(n));
  EXPECT_EQ(diag.drain().size(), static_cast<std::size_t>(n));
  EXPECT_GE(info.drain().size(), 1u);
  EXPECT_GE(map.drain().size(), 1u);
  EXPECT_GE(status.drain().size(), 1u);
  expect_subsequence(img.got, expected.images, "image");
  expect_subsequence(info.got, expected.camera_infos, "camera_info");
  expect_subsequence(odom.got, expected.odometry, "odometry");
  expect_subsequence(pose.got, expected.poses, "pose");
  expect_subsequence(feat.got, expected.features, "features");
  expect_subsequence(map.got, expected.maps, "map");
  expect_subsequence(place.got, expected.matches, "place");
  expect_subsequence(status.got, expected.statuses, "status");
  expect_subsequence(diag.got, expected.diagnostics, "diagnostics");

  std::map<std::string, ServiceCounters*> by_topic = {
      {"image", img.counters.get()},   {"odometry", odom.counters.get()}, {"features", feat.counters.get()},
      {"pose", pose.counters.get()},   {"camera_info", info.counters.get()}, {"map", map.counters.get()},
      {"place", place.counters.get()}, {"status", status.counters.get()}, {"diagnostics", diag.counters.get()}};
  std::map<std::string, std::uint64_t> expected_total;
  for (const auto& [topic, kind] : test::expected_rejections()) {
    EXPECT_GE(by_topic[topic]->get("rejected." + kind), 1u) << topic << " did not count a '" << kind << "' rejection";
    ++expected_total[topic];
  }
  for (const auto& [topic, counters] : by_topic) {
    EXPECT_EQ(counters->get("rejected"), expected_total[topic]) << topic;
    std::cout << "[transport] " << topic << ": received " << counters->get("received") << ", rejected "
              << counters->get("rejected") << "\n";
  }
}

// The QoS profiles (deploy/qos.xml, embedded) the streams depend on, as DESIGN.md and the comments in
// topics.hpp state them: every stream's writer and reader profile exists; the features writer keeps a
// reliable TRANSIENT_LOCAL history for the estimators (live and replay readers), while the evaluator's
// monitor reader is best effort, so that after an outage only the estimators' backlog is repaired.
TEST(TransportProfiles, EveryStreamHasItsProfilesWithTheDurabilityItNeeds) {
  ParticipantOptions po;
  po.domain_id = test::unique_domain();
  po.profile = "dvslam_loopback";
  po.name = "profile_test";
  Participant p(po);
  namespace dds = eprosima::fastdds::dds;
  for (const char* s : {tp::qos::kImage, tp::qos::kCameraInfo, tp::qos::kOdometry, tp::qos::kFeatures, tp::qos::kPose,
                        tp::qos::kMap, tp::qos::kDiagnostics, tp::qos::kPlaceMatch, tp::qos::kGroundTruth, tp::qos::kStatus}) {
    EXPECT_NO_THROW(p.writer_qos(s)) << s;
    EXPECT_NO_THROW(p.reader_qos(s)) << s;
  }
  const auto w = p.writer_qos(tp::qos::kFeatures);
  EXPECT_EQ(w.reliability().kind, dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(w.durability().kind, dds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(w.history().depth, 150);
  for (const char* r : {tp::qos::kFeatures, tp::qos::kFeaturesReplay})
    EXPECT_EQ(p.reader_qos(r).reliability().kind, dds::RELIABLE_RELIABILITY_QOS) << r;
  EXPECT_EQ(p.reader_qos(tp::qos::kFeaturesReplay).durability().kind, dds::TRANSIENT_LOCAL_DURABILITY_QOS);
  // Late joiners get the start of the run (instances side by side begin at the same sample).
  for (const char* r : {tp::qos::kOdometry, tp::qos::kGroundTruth})
    EXPECT_EQ(p.reader_qos(r).durability().kind, dds::TRANSIENT_LOCAL_DURABILITY_QOS) << r;
  EXPECT_THROW(p.reader_qos("no_such_stream"), TransportError);
}
