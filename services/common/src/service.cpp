#include "dvslam/service/service.hpp"

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <malloc.h>
#include <pthread.h>
#include <thread>
#include <unistd.h>

namespace dvslam::service {

std::string Context::resolve(const std::string& path) const {
  if (path.empty() || path[0] == '/') return path;
  return (std::filesystem::path(config_dir) / path).lexically_normal().string();
}

namespace {
long resident_kb() {
  std::ifstream f("/proc/self/statm");
  long size = 0, resident = 0;
  if (!(f >> size >> resident)) return -1;
  return resident * (::sysconf(_SC_PAGESIZE) / 1024);
}
}  // namespace

long MemoryTrimmer::trim_now() {
  const long before = resident_kb();
  ::malloc_trim(0);
  const long after = resident_kb();
  return before >= 0 && after >= 0 && before > after ? before - after : 0;
}

MemoryTrimmer::MemoryTrimmer(double period_s) {
  if (!(period_s > 0)) return;
  const auto period = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::duration<double>(period_s));
  thread_ = std::thread([this, period] {
    while (!stop_.wait_for(period)) {
      if (const long kb = trim_now(); kb > 0) core::logger("service")->debug("malloc_trim returned {} kB to the OS", kb);
    }
  });
}

MemoryTrimmer::~MemoryTrimmer() {
  stop_.request_stop();
  if (thread_.joinable()) thread_.join();
}

namespace {

/// Blocks SIGINT/SIGTERM in every thread (call before any thread is created) and waits for them on a
/// dedicated thread, turning them into a stop request.
class SignalWatcher {
 public:
  explicit SignalWatcher(StopToken& stop) : stop_(stop) {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    sigaddset(&set_, SIGUSR1);  // used to wake the watcher at shutdown
    sigaddset(&set_, SIGUSR2);  // a request to the service (StopToken::user_requests)
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);
    thread_ = std::thread([this] {
      for (;;) {
        int sig = 0;
        if (sigwait(&set_, &sig) != 0) continue;
        if (sig == SIGUSR1 && done_) return;
        if (sig == SIGUSR2) {
          core::logger("service")->info("received SIGUSR2: a request to the service");
          stop_.note_user_request();
          continue;
        }
        if (sig == SIGINT || sig == SIGTERM) {
          core::logger("service")->info("received {}, stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
          stop_.request_stop();
        }
      }
    });
  }
  ~SignalWatcher() {
    done_ = true;
    pthread_kill(thread_.native_handle(), SIGUSR1);
    thread_.join();
  }

 private:
  StopToken& stop_;
  sigset_t set_{};
  std::atomic<bool> done_{false};
  std::thread thread_;
};

constexpr const char* kTransportHelp =
    "Transport (section transport: profile, domain_id, discovery_server, peers, security_dir, no_writer_warn_s): a key set in\n"
    "the config wins over the environment (DVSLAM_TRANSPORT_PROFILE, DVSLAM_DOMAIN_ID else ROS_DOMAIN_ID,\n"
    "DVSLAM_DISCOVERY_SERVER, DVSLAM_PEERS, DVSLAM_SECURITY_DIR), which wins over the deployment file of a dvslam-launch\n"
    "that started the service. Streams the service reads without a matched writer for no_writer_warn_s (5 s) are\n"
    "counted on its status (transport.no_writer), named in its status message and logged.";

}  // namespace

int run_main(int argc, char** argv, const ServiceInfo& info) {
  CLI::App app{"dvslam " + info.kind + ": " + info.description};
  std::string config_file, name, log_level;
  bool print_config = false;
  app.add_option("-c,--config", config_file, "YAML config file (sections: service, transport, " + info.kind + ")")
      ->check(CLI::ExistingFile);
  app.add_option("-n,--name", name, "instance name (default: service.name from the config, else " + info.kind + ")");
  app.add_option("-l,--log-level", log_level, "trace|debug|info|warn|error|critical|off (overrides $DVSLAM_LOG_LEVEL, which overrides service.log_level)");
  app.add_flag("--print-config", print_config, "print the effective configuration and exit");
  app.footer((info.help_epilog.empty() ? std::string() : info.help_epilog + "\n") + kTransportHelp);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  StopToken stop;
  SignalWatcher signals(stop);
  std::shared_ptr<spdlog::logger> log;
  try {
    core::ConfigNode root = config_file.empty() ? core::ConfigNode::empty("<defaults>") : core::ConfigNode::load_file(config_file);
    auto svc = root.child("service");
    std::string cfg_name = info.kind, cfg_level = "info";
    double memory_trim_s = 10.0;
    svc.get("name", cfg_name);
    svc.get("log_level", cfg_level, {"trace", "debug", "info", "warn", "error", "critical", "off"});
    // s, how often free heap memory is returned to the OS (MemoryTrimmer; 0 = never)
    svc.get("memory_trim_s", memory_trim_s, core::Range{0, 3600});
    if (name.empty()) name = cfg_name;
    if (const char* env_level = std::getenv("DVSLAM_LOG_LEVEL"); env_level && *env_level) cfg_level = env_level;
    if (!log_level.empty()) cfg_level = log_level;
    core::set_log_level(cfg_level);
    core::set_log_pattern_tag(name);
    log = core::logger(info.kind);

    auto tnode = root.child("transport");
    transport::ParticipantOptions popt;
    popt.name = name;
    popt.load(tnode);
    auto section = root.child(info.kind);

    // The participant comes first so that services can create their endpoints when constructed.
    std::unique_ptr<transport::Participant> participant;
    try {
      participant = std::make_unique<transport::Participant>(popt);
    } catch (const transport::TransportError& e) {
      std::cerr << info.kind << ": transport error: " << e.what() << "\n";
      return 3;
    }
    auto counters = std::make_shared<transport::ServiceCounters>();
    transport::StatusReporter status(*participant, name, counters);
    Context ctx{name, *participant, counters, status, stop, log,
                config_file.empty() ? std::string(".") : std::filesystem::absolute(config_file).parent_path().string()};
    std::unique_ptr<Service> service = info.make(section, root, ctx);
    root.finish();
    if (print_config) {
      std::cout << root.effective();
      return 0;
    }
    log->info("starting {} ({}), pid {}, config {}", name, info.kind, ::getpid(), config_file.empty() ? "<defaults>" : config_file);
    log->info("effective configuration:\n{}", root.effective());
    status.set_state(core::ServiceStatus::State::kRunning, "running");
    MemoryTrimmer trimmer(memory_trim_s);
    int rc = 0;
    try {
      rc = service->run(ctx);
    } catch (const std::exception& e) {
      log->critical("fatal: {}", e.what());
      status.set_state(core::ServiceStatus::State::kError, e.what());
      rc = 1;
    }
    status.set_state(core::ServiceStatus::State::kStopping, rc == 0 ? "stopped" : "failed");
    service.reset();
    log->info("{} stopped (exit code {})", name, rc);
    return rc;
  } catch (const core::ConfigError& e) {
    std::cerr << info.kind << ": configuration error: " << e.what() << "\n";
    return 2;
  } catch (const transport::TransportError& e) {
    std::cerr << info.kind << ": transport error: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << info.kind << ": error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace dvslam::service
