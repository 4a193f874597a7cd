#pragma once
/// Starts the services of a deployment as child processes, prefixes and collects their output,
/// restarts crashed ones with exponential back-off, and stops everything cleanly (SIGTERM, then
/// SIGKILL after the deployment's stop timeout).
#include <sys/resource.h>
#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "dvslam/core/time.hpp"
#include "dvslam/launcher/deployment.hpp"

namespace dvslam::launcher {

/// Resource use and history of one service over the whole run (all its restarts).
struct ServiceReport {
  std::string name;
  pid_t pid{0};           ///< the current (or last) pid
  double cpu_s{0};        ///< user + system time of all its processes
  double max_rss_mb{0};   ///< peak resident set of any of its processes
  int restarts{0};
  int last_exit_code{0};  ///< exit code of the last process (128 + signal when killed)
  bool running{false};
  std::vector<int> exit_codes;  ///< every exit, in order
};

class Supervisor {
 public:
  struct Options {
    std::string bin_dir;      ///< where to look for programs first (default: beside dvslam-launch)
    std::string log_dir;      ///< per-service log files (empty: none)
    std::string state_dir;    ///< passed to every service as $DVSLAM_STATE_DIR (checkpoints; empty: none)
    std::vector<std::string> only;  ///< start only these services (empty: all)
    bool echo_output{true};   ///< copy children's output, prefixed, to our stdout
    std::ostream* out{nullptr};  ///< where to echo (default std::cout)
  };

  Supervisor(Deployment deployment, Options options);
  ~Supervisor();

  /// Start every service (respecting start_delay_s relative to now).
  void start();
  /// One supervision step: collect output, reap exits, restart what must be restarted. Waits at most
  /// `timeout_ms` for output. Returns false once nothing is running and nothing is scheduled.
  bool poll(int timeout_ms);
  /// True when every `source` service has exited with code 0 (a finite run is complete).
  bool sources_done() const;
  /// Stop everything: SIGTERM, wait up to the stop timeout, then SIGKILL. Returns true if every
  /// service exited with code 0 on this stop.
  bool stop_all();
  /// Send a signal to one service's current process (tests: kill -9).
  bool signal_service(const std::string& name, int sig);

  std::vector<ServiceReport> reports() const;
  const Deployment& deployment() const { return dep_; }
  /// The common wall-clock epoch handed to the sources ($DVSLAM_EPOCH_WALL_NS).
  core::TimeNs epoch_wall_ns() const { return epoch_ns_; }
  /// Called for every line a child prints (after the prefix is applied).
  std::function<void(const std::string& service, const std::string& line)> on_line;

 private:
  struct Child {
    ServiceSpec spec;
    pid_t pid{-1};
    int out_fd{-1};
    std::string partial;
    core::TimeNs started_ns{0};
    core::TimeNs restart_at_ns{0};  ///< when > 0, a (re)start is scheduled
    int consecutive_failures{0};
    bool finished{false};  ///< exited and will not be restarted
    ServiceReport report;
  };
  void spawn(Child& c);
  void drain(Child& c, bool final_flush);
  void reap(bool blocking_for_stop);
  void on_exit(Child& c, int status, const ::rusage& ru);
  std::string resolve_program(const std::string& program) const;
  void dump_stacks(const Child& c) const;  ///< gdb backtraces of a child that would not stop

  Deployment dep_;
  Options opt_;
  std::vector<Child> children_;
  core::TimeNs epoch_ns_{0};
  bool stopping_{false};
  std::map<std::string, std::FILE*> logs_;
};

}  // namespace dvslam::launcher
