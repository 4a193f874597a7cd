#include "dvslam/eval/report.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include "dvslam/core/stats.hpp"

namespace dvslam::eval {
namespace {

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string fmt(double v, int prec = 4) {
  if (!std::isfinite(v)) return "–";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

}  // namespace

nlohmann::json to_json(const FilterSummary& s) {
  nlohmann::json j;
  j["scenario"] = s.scenario;
  j["filter"] = s.filter;
  j["runs"] = s.runs;
  j["rmse_x"] = num(s.rmse_x);
  j["rmse_y"] = num(s.rmse_y);
  j["rmse_theta"] = num(s.rmse_theta);
  j["rmse_position"] = num(s.rmse_position);
  j["rmse_map"] = num(s.rmse_map);
  j["anees"] = num(s.anees);
  j["step_time_us_median"] = num(s.step_time_us_median);
  j["rmse_position_std"] = num(s.rmse_position_std);
  j["ate_position_rmse"] = num(s.ate_position_rmse);
  j["anees_bounds"] = {num(s.anees_bounds.lo), num(s.anees_bounds.hi)};
  j["anees_fraction_inside"] = num(s.anees_fraction_inside);
  j["anees_first_above_s"] = num(s.anees_first_above_s);
  j["anees_last_5pct"] = num(s.anees_last_5pct);
  // The consistency keys every mode shares (the live evaluator's summary.json too): the pose ANEES of
  // the 3-dof error (3 = consistent), the fraction of time inside its 95 % χ² interval.
  j["anees_pose"] = num(3.0 * s.anees);
  j["nees_in_95"] = num(s.anees_fraction_inside);
  if (s.dataset) j["dataset"] = *s.dataset;
  if (s.robot) j["robot"] = *s.robot;
  for (auto it = s.extra.begin(); it != s.extra.end(); ++it) j[it.key()] = it.value();
  return j;
}

std::string comparison_markdown(const std::vector<FilterSummary>& rows, const std::string& title) {
  std::ostringstream o;
  if (!title.empty()) o << "# " << title << "\n\n";
  const bool ds = !rows.empty() && rows.front().dataset.has_value();
  o << "| " << (ds ? "dataset | robot | " : "scenario | ") << "filter | runs | RMSE x (m) | RMSE y (m) | RMSE θ (rad) | "
    << "RMSE position (m) | ± std | ATE (m) | RMSE map (m) | ANEES | ANEES 95 % interval | inside | step (µs) |\n";
  o << "|" << (ds ? "---|---|" : "---|") << "---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|\n";
  for (const auto& r : rows) {
    o << "| ";
    if (ds) o << *r.dataset << " | " << (r.robot ? std::to_string(*r.robot) : "") << " | ";
    else o << r.scenario << " | ";
    o << r.filter << " | " << r.runs << " | " << fmt(r.rmse_x) << " | " << fmt(r.rmse_y) << " | " << fmt(r.rmse_theta) << " | "
      << fmt(r.rmse_position) << " | " << fmt(r.rmse_position_std) << " | " << fmt(r.ate_position_rmse) << " | " << fmt(r.rmse_map)
      << " | " << fmt(r.anees, 2) << " | [" << fmt(r.anees_bounds.lo, 2) << ", " << fmt(r.anees_bounds.hi, 2) << "] | "
      << fmt(100.0 * r.anees_fraction_inside, 0) << " % | " << fmt(r.step_time_us_median, 1) << " |\n";
  }
  return o.str();
}

core::Status write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return core::make_error("io", "cannot open '" + path + "' for writing");
  f << text;
  f.close();
  if (!f) return core::make_error("io", "cannot write '" + path + "'");
  return core::Ok{};
}

core::Status write_json(const std::string& path, const nlohmann::json& j) { return write_text(path, j.dump(2) + "\n"); }

void MonteCarlo::add(const RunMetrics& m, const ErrorSeries& es) {
  metrics_.push_back(m);
  auto grow = [](auto& v, std::size_t n) {
    if (v.size() < n) v.resize(n, {});
  };
  const std::size_t n = es.t_s.size();
  grow(t_, n), grow(sx_, n), grow(sy_, n), grow(sth_, n), grow(spos_, n), grow(snees_, n), grow(n_, n), grow(nn_, n);
  for (std::size_t k = 0; k < n; ++k) {
    if (n_[k] == 0) t_[k] = es.t_s[k];
    sx_[k] += es.ex[k] * es.ex[k];
    sy_[k] += es.ey[k] * es.ey[k];
    sth_[k] += es.etheta[k] * es.etheta[k];
    spos_[k] += es.epos[k] * es.epos[k];
    ++n_[k];
    if (std::isfinite(es.nees[k])) {
      snees_[k] += es.nees[k];
      ++nn_[k];
    }
  }
  const std::size_t nm = es.map_t_s.size();
  grow(mt_, nm), grow(smap_, nm), grow(nmap_, nm);
  for (std::size_t k = 0; k < nm; ++k) {
    if (nmap_[k] == 0) mt_[k] = es.map_t_s[k];
    smap_[k] += es.map_rmse[k] * es.map_rmse[k];
    ++nmap_[k];
  }
}

MonteCarlo::OverTime MonteCarlo::over_time() const {
  OverTime o;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 0; k < t_.size(); ++k) {
    const double n = n_[k];
    o.t_s.push_back(t_[k]);
    o.rmse_x.push_back(std::sqrt(sx_[k] / n));
    o.rmse_y.push_back(std::sqrt(sy_[k] / n));
    o.rmse_theta.push_back(std::sqrt(sth_[k] / n));
    o.rmse_position.push_back(std::sqrt(spos_[k] / n));
    o.anees.push_back(nn_[k] > 0 ? snees_[k] / (3.0 * nn_[k]) : nan);
    o.runs.push_back(n_[k]);
  }
  for (std::size_t k = 0; k < mt_.size(); ++k) {
    o.map_t_s.push_back(mt_[k]);
    o.map_rmse.push_back(std::sqrt(smap_[k] / nmap_[k]));
  }
  return o;
}

FilterSummary MonteCarlo::summary(const std::string& scenario, const std::string& filter) const {
  FilterSummary s;
  s.scenario = scenario;
  s.filter = filter;
  s.runs = runs();
  std::vector<double> x, y, th, pos, map, ate, step;
  for (const auto& m : metrics_) {
    x.push_back(m.rmse_x);
    y.push_back(m.rmse_y);
    th.push_back(m.rmse_theta);
    pos.push_back(m.rmse_position);
    map.push_back(m.rmse_map);
    ate.push_back(m.ate_position_rmse);
    step.push_back(m.step_time_us_median);
  }
  s.rmse_x = mean_finite(x);
  s.rmse_y = mean_finite(y);
  s.rmse_theta = mean_finite(th);
  s.rmse_position = mean_finite(pos);
  s.rmse_position_std = stddev_finite(pos);
  s.rmse_map = mean_finite(map);
  s.ate_position_rmse = mean_finite(ate);
  s.step_time_us_median = core::median(step);
  // ANEES over time (normalized by the dof, so the expected value is 1) against the 95 % interval of
  // the runs at each time, over the common horizon that every run reaches (the simulation's random
  // paths end at different times).
  const OverTime o = over_time();
  std::size_t horizon = 0;
  while (horizon < o.runs.size() && o.runs[horizon] == s.runs) ++horizon;
  s.anees = mean_finite(std::vector<double>(o.anees.begin(), o.anees.begin() + static_cast<std::ptrdiff_t>(horizon)));
  s.anees_bounds = anees_interval(3, std::max(1, s.runs));
  s.anees_bounds.lo /= 3.0;
  s.anees_bounds.hi /= 3.0;
  int inside = 0, counted = 0;
  std::vector<double> tail;
  for (std::size_t k = 0; k < horizon; ++k) {
    if (!std::isfinite(o.anees[k])) continue;
    ++counted;
    if (o.anees[k] >= s.anees_bounds.lo && o.anees[k] <= s.anees_bounds.hi) ++inside;
    // Leaving the interval: the centred moving average over 21 samples is above the upper bound (single
    // samples are outside 5 % of the time by chance).
    if (s.anees_first_above_s < 0 && k >= 10 && k + 10 < horizon) {
      double m = 0.0;
      for (std::size_t i = k - 10; i <= k + 10; ++i) m += o.anees[i];
      if (m / 21.0 > s.anees_bounds.hi) s.anees_first_above_s = o.t_s[k];
    }
    if (k >= horizon * 95 / 100) tail.push_back(o.anees[k]);
  }
  s.extra["anees_horizon_s"] = horizon > 0 ? o.t_s[horizon - 1] : 0.0;
  s.anees_fraction_inside = counted ? static_cast<double>(inside) / counted : 0.0;
  s.anees_last_5pct = mean_finite(tail);
  // NIS over every update of every run: its expectation is the measurement dimension.
  double nis = 0;
  std::int64_t upd = 0;
  int z_dim = 0;
  for (const auto& m : metrics_) {
    nis += m.nis_sum;
    upd += m.nis_updates;
    if (m.z_dim > 0) z_dim = m.z_dim;
  }
  // A filter that computed no NIS (SEIF without its `nis` option or gating) reports a zero sum: null.
  s.extra["anis"] = num(upd > 0 && nis > 0 ? nis / static_cast<double>(upd) : std::numeric_limits<double>::quiet_NaN());
  if (z_dim > 0) s.extra["anis_expected"] = z_dim;
  return s;
}

}  // namespace dvslam::eval
