#pragma once
/// Publishes a service's ServiceStatus on rt/dvslam/status at 1 Hz (DDS liveliness lease in the
/// "status" QoS profile), from its ServiceCounters plus process CPU time and RSS, and the counters
/// transport.peers (remote participants discovered) and, with DDS Security,
/// transport.unauthenticated (peers with a security identity discovered > 10 s ago whose authentication
/// never completed) and transport.plain_peers (participants without security on the domain: refused).
/// transport.no_writer counts the topics this service reads that have had no matched writer for
/// ParticipantOptions::no_writer_warn_s (StreamWatch); the status message then ends with
/// "no writer of rt/dvslam/odom (7 s), ..." and the log warns once per topic.
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "dvslam/core/messages.hpp"
#include "dvslam/transport/counters.hpp"
#include "dvslam/transport/pubsub.hpp"

namespace dvslam::transport {

/// CPU time (user + system, s) and resident set size (MB) of this process.
double process_cpu_seconds();
double process_rss_mb();
std::string host_name();

class StatusReporter {
 public:
  StatusReporter(Participant& participant, std::string service, std::shared_ptr<ServiceCounters> counters,
                 double period_s = 1.0);
  ~StatusReporter();
  StatusReporter(const StatusReporter&) = delete;
  StatusReporter& operator=(const StatusReporter&) = delete;

  void set_state(core::ServiceStatus::State state, const std::string& message = "");
  /// Publish one status now (also done periodically).
  void publish_now();
  /// The status that would be published now.
  core::ServiceStatus current() const;

 private:
  void run();
  Participant& participant_;
  std::string service_;
  std::shared_ptr<ServiceCounters> counters_;
  Publisher<core::ServiceStatus> publisher_;
  double period_s_;
  mutable std::mutex mutex_;
  core::ServiceStatus::State state_{core::ServiceStatus::State::kStarting};
  std::string message_;
  std::condition_variable cv_;
  bool stop_{false};
  std::thread thread_;
};

}  // namespace dvslam::transport
