// StatusReporter publishes the service's counters at its period; a status reader sees the writer
// alive through the DDS liveliness lease and notices when it goes away.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "dvslam/transport/status_reporter.hpp"
#include "dvslam/transport/topics.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::transport;

TEST(StatusReporter, PublishesCountersAndLiveliness) {
  const int domain = test::unique_domain();
  ParticipantOptions po;
  po.domain_id = domain;
  po.profile = "dvslam_loopback";
  Participant listener(po);
  Subscriber<core::ServiceStatus> sub(listener, topics::kStatus, topics::qos::kStatus);
  {
    po.name = "reporter";
    Participant service(po);
    auto counters = std::make_shared<ServiceCounters>();
    StatusReporter reporter(service, "unit-service", counters, 0.2);
    counters->received(10);
    counters->rejected("nan", 3);
    counters->dropped("gap", 2);
    counters->processed(7);
    counters->latency_ms(5.0);
    counters->latency_ms(15.0);
    reporter.set_state(core::ServiceStatus::State::kRunning, "ready");
    // Wait for a status that reflects the counters.
    std::optional<core::ServiceStatus> last;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < end) {
      if (auto r = sub.wait_take(std::chrono::milliseconds(200))) {
        last = r->msg;
        if (last->received == 10 && last->state == core::ServiceStatus::State::kRunning) break;
      }
    }
    ASSERT_TRUE(last.has_value()) << "no status received";
    EXPECT_EQ(last->service, "unit-service");
    EXPECT_EQ(last->pid, ::getpid());
    EXPECT_EQ(last->received, 10u);
    EXPECT_EQ(last->rejected, 3u);
    EXPECT_EQ(last->dropped, 2u);
    EXPECT_EQ(last->processed, 7u);
    EXPECT_EQ(last->message, "ready");
    EXPECT_NEAR(last->latency_ms_p50, 10.0, 1e-9);
    EXPECT_GT(last->rss_mb, 1.0);
    EXPECT_GT(last->cpu_s, 0.0);
    bool has_nan = false;
    for (const auto& [k, v] : last->counters) has_nan |= (k == "rejected.nan" && v == 3);
    EXPECT_TRUE(has_nan);
    const auto alive_end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (sub.alive_writers() != 1 && std::chrono::steady_clock::now() < alive_end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(sub.alive_writers(), 1);
  }
  // The reporter's participant is gone: liveliness drops (writer removed or lease expired).
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  while (sub.alive_writers() != 0 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(sub.alive_writers(), 0);
}

namespace {
/// The value of a named counter in a status (-1 when absent).
long long counter(const core::ServiceStatus& s, const std::string& name) {
  for (const auto& [k, v] : s.counters)
    if (k == name) return static_cast<long long>(v);
  return -1;
}
}  // namespace

// A service that reads a stream nobody writes says so on its status after the grace period
// (transport.no_writer, the topic in the message), and stops saying so once a writer matches.
TEST(StatusReporter, ReportsAStreamWithoutWriterUntilOneMatches) {
  const int domain = test::unique_domain();
  ParticipantOptions po;
  po.domain_id = domain;
  po.profile = "dvslam_loopback";
  po.name = "waiting-service";
  po.no_writer_warn_s = 1.0;
  Participant service(po);
  Subscriber<core::Odometry> odom(service, topics::kOdometry, topics::qos::kOdometry);
  StatusReporter reporter(service, "waiting-service", nullptr, 0.2);
  reporter.set_state(core::ServiceStatus::State::kRunning, "running");
  EXPECT_EQ(counter(reporter.current(), "transport.no_writer"), 0) << "reported before the grace period";
  const auto start = std::chrono::steady_clock::now();
  core::ServiceStatus s = reporter.current();
  while (counter(s, "transport.no_writer") != 1 && std::chrono::steady_clock::now() - start < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    s = reporter.current();
  }
  EXPECT_EQ(counter(s, "transport.no_writer"), 1);
  EXPECT_NE(s.message.find("running; no writer of rt/dvslam/odom ("), std::string::npos) << s.message;
  EXPECT_EQ(s.state, core::ServiceStatus::State::kRunning);

  po.name = "writer";
  Participant other(po);
  Publisher<core::Odometry> pub(other, topics::kOdometry, topics::qos::kOdometry);
  ASSERT_TRUE(odom.wait_for_writers(1, std::chrono::seconds(10)));
  s = reporter.current();
  EXPECT_EQ(counter(s, "transport.no_writer"), 0);
  EXPECT_EQ(s.message, "running");
}
