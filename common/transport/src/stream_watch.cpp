#include "dvslam/transport/stream_watch.hpp"

#include <algorithm>
#include <cmath>

namespace dvslam::transport {

namespace {
double seconds(StreamWatch::Clock::duration d) { return std::chrono::duration<double>(d).count(); }

/// Adds (topic, s) to `out`, or keeps the longer wait when the topic is already listed.
void merge(std::vector<StreamWatch::Finding>& out, const std::string& topic, double s) {
  for (auto& f : out) {
    if (f.topic != topic) continue;
    f.waited_s = std::max(f.waited_s, s);
    return;
  }
  out.push_back({topic, s});
}
}  // namespace

StreamWatch::StreamWatch(Clock::duration grace) : grace_(grace) {}

std::uint64_t StreamWatch::add(const std::string& topic, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::uint64_t id = next_id_++;
  readers_[id] = Reader{topic, 0, now, false, -1};
  return id;
}

void StreamWatch::remove(std::uint64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  readers_.erase(id);
}

void StreamWatch::matched(std::uint64_t id, int writers, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = readers_.find(id);
  if (it == readers_.end()) return;
  Reader& r = it->second;
  if (writers > 0 && r.writers <= 0 && r.reported) {
    r.recovered_after_s = seconds(now - r.without_since);
    r.reported = false;
  }
  if (writers <= 0 && r.writers > 0) r.without_since = now;
  r.writers = writers;
}

StreamWatch::Check StreamWatch::check(Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  Check c;
  // A topic has a writer when any of its readers has one; the others may still be matching.
  std::map<std::string, bool> has_writer;
  for (const auto& [id, r] : readers_) has_writer[r.topic] = has_writer[r.topic] || r.writers > 0;
  std::map<std::string, bool> newly;
  for (auto& [id, r] : readers_) {
    if (r.recovered_after_s >= 0) {
      merge(c.recovered, r.topic, r.recovered_after_s);
      r.recovered_after_s = -1;
    }
    if (has_writer[r.topic] || now - r.without_since < grace_) continue;
    merge(c.without_writer, r.topic, seconds(now - r.without_since));
    auto [slot, inserted] = newly.emplace(r.topic, !r.reported);
    if (!inserted) slot->second = slot->second && !r.reported;
    r.reported = true;
  }
  for (const auto& f : c.without_writer)
    if (newly[f.topic]) c.newly_without_writer.push_back(f);
  auto by_topic = [](const Finding& a, const Finding& b) { return a.topic < b.topic; };
  std::sort(c.without_writer.begin(), c.without_writer.end(), by_topic);
  std::sort(c.newly_without_writer.begin(), c.newly_without_writer.end(), by_topic);
  std::sort(c.recovered.begin(), c.recovered.end(), by_topic);
  return c;
}

std::string StreamWatch::describe(const std::vector<Finding>& findings) {
  std::string out;
  for (const auto& f : findings) {
    if (!out.empty()) out += ", ";
    out += f.topic + " (" + std::to_string(static_cast<long long>(std::floor(f.waited_s))) + " s)";
  }
  return out;
}

}  // namespace dvslam::transport
