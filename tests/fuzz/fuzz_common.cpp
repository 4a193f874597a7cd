#include "fuzz_common.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace dvslam::fuzz {

void fail(const std::string& what) { throw Violation{what}; }

namespace detail {

void check_finite(double x, const std::string& what) { check(std::isfinite(x), what + ": non-finite value in an accepted result"); }

std::uint64_t& accepted() {
  static thread_local std::uint64_t n = 0;
  return n;
}

std::string bytes_of(const std::uint8_t* data, std::size_t size) {
  return size ? std::string(reinterpret_cast<const char*>(data), size) : std::string();
}

const std::string& scratch() {
  /// Removed at process exit (libFuzzer and the test both exit normally).
  struct Dir {
    std::string path;
    Dir() {
      const std::filesystem::path base = std::filesystem::exists("/dev/shm") ? std::filesystem::path("/dev/shm")
                                                                              : std::filesystem::temp_directory_path();
      const auto p = base / ("dvslam-fuzz-" + std::to_string(::getpid()));
      std::filesystem::create_directories(p);
      path = p.string();
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return dir.path;
}

std::string write_temp(const std::string& name, const std::string& bytes) {
  const std::string path = scratch() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

}  // namespace detail
}  // namespace dvslam::fuzz
