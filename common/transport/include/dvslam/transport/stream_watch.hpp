#pragma once
/// Which readers of a participant have had no writer, and for how long: the diagnosis of a deployment
/// whose services do not discover each other (mismatched transport profiles, a Discovery Server only
/// one side uses, a missing service), which otherwise shows as a service waiting silently for a stream.
///
/// Plain logic, no DDS: the Participant registers each reader here (RawReader does it) and reports its
/// matched-writer count; the StatusReporter asks which readers have been without a writer for longer
/// than the grace period, puts them on the status topic (`transport.no_writer`, the message) and logs
/// them once. Every reader a service creates is for a stream it needs (optional inputs are not
/// subscribed at all), so every reader is watched. Thread-safe.
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace dvslam::transport {

class StreamWatch {
 public:
  using Clock = std::chrono::steady_clock;

  /// One topic without writer: since when (s, at the time of the check).
  struct Finding {
    std::string topic;
    double waited_s{0};
  };
  struct Check {
    /// Every topic whose readers have had no writer for at least the grace period (by topic name;
    /// a topic read by several readers is listed once, with the longest wait).
    std::vector<Finding> without_writer;
    /// Those reported for the first time since they last had a writer (log these).
    std::vector<Finding> newly_without_writer;
    /// Topics reported earlier that have a writer again; waited_s: how long they had none.
    std::vector<Finding> recovered;
  };

  /// `grace`: how long a reader may wait for its first writer (or for one to come back) before it is
  /// reported. ≤ 0: report at the first check.
  explicit StreamWatch(Clock::duration grace = std::chrono::seconds(5));

  /// A reader of `topic` exists from `now` on, without writer; returns its handle.
  std::uint64_t add(const std::string& topic, Clock::time_point now = Clock::now());
  /// The reader is gone (unknown handles are ignored).
  void remove(std::uint64_t id);
  /// The reader's matched-writer count is now `writers` (0: it lost its last writer at `now`).
  void matched(std::uint64_t id, int writers, Clock::time_point now = Clock::now());
  /// The readers' state at `now`; updates which topics count as reported.
  Check check(Clock::time_point now = Clock::now());

  Clock::duration grace() const { return grace_; }
  /// "rt/dvslam/odom (7 s), rt/dvslam/features (7 s)".
  static std::string describe(const std::vector<Finding>& findings);

 private:
  struct Reader {
    std::string topic;
    int writers{0};
    Clock::time_point without_since;  ///< creation, or when the last writer went away
    bool reported{false};             ///< part of a without_writer report not yet recovered
    double recovered_after_s{-1};     ///< ≥ 0: matched again after this long, not yet reported
  };
  Clock::duration grace_;
  std::mutex mutex_;
  std::uint64_t next_id_{1};
  std::map<std::uint64_t, Reader> readers_;
};

}  // namespace dvslam::transport
