#include "dvslam/launcher/report.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

namespace dvslam::launcher {

namespace {
nlohmann::json num(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
}  // namespace

std::string summary_json(const RunSummary& s, const std::vector<ServiceReport>& services) {
  nlohmann::json j;
  j["estimators"] = nlohmann::json::array();
  for (const auto& e : s.estimators) {
    j["estimators"].push_back({{"filter", e.filter},
                               {"rmse_position", num(e.rmse_position)},
                               {"rmse_theta", num(e.rmse_theta)},
                               {"poses", e.poses},
                               {"poses_matched", e.matched},
                               {"final_error_m", num(e.final_error_m)},
                               {"landmarks", e.landmarks},
                               {"latency_ms_p50", num(e.latency_ms_p50)},
                               {"latency_ms_p99", num(e.latency_ms_p99)}});
  }
  j["frames_published"] = s.frames_published;
  j["frames_processed"] = s.frames_processed;
  j["ground_truth_poses"] = s.ground_truth_poses;
  j["latency_ms_p50"] = num(s.latency_ms_p50);
  j["latency_ms_p99"] = num(s.latency_ms_p99);
  j["services"] = nlohmann::json::array();
  for (const auto& r : services) {
    j["services"].push_back({{"name", r.name},
                             {"pid", r.pid},
                             {"cpu_s", r.cpu_s},
                             {"max_rss_mb", r.max_rss_mb},
                             {"restarts", r.restarts},
                             {"exit_code", r.last_exit_code}});
  }
  return j.dump(2);
}

void write_run_outputs(const std::string& dir, const RunSummary& s, const std::vector<ServiceReport>& services,
                       const Evaluator& evaluator) {
  std::ofstream(dir + "/summary.json") << summary_json(s, services) << "\n";
  evaluator.write_csvs(dir);
}

std::string summary_table(const RunSummary& s, const std::vector<ServiceReport>& services) {
  std::ostringstream t;
  t << std::fixed;
  t << "\n  estimator   rmse_pos [m]  rmse_theta [rad]  poses  landmarks  latency p50/p99 [ms]\n";
  for (const auto& e : s.estimators) {
    t << "  " << std::left << std::setw(10) << e.filter << std::right << std::setprecision(3) << std::setw(14) << e.rmse_position
      << std::setw(18) << e.rmse_theta << std::setw(7) << e.poses << std::setw(11) << e.landmarks << std::setprecision(1)
      << std::setw(12) << e.latency_ms_p50 << " / " << e.latency_ms_p99 << "\n";
  }
  t << "\n  frames published " << s.frames_published << ", processed " << s.frames_processed << "; capture -> pose latency p50 "
    << std::setprecision(1) << s.latency_ms_p50 << " ms, p99 " << s.latency_ms_p99 << " ms\n\n";
  t << "  service              pid    cpu [s]  max rss [MB]  restarts  exit\n";
  for (const auto& r : services) {
    t << "  " << std::left << std::setw(18) << r.name << std::right << std::setw(7) << r.pid << std::setprecision(1) << std::setw(11)
      << r.cpu_s << std::setw(14) << r.max_rss_mb << std::setw(10) << r.restarts << std::setw(6) << r.last_exit_code << "\n";
  }
  return t.str();
}

}  // namespace dvslam::launcher
