#include "dvslam/odometry_bridge/odometry_bridge.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dvslam/service/source_clock.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/transport/pubsub.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::odometry_bridge {

void Options::load(core::ConfigNode& n) {
  n.get_enum("source", source, kSourceNames);
  n.get("file", file);
  n.get("world", world);
  n.get("seconds", seconds, core::Range{0, 1e7});
  n.get("laps", laps, core::Range{0, 1000});
  n.get("seed", seed);
  n.get("udp_bind", udp_bind);
  n.get("udp_port", udp_port, core::Range{1, 65535});
  n.get("rate", rate, core::Range{-1, 1000});
  n.get("start_delay_s", start_delay_s, core::Range{0, 3600});
  n.get("sigma_v", sigma_v, core::Range{0, 10});
  n.get("sigma_w", sigma_w, core::Range{0, 10});
  n.get("exact_arc", exact_arc);
  n.get("max_gap_s", max_gap_s, core::Range{0, 3600, false, true});
  n.get("frame_id", frame_id);
  n.get("child_frame_id", child_frame_id);
  auto ox = n.child("oxts");
  oxts.load(ox);
  n.get("dropout_s", dropout_s);
  if (dropout_s.size() % 2 != 0) n.fail("dropout_s", "expected pairs [begin, end, ...] (s)");
  for (std::size_t i = 0; i + 1 < dropout_s.size(); i += 2)
    if (!(dropout_s[i + 1] > dropout_s[i])) n.fail("dropout_s", "each interval's end must exceed its begin");
  if ((source == Source::kCsv || source == Source::kMrclam || source == Source::kKittiOxts) && file.empty())
    n.fail("file", "source '" + core::enum_name(kSourceNames, source) + "' needs a file" +
                       std::string(source == Source::kKittiOxts ? " (the KITTI raw drive folder)" : ""));
}

// ---------------------------------------------------------------- parsing
core::Result<VelocitySample> parse_velocity_line(const std::string& line) {
  std::string s = line;
  for (char& c : s)
    if (c == ',' || c == '\t' || c == '\r') c = ' ';
  std::istringstream in(s);
  std::string ts, vs, ws, extra;
  if (!(in >> ts >> vs >> ws)) return core::make_error("parse", "expected 't_ns v w', got '" + line.substr(0, 80) + "'");
  if (in >> extra) return core::make_error("parse", "trailing text in '" + line.substr(0, 80) + "'");
  char* end = nullptr;
  errno = 0;
  const long long t = std::strtoll(ts.c_str(), &end, 10);
  if (*end != '\0' || errno != 0) return core::make_error("parse", "bad stamp '" + ts.substr(0, 40) + "' (int64 ns expected)");
  const double v = std::strtod(vs.c_str(), &end);
  if (*end != '\0') return core::make_error("parse", "bad v '" + vs.substr(0, 40) + "'");
  const double w = std::strtod(ws.c_str(), &end);
  if (*end != '\0') return core::make_error("parse", "bad w '" + ws.substr(0, 40) + "'");
  if (!std::isfinite(v) || !std::isfinite(w)) return core::make_error("nan", "non-finite velocity in '" + line.substr(0, 80) + "'");
  if (t < 0) return core::make_error("bad_stamp", "negative stamp");
  return VelocitySample{t, v, w};
}

namespace {

/// Replays a whole file, paced by a SourceClock relative to its first stamp.
class FileSource final : public VelocitySource {
 public:
  FileSource(std::vector<VelocitySample> samples, const Options& opt)
      : samples_(std::move(samples)), clock_(opt.rate, opt.start_delay_s) {}
  std::optional<VelocitySample> next(service::StopToken& stop) override {
    if (i_ >= samples_.size()) return std::nullopt;
    const auto& s = samples_[i_];
    if (!clock_.wait_until(s.t_ns - samples_.front().t_ns, stop)) return std::nullopt;
    ++i_;
    return s;
  }

 private:
  std::vector<VelocitySample> samples_;
  service::SourceClock clock_;
  std::size_t i_{0};
};

std::vector<VelocitySample> read_csv(const std::string& path, transport::ServiceCounters& counters) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open odometry file '" + path + "'");
  std::vector<VelocitySample> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#' || (lineno == 1 && line.find("t_ns") != std::string::npos)) continue;
    auto r = parse_velocity_line(line);
    if (!r) {
      counters.rejected(r.error().kind);
      core::logger("odometry_bridge")->warn("{}:{}: {}", path, lineno, r.error().detail);
      continue;
    }
    if (!out.empty() && r->t_ns <= out.back().t_ns) {
      counters.rejected("out_of_order");
      continue;
    }
    out.push_back(*r);
  }
  if (out.empty()) throw std::runtime_error("odometry file '" + path + "' holds no valid samples");
  return out;
}

/// MRCLAM Robot<N>_Odometry.dat: '#' header lines, then `time[s] v w`.
std::vector<VelocitySample> read_mrclam(const std::string& path, transport::ServiceCounters& counters) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open MRCLAM odometry file '" + path + "'");
  std::vector<VelocitySample> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    double t = 0, v = 0, w = 0;
    if (!(ss >> t >> v >> w) || !std::isfinite(t) || !std::isfinite(v) || !std::isfinite(w)) {
      counters.rejected("parse");
      continue;
    }
    const auto t_ns = static_cast<core::TimeNs>(std::llround(t * 1e9));
    if (!out.empty() && t_ns <= out.back().t_ns) {
      counters.rejected("out_of_order");
      continue;
    }
    out.push_back({t_ns, v, w});
  }
  if (out.empty()) throw std::runtime_error("MRCLAM odometry file '" + path + "' holds no samples");
  return out;
}

/// KITTI raw OXTS records as wheel odometry, on the images' clock (relative to image_00's first stamp).
std::vector<VelocitySample> read_kitti_oxts(const Options& opt) {
  namespace fs = std::filesystem;
  const fs::path drive = fs::path(opt.file).filename() == "oxts" ? fs::path(opt.file).parent_path() : fs::path(opt.file);
  core::TimeNs t0 = 0;
  for (const char* cam : {"image_00", "image_02"}) {
    std::error_code ec;
    if (!fs::is_regular_file(drive / cam / "timestamps.txt", ec)) continue;
    auto t = datasets::read_kitti_timestamps((drive / cam / "timestamps.txt").string());
    if (!t) throw std::runtime_error("kitti_oxts: " + t.error().detail);
    t0 = t->front();
    break;
  }
  auto recs = datasets::read_kitti_oxts((drive / "oxts").string(), t0);
  if (!recs) throw std::runtime_error("kitti_oxts: " + recs.error().detail);
  if (t0 == 0 && !recs->empty()) {  // no image stamps: the first OXTS sample is t = 0
    const core::TimeNs first = recs->front().t_ns;
    for (auto& r : *recs) r.t_ns -= first;
  }
  std::vector<VelocitySample> out;
  for (const auto& s : datasets::oxts_odometry(*recs, opt.oxts)) out.push_back({s.t_ns, s.v, s.w});
  if (out.empty()) throw std::runtime_error("kitti_oxts: " + opt.file + " holds no OXTS records");
  core::logger("odometry_bridge")->info("KITTI OXTS {}: {} samples over {:.1f} s (scale_v {}, bias_w {} rad/s, sigma_v {}, sigma_w {})",
                                        opt.file, out.size(), core::to_seconds(out.back().t_ns - out.front().t_ns), opt.oxts.scale_v,
                                        opt.oxts.bias_w, opt.oxts.sigma_v, opt.oxts.sigma_w);
  return out;
}

/// Receives the line protocol on a UDP socket.
class UdpSource final : public VelocitySource {
 public:
  UdpSource(const Options& opt, transport::ServiceCounters& counters) : counters_(counters) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("udp: cannot create socket");
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(opt.udp_port));
    if (::inet_pton(AF_INET, opt.udp_bind.c_str(), &addr.sin_addr) != 1) {
      ::close(fd_);
      throw std::runtime_error("udp: bad bind address '" + opt.udp_bind + "'");
    }
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
      ::close(fd_);
      throw std::runtime_error("udp: cannot bind " + opt.udp_bind + ":" + std::to_string(opt.udp_port));
    }
    core::logger("odometry_bridge")->info("listening for 't_ns v w' datagrams on udp {}:{}", opt.udp_bind, opt.udp_port);
  }
  ~UdpSource() override { ::close(fd_); }

  std::optional<VelocitySample> next(service::StopToken& stop) override {
    while (!stop.stop_requested()) {
      if (!pending_.empty()) {
        auto s = pending_.front();
        pending_.erase(pending_.begin());
        return s;
      }
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      char buf[65536];
      const ssize_t n = ::recv(fd_, buf, sizeof(buf) - 1, 0);
      if (n <= 0) continue;
      std::istringstream lines(std::string(buf, static_cast<std::size_t>(n)));
      std::string line;
      while (std::getline(lines, line)) {
        if (line.empty() || line == "\r") continue;
        counters_.received();
        auto r = parse_velocity_line(line);
        if (!r) {
          counters_.rejected(r.error().kind);
          continue;
        }
        if (last_ && r->t_ns <= *last_) {
          counters_.rejected(r->t_ns == *last_ ? "duplicate" : "out_of_order");
          continue;
        }
        last_ = r->t_ns;
        pending_.push_back(*r);
      }
    }
    return std::nullopt;
  }

 private:
  transport::ServiceCounters& counters_;
  int fd_{-1};
  std::vector<VelocitySample> pending_;
  std::optional<core::TimeNs> last_;
};

/// The simulated world's wheel odometry (its `odometry:` noise model, seeded), paced in real time.
class SyntheticSource final : public VelocitySource {
 public:
  explicit SyntheticSource(const Options& opt) : clock_(opt.rate, opt.start_delay_s) {
    sim::WorldOverrides ov;
    if (opt.laps > 0) ov.laps = opt.laps;
    world_ = sim::World::load(opt.world, ov);
    sim::OdometryOptions oo = world_->odometry_options();
    oo.seed = opt.seed;
    std::optional<core::TimeNs> end;
    if (opt.seconds > 0) end = core::from_seconds(opt.seconds);
    sim_ = std::make_unique<sim::OdometrySimulator>(world_->trajectory(), oo, 0, end);
    core::logger("odometry_bridge")->info("synthetic odometry of world '{}' at {} Hz (sigma_v {}, sigma_w {}, seed {})", world_->name(),
                                          oo.rate_hz, oo.sigma_v, oo.sigma_w, oo.seed);
  }
  std::optional<VelocitySample> next(service::StopToken& stop) override {
    auto s = sim_->next();
    if (!s) return std::nullopt;
    if (!clock_.wait_until(s->t_ns, stop)) return std::nullopt;
    return VelocitySample{s->t_ns, s->v, s->w};
  }

 private:
  std::shared_ptr<const sim::World> world_;
  std::unique_ptr<sim::OdometrySimulator> sim_;
  service::SourceClock clock_;
};

}  // namespace

std::unique_ptr<VelocitySource> make_source(const Options& opt, transport::ServiceCounters& counters) {
  if (opt.source == Options::Source::kCsv) return std::make_unique<FileSource>(read_csv(opt.file, counters), opt);
  if (opt.source == Options::Source::kMrclam) return std::make_unique<FileSource>(read_mrclam(opt.file, counters), opt);
  if (opt.source == Options::Source::kUdp) return std::make_unique<UdpSource>(opt, counters);
  if (opt.source == Options::Source::kKittiOxts) return std::make_unique<FileSource>(read_kitti_oxts(opt), opt);
  return std::make_unique<SyntheticSource>(opt);
}

// ---------------------------------------------------------------- service
OdometryBridge::OdometryBridge(const Options& opt, service::Context& ctx) : opt_(opt) {
  // One deployment file for any KITTI raw drive (./dvslam demo --sequence kitti:DIR --odometry oxts).
  if (const char* dir = std::getenv("DVSLAM_SEQUENCE_DIR"); dir && *dir && opt_.source == Options::Source::kKittiOxts) opt_.file = dir;
  if (opt_.source == Options::Source::kKittiOxts) opt_.file = ctx.resolve(opt_.file);
}

int OdometryBridge::run(service::Context& ctx) {
  transport::Publisher<core::Odometry> pub(ctx.participant, transport::topics::kOdometry, transport::topics::qos::kOdometry);
  auto source = make_source(opt_, *ctx.counters);
  estimation::OdometryIntegrator reckoner(opt_.integrator());
  std::optional<core::TimeNs> last;
  std::uint64_t published = 0;
  while (auto s = source->next(ctx.stop)) {
    if (opt_.source != Options::Source::kUdp) ctx.counters->received();
    bool withheld = false;
    for (std::size_t i = 0; i + 1 < opt_.dropout_s.size(); i += 2)
      withheld = withheld || (core::to_seconds(s->t_ns) >= opt_.dropout_s[i] && core::to_seconds(s->t_ns) < opt_.dropout_s[i + 1]);
    if (withheld) {
      ctx.counters->dropped("dropout");
      continue;
    }
    if (last && core::to_seconds(s->t_ns - *last) > opt_.max_gap_s) ctx.counters->dropped("gap");
    last = s->t_ns;
    if (pub.publish(reckoner.add(s->t_ns, s->v, s->w))) {
      ctx.counters->processed();
      ++published;
    } else {
      ctx.counters->dropped("publish_failed");
    }
    if (published % 1000 == 1) ctx.log->debug("published {} odometry samples", published);
  }
  ctx.log->info("published {} odometry samples; final dead-reckoned pose ({:.3f}, {:.3f}, {:.3f})", published,
                reckoner.pose().x, reckoner.pose().y, reckoner.pose().theta);
  // Give reliable readers a moment to receive the last samples before the writer goes away.
  for (int i = 0; i < 20 && !ctx.stop.stop_requested() && pub.matched() > 0; ++i) ctx.stop.wait_for(std::chrono::milliseconds(50));
  return 0;
}

}  // namespace dvslam::odometry_bridge
