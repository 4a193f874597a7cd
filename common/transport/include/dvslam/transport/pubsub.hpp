#pragma once
/// Typed publishers and subscribers (RAII). Publisher<T> / Subscriber<T> take and deliver the core
/// message types of common/core and convert at the boundary; Subscriber validates every sample
/// (Wire<T>::from_wire, per-writer stamp order), counts and rate-limit-logs the rejected ones and
/// never delivers them. RawWriter / RawReader work on the generated DDS types directly (tests,
/// interoperability, fault injection).
#include <fastdds/dds/core/status/SubscriptionMatchedStatus.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <string>

#include "dvslam/core/log.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/transport/counters.hpp"
#include "dvslam/transport/participant.hpp"
#include "dvslam/transport/wire.hpp"

namespace dvslam::transport {

/// Where a sample came from and when.
struct SampleMeta {
  std::uint64_t writer_id{0};       ///< hash of the writer's GUID (stable for the writer's lifetime)
  std::uint64_t sequence{0};        ///< the writer's DDS sequence number (gaps = lost samples)
  core::TimeNs source_wall_ns{0};   ///< the writer's source timestamp (wall clock)
  core::TimeNs received_wall_ns{0}; ///< wall clock at reception
};

namespace detail {
std::uint64_t guid_hash(const eprosima::fastrtps::rtps::GUID_t& g);
SampleMeta make_meta(const eprosima::fastdds::dds::SampleInfo& info);
/// Debug log of a (un)match on an endpoint: "reader rt/dvslam/features: 2 writers matched (+1)".
void log_match(const std::string& topic, bool reader, int current, int change);
}  // namespace detail

/// A DataWriter of the generated type `DdsT` on `topic`, with the "<stream>_writer" QoS profile.
template <class DdsT, class PubSubT>
class RawWriter {
 public:
  RawWriter(Participant& participant, const std::string& topic, const std::string& stream)
      : participant_(participant), topic_name_(topic) {
    listener_.topic = topic;
    topic_ = participant_.acquire_topic(topic, eprosima::fastdds::dds::TypeSupport(new PubSubT()));
    writer_ = participant_.publisher()->create_datawriter(topic_, participant_.writer_qos(stream), &listener_,
                                                          eprosima::fastdds::dds::StatusMask::publication_matched());
    if (!writer_) {
      participant_.release_topic(topic_);
      throw TransportError("cannot create a data writer on '" + topic + "' with profile " + stream + "_writer");
    }
  }
  ~RawWriter() {
    // Empty the history in one call first: Fast DDS 2.9's deinit releases a deep history (odometry:
    // 1000 samples) one sample at a time while the periodic heartbeat computes gaps over the holes it
    // leaves under the same lock; with readers across a slow link a service's shutdown took > 10 s
    // (stacks: RTPSWriter::release_change vs StatefulWriter::add_gaps_for_holes_in_history_).
    std::size_t removed = 0;
    writer_->clear_history(&removed);
    participant_.publisher()->delete_datawriter(writer_);
    participant_.release_topic(topic_);
  }
  RawWriter(const RawWriter&) = delete;
  RawWriter& operator=(const RawWriter&) = delete;

  /// Publish one sample; false when the middleware refused it (e.g. history full, timeout).
  bool write(const DdsT& sample) {
    const bool ok = writer_->write(const_cast<DdsT*>(&sample));
    if (ok) ++written_;
    return ok;
  }
  /// Number of matched readers right now.
  int matched() const { return listener_.matched.load(); }
  std::uint64_t written() const { return written_; }
  const std::string& topic() const { return topic_name_; }
  /// Block until at least `n` readers matched or the timeout expires; true if matched.
  bool wait_for_readers(int n, std::chrono::milliseconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (matched() < n) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  eprosima::fastdds::dds::DataWriter* dds() { return writer_; }

 private:
  struct Listener : eprosima::fastdds::dds::DataWriterListener {
    std::string topic;
    std::atomic<int> matched{0};
    void on_publication_matched(eprosima::fastdds::dds::DataWriter*,
                                const eprosima::fastdds::dds::PublicationMatchedStatus& s) override {
      matched = s.current_count;
      detail::log_match(topic, false, s.current_count, s.current_count_change);
    }
  };
  Participant& participant_;
  std::string topic_name_;
  eprosima::fastdds::dds::Topic* topic_{nullptr};
  eprosima::fastdds::dds::DataWriter* writer_{nullptr};
  Listener listener_;
  std::uint64_t written_{0};
};

/// A DataReader of the generated type `DdsT`; `handler` is called on the middleware's listener thread
/// for every valid sample.
template <class DdsT, class PubSubT>
class RawReader {
 public:
  using Handler = std::function<void(DdsT&&, const SampleMeta&)>;

  RawReader(Participant& participant, const std::string& topic, const std::string& stream, Handler handler)
      : participant_(participant), listener_(std::move(handler)) {
    listener_.topic = topic;
    // Watched from before it exists, so that a match reported while it is created is not lost.
    listener_.streams = &participant_.streams();
    listener_.watch_id = participant_.streams().add(topic);
    topic_ = participant_.acquire_topic(topic, eprosima::fastdds::dds::TypeSupport(new PubSubT()));
    reader_ = participant_.subscriber()->create_datareader(
        topic_, participant_.reader_qos(stream), &listener_,
        eprosima::fastdds::dds::StatusMask::data_available() << eprosima::fastdds::dds::StatusMask::subscription_matched()
                                                             << eprosima::fastdds::dds::StatusMask::sample_lost()
                                                             << eprosima::fastdds::dds::StatusMask::liveliness_changed());
    if (!reader_) {
      participant_.streams().remove(listener_.watch_id);
      participant_.release_topic(topic_);
      throw TransportError("cannot create a data reader on '" + topic + "' with profile " + stream + "_reader");
    }
  }
  ~RawReader() {
    // Detach the listener first so no callback runs while we tear down.
    reader_->set_listener(nullptr);
    participant_.streams().remove(listener_.watch_id);
    participant_.subscriber()->delete_datareader(reader_);
    participant_.release_topic(topic_);
  }
  RawReader(const RawReader&) = delete;
  RawReader& operator=(const RawReader&) = delete;

  int matched() const { return listener_.matched.load(); }
  /// Samples the middleware reports lost (best-effort gaps).
  std::uint64_t lost() const { return listener_.lost.load(); }
  /// Writers currently alive on this topic (liveliness).
  int alive_writers() const { return listener_.alive.load(); }
  bool wait_for_writers(int n, std::chrono::milliseconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (matched() < n) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  eprosima::fastdds::dds::DataReader* dds() { return reader_; }

 private:
  struct Listener : eprosima::fastdds::dds::DataReaderListener {
    explicit Listener(Handler h) : handler(std::move(h)) {}
    void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
      DdsT sample;
      eprosima::fastdds::dds::SampleInfo info;
      while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
        if (!info.valid_data) continue;
        if (handler) handler(std::move(sample), detail::make_meta(info));
        sample = DdsT();
      }
    }
    void on_subscription_matched(eprosima::fastdds::dds::DataReader*,
                                 const eprosima::fastdds::dds::SubscriptionMatchedStatus& s) override {
      matched = s.current_count;
      streams->matched(watch_id, s.current_count);
      detail::log_match(topic, true, s.current_count, s.current_count_change);
    }
    void on_sample_lost(eprosima::fastdds::dds::DataReader*, const eprosima::fastdds::dds::SampleLostStatus& s) override {
      lost = static_cast<std::uint64_t>(s.total_count);
    }
    void on_liveliness_changed(eprosima::fastdds::dds::DataReader*,
                               const eprosima::fastdds::dds::LivelinessChangedStatus& s) override {
      alive = s.alive_count;
    }
    Handler handler;
    std::string topic;
    StreamWatch* streams{nullptr};
    std::uint64_t watch_id{0};
    std::atomic<int> matched{0};
    std::atomic<int> alive{0};
    std::atomic<std::uint64_t> lost{0};
  };
  Participant& participant_;
  eprosima::fastdds::dds::Topic* topic_{nullptr};
  eprosima::fastdds::dds::DataReader* reader_{nullptr};
  Listener listener_;
};

/// Publishes core messages of type T.
template <class T>
class Publisher {
 public:
  Publisher(Participant& participant, const std::string& topic, const std::string& stream)
      : writer_(participant, topic, stream) {}
  bool publish(const T& msg) { return writer_.write(Wire<T>::to_wire(msg)); }
  int matched() const { return writer_.matched(); }
  std::uint64_t published() const { return writer_.written(); }
  bool wait_for_readers(int n, std::chrono::milliseconds timeout) const { return writer_.wait_for_readers(n, timeout); }
  const std::string& topic() const { return writer_.topic(); }

 private:
  RawWriter<typename Wire<T>::Type, typename Wire<T>::PubSubType> writer_;
};

struct SubscriberOptions {
  Limits limits;
  /// Reject samples whose header stamp is not after the previous one of the same writer
  /// ("out_of_order" / "duplicate"). Types without a header stamp are never checked.
  bool check_stamp_order{true};
  /// Take-style queue depth (when no callback is given); the oldest sample is dropped when full.
  std::size_t queue_depth{200};
  /// Name used in log lines (defaults to the topic).
  std::string name;
};

/// A received, validated sample.
template <class T>
struct Received {
  T msg;
  SampleMeta meta;
};

/// Subscribes to core messages of type T. With a callback, every valid sample is delivered on the
/// middleware thread; without, samples queue up for take() / wait_take().
template <class T>
class Subscriber {
 public:
  using Callback = std::function<void(T&&, const SampleMeta&)>;

  Subscriber(Participant& participant, const std::string& topic, const std::string& stream,
             std::shared_ptr<ServiceCounters> counters = nullptr, Callback callback = nullptr,
             SubscriberOptions options = {})
      : opt_(std::move(options)),
        counters_(counters ? std::move(counters) : std::make_shared<ServiceCounters>()),
        callback_(std::move(callback)),
        log_(core::logger("transport")),
        name_(opt_.name.empty() ? topic : opt_.name),
        reader_(participant, topic, stream,
                [this](typename Wire<T>::Type&& w, const SampleMeta& meta) { on_sample(std::move(w), meta); }) {}

  ~Subscriber() = default;

  /// The next queued sample, if any (take-style use).
  std::optional<Received<T>> take() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (queue_.empty()) return std::nullopt;
    Received<T> r = std::move(queue_.front());
    queue_.pop_front();
    return r;
  }
  /// Wait up to `timeout` for a sample.
  std::optional<Received<T>> wait_take(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [&] { return !queue_.empty(); });
    if (queue_.empty()) return std::nullopt;
    Received<T> r = std::move(queue_.front());
    queue_.pop_front();
    return r;
  }
  std::size_t queued() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return queue_.size();
  }

  std::uint64_t accepted() const { return accepted_.load(); }
  std::uint64_t rejected() const { return rejected_.load(); }
  int matched() const { return reader_.matched(); }
  std::uint64_t lost() const { return reader_.lost(); }
  int alive_writers() const { return reader_.alive_writers(); }
  bool wait_for_writers(int n, std::chrono::milliseconds timeout) const { return reader_.wait_for_writers(n, timeout); }
  ServiceCounters& counters() { return *counters_; }

 private:
  void reject(const core::Error& e) {
    ++rejected_;
    counters_->rejected(e.kind);
    unsigned long long suppressed = 0;
    std::lock_guard<std::mutex> lock(log_mutex_);
    if (limiter_.should_log(e.kind, core::steady_now_ns(), suppressed)) {
      log_->warn("{}: rejected a sample ({}: {}){}", name_, e.kind, e.detail,
                 suppressed ? " — " + std::to_string(suppressed) + " more of this kind suppressed" : "");
    }
  }

  void on_sample(typename Wire<T>::Type&& w, const SampleMeta& meta) {
    counters_->received();
    auto r = Wire<T>::from_wire(w, opt_.limits);
    if (!r) return reject(r.error());
    if (opt_.check_stamp_order) {
      if (auto st = Wire<T>::stamp(*r)) {
        std::optional<core::Error> order_error;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          auto it = last_stamp_.find(meta.writer_id);
          if (it != last_stamp_.end() && *st == it->second) {
            order_error = core::make_error("duplicate", "stamp " + std::to_string(*st) + " repeats the previous one");
          } else if (it != last_stamp_.end() && *st < it->second) {
            order_error = core::make_error("out_of_order",
                                           "stamp " + std::to_string(*st) + " is older than " + std::to_string(it->second));
          } else {
            last_stamp_[meta.writer_id] = *st;
          }
        }
        if (order_error) return reject(*order_error);
      }
    }
    ++accepted_;
    if (callback_) {
      callback_(std::move(r).value(), meta);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (queue_.size() >= opt_.queue_depth) {
        queue_.pop_front();
        counters_->dropped("queue_full");
      }
      queue_.push_back(Received<T>{std::move(r).value(), meta});
    }
    cv_.notify_one();
  }

  SubscriberOptions opt_;
  std::shared_ptr<ServiceCounters> counters_;
  Callback callback_;
  std::shared_ptr<spdlog::logger> log_;
  std::string name_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Received<T>> queue_;
  std::map<std::uint64_t, core::TimeNs> last_stamp_;
  std::atomic<std::uint64_t> accepted_{0}, rejected_{0};
  std::mutex log_mutex_;
  core::RateLimitedLog limiter_{5.0};
  // Declared last: destroyed first, so no callback can run on a half-destroyed subscriber.
  RawReader<typename Wire<T>::Type, typename Wire<T>::PubSubType> reader_;
};

}  // namespace dvslam::transport
