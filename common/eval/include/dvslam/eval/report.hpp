#pragma once
/// Monte-Carlo aggregation and reports: metrics.json (one object per filter), comparison.md (the same
/// as a table), trajectory CSV. Shared by dvslam-sim and any tool that runs filters against truth.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/eval/metrics.hpp"

namespace dvslam::eval {

/// One row of metrics.json: the required fields of the issue plus extras.
struct FilterSummary {
  std::string scenario, filter;
  int runs{0};
  double rmse_x{0}, rmse_y{0}, rmse_theta{0}, rmse_position{0}, rmse_map{0};  ///< means over runs (m, rad)
  double anees{0};                ///< mean over time of the ANEES (pose, per dof: 1 = consistent), over the horizon all runs reach
  double step_time_us_median{0};  ///< median over runs of the per-run median step time (µs)
  // extras
  double rmse_position_std{0};  ///< spread over runs (m)
  double ate_position_rmse{0};  ///< mean over runs (m), after SE(2) alignment
  Interval anees_bounds;        ///< 95 % interval of the ANEES of `runs` runs at one time
  double anees_fraction_inside{0};  ///< fraction of time steps whose ANEES is inside anees_bounds
  double anees_first_above_s{-1};   ///< first time the ANEES (moving average of 21 samples) exceeds the upper bound (−1: never)
  double anees_last_5pct{0};        ///< mean ANEES over the last 5 % of the run
  std::optional<std::string> dataset;
  std::optional<int> robot;
  nlohmann::json extra = nlohmann::json::object();  ///< merged into the JSON object
};

nlohmann::json to_json(const FilterSummary& s);
/// A Markdown table of the summaries (one row per filter).
std::string comparison_markdown(const std::vector<FilterSummary>& rows, const std::string& title = "");
/// Writes `j` to `path` (pretty-printed); error when the file cannot be written.
core::Status write_json(const std::string& path, const nlohmann::json& j);
core::Status write_text(const std::string& path, const std::string& text);

/// Per-filter accumulator over Monte-Carlo runs. Series over time are aligned by step index (the
/// simulation's steps share the sample period); each time value averages the runs that reach it.
class MonteCarlo {
 public:
  void add(const RunMetrics& m, const ErrorSeries& es);
  int runs() const { return static_cast<int>(metrics_.size()); }
  const std::vector<RunMetrics>& metrics() const { return metrics_; }
  FilterSummary summary(const std::string& scenario, const std::string& filter) const;

  /// Over time: the time (s) of each index, RMSE across runs of each error, ANEES, mean map error.
  struct OverTime {
    std::vector<double> t_s, rmse_x, rmse_y, rmse_theta, rmse_position, anees;
    std::vector<int> runs;  ///< runs contributing to each index
    std::vector<double> map_t_s, map_rmse;
  };
  OverTime over_time() const;

 private:
  std::vector<RunMetrics> metrics_;
  // Sums by index.
  std::vector<double> t_, sx_, sy_, sth_, spos_, snees_;
  std::vector<int> n_, nn_;
  std::vector<double> mt_, smap_;
  std::vector<int> nmap_;
};

}  // namespace dvslam::eval
