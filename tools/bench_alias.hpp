#pragma once
// The benchmarks that moved to bench/ keep their old subcommands as aliases (`dvslam-place bench`,
// `dvslam-features bench|frontend`): the tool replaces itself with the benchmark binary that sits in its
// own directory (build/bin), passing the arguments on unchanged.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace dvslam::tools {

/// Replaces this process with `binary` from the directory of /proc/self/exe, run with `args` (without
/// argv[0]). Returns only when that fails: 127, after a message on stderr naming the missing binary.
inline int exec_sibling(const char* tool, const std::string& binary, const std::vector<std::string>& args) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::string path = ec ? binary : (self.parent_path() / binary).string();
  std::vector<std::string> words{path};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  ::execv(path.c_str(), argv.data());
  std::fprintf(stderr, "%s: error: cannot run %s: %s (the benchmark is built beside %s: build it)\n", tool,
               path.c_str(), std::strerror(errno), tool);
  return 127;
}

}  // namespace dvslam::tools
