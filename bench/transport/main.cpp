// dvslam-bench-transport: the baseline for the pipeline's latency figures — raw Fast DDS
// publish → receive latency of the pipeline's own payloads (a 640×480 mono8 image, a FeatureFrame of
// N features) through common/transport with the same QoS profiles, between two processes.
//   dvslam-bench-transport --payload image --count 300 --rate 10    (spawns its own subscriber)
// Prints JSON: {"payload","bytes","profile","count","received","latency_ms_p50","latency_ms_p99"}.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "dvslam/core/messages.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/transport/participant.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/transport/wire.hpp"

extern char** environ;

namespace {
using namespace dvslam;

core::Image make_image(int w, int h) {
  core::Image img;
  img.width = static_cast<std::uint32_t>(w);
  img.height = static_cast<std::uint32_t>(h);
  img.step = img.width;
  img.data.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (std::size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<std::uint8_t>((i * 2654435761u) >> 24);
  return img;
}

core::FeatureFrame make_features(int n) {
  core::FeatureFrame f;
  f.camera_id = "stereo";
  f.image_width = 640;
  f.image_height = 480;
  f.fx = f.fy = 450;
  f.cx = 320;
  f.cy = 240;
  f.baseline = 0.12;
  for (int i = 0; i < n; ++i) {
    core::Feature x;
    x.u = static_cast<float>(i % 640);
    x.v = static_cast<float>(i % 480);
    x.scale = 2.0f;
    for (std::size_t k = 0; k < x.descriptor.size(); ++k) x.descriptor[k] = 0.1f;
    x.has_point = true;
    x.point_B = Eigen::Vector3d(2, 0.1, 0.5);
    x.cov_B = Eigen::Matrix3d::Identity() * 1e-4;
    x.track_id = static_cast<std::uint64_t>(i + 1);
    f.features.push_back(x);
  }
  return f;
}

/// The sample's CDR-serialized size (what goes on the wire, without RTPS headers).
template <class T>
std::size_t payload_bytes(const T& msg) {
  using W = transport::Wire<T>;
  return W::Type::getCdrSerializedSize(W::to_wire(msg));
}

template <class T>
int subscribe(transport::Participant& p, const std::string& topic, const std::string& stream, int count, double timeout_s) {
  std::mutex m;
  std::vector<double> lat;
  transport::SubscriberOptions so;
  so.check_stamp_order = false;
  transport::Subscriber<T> sub(
      p, topic, stream, nullptr,
      [&](T&&, const transport::SampleMeta& meta) {
        std::lock_guard<std::mutex> lock(m);
        lat.push_back(static_cast<double>(core::wall_now_ns() - meta.source_wall_ns) * 1e-6);
      },
      so);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(m);
      if (static_cast<int>(lat.size()) >= count) break;
    }
    if (std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::lock_guard<std::mutex> lock(m);
  // One line for the parent: received count and the latencies' percentiles.
  std::printf("%zu %.6f %.6f\n", lat.size(), core::percentile(lat, 0.5), core::percentile(lat, 0.99));
  return 0;
}

template <class T>
int publish(transport::Participant& p, const std::string& topic, const std::string& stream, T msg, int count, double rate) {
  transport::Publisher<T> pub(p, topic, stream);
  if (!pub.wait_for_readers(1, std::chrono::seconds(20))) {
    std::cerr << "dvslam-bench-transport: no subscriber matched\n";
    return 3;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto period = std::chrono::duration<double>(1.0 / rate);
  auto next = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    msg.header.stamp_ns = static_cast<core::TimeNs>(i + 1) * 100'000'000;
    pub.publish(msg);
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
    std::this_thread::sleep_until(next);
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dvslam-bench-transport: raw Fast DDS publish -> receive latency of the pipeline's payloads (baseline)"};
  std::string payload = "image", role = "both", profile = "dvslam_local";
  int count = 300, features = 300, width = 640, height = 480;
  double rate = 10;
  app.add_option("--payload", payload, "image (width×height mono8) | features (FeatureFrame of --features)")
      ->check(CLI::IsMember({"image", "features"}))
      ->capture_default_str();
  app.add_option("--role", role, "both (spawn a subscriber process, then publish) | pub | sub")
      ->check(CLI::IsMember({"both", "pub", "sub"}))
      ->capture_default_str();
  app.add_option("--profile", profile, "participant profile of deploy/qos.xml")->capture_default_str();
  app.add_option("--count", count, "samples")->check(CLI::Range(1, 1000000))->capture_default_str();
  app.add_option("--rate", rate, "samples per second")->check(CLI::Range(0.1, 10000.0))->capture_default_str();
  app.add_option("--features", features, "features per FeatureFrame")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--width", width, "image width")->check(CLI::Range(1, 10000))->capture_default_str();
  app.add_option("--height", height, "image height")->check(CLI::Range(1, 10000))->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const std::string topic = "rt/dvslam/bench/" + payload;
  const std::string stream = payload == "image" ? transport::topics::qos::kImage : transport::topics::qos::kFeatures;
  try {
    if (role == "both") {
      // The subscriber is a separate process (no intra-process shortcut), reporting on a pipe.
      int fd[2];
      if (::pipe(fd) != 0) return 1;
      posix_spawn_file_actions_t fa;
      posix_spawn_file_actions_init(&fa);
      posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
      posix_spawn_file_actions_addclose(&fa, fd[0]);
      std::vector<std::string> args = {argv[0], "--role", "sub", "--payload", payload, "--profile", profile, "--count",
                                       std::to_string(count)};
      std::vector<char*> cargs;
      for (auto& a : args) cargs.push_back(a.data());
      cargs.push_back(nullptr);
      pid_t pid = 0;
      if (posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, cargs.data(), environ) != 0) return 1;
      ::close(fd[1]);
      transport::ParticipantOptions po;
      po.name = "bench-pub";
      po.profile = profile;
      transport::Participant p(po);
      const int rc = payload == "image" ? publish(p, topic, stream, make_image(width, height), count, rate)
                                        : publish(p, topic, stream, make_features(features), count, rate);
      char buf[256] = {0};
      const auto n = ::read(fd[0], buf, sizeof(buf) - 1);
      int status = 0;
      ::waitpid(pid, &status, 0);
      std::size_t received = 0;
      double p50 = 0, p99 = 0;
      if (n <= 0 || std::sscanf(buf, "%zu %lf %lf", &received, &p50, &p99) != 3) {
        std::cerr << "dvslam-bench-transport: subscriber reported nothing\n";
        return 4;
      }
      nlohmann::json j{{"payload", payload},
                       {"bytes", payload == "image" ? payload_bytes(make_image(width, height)) : payload_bytes(make_features(features))},
                       {"profile", profile},
                       {"count", count},
                       {"rate_hz", rate},
                       {"received", received},
                       {"latency_ms_p50", p50},
                       {"latency_ms_p99", p99}};
      std::cout << j.dump() << "\n";
      return rc;
    }
    transport::ParticipantOptions po;
    po.name = "bench-" + role;
    po.profile = profile;
    transport::Participant p(po);
    if (role == "sub")
      return payload == "image" ? subscribe<core::Image>(p, topic, stream, count, 30.0 + count / rate)
                                : subscribe<core::FeatureFrame>(p, topic, stream, count, 30.0 + count / rate);
    return payload == "image" ? publish(p, topic, stream, make_image(width, height), count, rate)
                              : publish(p, topic, stream, make_features(features), count, rate);
  } catch (const std::exception& e) {
    std::cerr << "dvslam-bench-transport: " << e.what() << "\n";
    return 2;
  }
}
