// deploy_probe: a reader outside the containers of a deployment (tests/docker). Subscribes to the
// poses of the named estimators and to the status topic, prints what it sees and exits 0 as soon as
// every condition holds (1 on timeout):
//   --poses N               N poses from each estimator of --estimators (default ekf,seif,asvsf)
//   --until SVC:COUNTER>=V  a status of service SVC with that counter ≥ V (repeatable; "pid!=P" too:
//                           a status of SVC from another process than P, i.e. a restarted one)
//   --linger S              then go on printing status changes for S seconds
// Output lines: "pose <inst> first after <s> s", "poses <inst> <n> after <s> s",
// "status <svc> pid <pid> after <s> s <counter>=<v> ... message '<text>'" (when a watched value changes),
// "met <condition> after <s> s" and, at the end, "summary ...". Transport settings as every service:
// --profile / --discovery-server / --security-dir + --identity, else the DVSLAM_* environment.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

using namespace dvslam;
using namespace dvslam::transport;
using Clock = std::chrono::steady_clock;

namespace {

/// "svc:name>=value" or "svc:pid!=value".
struct Condition {
  std::string text, service, counter;
  long long value{0};
  bool not_equal{false};
  bool met{false};
};

Condition parse_condition(const std::string& text) {
  Condition c;
  c.text = text;
  const auto colon = text.find(':');
  auto op = text.find(">=");
  c.not_equal = op == std::string::npos;
  if (c.not_equal) op = text.find("!=");
  if (colon == std::string::npos || op == std::string::npos || op < colon)
    throw std::invalid_argument("--until '" + text + "': expected SERVICE:COUNTER>=VALUE or SERVICE:pid!=PID");
  c.service = text.substr(0, colon);
  c.counter = text.substr(colon + 1, op - colon - 1);
  c.value = std::stoll(text.substr(op + 2));
  return c;
}

long long value_of(const core::ServiceStatus& s, const std::string& name) {
  if (name == "pid") return s.pid;
  if (name == "processed") return static_cast<long long>(s.processed);
  for (const auto& [k, v] : s.counters)
    if (k == name) return static_cast<long long>(v);
  return -1;
}

class Probe {
 public:
  Probe(Participant& p, const std::vector<std::string>& estimators, std::vector<Condition> conditions, int want)
      : conditions_(std::move(conditions)), want_(want), t0_(Clock::now()) {
    for (const auto& e : estimators) {
      counts_[e] = 0;
      poses_.push_back(std::make_unique<Subscriber<core::PoseWithCovarianceStamped>>(
          p, topics::estimator_pose(e), topics::qos::kPose, nullptr,
          [this, e](core::PoseWithCovarianceStamped&&, const SampleMeta&) { on_pose(e); }));
    }
    SubscriberOptions so;
    so.check_stamp_order = false;  // statuses of several services on one topic
    status_ = std::make_unique<Subscriber<core::ServiceStatus>>(
        p, topics::kStatus, topics::qos::kStatus, nullptr,
        [this](core::ServiceStatus&& s, const SampleMeta&) { on_status(s); }, so);
  }

  bool done() {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [e, n] : counts_)
      if (n < want_) return false;
    for (const auto& c : conditions_)
      if (!c.met) return false;
    return true;
  }

  void summary() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::cout << "summary after " << elapsed() << " s:";
    for (const auto& [e, n] : counts_) std::cout << " " << e << " " << n << "/" << want_;
    for (const auto& c : conditions_) std::cout << " [" << c.text << (c.met ? " met]" : " NOT met]");
    std::cout << std::endl;
  }

 private:
  double elapsed() const { return std::round(std::chrono::duration<double>(Clock::now() - t0_).count() * 10) / 10; }

  void on_pose(const std::string& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    const int n = ++counts_[e];
    if (n == 1) std::cout << "pose " << e << " first after " << elapsed() << " s" << std::endl;
    if (n == want_) std::cout << "poses " << e << " " << n << " after " << elapsed() << " s" << std::endl;
  }

  void on_status(const core::ServiceStatus& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::ostringstream line;
    line << "pid " << s.pid;
    for (const auto& name : {"transport.peers", "transport.no_writer", "checkpoint.resumed"})
      if (value_of(s, name) >= 0) line << " " << name << "=" << value_of(s, name);
    line << " message '" << s.message << "'";
    if (last_[s.service] != line.str()) {
      last_[s.service] = line.str();
      std::cout << "status " << s.service << " after " << elapsed() << " s " << line.str() << std::endl;
    }
    for (auto& c : conditions_) {
      if (c.met || c.service != s.service) continue;
      const long long v = value_of(s, c.counter);
      if (c.not_equal ? (v != c.value) : (v >= c.value)) {
        c.met = true;
        std::cout << "met " << c.text << " after " << elapsed() << " s (" << c.counter << " " << v << ", message '" << s.message
                  << "')" << std::endl;
      }
    }
  }

  std::mutex mutex_;
  std::map<std::string, int> counts_;
  std::map<std::string, std::string> last_;
  std::vector<Condition> conditions_;
  int want_;
  Clock::time_point t0_;
  std::vector<std::unique_ptr<Subscriber<core::PoseWithCovarianceStamped>>> poses_;
  std::unique_ptr<Subscriber<core::ServiceStatus>> status_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"deploy_probe: waits for poses and status conditions of a running deployment (tests/docker)"};
  std::string estimators = "ekf,seif,asvsf";
  std::vector<std::string> until;
  int want = 5;
  double timeout_s = 60, linger_s = 0;
  ParticipantOptions po;
  po.name = "deploy-probe";
  app.add_option("--estimators", estimators, "estimator instances whose poses to count (comma-separated; empty: none)");
  app.add_option("--poses", want, "poses wanted from each estimator");
  app.add_option("--until", until, "SERVICE:COUNTER>=VALUE or SERVICE:pid!=PID, on the status topic (repeatable)");
  app.add_option("--timeout", timeout_s, "give up after this many seconds (exit 1)");
  app.add_option("--linger", linger_s, "once every condition holds, go on printing status changes for this many seconds");
  app.add_option("--domain", po.domain_id, "DDS domain (default $DVSLAM_DOMAIN_ID, else 0)");
  app.add_option("--profile", po.profile, "participant profile (default $DVSLAM_TRANSPORT_PROFILE, else dvslam_local)");
  app.add_option("--discovery-server", po.discovery_server, "ip:port of a Discovery Server (default $DVSLAM_DISCOVERY_SERVER)");
  app.add_option("--security-dir", po.security_dir, "DDS Security material (default $DVSLAM_SECURITY_DIR)");
  app.add_option("--identity", po.security_identity, "security identity (e.g. evaluator)");
  CLI11_PARSE(app, argc, argv);
  core::set_log_level("warn");
  try {
    std::vector<Condition> conditions;
    for (const auto& u : until) conditions.push_back(parse_condition(u));
    std::vector<std::string> names;
    std::stringstream ss(estimators);
    for (std::string e; std::getline(ss, e, ',');)
      if (!e.empty()) names.push_back(e);
    Participant p(po);
    Probe probe(p, names, std::move(conditions), want);
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
    while (!probe.done() && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (probe.done()) std::this_thread::sleep_for(std::chrono::duration<double>(linger_s));
    probe.summary();
    return probe.done() ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "deploy_probe: " << e.what() << "\n";
    return 2;
  }
}
