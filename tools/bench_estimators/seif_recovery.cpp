// dvslam-bench-seif-recovery: the cost of one exact SEIF mean recovery μ = Ω⁻¹ ξ (seif.hpp:
// exact_cg_min_dim) on a real state, conjugate gradients against the sparse Cholesky factorization.
//
// Input: an estimator checkpoint of a SEIF (e.g. the soak's seif-<seq>.ckpt; a state of 3D points).
// Each method runs in its own child process, the filter restored from the checkpoint, --repeat times
// the map output (Seif::landmarks(), exact_map_covariance_max 0: the means only) and once
// recover_mean_exact(); reported per method: wall and thread-CPU time of landmarks() (median over the
// repeats), the peak-RSS increase over the restored filter's RSS (VmHWM − VmRSS before the first
// solve: the transient memory of one recovery), CG iterations and residual; then the largest
// difference of the two methods' means (m). JSON on stdout (or --out), progress on stderr.
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/seif.hpp"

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

/// One method in this process: the filter restored from the snapshot, `repeat` map outputs, one
/// recover_mean_exact(); the means of the last map output in "means".
json run_method(const estimation::FilterSnapshot& snap, const std::string& method, int repeat, double tolerance) {
  estimation::SeifOptions o;
  o.exact_map_covariance_max = 0;
  o.exact_cg_min_dim = method == "cg" ? 1 : 0;
  o.exact_cg_tolerance = tolerance;
  estimation::Seif seif(o, std::make_shared<estimation::StereoPointModel>());
  seif.restore(snap);
  // Reset the peak to the current RSS (Linux ≥ 4.0: writing 5 to clear_refs).
  { std::ofstream("/proc/self/clear_refs") << "5"; }
  const long rss0 = status_kb("VmRSS");
  std::vector<double> wall, cpu;
  std::vector<estimation::LandmarkEstimate> map;
  for (int k = 0; k < repeat; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    map = seif.landmarks();
    cpu.push_back(thread_cpu_ms() - c0);
    wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    std::fprintf(stderr, "  %s: landmarks() %d/%d: %.1f ms\n", method.c_str(), k + 1, repeat, wall.back());
  }
  const long hwm = status_kb("VmHWM");
  const estimation::SeifStats st_map = seif.stats();
  const auto t0 = std::chrono::steady_clock::now();
  const bool ok = seif.recover_mean_exact();
  const double recover_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const estimation::SeifStats st = seif.stats();
  json means = json::array();
  for (const auto& l : map) means.push_back({l.mean(0), l.mean(1), l.mean(2)});
  return {{"method", method},
          {"landmarks_ms_median", core::median(wall)},
          {"landmarks_cpu_ms_median", core::median(cpu)},
          {"peak_rss_increase_mb", static_cast<double>(hwm - rss0) / 1024.0},
          {"rss_mb_restored", static_cast<double>(rss0) / 1024.0},
          {"recover_mean_exact_ms", recover_ms},
          {"recover_mean_exact_ok", ok},
          {"cg_solves", st.exact_cg},
          {"cg_failed", st.exact_cg_failed},
          {"cholesky_solves", st.exact_cholesky},
          {"cg_iterations_map", st_map.exact_cg_last_iterations},
          {"cg_residual_map", st_map.exact_cg_last_residual},
          {"cg_iterations_recover", st.exact_cg_last_iterations},
          {"means", means}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dvslam-bench-seif-recovery: one exact SEIF mean recovery on a checkpointed state, conjugate "
               "gradients vs sparse Cholesky (time, transient memory, difference of the means)"};
  std::string path, out;
  int repeat = 3;
  double tolerance = 1e-12;
  app.add_option("checkpoint", path, "a SEIF estimator checkpoint (.ckpt) of 3D-point landmarks")->required();
  app.add_option("--repeat", repeat, "map outputs timed per method")->check(CLI::Range(1, 1000));
  app.add_option("--tolerance", tolerance, "exact_cg_tolerance")->check(CLI::Range(1e-16, 0.5));
  app.add_option("--out", out, "JSON output file (default: stdout)");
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
  std::vector<json> runs;
  for (const std::string method : {"cholesky", "cg"}) {
    // A child per method: its peak RSS is its own.
    int fd[2];
    if (pipe(fd) != 0) return 1;
    const pid_t pid = fork();
    if (pid == 0) {
      close(fd[0]);
      std::string s;
      try {
        s = run_method(snap, method, repeat, tolerance).dump();
      } catch (const std::exception& e) {
        s = json{{"method", method}, {"error", e.what()}}.dump();
      }
      const char* p = s.data();
      std::size_t left = s.size();
      while (left > 0) {
        const ssize_t w = write(fd[1], p, left);
        if (w <= 0) break;
        p += w;
        left -= static_cast<std::size_t>(w);
      }
      close(fd[1]);
      _exit(0);
    }
    close(fd[1]);
    std::string s;
    char buf[65536];
    ssize_t r;
    while ((r = read(fd[0], buf, sizeof buf)) > 0) s.append(buf, static_cast<std::size_t>(r));
    close(fd[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (s.empty()) {
      std::fprintf(stderr, "dvslam-bench-seif-recovery: the %s child failed\n", method.c_str());
      return 1;
    }
    runs.push_back(json::parse(s));
  }
  double worst = 0;
  const auto& a = runs[0]["means"];
  const auto& b = runs[1]["means"];
  if (a.size() == b.size())
    for (std::size_t i = 0; i < a.size(); ++i)
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(a[i][k].get<double>() - b[i][k].get<double>()));
  for (auto& r : runs) r.erase("means");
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
  return 0;
}
