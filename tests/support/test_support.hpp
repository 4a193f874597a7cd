#pragma once
/// Helpers shared by the test suites: locating the repository, the build and the shared real data.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace dvslam::test {

inline std::string source_dir() { return DVSLAM_SOURCE_DIR; }
inline std::string binary_dir() { return DVSLAM_BINARY_DIR; }
inline std::string bin(const std::string& name) { return std::string(DVSLAM_BINARY_DIR) + "/bin/" + name; }

/// The shared recorded data (../shared/data beside the repository, or $DVSLAM_DATA_DIR).
inline std::string data_dir() {
  if (const char* env = std::getenv("DVSLAM_DATA_DIR")) return env;
  return (std::filesystem::path(DVSLAM_SOURCE_DIR) / ".." / "shared" / "data").lexically_normal().string();
}

/// A path inside the shared data; tests fail (not skip) when it is missing, since CI has the data.
inline std::string data_path(const std::string& rel) { return data_dir() + "/" + rel; }

/// A DDS domain id no other test process on this machine holds (100..199): each call locks one
/// /tmp/dvslam-test-domain-<id>.lock for the lifetime of the process, so parallel ctest runs never
/// see each other's samples.
inline int unique_domain() {
  if (const char* d = std::getenv("DVSLAM_TEST_DOMAIN")) return std::atoi(d);
  const int start = static_cast<int>(::getpid() % 100);
  for (int k = 0; k < 100; ++k) {
    const int id = 100 + (start + k) % 100;
    const std::string path = "/tmp/dvslam-test-domain-" + std::to_string(id) + ".lock";
    const int fd = ::open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0666);
    if (fd < 0) continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return id;  // fd intentionally kept open: the lock lives with us
    ::close(fd);
  }
  return 100 + start;
}

/// A fresh scratch directory for one test.
inline std::string scratch_dir(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() / ("dvslam-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

/// A file's bytes ("" when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}
/// Writes `bytes` to `path`, replacing it (for corrupt-file tests).
inline void spit(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

/// One run of a built program: its exit code and stdout (stderr discarded).
struct ToolRun {
  int code{0};
  std::string out;
};
inline ToolRun run_bin(const std::string& binary, const std::string& args) {
  const std::string cmd = bin(binary) + " " + args + " 2>/dev/null";
  ToolRun r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {-1, ""};
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace dvslam::test
