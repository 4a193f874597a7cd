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
