#include "dvslam/eval/figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>

#include "dvslam/core/stats.hpp"

namespace dvslam::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string g(double v) {
  if (!std::isfinite(v)) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

/// The part of an over-time series that every run reaches (runs end at different times in the
/// simulation's random paths; averages over the last few runs only are noise).
MonteCarlo::OverTime common_horizon(const MonteCarlo::OverTime& o) {
  MonteCarlo::OverTime c = o;
  int full = 0;
  for (int r : o.runs) full = std::max(full, r);
  std::size_t n = 0;
  while (n < o.runs.size() && o.runs[n] == full) ++n;
  for (auto* v : {&c.t_s, &c.rmse_x, &c.rmse_y, &c.rmse_theta, &c.rmse_position, &c.anees}) v->resize(std::min(v->size(), n));
  c.runs.resize(n);
  const double t_end = n > 0 ? o.t_s[n - 1] : 0.0;
  std::size_t nm = 0;
  while (nm < c.map_t_s.size() && c.map_t_s[nm] <= t_end) ++nm;
  c.map_t_s.resize(nm);
  c.map_rmse.resize(nm);
  return c;
}

}  // namespace

cv::Scalar filter_color(const std::string& f) {
  if (f == "truth") return {0, 0, 0};
  if (f == "odometry") return {40, 40, 220};
  if (f == "ekf") return {200, 110, 20};
  if (f == "svsf") return {40, 160, 40};
  if (f == "asvsf") return {170, 50, 170};
  if (f == "eif") return {20, 150, 230};
  if (f == "seif") return {150, 150, 20};
  std::size_t h = 0;
  for (char c : f) h = h * 31 + static_cast<unsigned char>(c);
  return palette(static_cast<int>(h % 8));
}

core::Status write_trajectory_csv(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs, int stride) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) return core::make_error("io", "cannot write '" + path + "'");
  f << "t_s,truth_x,truth_y,truth_theta";
  for (const auto& r : runs) {
    const auto& n = r.filter;
    f << ',' << n << "_x," << n << "_y," << n << "_theta," << n << "_sigma_x," << n << "_sigma_y," << n << "_sigma_theta";
  }
  f << '\n';
  if (runs.empty()) return core::Ok{};
  const auto& ref = runs.front().result.steps;
  for (std::size_t k = 0; k < ref.size(); k += static_cast<std::size_t>(std::max(1, stride))) {
    const auto t = ref[k].t_ns;
    f << g(core::to_seconds(t - seq.t0_ns));
    const auto gt = interpolate_pose(seq.ground_truth, t, 0.5);
    if (gt) f << ',' << g(gt->x) << ',' << g(gt->y) << ',' << g(gt->theta);
    else f << ",,,";
    for (const auto& r : runs) {
      if (k < r.result.steps.size() && r.result.steps[k].t_ns == t) {
        const auto& s = r.result.steps[k];
        f << ',' << g(s.pose.x) << ',' << g(s.pose.y) << ',' << g(s.pose.theta) << ',' << g(std::sqrt(std::max(0.0, s.P(0, 0)))) << ','
          << g(std::sqrt(std::max(0.0, s.P(1, 1)))) << ',' << g(std::sqrt(std::max(0.0, s.P(2, 2))));
      } else {
        f << ",,,,,,";
      }
    }
    f << '\n';
  }
  if (!f) return core::make_error("io", "write failed: '" + path + "'");
  return core::Ok{};
}

core::Status plot_trajectories(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs,
                               const std::string& title) {
  Axes ax;
  ax.title = title.empty() ? "trajectories" : title + ": trajectories and maps";
  ax.xlabel = "x (m)";
  ax.ylabel = "y (m)";
  ax.equal_aspect = true;
  Series truth;
  truth.label = "ground truth";
  truth.color = filter_color("truth");
  truth.thickness = 2;
  for (const auto& p : seq.ground_truth) {
    if (p.t_ns < seq.t0_ns || p.t_ns > seq.end_ns) continue;
    truth.x.push_back(p.pose.x);
    truth.y.push_back(p.pose.y);
  }
  ax.series.push_back(std::move(truth));
  for (const auto& r : runs) {
    Series s;
    s.label = r.filter;
    s.color = filter_color(r.filter);
    s.thickness = r.filter == "odometry" ? 1 : 1;
    for (const auto& st : r.result.steps) {
      s.x.push_back(st.pose.x);
      s.y.push_back(st.pose.y);
    }
    ax.series.push_back(std::move(s));
  }
  Series lm;
  lm.label = "true landmarks";
  lm.style = Series::Style::kMarkers;
  lm.marker = cv::MARKER_TILTED_CROSS;
  lm.color = filter_color("truth");
  lm.thickness = 2;
  for (const auto& l : seq.landmarks) {
    lm.x.push_back(l.position.x());
    lm.y.push_back(l.position.y());
  }
  ax.series.push_back(std::move(lm));
  for (const auto& r : runs) {
    if (r.result.final_map.empty()) continue;
    Series m;
    m.label = r.filter + " map";
    m.style = Series::Style::kMarkers;
    m.marker = cv::MARKER_DIAMOND;
    m.marker_size = 6;
    m.color = filter_color(r.filter);
    for (const auto& l : r.result.final_map) {
      if (l.mean.size() < 2 || l.kind == estimation::LandmarkKind::kInverseDepth) continue;
      m.x.push_back(l.mean(0));
      m.y.push_back(l.mean(1));
    }
    ax.series.push_back(std::move(m));
  }
  return save_png(path, render_axes(ax, {1000, 860}));
}

core::Status plot_rmse_over_time(const std::string& path, const std::vector<FilterMonteCarlo>& filters, const std::string& title) {
  struct Panel {
    const char* name;
    const char* unit;
    std::vector<double> MonteCarlo::OverTime::*y;
  };
  const Panel panels[] = {{"RMSE x", "m", &MonteCarlo::OverTime::rmse_x},
                          {"RMSE y", "m", &MonteCarlo::OverTime::rmse_y},
                          {"RMSE theta", "rad", &MonteCarlo::OverTime::rmse_theta},
                          {"RMSE position", "m", &MonteCarlo::OverTime::rmse_position}};
  std::vector<FilterMonteCarlo> cut = filters;
  for (auto& f : cut) f.over_time = common_horizon(f.over_time);
  std::vector<Axes> axes;
  for (const auto& p : panels) {
    Axes ax;
    ax.title = p.name;
    ax.xlabel = "time (s)";
    ax.ylabel = p.unit;
    for (const auto& f : cut) {
      Series s;
      s.label = f.filter;
      s.color = filter_color(f.filter);
      s.x = f.over_time.t_s;
      s.y = f.over_time.*(p.y);
      ax.series.push_back(std::move(s));
    }
    axes.push_back(std::move(ax));
  }
  Axes map;
  map.title = "RMSE map";
  map.xlabel = "time (s)";
  map.ylabel = "m";
  for (const auto& f : cut) {
    if (f.over_time.map_rmse.empty() || f.filter == "odometry") continue;
    Series s;
    s.label = f.filter;
    s.color = filter_color(f.filter);
    s.x = f.over_time.map_t_s;
    s.y = f.over_time.map_rmse;
    map.series.push_back(std::move(s));
  }
  axes.push_back(std::move(map));
  // The same without dead reckoning, whose error dwarfs the filters'.
  Axes zoom;
  zoom.title = "RMSE position (SLAM filters)";
  zoom.xlabel = "time (s)";
  zoom.ylabel = "m";
  for (const auto& f : cut) {
    if (f.filter == "odometry") continue;
    Series s;
    s.label = f.filter;
    s.color = filter_color(f.filter);
    s.x = f.over_time.t_s;
    s.y = f.over_time.rmse_position;
    zoom.series.push_back(std::move(s));
  }
  axes.push_back(std::move(zoom));
  return save_png(path, render_grid(axes, 3, {560, 380}, title.empty() ? "" : title + ": RMSE over time"));
}

core::Status plot_nees(const std::string& path, const std::vector<FilterMonteCarlo>& filters, const std::string& title) {
  Axes ax;
  ax.title = (title.empty() ? std::string() : title + ": ") +
             "ANEES of the pose (per dof; 1 = consistent; moving average of 21 samples)";
  ax.xlabel = "time (s)";
  ax.ylabel = "ANEES";
  ax.log_y = true;
  for (const auto& f : filters) {
    const auto o = common_horizon(f.over_time);
    Series s;
    s.label = f.filter;
    s.color = filter_color(f.filter);
    s.x = o.t_s;
    // Centred moving average over 21 samples: single samples of the ANEES of a few dozen runs are
    // noisy; the summary's exit time uses the same window.
    s.y.assign(o.anees.size(), std::numeric_limits<double>::quiet_NaN());
    for (std::size_t k = 10; k + 10 < o.anees.size(); ++k) {
      double m = 0.0;
      for (std::size_t i = k - 10; i <= k + 10; ++i) m += o.anees[i];
      s.y[k] = m / 21.0;
    }
    if (o.anees.size() < 21) s.y = o.anees;
    ax.series.push_back(std::move(s));
  }
  if (!filters.empty()) {
    const auto& b = filters.front().summary.anees_bounds;
    char lab[96];
    std::snprintf(lab, sizeof lab, "95%% interval, %d runs", filters.front().summary.runs);
    ax.hlines.push_back({b.hi, {90, 90, 90}, lab, true});
    ax.hlines.push_back({b.lo, {90, 90, 90}, "", true});
    ax.hlines.push_back({1.0, {170, 170, 170}, "", false});
  }
  return save_png(path, render_axes(ax, {1100, 600}).clone());
}

core::Status plot_psi(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs, const std::string& title) {
  Axes psi;
  psi.title = "ASVSF: diag(Psi) per update (Fig. 8)";
  psi.xlabel = "time (s)";
  psi.ylabel = "Psi_ii";
  psi.log_y = true;
  Axes err;
  err.title = "a posteriori error |e_bar| per update, mean per step (Fig. 7)";
  err.xlabel = "time (s)";
  err.ylabel = "|e_bar|";
  err.log_y = true;
  for (const auto& r : runs) {
    bool any_psi = false;
    for (const auto& st : r.result.steps) any_psi |= !st.psi_diagonal.empty();
    if (any_psi) {
      for (int i = 0; i < 3; ++i) {
        Series s;
        s.label = "Psi_" + std::to_string(i + 1) + std::to_string(i + 1);
        s.color = palette(i);
        for (const auto& st : r.result.steps) {
          if (st.psi_diagonal.empty()) continue;
          std::vector<double> v;
          for (const auto& p : st.psi_diagonal)
            if (std::isfinite(p(i))) v.push_back(p(i));
          if (v.empty()) continue;
          s.x.push_back(core::to_seconds(st.t_ns - seq.t0_ns));
          s.y.push_back(core::median(v));
        }
        if (!s.x.empty()) psi.series.push_back(std::move(s));
      }
    }
    bool any_err = false;
    for (const auto& st : r.result.steps) any_err |= !st.posterior_errors.empty();
    if (!any_err) continue;
    Series s;
    s.label = r.filter;
    s.color = filter_color(r.filter);
    for (const auto& st : r.result.steps) {
      if (st.posterior_errors.empty()) continue;
      double sum = 0.0;
      for (const auto& e : st.posterior_errors) sum += e.norm();
      s.x.push_back(core::to_seconds(st.t_ns - seq.t0_ns));
      s.y.push_back(sum / static_cast<double>(st.posterior_errors.size()));
    }
    err.series.push_back(std::move(s));
  }
  if (psi.series.empty()) psi.title += " - no ASVSF run";
  return save_png(path, render_grid({psi, err}, 1, {1100, 420}, title.empty() ? "" : title + ": ASVSF boundary layer and a posteriori errors"));
}

std::vector<Axes> error_envelope_panels(const ErrorEnvelope& e, cv::Scalar color) {
  const std::vector<double>* err[3] = {&e.ex, &e.ey, &e.etheta};
  const std::vector<double>* sig[3] = {&e.sx, &e.sy, &e.stheta};
  const char* comp[3] = {"x", "y", "theta"};
  const char* unit[3] = {"m", "m", "rad"};
  // The envelope in a lighter shade of the estimator's colour.
  const cv::Scalar light = 0.45 * color + 0.55 * cv::Scalar(255, 255, 255);
  std::vector<Axes> panels;
  for (int c = 0; c < 3; ++c) {
    Axes a;
    a.title = e.name + ": " + comp[c] + " error and +-3 sigma";
    a.xlabel = "t [s]";
    a.ylabel = std::string(comp[c]) + " [" + unit[c] + "]";
    Series lo, hi, er;
    lo.color = hi.color = light;
    hi.label = "+-3 sigma";
    er.label = "error";
    er.color = color;
    er.thickness = 2;
    const std::size_t n = std::min({e.t_s.size(), err[c]->size(), sig[c]->size()});
    for (std::size_t k = 0; k < n; ++k) {
      const double s3 = 3.0 * (*sig[c])[k];
      lo.x.push_back(e.t_s[k]);
      hi.x.push_back(e.t_s[k]);
      er.x.push_back(e.t_s[k]);
      lo.y.push_back(-s3);
      hi.y.push_back(s3);
      er.y.push_back((*err[c])[k]);
    }
    a.series = {std::move(lo), std::move(hi), std::move(er)};
    HLine zero;
    zero.y = 0.0;
    a.hlines.push_back(zero);
    panels.push_back(std::move(a));
  }
  return panels;
}

core::Status plot_error_envelopes(const std::string& path, const std::vector<ErrorEnvelope>& estimators, const std::string& title) {
  std::vector<Axes> panels;
  for (const auto& e : estimators) {
    auto p = error_envelope_panels(e, filter_color(e.name));
    for (auto& a : p) panels.push_back(std::move(a));
  }
  if (panels.empty()) return core::make_error("plot", "no estimator to plot");
  return save_png(path, render_grid(panels, 3, cv::Size(520, 300), title));
}

}  // namespace dvslam::eval
