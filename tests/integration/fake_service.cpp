// A stand-in service for the launcher tests. Behaviour from $FAKE_MODE:
//   source:      print a few lines and exit 0
//   worker:      run until SIGTERM, then exit 0
//   crash_once:  first start (DVSLAM_RESTART_COUNT=0) abort()s after 0.2 s, later starts behave as worker
//   stubborn:    ignore SIGTERM (the launcher must SIGKILL it)
//   env:         print DVSLAM_TRANSPORT_PROFILE=<value> and exit 0 (a source)
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <thread>

namespace {
volatile std::sig_atomic_t g_term = 0;
void on_term(int) { g_term = 1; }
}  // namespace

int main(int argc, char** argv) {
  const char* m0 = std::getenv("FAKE_MODE");
  std::signal(SIGTERM, (m0 && std::string(m0) == "stubborn") ? SIG_IGN : on_term);
  std::signal(SIGINT, on_term);
  std::string name = "fake";
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--name") == 0) name = argv[i + 1];
  const char* m = std::getenv("FAKE_MODE");
  const std::string mode = m ? m : "worker";
  const int restarts = std::getenv("DVSLAM_RESTART_COUNT") ? std::atoi(std::getenv("DVSLAM_RESTART_COUNT")) : 0;
  std::cout << "hello from " << name << " mode " << mode << " restart " << restarts << std::endl;
  std::cerr << "epoch " << (std::getenv("DVSLAM_EPOCH_WALL_NS") ? "set" : "unset") << std::endl;
  if (mode == "env") {
    const char* p = std::getenv("DVSLAM_TRANSPORT_PROFILE");
    std::cout << "DVSLAM_TRANSPORT_PROFILE=" << (p ? p : "<unset>") << std::endl;
    return 0;
  }
  if (mode == "source") {
    for (int i = 0; i < 3; ++i) std::cout << "frame " << i << std::endl;
    return 0;
  }
  if (mode == "crash_once" && restarts == 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::abort();
  }
  while (!g_term) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::cout << name << " stopping cleanly" << std::endl;
  return 0;
}
