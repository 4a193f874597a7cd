#include "dvslam/transport/status_reporter.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <fstream>

#include "dvslam/core/log.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::transport {

double process_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double process_rss_mb() {
  std::ifstream in("/proc/self/statm");
  long pages_total = 0, pages_rss = 0;
  in >> pages_total >> pages_rss;
  return static_cast<double>(pages_rss) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

std::string host_name() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof(buf) - 1) != 0) return "unknown";
  return buf;
}

namespace {
/// The log lines of a stream diagnosis: a warning the first time a topic has had no writer for the grace
/// period (with what this participant runs, to compare with the writer's side), info when it has one again.
void log_streams(const StreamWatch::Check& c, Participant& p) {
  auto log = core::logger("transport");
  const auto& o = p.options();
  for (const auto& f : c.newly_without_writer) {
    log->warn("no writer of {} for {:.0f} s ({} remote participants discovered; this participant: domain {}, profile {}, {}): "
              "if the service that writes it is running, the two do not discover each other: every service of a "
              "deployment must run the same transport profile and discovery (DVSLAM_TRANSPORT_PROFILE, "
              "DVSLAM_DISCOVERY_SERVER; README \"Configuration\")",
              f.topic, f.waited_s, p.remote_participants(), o.domain_id, o.profile,
              o.discovery_server.empty() ? std::string("simple discovery") : "discovery server " + o.discovery_server);
  }
  for (const auto& f : c.recovered) log->info("{}: a writer matched after {:.1f} s without one", f.topic, f.waited_s);
}
}  // namespace

StatusReporter::StatusReporter(Participant& participant, std::string service, std::shared_ptr<ServiceCounters> counters,
                               double period_s)
    : participant_(participant),
      service_(std::move(service)),
      counters_(counters ? std::move(counters) : std::make_shared<ServiceCounters>()),
      publisher_(participant, topics::kStatus, topics::qos::kStatus),
      period_s_(period_s) {
  thread_ = std::thread([this] { run(); });
}

StatusReporter::~StatusReporter() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void StatusReporter::set_state(core::ServiceStatus::State state, const std::string& message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    state_ = state;
    if (!message.empty()) message_ = message;
  }
  publish_now();
}

core::ServiceStatus StatusReporter::current() const {
  const auto snap = counters_->snapshot();
  core::ServiceStatus s;
  s.stamp_ns = core::wall_now_ns();
  s.service = service_;
  s.host = host_name();
  s.pid = static_cast<std::int32_t>(::getpid());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    s.state = state_;
    s.message = message_;
  }
  s.received = snap.received;
  s.processed = snap.processed;
  s.dropped = snap.dropped;
  s.rejected = snap.rejected;
  s.rate_in_hz = snap.rate_in_hz;
  s.rate_out_hz = snap.rate_out_hz;
  s.latency_ms_p50 = snap.latency_ms_p50;
  s.latency_ms_p99 = snap.latency_ms_p99;
  s.cpu_s = process_cpu_seconds();
  s.rss_mb = process_rss_mb();
  s.counters = snap.counters;
  s.counters.emplace_back("transport.peers", static_cast<std::uint64_t>(participant_.remote_participants()));
  // Readers without a writer for longer than the grace period: a service waiting for a stream says so.
  const auto streams = participant_.streams().check();
  log_streams(streams, participant_);
  s.counters.emplace_back("transport.no_writer", static_cast<std::uint64_t>(streams.without_writer.size()));
  if (!streams.without_writer.empty())
    s.message += (s.message.empty() ? "" : "; ") + std::string("no writer of ") + StreamWatch::describe(streams.without_writer);
  if (participant_.secure()) {
    s.counters.emplace_back("transport.unauthenticated",
                            participant_.unauthenticated_participants(std::chrono::seconds(10)).size());
    s.counters.emplace_back("transport.plain_peers", static_cast<std::uint64_t>(participant_.plain_participants()));
  }
  return s;
}

void StatusReporter::publish_now() { publisher_.publish(current()); }

void StatusReporter::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_) {
    lock.unlock();
    publish_now();
    lock.lock();
    cv_.wait_for(lock, std::chrono::duration<double>(period_s_), [&] { return stop_; });
  }
}

}  // namespace dvslam::transport
