#pragma once
// One measurement in a forked child (the benchmarks of bench/estimators): its peak RSS and its
// allocator state are its own, and a crash does not take the benchmark down. The child runs `work`
// and writes its JSON to a pipe; an exception becomes error_row(what). A child that dies without
// writing anything gives error_row("child process died (status N)").
#include <sys/wait.h>
#include <unistd.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace dvslam::tools::bench {

inline nlohmann::json run_in_child(const std::function<nlohmann::json()>& work,
                                   const std::function<nlohmann::json(const std::string&)>& error_row) {
  int fd[2];
  if (pipe(fd) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    close(fd[0]);
    std::string text;
    try {
      text = work().dump();
    } catch (const std::exception& e) {
      text = error_row(e.what()).dump();
    }
    std::size_t off = 0;
    while (off < text.size()) {
      const ssize_t w = write(fd[1], text.data() + off, text.size() - off);
      if (w <= 0) break;
      off += static_cast<std::size_t>(w);
    }
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  std::string text;
  char buf[65536];
  ssize_t r;
  while ((r = read(fd[0], buf, sizeof buf)) > 0) text.append(buf, static_cast<std::size_t>(r));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (text.empty()) return error_row("child process died (status " + std::to_string(status) + ")");
  return nlohmann::json::parse(text);
}

}  // namespace dvslam::tools::bench
