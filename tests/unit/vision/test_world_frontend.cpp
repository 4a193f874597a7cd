// Exploration (temporary): front-end statistics on rendered frames of the default world.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "dvslam/core/stats.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/sim/world.hpp"
#include "dvslam/vision/frontend.hpp"
#include "dvslam/vision/odometry_prior.hpp"

using namespace dvslam;

namespace {
vision::StereoCalibration calib_of(const core::StereoRig& rig) {
  vision::StereoCalibration c;
  c.left = rig.left;
  c.right = rig.left;
  c.T_R_L.translation() = Eigen::Vector3d(-rig.baseline, 0, 0);
  c.T_B_L = rig.T_B_C;
  c.rectified = true;
  return c;
}
}  // namespace

TEST(WorldExplore, Triangulation) {
  auto world = sim::World::load("office_loop");
  sim::StereoRenderer ren(world);
  vision::StereoFrontendOptions fo;
  fo.track = false;
  vision::StereoFrontend fe(fo, calib_of(world->rig()));
  std::map<int, std::vector<double>> d2_by_oct;
  std::vector<double> d2, dz, dz_sig;
  std::size_t n = 0, inside = 0, obj = 0;
  const double T = world->trajectory().duration_s();
  for (double t = 1.0; t < T; t += 4.0) {
    const auto tn = core::from_seconds(t);
    auto f = ren.render(tn);
    auto fr = fe.process(f.left, f.right, tn);
    ASSERT_TRUE(fr.ok());
    const core::Isometry3 T_B_W = f.T_W_B.inverse();
    for (std::size_t i = 0; i < fr->features.size(); ++i) {
      const auto& ft = fr->features[i];
      if (!ft.has_point) continue;
      auto hit = ren.surface_point(tn, sim::Eye::kLeft, ft.u, ft.v);
      if (!hit) continue;
      if (hit->object >= 0) ++obj;
      const Eigen::Vector3d e = ft.point_B - T_B_W * hit->point_W;
      const double m2 = e.dot(ft.cov_B.ldlt().solve(e));
      d2.push_back(m2);
      ++n;
      inside += m2 <= 9.0;
      const int oct = static_cast<int>(std::round(std::log2(std::max(1.0f, ft.scale / 1.6f))));
      d2_by_oct[oct].push_back(m2);
      const Eigen::Vector3d pC = world->rig().T_B_C.inverse() * ft.point_B;
      dz.push_back(pC.z() - hit->distance);
      dz_sig.push_back((pC.z() - hit->distance) / std::sqrt((world->rig().T_B_C.linear().transpose() * ft.cov_B * world->rig().T_B_C.linear())(2, 2)));
    }
  }
  std::printf("points %zu inside3sigma %.4f objects %zu d2 median %.3f p90 %.3f p99 %.3f\n", n, double(inside) / n, obj,
              core::median(d2), core::percentile(d2, 0.9), core::percentile(d2, 0.99));
  std::vector<double> adz;
  for (double x : dz_sig) adz.push_back(std::fabs(x));
  std::printf("|dz/sigma| median %.3f p90 %.3f p99 %.3f\n", core::median(adz), core::percentile(adz, 0.9), core::percentile(adz, 0.99));
  for (auto& [o, v] : d2_by_oct)
    std::printf(" oct~%d n=%zu d2 median %.3f p95 %.3f\n", o, v.size(), core::median(v), core::percentile(v, 0.95));
}

TEST(WorldExplore, Tracking) {
  auto world = sim::World::load("office_loop");
  sim::StereoRenderer ren(world);
  const vision::StereoFrontendOptions fo;
  vision::StereoFrontend fe(fo, calib_of(world->rig()));
  sim::OdometrySimulator odo(world->trajectory(), world->odometry_options());
  vision::OdometryPrior prior(100000);
  core::Pose2 p;
  std::vector<sim::OdometrySample> samples = odo.generate_all();
  {
    auto dr = sim::dead_reckon(samples, core::Pose2());
    for (std::size_t i = 0; i < samples.size(); ++i) prior.add(samples[i].t_ns, dr[i]);
  }
  struct Tr {
    Eigen::Vector3d p_W;
    int object;
    int n{0}, n_dyn{0};
    bool last_dyn{false};
    int len{0};
    std::string votes;
    double t0{0};
    std::vector<double> c2;
  };
  std::map<std::uint64_t, Tr> tracks;
  std::map<int, std::vector<double>> err_by_oct;
  const double T0 = 2.0, T1 = 32.0;
  core::TimeNs tprev = -1;
  for (double t = T0; t < T1; t += 0.1) {
    const auto tn = core::from_seconds(t);
    auto f = ren.render(tn);
    const core::Isometry3 Tpc = tprev < 0 ? core::Isometry3::Identity() : *prior.relative(tprev, tn);
    auto fr = fe.process(f.left, f.right, tn, Tpc);
    ASSERT_TRUE(fr.ok());
    tprev = tn;
    const core::Isometry3 T_C_W = f.T_W_CL.inverse();
    for (const auto& ft : fr->features) {
      auto it = tracks.find(ft.track_id);
      if (it == tracks.end()) {
        auto hit = ren.surface_point(tn, sim::Eye::kLeft, ft.u, ft.v);
        if (!hit) continue;
        Tr tr;
        tr.p_W = hit->point_W;
        tr.object = hit->object;
        tr.t0 = t;
        it = tracks.emplace(ft.track_id, tr).first;
      }
      Tr& tr = it->second;
      tr.len = ft.track_length;
      for (const auto& ts : fe.tracker().tracks())
        if (ts.id == ft.track_id) {
          tr.votes.clear();
          for (auto v : ts.votes) tr.votes += v ? '1' : '0';
          if (ts.anchor_frames == 0 || true) tr.c2.push_back(ts.last_anchor_chi2);
        }
      if (ft.has_point) {
        ++tr.n;
        tr.n_dyn += ft.dynamic;
        tr.last_dyn = ft.dynamic;
      }
      if (tr.object < 0 && ft.track_length > 1) {
        auto uv = world->rig().left.project(T_C_W * tr.p_W);
        if (uv) {
          const double e = (*uv - Eigen::Vector2d(ft.u, ft.v)).norm();
          const int oct = static_cast<int>(std::round(std::log2(std::max(1.0f, ft.scale / 1.6f))));
          err_by_oct[oct].push_back(e);
        }
      }
    }
  }
  for (auto& [o, v] : err_by_oct)
    std::printf(" oct~%d n=%zu reproj err median %.3f p90 %.3f p99 %.3f\n", o, v.size(), core::median(v), core::percentile(v, 0.9),
                core::percentile(v, 0.99));
  std::size_t mov = 0, mov_dyn = 0, mov_any = 0, stat = 0, stat_dyn = 0, stat_any = 0;
  std::vector<double> lens;
  for (auto& [id, tr] : tracks) {
    if (tr.n < 5) continue;
    lens.push_back(tr.len);
    if (tr.object >= 0) {
      if (!tr.last_dyn) {
        std::printf("  missed moving track %llu obj %d t0 %.1f len %d n %d votes %s c2:", (unsigned long long)id, tr.object, tr.t0, tr.len, tr.n, tr.votes.c_str());
        for (double c : tr.c2) std::printf(" %.1f", c);
        std::printf("\n");
      }
      ++mov;
      mov_dyn += tr.last_dyn;
      mov_any += tr.n_dyn > 0;
    } else {
      if (tr.last_dyn && stat_dyn < 15) {
        std::printf("  static labelled %llu t0 %.1f len %d n %d votes %s c2:", (unsigned long long)id, tr.t0, tr.len, tr.n, tr.votes.c_str());
        for (double c : tr.c2) std::printf(" %.1f", c);
        std::printf("\n");
      }
      ++stat;
      stat_dyn += tr.last_dyn;
      stat_any += tr.n_dyn > 0;
    }
  }
  std::printf("tracks>=5: %zu, length median %.1f p90 %.1f; moving %zu: last-dyn %zu any %zu; static %zu: last-dyn %zu any %zu\n",
              lens.size(), core::median(lens), core::percentile(lens, 0.9), mov, mov_dyn, mov_any, stat, stat_dyn, stat_any);
}
