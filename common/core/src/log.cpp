#include "dvslam/core/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <mutex>
#include <stdexcept>

namespace dvslam::core {
namespace {
std::mutex g_mutex;
spdlog::level::level_enum g_level = spdlog::level::info;
std::string g_tag;

void apply_pattern(spdlog::logger& l) {
  l.set_pattern(g_tag.empty() ? "[%H:%M:%S.%e] [%n] [%^%l%$] %v" : "[%H:%M:%S.%e] [" + g_tag + "/%n] [%^%l%$] %v");
}
}  // namespace

std::shared_ptr<spdlog::logger> logger(const std::string& name) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (auto l = spdlog::get(name)) return l;
  auto l = spdlog::stderr_color_mt(name);
  l->set_level(g_level);
  apply_pattern(*l);
  return l;
}

void set_log_level(const std::string& level) {
  const auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off") {
    throw std::invalid_argument("unknown log level '" + level + "' (trace|debug|info|warn|error|critical|off)");
  }
  std::lock_guard<std::mutex> lock(g_mutex);
  g_level = lvl;
  spdlog::apply_all([&](const std::shared_ptr<spdlog::logger>& l) { l->set_level(lvl); });
}

void set_log_pattern_tag(const std::string& tag) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_tag = tag;
  spdlog::apply_all([&](const std::shared_ptr<spdlog::logger>& l) { apply_pattern(*l); });
}

bool RateLimitedLog::should_log(const std::string& kind, long long now_ns, unsigned long long& suppressed) {
  for (auto& [k, e] : entries_) {
    if (k != kind) continue;
    if (now_ns - e.last_ns >= period_ns_) {
      suppressed = e.suppressed;
      e.suppressed = 0;
      e.last_ns = now_ns;
      return true;
    }
    ++e.suppressed;
    return false;
  }
  entries_.push_back({kind, Entry{now_ns, 0, true}});
  suppressed = 0;
  return true;
}

}  // namespace dvslam::core
