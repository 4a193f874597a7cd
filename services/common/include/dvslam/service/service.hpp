#pragma once
/// What every service's main() shares: command line (--config, --name, --log-level, --print-config,
/// --help), YAML config with a `service:` and a `transport:` section plus the service's own section,
/// SIGINT/SIGTERM handling, the DDS participant, the status reporter, clean shutdown and exit codes
/// (0 clean, 1 runtime failure, 2 bad configuration, 3 transport failure), and the periodic return
/// of free heap memory to the OS (`service.memory_trim_s`, MemoryTrimmer).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "dvslam/core/config.hpp"
#include "dvslam/core/log.hpp"
#include "dvslam/transport/counters.hpp"
#include "dvslam/transport/participant.hpp"
#include "dvslam/transport/status_reporter.hpp"

namespace dvslam::service {

/// Set by SIGINT/SIGTERM (or by the service itself when its input is exhausted).
class StopToken {
 public:
  bool stop_requested() const { return stop_.load(); }
  /// SIGUSR2 received so far: a service-specific request (the estimator writes its map now).
  std::uint64_t user_requests() const { return user_.load(); }
  void note_user_request() { ++user_; }
  void request_stop() {
    stop_ = true;
    std::lock_guard<std::mutex> lock(m_);
    cv_.notify_all();
  }
  /// Sleep up to `d`; returns true if a stop was requested meanwhile.
  template <class Rep, class Period>
  bool wait_for(std::chrono::duration<Rep, Period> d) {
    std::unique_lock<std::mutex> lock(m_);
    return cv_.wait_for(lock, d, [&] { return stop_.load(); });
  }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> user_{0};
  std::mutex m_;
  std::condition_variable cv_;
};

/// Returns the heap's free memory to the OS every `period` (glibc malloc_trim(0): free pages inside
/// every arena, not only the top of the main heap, are released with madvise). A long-running service
/// otherwise keeps the high-water mark of its transient allocations resident — a queue of images after
/// a stall, a SEIF's sparse Cholesky, a checkpoint's serialization buffer — spread over the per-thread
/// arenas of the DDS and worker threads, so its RSS follows its peaks, not its live memory. Owns one
/// thread; stops and joins it on destruction. A period ≤ 0 does nothing.
class MemoryTrimmer {
 public:
  explicit MemoryTrimmer(double period_s);
  ~MemoryTrimmer();
  MemoryTrimmer(const MemoryTrimmer&) = delete;
  MemoryTrimmer& operator=(const MemoryTrimmer&) = delete;
  /// One trim now; returns the resident set released (kB, from /proc/self/statm; 0 if unknown).
  static long trim_now();

 private:
  StopToken stop_;
  std::thread thread_;
};

/// Everything a service gets from the framework.
struct Context {
  std::string name;  ///< instance name (e.g. "estimator-ekf")
  transport::Participant& participant;
  std::shared_ptr<transport::ServiceCounters> counters;
  transport::StatusReporter& status;
  StopToken& stop;
  std::shared_ptr<spdlog::logger> log;
  /// Folder of the config file (relative paths in a config are resolved against it); "." without one.
  std::string config_dir{"."};
  /// `path` resolved against config_dir when relative (empty stays empty).
  std::string resolve(const std::string& path) const;
};

/// A service: constructed from its config section (validate there: throw core::ConfigError), then
/// run() until ctx.stop is requested or its work is done. run() returns the process exit code.
class Service {
 public:
  virtual ~Service() = default;
  virtual int run(Context& ctx) = 0;
};

struct ServiceInfo {
  std::string kind;         ///< e.g. "odometry_bridge": the config section and the default name
  std::string description;  ///< one line for --help
  /// Build the service from its config section (the node is `<kind>:` of the file). May read other
  /// top-level sections through `root`.
  std::function<std::unique_ptr<Service>(core::ConfigNode& section, core::ConfigNode& root, Context& ctx)> make;
  /// Extra text for --help (config keys, examples).
  std::string help_epilog;
};

/// The whole main(): returns the process exit code.
int run_main(int argc, char** argv, const ServiceInfo& info);

}  // namespace dvslam::service
