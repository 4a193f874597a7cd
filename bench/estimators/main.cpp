// dvslam-bench-estimators: step time, memory and accuracy of the SLAM filters as the map grows
// (issue 4: the SEIF's constant time at 10,000 landmarks against the EKF in the same run).
//
// For every filter and map size N: a synthetic world of N landmarks at constant density (the area
// grows with N), a lawnmower route that maps it (mapping phase: one full pass), then --steps more
// steps back along the route over the complete map (timed phase; old landmarks are re-observed).
// Each (filter, N) runs in its own child process so that its peak RSS is its own.
// Output: a JSON array of {"filter","landmarks","step_us_median","step_us_p99","rss_mb",
// "rmse_position", ...}; filters above their --max-landmarks bound are listed with "skipped": true.
// step_us_* is wall time of predict + update; step_cpu_us_* the thread's CPU time over the same calls
// (robust to other processes taking the core on a shared machine).
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/seif.hpp"
#include "isolated.hpp"
#include "scale_world.hpp"

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

struct BenchOptions {
  std::vector<int> landmarks{100, 1000, 10000};
  std::vector<std::string> filters{"ekf", "eif", "seif", "svsf", "asvsf"};
  int steps{1000};
  std::string out;
  std::string model{"stereo"};
  std::uint64_t seed{1};
  std::vector<std::string> max_landmarks{"ekf=1000", "svsf=1000", "asvsf=1000", "eif=300"};
  double time_budget_s{900.0};
  std::string config;
  double speed{2.0};
  double obs_per_step{15.0};
  double density{0.25};
  bool no_fork{false};
};

/// CPU time of this thread (µs): unlike wall time, not inflated when other processes take the core.
double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // Linux: KiB
}

/// A filter spec "kind" or "kind:key=value:key=value" (options inline, e.g. "seif:max_active=30").
struct FilterSpec {
  std::string kind;
  std::string inline_yaml;  // "key: value" lines; empty when none
};

FilterSpec parse_spec(const std::string& spec) {
  FilterSpec f;
  std::size_t p = spec.find(':');
  f.kind = spec.substr(0, p);
  while (p != std::string::npos) {
    const std::size_t q = spec.find(':', p + 1);
    const std::string kv = spec.substr(p + 1, q == std::string::npos ? std::string::npos : q - p - 1);
    const std::size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0)
      throw std::invalid_argument("filter option '" + kv + "' in '" + spec + "' is not key=value");
    f.inline_yaml += kv.substr(0, eq) + ": " + kv.substr(eq + 1) + "\n";
    p = q;
  }
  return f;
}

/// The filter's option section: inline options when given, else the config file's section of the kind.
dvslam::core::ConfigNode filter_section(const FilterSpec& spec, dvslam::core::ConfigNode& root) {
  if (!spec.inline_yaml.empty())
    return dvslam::core::ConfigNode::from_string(spec.inline_yaml, "--filters " + spec.kind);
  return root.child(spec.kind);
}

/// One (filter, N) run; returns its JSON row. Runs in a child process unless --no-fork.
json run_one(const BenchOptions& opt, const std::string& name, int n) {
  json row = {{"filter", name}, {"landmarks", n}};
  const FilterSpec spec = parse_spec(name);
  const std::string& kind = spec.kind;
  dvslam::tools::ScaleWorldOptions wo;
  wo.landmarks = n;
  wo.stereo = opt.model == "stereo";
  wo.speed = opt.speed;
  wo.obs_per_step = opt.obs_per_step;
  wo.density = opt.density;
  wo.seed = opt.seed;
  dvslam::tools::ScaleWorld world(wo);
  std::shared_ptr<const dvslam::estimation::MeasurementModel> model;
  if (wo.stereo)
    model = std::make_shared<dvslam::estimation::StereoPointModel>();
  else
    model = std::make_shared<dvslam::estimation::RangeBearingModel>();

  // Oracle ids and Gaussian noise, as the paper's simulation: every observation is used (the library
  // gates known ids, which costs the SEIF a blanket marginal per observation); `filter:` decides.
  dvslam::estimation::FilterOptions common;
  common.gate_known_ids = false;
  auto root = opt.config.empty() ? dvslam::core::ConfigNode::empty() : dvslam::core::ConfigNode::load_file(opt.config);
  if (root.has("filter")) {
    auto c = root.child("filter");
    dvslam::estimation::load_filter_options(c, common);
  }
  auto section = filter_section(spec, root);
  auto filter = dvslam::estimation::make_filter(kind, model, common, &section);
  section.finish();
  filter->initialize(world.start(), Eigen::Matrix3d::Identity() * 1e-6);
  const double rss_before = peak_rss_mb();

  const std::size_t mapping = world.mapping_steps();
  const std::size_t total = mapping + static_cast<std::size_t>(opt.steps);
  std::vector<double> step_us, step_cpu_us;
  step_us.reserve(total);
  step_cpu_us.reserve(total);
  double se = 0.0, obs_count = 0.0;
  std::size_t done = 0;
  bool truncated = false;
  const auto t_start = Clock::now();
  std::size_t next_progress = total / 10;
  for (; done < total; ++done) {
    const dvslam::tools::ScaleStep st = world.step();
    const double c0 = thread_cpu_us();
    const auto t0 = Clock::now();
    filter->predict(st.u);
    filter->update(st.obs);
    const auto t1 = Clock::now();
    const double c1 = thread_cpu_us();
    step_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    step_cpu_us.push_back(c1 - c0);
    const auto p = filter->pose();
    se += (p.x - st.truth.x) * (p.x - st.truth.x) + (p.y - st.truth.y) * (p.y - st.truth.y);
    obs_count += static_cast<double>(st.obs.size());
    if (done >= next_progress) {
      std::fprintf(stderr, "[bench-estimators] %s N=%d: %3.0f %% (%zu landmarks in the state)\n", kind.c_str(), n,
                   100.0 * static_cast<double>(done) / static_cast<double>(total), filter->num_landmarks());
      next_progress += total / 10;
    }
    if (std::chrono::duration<double>(Clock::now() - t_start).count() > opt.time_budget_s) {
      truncated = true;
      ++done;
      break;
    }
  }
  // Timed phase: the steps after the mapping pass; when the time budget cut the run short, the last
  // fifth of the steps done (flagged "truncated").
  std::size_t from = mapping;
  if (done <= mapping) from = done - std::max<std::size_t>(1, done / 5);
  const std::vector<double> timed(step_us.begin() + static_cast<long>(from), step_us.begin() + static_cast<long>(done));
  row["step_us_median"] = dvslam::core::median(timed);
  row["step_us_p99"] = dvslam::core::percentile(timed, 0.99);
  row["step_us_mean"] = dvslam::core::mean(timed);
  const std::vector<double> timed_cpu(step_cpu_us.begin() + static_cast<long>(from),
                                      step_cpu_us.begin() + static_cast<long>(done));
  row["step_cpu_us_median"] = dvslam::core::median(timed_cpu);
  row["step_cpu_us_p99"] = dvslam::core::percentile(timed_cpu, 0.99);
  row["rss_mb"] = peak_rss_mb();
  row["rss_mb_before_run"] = rss_before;
  row["rmse_position"] = std::sqrt(se / static_cast<double>(done));
  const auto p = filter->pose();
  row["final_position_error"] = std::hypot(p.x - world.truth().x, p.y - world.truth().y);
  row["landmarks_in_state"] = filter->num_landmarks();
  row["steps_mapping"] = mapping;
  row["steps_timed"] = timed.size();
  row["steps_done"] = done;
  row["truncated"] = truncated;
  row["obs_per_step"] = obs_count / static_cast<double>(done);
  row["world_side_m"] = world.side();
  row["sensor_range_m"] = world.sensor_range();
  row["model"] = opt.model;
  row["seed"] = opt.seed;
  row["skipped"] = false;
  if (const auto* s = dynamic_cast<const dvslam::estimation::Seif*>(filter.get())) {
    const auto st = s->stats();
    row["seif"] = {{"max_active", s->options().max_active},
                   {"active", st.active},
                   {"links", st.links},
                   {"max_degree", st.max_degree},
                   {"omega_mb", static_cast<double>(st.memory_bytes) / 1048576.0},
                   {"sparsifications", st.sparsifications}};
  }
  return row;
}

json run_isolated(const BenchOptions& opt, const std::string& kind, int n) {
  if (opt.no_fork) return run_one(opt, kind, n);
  return dvslam::tools::bench::run_in_child([&] { return run_one(opt, kind, n); },
                                            [&](const std::string& e) {
                                              return json{{"filter", kind}, {"landmarks", n}, {"error", e}};
                                            });
}

void add_options(CLI::App& app, BenchOptions& opt) {
  app.add_option("--landmarks", opt.landmarks, "map sizes N (comma-separated)")
      ->delimiter(',')
      ->check(CLI::Range(1, 10000000));
  app.add_option("--filters", opt.filters,
                 "filters (comma-separated): ekf, eif, seif, svsf, asvsf, odometry; options inline as "
                 "kind:key=value[:key=value]"
                 " (e.g. seif:max_active=30)")
      ->delimiter(',');
  app.add_option("--steps", opt.steps, "timed steps after the mapping pass")->check(CLI::Range(1, 100000000));
  app.add_option("--out", opt.out, "output JSON file")->required();
  app.add_option("--model", opt.model, "stereo (3D points, §3.1) | range_bearing (§3.3)")
      ->check(CLI::IsMember({"stereo", "range_bearing"}));
  app.add_option("--seed", opt.seed, "world and noise seed");
  app.add_option(
         "--max-landmarks", opt.max_landmarks,
         "skip a filter above this N, as filter=N (comma-separated; default ekf=1000,svsf=1000,asvsf=1000,eif=300)")
      ->delimiter(',');
  app.add_option("--time-budget", opt.time_budget_s,
                 "seconds per (filter, N) run before it is cut short (flagged 'truncated')")
      ->check(CLI::PositiveNumber);
  app.add_option("--config", opt.config,
                 "YAML with a 'filter:' section (common options) and one section per filter kind");
  app.add_option("--speed", opt.speed, "robot speed (m/s); steps are 0.1 s")->check(CLI::PositiveNumber);
  app.add_option("--obs-per-step", opt.obs_per_step, "expected observations per step (sets the sensor range)")
      ->check(CLI::PositiveNumber);
  app.add_option("--density", opt.density, "landmarks per m²")->check(CLI::PositiveNumber);
  app.add_flag("--no-fork", opt.no_fork, "run everything in this process (RSS is then cumulative)");
}

/// --max-landmarks as filter kind → bound.
std::map<std::string, int> landmark_bounds(const BenchOptions& opt) {
  std::map<std::string, int> bound;
  for (const auto& b : opt.max_landmarks) {
    const auto eq = b.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("--max-landmarks expects filter=N, got '" + b + "'");
    bound[b.substr(0, eq)] = std::stoi(b.substr(eq + 1));
  }
  return bound;
}

/// Throws on an unknown filter or bad inline options, and on a bad --config, before any run.
void validate_filters(const BenchOptions& opt, const dvslam::estimation::FilterRegistry& reg) {
  for (const auto& f : opt.filters) {
    const FilterSpec spec = parse_spec(f);
    if (!reg.contains(spec.kind)) throw std::invalid_argument("unknown filter '" + spec.kind + "'");
    if (!spec.inline_yaml.empty()) {  // validate inline options now
      auto sec = dvslam::core::ConfigNode::from_string(spec.inline_yaml, "--filters " + f);
      reg.create(spec.kind, std::make_shared<dvslam::estimation::StereoPointModel>(), {}, &sec);
      sec.finish();
    }
  }
  if (!opt.config.empty()) {
    // Validate the whole config once (unknown keys, bad values) before any run.
    auto root = dvslam::core::ConfigNode::load_file(opt.config);
    if (root.has("filter")) {
      auto c = root.child("filter");
      dvslam::estimation::FilterOptions common;
      dvslam::estimation::load_filter_options(c, common);
    }
    for (const auto& k : reg.kinds()) {
      if (!root.has(k)) continue;
      auto sec = root.child(k);
      reg.create(k, std::make_shared<dvslam::estimation::StereoPointModel>(), {}, &sec);
    }
    root.finish();
  }
}

/// Every (filter, N) run (N ascending), or its "skipped" row above the filter's bound.
json run_all(BenchOptions& opt, const std::map<std::string, int>& bound) {
  json rows = json::array();
  std::sort(opt.landmarks.begin(), opt.landmarks.end());
  for (int n : opt.landmarks) {
    for (const auto& f : opt.filters) {
      const auto b = bound.find(parse_spec(f).kind);
      if (b != bound.end() && n > b->second) {
        rows.push_back({{"filter", f},
                        {"landmarks", n},
                        {"skipped", true},
                        {"reason", "N above the --max-landmarks bound " + f + "=" + std::to_string(b->second)},
                        {"step_us_median", nullptr},
                        {"step_us_p99", nullptr},
                        {"rss_mb", nullptr},
                        {"rmse_position", nullptr}});
        std::fprintf(stderr, "[bench-estimators] %s N=%d: skipped (bound %d)\n", f.c_str(), n, b->second);
        continue;
      }
      std::fprintf(stderr, "[bench-estimators] %s N=%d ...\n", f.c_str(), n);
      json row = run_isolated(opt, f, n);
      if (row.contains("error"))
        std::fprintf(stderr, "[bench-estimators] %s N=%d failed: %s\n", f.c_str(), n,
                     row["error"].get<std::string>().c_str());
      rows.push_back(std::move(row));
      // Write what we have after every run, so a long benchmark can be inspected (and survives a kill).
      std::ofstream(opt.out) << rows.dump(2) << "\n";
    }
  }
  return rows;
}

// Ratios in the same run: against the EKF at the same N, and against the filter's own smallest N.
void add_ratios(json& rows) {
  for (auto& r : rows) {
    if (!r.contains("step_us_median") || !r["step_us_median"].is_number()) continue;
    const double med = r["step_us_median"].get<double>();
    for (const auto& o : rows) {
      if (!o.contains("step_us_median") || !o["step_us_median"].is_number()) continue;
      if (o["filter"] == "ekf" && o["landmarks"] == r["landmarks"]) {
        r["ekf_over_this_median"] = o["step_us_median"].get<double>() / med;
        r["ekf_over_this_cpu_median"] = o["step_cpu_us_median"].get<double>() / r["step_cpu_us_median"].get<double>();
      }
    }
    for (const auto& o : rows) {
      if (o["filter"] != r["filter"] || !o.contains("step_us_median") || !o["step_us_median"].is_number()) continue;
      r["median_over_smallest_n"] = med / o["step_us_median"].get<double>();
      r["cpu_median_over_smallest_n"] = r["step_cpu_us_median"].get<double>() / o["step_cpu_us_median"].get<double>();
      r["smallest_n"] = o["landmarks"];
      break;
    }
  }
}

/// The table of the runs on stderr.
void print_table(const json& rows) {
  std::fprintf(stderr, "%-8s %8s %12s %12s %12s %9s %10s %10s %10s\n", "filter", "N", "median_us", "p99_us",
               "cpu_med_us", "rss_mb", "rmse_m", "ekf/this", "vs_min_N");
  for (const auto& r : rows) {
    if (r.value("skipped", false) || r.contains("error")) {
      std::fprintf(stderr, "%-8s %8d %12s\n", r["filter"].get<std::string>().c_str(), r["landmarks"].get<int>(),
                   r.contains("error") ? "error" : "skipped");
      continue;
    }
    std::fprintf(
        stderr, "%-8s %8d %12.1f %12.1f %12.1f %9.1f %10.4f %10s %10.2f\n", r["filter"].get<std::string>().c_str(),
        r["landmarks"].get<int>(), r["step_us_median"].get<double>(), r["step_us_p99"].get<double>(),
        r["step_cpu_us_median"].get<double>(), r["rss_mb"].get<double>(), r["rmse_position"].get<double>(),
        r.contains("ekf_over_this_median") ? std::to_string(r["ekf_over_this_median"].get<double>()).c_str() : "-",
        r.value("median_over_smallest_n", 1.0));
  }
}

}  // namespace

int main(int argc, char** argv) {
  BenchOptions opt;
  CLI::App app{
      "dvslam-bench-estimators: per filter and map size N, the median and p99 step time (predict + update, µs),\n"
      "peak RSS (MB) and position RMSE (m) on a large synthetic world (N landmarks at constant density, a\n"
      "lawnmower route mapping it, then --steps timed steps re-observing the complete map, ~15 observations per\n"
      "step). Each (filter, N) runs in its own process. Writes a JSON array to --out.",
      "dvslam-bench-estimators"};
  add_options(app, opt);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    const std::map<std::string, int> bound = landmark_bounds(opt);
    validate_filters(opt, dvslam::estimation::builtin_filters());
    json rows = run_all(opt, bound);
    add_ratios(rows);
    std::ofstream os(opt.out);
    if (!os) throw std::runtime_error("cannot write '" + opt.out + "'");
    os << rows.dump(2) << "\n";
    print_table(rows);
    std::fprintf(stderr, "[bench-estimators] wrote %s\n", opt.out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvslam-bench-estimators: error: %s\n", e.what());
    return 2;
  }
}
