#include "dvslam/launcher/supervisor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include "dvslam/core/log.hpp"

extern char** environ;

namespace dvslam::launcher {
namespace fs = std::filesystem;

namespace {
std::string self_dir() {
  std::error_code ec;
  auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? "." : p.parent_path().string();
}
double backoff_s(int failures) { return std::min(10.0, 0.5 * std::pow(2.0, std::max(0, failures - 1))); }
}  // namespace

Supervisor::Supervisor(Deployment deployment, Options options) : dep_(std::move(deployment)), opt_(std::move(options)) {
  if (opt_.bin_dir.empty()) opt_.bin_dir = self_dir();
  if (!opt_.out) opt_.out = &std::cout;
  for (const auto& s : dep_.services) {
    if (!opt_.only.empty() && std::find(opt_.only.begin(), opt_.only.end(), s.name) == opt_.only.end()) continue;
    Child c;
    c.spec = s;
    c.report.name = s.name;
    children_.push_back(std::move(c));
  }
  if (!opt_.log_dir.empty()) fs::create_directories(opt_.log_dir);
}

Supervisor::~Supervisor() {
  bool any = false;
  for (const auto& c : children_) any |= c.pid > 0;
  if (any) stop_all();
  for (auto& [n, f] : logs_) std::fclose(f);
}

std::string Supervisor::resolve_program(const std::string& program) const {
  if (program.find('/') != std::string::npos) return program;
  const fs::path local = fs::path(opt_.bin_dir) / program;
  if (fs::exists(local)) return local.string();
  if (const char* path = std::getenv("PATH")) {
    std::string p = path;
    std::size_t start = 0;
    while (start <= p.size()) {
      const auto end = p.find(':', start);
      const fs::path cand = fs::path(p.substr(start, end - start)) / program;
      if (fs::exists(cand)) return cand.string();
      if (end == std::string::npos) break;
      start = end + 1;
    }
  }
  return local.string();  // spawn will fail with a clear message
}

void Supervisor::start() {
  epoch_ns_ = core::wall_now_ns() + static_cast<core::TimeNs>(dep_.startup_delay_s * 1e9);
  const core::TimeNs now = core::steady_now_ns();
  for (auto& c : children_) c.restart_at_ns = now + static_cast<core::TimeNs>(c.spec.start_delay_s * 1e9) + 1;
}

void Supervisor::spawn(Child& c) {
  int pipefd[2];
  if (::pipe2(pipefd, O_CLOEXEC) != 0) throw std::runtime_error("pipe: " + std::string(std::strerror(errno)));
  std::vector<std::string> args = {resolve_program(c.spec.program)};
  // Our services take --config/--name; other programs (e.g. `fastdds discovery`) get their args only.
  const bool ours = c.spec.service_args;
  if (ours && !c.spec.config.empty()) {
    args.push_back("--config");
    args.push_back(c.spec.config);
  }
  if (ours) {
    args.push_back("--name");
    args.push_back(c.spec.name);
  }
  for (const auto& a : c.spec.args) args.push_back(a);

  std::map<std::string, std::string> env;
  for (char** e = environ; *e; ++e) {
    const std::string kv = *e;
    const auto eq = kv.find('=');
    if (eq != std::string::npos) env[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  if (!dep_.transport_profile.empty()) env["DVSLAM_TRANSPORT_PROFILE"] = dep_.transport_profile;
  if (dep_.domain_id >= 0) env["DVSLAM_DOMAIN_ID"] = std::to_string(dep_.domain_id);
  if (!dep_.discovery_server.empty()) env["DVSLAM_DISCOVERY_SERVER"] = dep_.discovery_server;
  if (!dep_.peers.empty()) env["DVSLAM_PEERS"] = dep_.peers;
  if (!dep_.security_dir.empty()) {
    env["DVSLAM_SECURITY_DIR"] = dep_.security_dir;
    env["DVSLAM_SECURITY_IDENTITY"] = c.spec.security_identity;
  }
  if (!opt_.state_dir.empty()) env["DVSLAM_STATE_DIR"] = opt_.state_dir;
  env["DVSLAM_EPOCH_WALL_NS"] = std::to_string(epoch_ns_);
  env["DVSLAM_RESTART_COUNT"] = std::to_string(c.report.restarts);
  for (const auto& [k, v] : c.spec.env) env[k] = v;
  std::vector<std::string> env_strings;
  for (const auto& [k, v] : env) env_strings.push_back(k + "=" + v);

  std::vector<char*> argv, envp;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);

  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, pipefd[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&fa, pipefd[1], STDERR_FILENO);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none, all;
  sigemptyset(&none);
  sigfillset(&all);
  posix_spawnattr_setsigmask(&attr, &none);  // children start with no blocked signals
  sigset_t dfl;
  sigemptyset(&dfl);
  sigaddset(&dfl, SIGINT);
  sigaddset(&dfl, SIGTERM);
  sigaddset(&dfl, SIGPIPE);
  posix_spawnattr_setsigdefault(&attr, &dfl);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, &attr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&attr);
  ::close(pipefd[1]);
  (void)all;
  if (rc != 0) {
    ::close(pipefd[0]);
    *opt_.out << "[launcher] cannot start " << c.spec.name << " (" << argv[0] << "): " << std::strerror(rc) << std::endl;
    c.finished = true;
    c.report.last_exit_code = 127;
    c.report.exit_codes.push_back(127);
    return;
  }
  ::fcntl(pipefd[0], F_SETFL, O_NONBLOCK);
  c.pid = pid;
  c.out_fd = pipefd[0];
  c.started_ns = core::steady_now_ns();
  c.restart_at_ns = 0;
  c.report.pid = pid;
  c.report.running = true;
  *opt_.out << "[launcher] started " << c.spec.name << " (pid " << pid << ")" << (c.report.restarts ? " — restart #" + std::to_string(c.report.restarts) : "")
            << std::endl;
}

void Supervisor::drain(Child& c, bool final_flush) {
  if (c.out_fd < 0) return;
  char buf[8192];
  for (;;) {
    const ssize_t n = ::read(c.out_fd, buf, sizeof(buf));
    if (n > 0) {
      c.partial.append(buf, static_cast<std::size_t>(n));
      continue;
    }
    if (n == 0) {  // EOF
      ::close(c.out_fd);
      c.out_fd = -1;
      final_flush = true;
    }
    break;
  }
  std::size_t pos;
  while ((pos = c.partial.find('\n')) != std::string::npos || (final_flush && !c.partial.empty())) {
    std::string line = pos == std::string::npos ? c.partial : c.partial.substr(0, pos);
    c.partial.erase(0, pos == std::string::npos ? c.partial.size() : pos + 1);
    if (opt_.echo_output) *opt_.out << "[" << c.spec.name << "] " << line << "\n";
    if (!opt_.log_dir.empty()) {
      auto& f = logs_[c.spec.name];
      if (!f) f = std::fopen((fs::path(opt_.log_dir) / (c.spec.name + ".log")).c_str(), "a");
      if (f) {
        std::fprintf(f, "%s\n", line.c_str());
        std::fflush(f);
      }
    }
    if (on_line) on_line(c.spec.name, line);
  }
  if (opt_.echo_output) opt_.out->flush();
}

void Supervisor::on_exit(Child& c, int status, const ::rusage& ru) {
  drain(c, true);
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  c.report.cpu_s += static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  c.report.max_rss_mb = std::max(c.report.max_rss_mb, static_cast<double>(ru.ru_maxrss) / 1024.0);
  c.report.last_exit_code = code;
  c.report.exit_codes.push_back(code);
  c.report.running = false;
  c.pid = -1;
  const double ran_s = core::to_seconds(core::steady_now_ns() - c.started_ns);
  *opt_.out << "[launcher] " << c.spec.name << " exited with code " << code
            << (WIFSIGNALED(status) ? std::string(" (") + strsignal(WTERMSIG(status)) + ")" : "") << " after " << ran_s << " s"
            << std::endl;
  if (stopping_) {
    c.finished = true;
    return;
  }
  const bool failed = code != 0;
  const bool restart = c.spec.restart == "always" || (c.spec.restart == "on-failure" && failed);
  if (!restart || c.report.restarts >= c.spec.max_restarts) {
    if (restart) *opt_.out << "[launcher] " << c.spec.name << " reached max_restarts (" << c.spec.max_restarts << "), giving up" << std::endl;
    c.finished = true;
    return;
  }
  c.consecutive_failures = ran_s > 30.0 ? 1 : c.consecutive_failures + 1;
  const double delay = backoff_s(c.consecutive_failures);
  c.restart_at_ns = core::steady_now_ns() + static_cast<core::TimeNs>(delay * 1e9);
  ++c.report.restarts;
  *opt_.out << "[launcher] restarting " << c.spec.name << " in " << delay << " s" << std::endl;
}

void Supervisor::reap(bool /*blocking_for_stop*/) {
  for (auto& c : children_) {
    if (c.pid <= 0) continue;
    int status = 0;
    struct rusage ru {};
    const pid_t r = ::wait4(c.pid, &status, WNOHANG, &ru);
    if (r == c.pid) on_exit(c, status, ru);
  }
}

bool Supervisor::poll(int timeout_ms) {
  const core::TimeNs now = core::steady_now_ns();
  for (auto& c : children_)
    if (!c.finished && c.pid <= 0 && c.restart_at_ns > 0 && now >= c.restart_at_ns && !stopping_) spawn(c);
  std::vector<pollfd> fds;
  std::vector<Child*> owners;
  for (auto& c : children_) {
    if (c.out_fd >= 0) {
      fds.push_back({c.out_fd, POLLIN, 0});
      owners.push_back(&c);
    }
  }
  if (!fds.empty()) {
    ::poll(fds.data(), fds.size(), timeout_ms);
  } else {
    std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
  }
  for (auto* c : owners) drain(*c, false);
  reap(false);
  for (const auto& c : children_)
    if (c.pid > 0 || (!c.finished && c.restart_at_ns > 0)) return true;
  return false;
}

bool Supervisor::sources_done() const {
  bool any = false;
  for (const auto& c : children_) {
    if (c.spec.role != "source") continue;
    any = true;
    if (!(c.finished && c.report.last_exit_code == 0)) return false;
  }
  return any;
}

void Supervisor::dump_stacks(const Child& c) const {
  // A hung shutdown is rare and hard to reproduce: keep every thread's stack for the next person, if
  // gdb is installed (logs/<name>.stacks.txt; bounded to 20 s).
  if (opt_.log_dir.empty() || std::system("command -v gdb >/dev/null 2>&1") != 0) return;
  const auto path = (fs::path(opt_.log_dir) / (c.spec.name + ".stacks.txt")).string();
  const std::string cmd = "timeout 20 gdb -p " + std::to_string(c.pid) + " -batch -ex 'thread apply all bt' > '" + path + "' 2>&1";
  if (std::system(cmd.c_str()) == 0) *opt_.out << "[launcher] " << c.spec.name << ": thread stacks in " << path << std::endl;
}

bool Supervisor::stop_all() {
  stopping_ = true;
  // A process that was just spawned may not have installed its signal handling yet (a SIGTERM then
  // kills it with the default action): give every child at least 0.5 s of life before asking it to stop.
  for (;;) {
    bool young = false;
    for (auto& c : children_) young |= c.pid > 0 && core::steady_now_ns() - c.started_ns < 500'000'000;
    if (!young) break;
    poll(20);
  }
  for (auto& c : children_)
    if (c.pid > 0) ::kill(c.pid, SIGTERM);
  const core::TimeNs deadline = core::steady_now_ns() + static_cast<core::TimeNs>(dep_.stop_timeout_s * 1e9);
  while (core::steady_now_ns() < deadline) {
    bool any = false;
    for (auto& c : children_) any |= c.pid > 0;
    if (!any) break;
    poll(50);
  }
  for (auto& c : children_) {
    if (c.pid > 0) {
      *opt_.out << "[launcher] " << c.spec.name << " did not stop within " << dep_.stop_timeout_s << " s: SIGKILL" << std::endl;
      dump_stacks(c);
      ::kill(c.pid, SIGKILL);
      int status = 0;
      struct rusage ru {};
      ::wait4(c.pid, &status, 0, &ru);
      on_exit(c, status, ru);
    }
  }
  // Other programs (service_args: false, e.g. `fastdds discovery`) have no SIGTERM handler: ended by
  // our own SIGTERM is their clean stop.
  for (auto& c : children_) {
    if (!c.spec.service_args && c.report.last_exit_code == 128 + SIGTERM) {
      c.report.last_exit_code = 0;
      if (!c.report.exit_codes.empty()) c.report.exit_codes.back() = 0;
    }
  }
  bool all_ok = true;
  for (const auto& c : children_) all_ok &= c.report.last_exit_code == 0;
  return all_ok;
}

bool Supervisor::signal_service(const std::string& name, int sig) {
  for (auto& c : children_)
    if (c.spec.name == name && c.pid > 0) return ::kill(c.pid, sig) == 0;
  return false;
}

std::vector<ServiceReport> Supervisor::reports() const {
  std::vector<ServiceReport> out;
  for (const auto& c : children_) out.push_back(c.report);
  return out;
}

}  // namespace dvslam::launcher
