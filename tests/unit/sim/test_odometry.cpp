#include <gtest/gtest.h>

#include <cmath>

#include "dvslam/core/stats.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/world.hpp"

using namespace dvslam;

namespace {

const sim::World& world() {
  static const auto w = sim::World::load("office_loop");
  return *w;
}

double pose_error(const core::Pose2& a, const core::Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace

TEST(Odometry, NoiseFreeStreamIsTheTrueVelocityAtTheConfiguredRate) {
  const auto& traj = world().trajectory();
  sim::OdometrySimulator sim(traj, sim::OdometryOptions::noise_free(100.0));
  const auto s = sim.generate_all();
  ASSERT_EQ(s.size(), static_cast<std::size_t>(std::floor(traj.duration_s() * 100.0)) + 1);
  for (std::size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(s[k].t_ns, static_cast<core::TimeNs>(k) * 10'000'000);
    EXPECT_EQ(s[k].v, s[k].v_true);
    EXPECT_EQ(s[k].w, s[k].w_true);
    if (k % 97 == 0) {
      const auto st = traj.state(s[k].t_ns);
      EXPECT_EQ(s[k].v_true, st.v);
      EXPECT_EQ(s[k].w_true, st.w);
    }
  }
}

TEST(Odometry, DeadReckoningTheNoiseFreeStreamReproducesTheGroundTruth) {
  const auto& traj = world().trajectory();
  sim::OdometrySimulator sim(traj, sim::OdometryOptions::noise_free(100.0));
  const auto s = sim.generate_all();
  const auto euler = sim::dead_reckon(s, traj.pose(0));
  const auto mid = sim::dead_reckon(s, traj.pose(0), /*midpoint=*/true);
  double max_euler = 0, max_mid = 0, max_th = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    const core::Pose2 gt = traj.pose(s[k].t_ns);
    max_euler = std::max(max_euler, pose_error(euler[k], gt));
    max_mid = std::max(max_mid, pose_error(mid[k], gt));
    max_th = std::max(max_th, std::abs(core::wrap_angle(mid[k].theta - gt.theta)));
  }
  // Two laps (≈ 92 m): the Euler form of §2 drifts by its O(T) discretization error only; the
  // second-order form is essentially exact.
  EXPECT_LT(max_euler, 0.05);
  EXPECT_LT(max_mid, 2e-3);
  EXPECT_LT(max_th, 1e-4);
}

TEST(Odometry, NoiseBiasAndScaleHaveTheConfiguredStatistics) {
  const auto& traj = world().trajectory();
  sim::OdometryOptions o;
  o.sigma_v = 0.05;
  o.sigma_w = 0.02;
  o.bias_v = 0.01;
  o.bias_w = -0.003;
  o.scale_v = 0.02;
  o.seed = 7;
  sim::OdometrySimulator sim(traj, o);
  const auto s = sim.generate_all();
  std::vector<double> ev, ew;
  for (const auto& x : s) {
    ev.push_back(x.v - (1.0 + o.scale_v) * x.v_true);
    ew.push_back(x.w - x.w_true);
  }
  auto sd = [](const std::vector<double>& v) {
    const double m = core::mean(v);
    double q = 0;
    for (double x : v) q += (x - m) * (x - m);
    return std::sqrt(q / static_cast<double>(v.size() - 1));
  };
  const double n = static_cast<double>(s.size());
  EXPECT_NEAR(core::mean(ev), o.bias_v, 4 * o.sigma_v / std::sqrt(n));
  EXPECT_NEAR(core::mean(ew), o.bias_w, 4 * o.sigma_w / std::sqrt(n));
  EXPECT_NEAR(sd(ev), o.sigma_v, 0.03 * o.sigma_v);
  EXPECT_NEAR(sd(ew), o.sigma_w, 0.03 * o.sigma_w);
}

TEST(Odometry, SlipEventsOverReportOneWheel) {
  const auto& traj = world().trajectory();
  sim::OdometryOptions o = sim::OdometryOptions::noise_free(100.0);
  o.slip_rate_hz = 0.2;
  o.slip_duration_s = 0.5;
  o.slip_factor = 0.3;
  o.seed = 3;
  sim::OdometrySimulator sim(traj, o);
  const auto s = sim.generate_all();
  std::size_t slipping = 0;
  for (const auto& x : s) {
    if (!x.slipping) {
      EXPECT_EQ(x.v, x.v_true);
      continue;
    }
    ++slipping;
    // One wheel ×1.3: the measured v exceeds the true v by 15 % of that wheel's speed, and ω changes
    // by ±0.3·wheel speed / track width.
    if (x.v_true > 0.3) {
      EXPECT_GT(x.v, x.v_true * 1.1);
      EXPECT_GT(std::abs(x.w - x.w_true), 0.1);
    }
  }
  // Expected fraction ≈ rate·duration / (1 + rate·duration) ≈ 9 %; allow a wide band.
  const double frac = static_cast<double>(slipping) / static_cast<double>(s.size());
  EXPECT_GT(frac, 0.03);
  EXPECT_LT(frac, 0.2);
}

TEST(Odometry, DeterministicForASeed) {
  const auto& traj = world().trajectory();
  sim::OdometryOptions o;
  o.bias_walk_v = 0.01;
  o.slip_rate_hz = 0.1;
  o.seed = 11;
  const auto a = sim::OdometrySimulator(traj, o).generate_all();
  const auto b = sim::OdometrySimulator(traj, o).generate_all();
  o.seed = 12;
  const auto c = sim::OdometrySimulator(traj, o).generate_all();
  ASSERT_EQ(a.size(), b.size());
  bool differs = false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].v, b[k].v);
    EXPECT_EQ(a[k].w, b[k].w);
    differs = differs || a[k].v != c[k].v;
  }
  EXPECT_TRUE(differs);
}

TEST(Odometry, OnlyWhenMovingSilencesTheRobotAtRest) {
  const auto& traj = world().trajectory();
  sim::OdometryOptions o;
  o.only_when_moving = true;
  sim::OdometrySimulator sim(traj, o);
  const auto first = sim.next();
  ASSERT_TRUE(first);
  EXPECT_EQ(first->v, 0.0);
  EXPECT_EQ(first->w, 0.0);
}

TEST(Odometry, RejectsBadOptions) {
  const auto& traj = world().trajectory();
  sim::OdometryOptions o;
  o.rate_hz = 0;
  EXPECT_THROW(sim::OdometrySimulator(traj, o), core::ConfigError);
  o = {};
  o.sigma_v = -1;
  EXPECT_THROW(sim::OdometrySimulator(traj, o), core::ConfigError);
}
