#pragma once
/// The outputs of an evaluated run: summary.json, CSVs of poses and maps, trajectory plot, table.
#include <string>
#include <vector>

#include "dvslam/launcher/evaluator.hpp"
#include "dvslam/launcher/supervisor.hpp"

namespace dvslam::launcher {

/// summary.json: {"estimators":[{"filter","rmse_position","rmse_theta","poses",...}],
/// "frames_published","frames_processed","latency_ms_p50","latency_ms_p99",
/// "services":[{"name","pid","cpu_s","max_rss_mb","restarts"}]}
std::string summary_json(const RunSummary& s, const std::vector<ServiceReport>& services);

/// Writes summary.json, groundtruth.csv, poses_<f>.csv, map_<f>.csv (and trajectory.png when plotting
/// is available) into `dir`.
void write_run_outputs(const std::string& dir, const RunSummary& s, const std::vector<ServiceReport>& services,
                       const Evaluator& evaluator);

/// A human-readable table of the summary.
std::string summary_table(const RunSummary& s, const std::vector<ServiceReport>& services);

}  // namespace dvslam::launcher
