#pragma once
/// Logging: one named spdlog logger per module / service, all writing to stderr.
#include <spdlog/spdlog.h>

#include <memory>
#include <string>

namespace dvslam::core {

/// The logger called `name` (created on first use, with the process-wide level).
std::shared_ptr<spdlog::logger> logger(const std::string& name);

/// Set the level of every logger (existing and future): trace|debug|info|warn|error|critical|off.
/// Throws std::invalid_argument for an unknown name.
void set_log_level(const std::string& level);

/// Prefix every line with `tag` (e.g. the service instance name) — used by services.
void set_log_pattern_tag(const std::string& tag);

/// Logs a message of a given kind at most once per `period_s`, with the count of suppressed ones:
/// used for rejected samples so a flood of garbage cannot flood the log.
class RateLimitedLog {
 public:
  explicit RateLimitedLog(double period_s = 5.0) : period_ns_(static_cast<long long>(period_s * 1e9)) {}
  /// Returns true when the caller should log now; `suppressed` is the number skipped since last time.
  bool should_log(const std::string& kind, long long now_ns, unsigned long long& suppressed);

 private:
  struct Entry {
    long long last_ns{0};
    unsigned long long suppressed{0};
    bool seen{false};
  };
  long long period_ns_;
  std::vector<std::pair<std::string, Entry>> entries_;
};

}  // namespace dvslam::core
