#pragma once
/// odometry_bridge: turns wheel-odometry velocity samples (v, ω) into dead-reckoned, sequence-numbered
/// nav_msgs/Odometry on rt/dvslam/odom (pose + covariance grow by the unicycle model, ALGORITHMS.md §2).
/// Sources: `csv` (our `t_ns,v,w` files), `mrclam` (a robot's Odometry.dat), `udp` (the line protocol
/// below), `synthetic` (the simulated world's odometry stream).
///
/// UDP line protocol: each datagram holds one or more lines `t_ns v w` (ASCII, whitespace-separated,
/// '\n'-terminated; t_ns int64 nanoseconds of the encoder clock, v m/s, w rad/s). Malformed lines,
/// non-finite values and stamps that do not increase are rejected and counted; nothing is answered.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/options.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/datasets/kitti_raw.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/odometry_integrator.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::odometry_bridge {

struct Options {
  enum class Source { kSynthetic, kCsv, kMrclam, kUdp, kKittiOxts };
  static inline const core::EnumNames<Source> kSourceNames{{"synthetic", Source::kSynthetic}, {"csv", Source::kCsv},
                                                           {"mrclam", Source::kMrclam},       {"udp", Source::kUdp},
                                                           {"kitti_oxts", Source::kKittiOxts}};
  Source source{Source::kSynthetic};  ///< synthetic | csv | mrclam | udp | kitti_oxts
  std::string file;                 ///< csv / mrclam: the file; kitti_oxts: the KITTI raw drive folder
  /// kitti_oxts: the GPS/INS speed vf and yaw rate wu as wheel odometry, with the errors of a car's
  /// odometry added (datasets::OxtsOdometryOptions: 2 % scale, 0.3°/s yaw-rate bias, white noise).
  datasets::OxtsOdometryOptions oxts;
  /// Withhold the samples in these intervals (s of the source clock, pairs [a1, b1, a2, b2, ...]):
  /// a wheel-odometry dropout, counted "dropped.dropout" (tests the estimators' visual fallback).
  std::vector<double> dropout_s;
  std::string world{"default"};     ///< synthetic: world name or YAML path
  double seconds{0.0};              ///< synthetic: sequence length (0 = the world's default route)
  int laps{0};                      ///< synthetic: laps of the route (0 = the world's default)
  std::uint32_t seed{1};            ///< synthetic: noise seed
  std::string udp_bind{"127.0.0.1"};
  int udp_port{5600};
  double rate{1.0};                 ///< replay speed (1 = real time; ≤ 0 = as fast as possible)
  double start_delay_s{0.0};
  double sigma_v{0.02};             ///< assumed noise of v (m/s), for the published covariances
  double sigma_w{0.02};             ///< assumed noise of ω (rad/s)
  bool exact_arc{false};            ///< dead reckoning by exact arcs instead of Euler steps
  double max_gap_s{1.0};            ///< a larger gap between samples is integrated but counted "dropped.gap"
  std::string frame_id{"odom"};
  std::string child_frame_id{"base_link"};

  void load(core::ConfigNode& n);
  estimation::OdometryIntegratorOptions integrator() const {
    return {sigma_v, sigma_w, exact_arc, frame_id, child_frame_id};
  }
};

/// One velocity sample.
struct VelocitySample {
  core::TimeNs t_ns{0};
  double v{0}, w{0};
};

/// A source of velocity samples. next() blocks until a sample is due (paced by the source's clock),
/// returns nullopt at the end of the input or when stopped.
class VelocitySource {
 public:
  virtual ~VelocitySource() = default;
  virtual std::optional<VelocitySample> next(service::StopToken& stop) = 0;
};

/// Parse one `t_ns v w` line (also `t_ns,v,w`). Errors: "parse", "nan".
core::Result<VelocitySample> parse_velocity_line(const std::string& line);

std::unique_ptr<VelocitySource> make_source(const Options& opt, transport::ServiceCounters& counters);

class OdometryBridge final : public service::Service {
 public:
  OdometryBridge(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
};

}  // namespace dvslam::odometry_bridge
