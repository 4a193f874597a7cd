// dvslam-bench-seif-recovery: the cost of one exact SEIF mean recovery μ = Ω⁻¹ ξ (seif.hpp:
// exact_cg_min_dim) on a real state, conjugate gradients against the sparse Cholesky factorization.
//
// Input: an estimator checkpoint of a SEIF (e.g. the soak's seif-<seq>.ckpt; a state of 3D points).
// Each method runs in its own child process, the filter restored from the checkpoint, --repeat times
// the map output (Seif::landmarks(), exact_map_covariance_max 0: the means only) and --repeat times
// recover_mean_exact() on a freshly restored filter; reported per method: wall and thread-CPU time
// (medians over the repeats), the peak-RSS increase over the restored filter's RSS (VmHWM − VmRSS
// before the first solve: the transient memory of one recovery), CG iterations and residual; then the
// largest difference of the two methods' means (m). A third child measures the same way what the
// estimator does at every checkpoint with this state (snapshot + checkpoint::save_checkpoint).
// JSON on stdout (or --out), progress on stderr.
#include <time.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/seif.hpp"
#include "isolated.hpp"

namespace {

using nlohmann::json;
using namespace dvslam;

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

/// VmRSS or VmHWM of this process (kB), from /proc/self/status.
long status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(f, line))
    if (line.rfind(k, 0) == 0) return std::stol(line.substr(k.size()));
  return -1;
}

/// Resets the peak RSS to the current RSS (Linux >= 4.0: 5 written to clear_refs) and returns VmRSS (kB).
long reset_peak() {
  { std::ofstream("/proc/self/clear_refs") << "5"; }
  return status_kb("VmRSS");
}

/// One method in this process. "cholesky" / "cg": the filter restored from the snapshot, `repeat` map
/// outputs (the means of the last in "means"), then `repeat` times recover_mean_exact() on a freshly
/// restored filter (the warm start is the amortized μ each time). "checkpoint": `repeat` times what
/// the estimator does every checkpoint period with this filter (Seif::snapshot(), then
/// checkpoint::save_checkpoint: encode + envelope + atomic write to `scratch_file`).
json run_method(const checkpoint::Checkpoint& ck, const std::string& method, int repeat, double tolerance,
                const std::string& scratch_file) {
  const estimation::FilterSnapshot& snap = ck.filter_state;
  estimation::SeifOptions o;
  o.exact_map_covariance_max = 0;
  o.exact_cg_min_dim = method == "cg" ? 1 : 0;
  o.exact_cg_tolerance = tolerance;
  auto model = std::make_shared<estimation::StereoPointModel>();
  auto seif = std::make_unique<estimation::Seif>(model, estimation::FilterOptions{}, o);
  seif->restore(snap);
  json r = {{"method", method}};
  if (method == "checkpoint") {
    checkpoint::Checkpoint base = ck;  // the pipeline state and descriptors as loaded, no filter state
    base.filter_state = estimation::FilterSnapshot{};
    const long rss0 = reset_peak();
    std::vector<double> wall, cpu;
    for (int k = 0; k < repeat; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      checkpoint::Checkpoint c = base;
      c.filter_state = seif->snapshot();
      const auto st = checkpoint::save_checkpoint(scratch_file, c);
      cpu.push_back(thread_cpu_ms() - c0);
      wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (!st) throw std::runtime_error(st.error().detail);
    }
    r["save_ms_median"] = core::median(wall);
    r["save_cpu_ms_median"] = core::median(cpu);
    r["peak_rss_increase_mb"] = static_cast<double>(status_kb("VmHWM") - rss0) / 1024.0;
    r["rss_mb_restored"] = static_cast<double>(rss0) / 1024.0;
    std::ifstream f(scratch_file, std::ios::binary | std::ios::ate);
    r["file_mb"] = static_cast<double>(f.tellg()) / (1024.0 * 1024.0);
    return r;
  }
  const long rss0 = reset_peak();
  std::vector<double> wall, cpu;
  std::vector<estimation::LandmarkEstimate> map;
  for (int k = 0; k < repeat; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    map = seif->landmarks();
    cpu.push_back(thread_cpu_ms() - c0);
    wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    std::fprintf(stderr, "  %s: landmarks() %d/%d: %.1f ms\n", method.c_str(), k + 1, repeat, wall.back());
  }
  r["landmarks_ms_median"] = core::median(wall);
  r["landmarks_cpu_ms_median"] = core::median(cpu);
  r["peak_rss_increase_mb"] = static_cast<double>(status_kb("VmHWM") - rss0) / 1024.0;
  r["rss_mb_restored"] = static_cast<double>(rss0) / 1024.0;
  const estimation::SeifStats st_map = seif->stats();
  r["cg_iterations"] = st_map.exact_cg_last_iterations;
  r["cg_residual"] = st_map.exact_cg_last_residual;
  std::vector<double> rwall, rcpu;
  bool ok = true;
  for (int k = 0; k < repeat; ++k) {
    seif = std::make_unique<estimation::Seif>(model, estimation::FilterOptions{}, o);
    seif->restore(snap);
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    ok = seif->recover_mean_exact() && ok;
    rcpu.push_back(thread_cpu_ms() - c0);
    rwall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  r["recover_cg_iterations"] = seif->stats().exact_cg_last_iterations;
  r["recover_mean_exact_ms_median"] = core::median(rwall);
  r["recover_mean_exact_cpu_ms_median"] = core::median(rcpu);
  r["recover_mean_exact_ok"] = ok;
  r["cg_solves"] = st_map.exact_cg;
  r["cg_failed"] = st_map.exact_cg_failed;
  r["cholesky_solves"] = st_map.exact_cholesky;
  json means = json::array();
  for (const auto& l : map) means.push_back({l.mean(0), l.mean(1), l.mean(2)});
  r["means"] = means;
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "dvslam-bench-seif-recovery: one exact SEIF mean recovery on a checkpointed state, conjugate "
      "gradients vs sparse Cholesky (time, transient memory, difference of the means)"};
  std::string path, out;
  int repeat = 3;
  double tolerance = 1e-12;
  app.add_option("checkpoint", path, "a SEIF estimator checkpoint (.ckpt) of 3D-point landmarks")->required();
  app.add_option("--repeat", repeat, "map outputs timed per method")->check(CLI::Range(1, 1000));
  app.add_option("--tolerance", tolerance, "exact_cg_tolerance")->check(CLI::Range(1e-16, 0.5));
  app.add_option("--out", out, "JSON output file (default: stdout)");
  bool stats_only = false;
  app.add_flag("--stats", stats_only, "only the state's size (landmarks, dimension, Ω's links and storage), no solve");
  std::string only;
  app.add_option("--only", only, "run this one method in this process (no child; e.g. under heaptrack)")
      ->check(CLI::IsMember({"cholesky", "cg", "checkpoint"}));
  CLI11_PARSE(app, argc, argv);

  auto c = checkpoint::load_checkpoint(path);
  if (!c) {
    std::fprintf(stderr, "dvslam-bench-seif-recovery: %s: %s (%s)\n", path.c_str(), c.error().detail.c_str(),
                 c.error().kind.c_str());
    return 1;
  }
  const estimation::FilterSnapshot& snap = c->filter_state;
  if (snap.filter != "seif") {
    std::fprintf(stderr, "dvslam-bench-seif-recovery: %s holds a '%s' filter, not a SEIF\n", path.c_str(),
                 snap.filter.c_str());
    return 1;
  }
  json result = {{"checkpoint", path},
                 {"landmarks", snap.landmarks.size()},
                 {"dim", snap.mean.size()},
                 {"omega_stored_entries", snap.sparse_triplets.size()},
                 {"cg_tolerance", tolerance}};
  std::fprintf(stderr, "dvslam-bench-seif-recovery: %zu landmarks, n = %ld, %zu stored entries of Ω\n",
               snap.landmarks.size(), static_cast<long>(snap.mean.size()), snap.sparse_triplets.size());
  if (stats_only) {
    estimation::Seif seif(std::make_shared<estimation::StereoPointModel>());
    seif.restore(snap);
    const estimation::SeifStats st = seif.stats();
    result["frames"] = c->pipeline.frames;
    result["links"] = st.links;
    result["max_degree"] = st.max_degree;
    result["mean_degree"] =
        snap.landmarks.empty() ? 0.0 : 2.0 * static_cast<double>(st.links) / static_cast<double>(snap.landmarks.size());
    result["omega_storage_mb"] = static_cast<double>(st.memory_bytes) / (1024.0 * 1024.0);
    std::printf("%s\n", result.dump(2).c_str());
    return 0;
  }
  std::vector<json> runs;
  if (!only.empty()) {
    const std::string scratch = "/tmp/dvslam-bench-seif-recovery-" + std::to_string(::getpid()) + ".ckpt";
    json r = run_method(*c, only, repeat, tolerance, scratch);
    std::remove(scratch.c_str());
    if (r.contains("means")) r.erase("means");
    result["runs"] = json::array({r});
    std::printf("%s\n", result.dump(2).c_str());
    return 0;
  }
  const std::string scratch = "/tmp/dvslam-bench-seif-recovery-" + std::to_string(::getpid()) + ".ckpt";
  int rc = 0;
  for (const std::string method : {"cholesky", "cg", "checkpoint"}) {
    // A child per method: its peak RSS is its own.
    json r = dvslam::tools::bench::run_in_child([&] { return run_method(*c, method, repeat, tolerance, scratch); },
                                                [&](const std::string& e) {
                                                  return json{{"method", method}, {"error", e}};
                                                });
    if (r.contains("error")) {
      std::fprintf(stderr, "dvslam-bench-seif-recovery: %s: %s\n", method.c_str(),
                   r["error"].get<std::string>().c_str());
      rc = 1;
    }
    runs.push_back(std::move(r));
  }
  std::remove(scratch.c_str());
  double worst = 0;
  const auto& a = runs[0]["means"];
  const auto& b = runs[1]["means"];
  if (a.size() == b.size())
    for (std::size_t i = 0; i < a.size(); ++i)
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(a[i][k].get<double>() - b[i][k].get<double>()));
  for (auto& r : runs)
    if (r.contains("means")) r.erase("means");
  result["runs"] = runs;
  result["max_abs_mean_difference_m"] = worst;
  const double tc = runs[0].value("landmarks_cpu_ms_median", 0.0), tg = runs[1].value("landmarks_cpu_ms_median", 0.0);
  if (tg > 0) result["cpu_ratio_cholesky_over_cg"] = tc / tg;
  const std::string text = result.dump(2);
  if (out.empty()) {
    std::printf("%s\n", text.c_str());
  } else {
    std::ofstream(out) << text << "\n";
  }
  return rc;
}
