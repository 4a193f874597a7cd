#include "sim_app.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "dvslam/core/config.hpp"
#include "dvslam/core/log.hpp"
#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/kitti_raw.hpp"
#include "dvslam/datasets/mrclam_sequence.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/eval/figures.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/offline/offline_run.hpp"
#include "dvslam/sim/paper_io.hpp"
#include "dvslam/sim/paper_scenario.hpp"
#include "relocalize_trials.hpp"

namespace dvslam::tools {
namespace {

namespace fs = std::filesystem;
using estimation::FilterRegistry;
using estimation::Sequence;

/// Everything read from --config.
struct Config {
  core::ConfigNode root = core::ConfigNode::empty();
  estimation::FilterOptions common;
  estimation::FilterOptions common_mrclam;
  sim::PaperScenarioOptions scenario;
  datasets::MrclamSequenceOptions mrclam;
  // --world / --sequence
  vision::StereoFrontendOptions frontend = offline::OfflineOptions::default_frontend_options();
  estimation::SlamPipelineOptions pipeline;
  datasets::OxtsOdometryOptions oxts;  ///< --odometry oxts: the wheel-odometry errors added to OXTS
  /// --world / --sequence: known ids (track ids) are gated unless `filter: gate_known_ids` says otherwise
  /// (front-end tracks carry wrong associations; one 20-px outlier drags an ungated EKF).
  bool world_gate_known_ids{true};
};

std::vector<std::string> resolve_filters(const std::vector<std::string>& requested, const FilterRegistry& reg) {
  std::vector<std::string> out;
  for (const auto& f : requested) {
    if (f == "all") {
      for (const auto& k : reg.kinds())
        if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
      continue;
    }
    if (!reg.contains(f)) {
      std::string known;
      for (const auto& k : reg.kinds()) known += " " + k;
      throw std::invalid_argument("unknown filter '" + f + "' (known:" + known + ", all)");
    }
    if (std::find(out.begin(), out.end(), f) == out.end()) out.push_back(f);
  }
  if (out.empty()) throw std::invalid_argument("no filter selected");
  return out;
}

/// Which defaults a filter gets where its config section is silent.
enum class FilterDefaults {
  kLibrary,  ///< the library's (what the deployments run): --world, --sequence
  /// The paper's (§V) and MRCLAM's runs, as the paper ran its filters: SVSF / ASVSF with the
  /// Moore–Penrose pseudo-inverse H⁺ (the library defaults to the covariance-weighted H⁺_P).
  kPaper,
};

/// A filter of `kind` with its options from the config section of the same name.
std::unique_ptr<estimation::SlamFilter> create_filter(Config& cfg, const FilterRegistry& reg, const std::string& kind,
                                                      std::shared_ptr<const estimation::MeasurementModel> model,
                                                      const estimation::FilterOptions& common,
                                                      FilterDefaults defaults = FilterDefaults::kLibrary) {
  core::ConfigNode section = cfg.root.child(kind);
  const bool svsf = kind == "svsf" || kind == "asvsf";
  if (defaults == FilterDefaults::kPaper && svsf && !section.has("pinv")) {
    YAML::Node y = YAML::Clone(section.yaml());
    y["pinv"] = "basic";
    core::ConfigNode paper =
        core::ConfigNode::from_string(YAML::Dump(y), cfg.root.has(kind) ? cfg.root.file() : "<paper defaults>");
    return reg.create(kind, std::move(model), common, &paper);
  }
  return reg.create(kind, std::move(model), common, &section);
}

Config load_config(const SimAppOptions& opt, const FilterRegistry& reg) {
  Config c;
  c.scenario = sim::PaperScenarioOptions::named(opt.scenario);
  // The paper's simulation has oracle ids: every observation is used, as in the paper (the library,
  // like every deployment, gates known ids: `filter: gate_known_ids` decides here).
  c.common.gate_known_ids = false;
  // MRCLAM: known ids are gated by default (false ids / outliers exist in the real data).
  c.common_mrclam.gate_known_ids = true;
  if (opt.config.empty()) return c;
  c.root = core::ConfigNode::load_file(opt.config);
  if (c.root.has("scenario")) {
    auto n = c.root.child("scenario");
    c.scenario.load(n);
  }
  if (c.root.has("filter")) {
    auto n = c.root.child("filter");
    if (n.has("gate_known_ids")) c.world_gate_known_ids = false;  // the config decides
    estimation::load_filter_options(n, c.common);
  }
  if (c.root.has("mrclam")) {
    auto n = c.root.child("mrclam");
    if (n.has("filter")) {
      auto f = n.child("filter");
      estimation::load_filter_options(f, c.common_mrclam);
    }
    c.mrclam.load(n);
  }
  if (c.root.has("frontend")) {
    auto n = c.root.child("frontend");
    c.frontend.load(n);
  }
  if (c.root.has("pipeline")) {
    auto n = c.root.child("pipeline");
    c.pipeline.load(n);
  }
  if (c.root.has("oxts")) {
    auto n = c.root.child("oxts");
    c.oxts.load(n);
  }
  // Read every filter section once (validation; also marks the keys as used).
  auto model = std::make_shared<estimation::StereoPointModel>();
  for (const auto& k : reg.kinds())
    if (c.root.has(k)) create_filter(c, reg, k, model, c.common);
  c.root.finish();
  return c;
}

void progress_line(const std::string& what, int done, int total) {
  std::fprintf(stderr, "\r[dvslam-sim] %s %d/%d", what.c_str(), done, total);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

/// Runs every filter on a set of sequences (Monte-Carlo runs) and writes the outputs to `out`.
struct Evaluation {
  std::vector<std::string> filters;
  std::map<std::string, eval::MonteCarlo> mc;
  std::vector<eval::FilterRun> first;  ///< run 0 of every filter (trajectories, diagnostics)
  Sequence first_sequence;
};

void run_filters_on(Evaluation& ev, Config& cfg, const FilterRegistry& reg, const Sequence& seq,
                    std::shared_ptr<const estimation::MeasurementModel> model, const estimation::FilterOptions& common,
                    bool keep, const eval::ErrorOptions& eopt, bool progress_inside) {
  for (const auto& kind : ev.filters) {
    auto f = create_filter(cfg, reg, kind, model, common, FilterDefaults::kPaper);
    estimation::RunOptions ropt;
    ropt.keep_diagnostics = keep;
    if (progress_inside) {
      ropt.progress = [&kind](double p) {
        std::fprintf(stderr, "\r[dvslam-sim] %s: %3.0f %%", kind.c_str(), 100.0 * p);
        if (p >= 1.0) std::fprintf(stderr, "\n");
        std::fflush(stderr);
      };
    }
    eval::FilterRun fr = eval::run_and_evaluate(*f, seq, eopt, ropt);
    ev.mc[kind].add(fr.metrics, fr.errors);
    if (keep) ev.first.push_back(std::move(fr));
  }
  if (keep) ev.first_sequence = seq;
}

Sequence strip_ids(Sequence seq) {
  for (auto& f : seq.frames)
    for (auto& o : f.observations) o.landmark_id = 0;
  return seq;
}

core::Status ensure_dir(const std::string& d) {
  std::error_code ec;
  fs::create_directories(d, ec);
  if (ec) return core::make_error("io", "cannot create '" + d + "': " + ec.message());
  return core::Ok{};
}

void check(const core::Status& st) {
  if (!st.ok()) throw std::runtime_error(st.error().detail);
}

/// metrics.json, comparison.md, trajectory.csv and the plots of one evaluation.
std::vector<eval::FilterSummary> write_outputs(const Evaluation& ev, const std::string& out, const std::string& scenario,
                                               const std::string& title, bool plots, const std::function<void(eval::FilterSummary&)>& decorate) {
  check(ensure_dir(out));
  std::vector<eval::FilterSummary> rows;
  for (const auto& k : ev.filters) {
    eval::FilterSummary s = ev.mc.at(k).summary(scenario, k);
    if (decorate) decorate(s);
    rows.push_back(std::move(s));
  }
  check(eval::write_trajectory_csv(out + "/trajectory.csv", ev.first_sequence, ev.first));
  if (plots) {
    std::vector<eval::FilterMonteCarlo> mcs;
    for (const auto& k : ev.filters) mcs.push_back({k, ev.mc.at(k).over_time(), ev.mc.at(k).summary(scenario, k)});
    check(eval::plot_trajectories(out + "/trajectory.png", ev.first_sequence, ev.first, title));
    check(eval::plot_rmse_over_time(out + "/rmse.png", mcs, title));
    check(eval::plot_nees(out + "/nees.png", mcs, title));
    check(eval::plot_psi(out + "/psi.png", ev.first_sequence, ev.first, title));
  }
  return rows;
}

void print_table(const std::vector<eval::FilterSummary>& rows) {
  std::fprintf(stderr, "%-10s %10s %10s %10s %12s %10s %8s\n", "filter", "rmse_x", "rmse_y", "rmse_th", "rmse_pos", "rmse_map", "anees");
  for (const auto& r : rows)
    std::fprintf(stderr, "%-10s %10.4f %10.4f %10.4f %12.4f %10.4f %8.2f\n", r.filter.c_str(), r.rmse_x, r.rmse_y, r.rmse_theta,
                 r.rmse_position, r.rmse_map, r.anees);
}

int run_simulation(const SimAppOptions& opt, Config& cfg, const FilterRegistry& reg) {
  auto model = std::make_shared<estimation::StereoPointModel>();
  Evaluation ev;
  ev.filters = resolve_filters(opt.filters, reg);
  std::string scenario = opt.scenario;
  int runs = opt.runs;
  if (!opt.from_dir.empty()) {
    auto imported = sim::import_scenario(opt.from_dir);
    if (!imported.ok()) throw std::runtime_error(imported.error().detail);
    scenario = imported->scenario;
    Sequence seq = opt.association == "nn" ? strip_ids(imported->sequence) : imported->sequence;
    runs = 1;
    run_filters_on(ev, cfg, reg, seq, model, cfg.common, true, {}, false);
  } else {
    for (int r = 0; r < runs; ++r) {
      sim::PaperRun run = sim::generate_paper_run(cfg.scenario, opt.seed + static_cast<std::uint64_t>(r));
      if (opt.association == "nn") run.sequence = strip_ids(std::move(run.sequence));
      run_filters_on(ev, cfg, reg, run.sequence, model, cfg.common, r == 0, {}, false);
      progress_line(scenario + " runs", r + 1, runs);
    }
  }
  const auto rows = write_outputs(ev, opt.out, scenario, scenario + " (" + std::to_string(runs) + " runs)", !opt.no_plots,
                                  [&](eval::FilterSummary& s) {
                                    s.extra["seed"] = opt.seed;
                                    s.extra["association"] = opt.association;
                                  });
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : rows) j.push_back(eval::to_json(r));
  check(eval::write_json(opt.out + "/metrics.json", j));
  check(eval::write_text(opt.out + "/comparison.md", eval::comparison_markdown(rows, scenario + ", " + std::to_string(runs) + " runs, seed " +
                                                                                         std::to_string(opt.seed))));
  print_table(rows);
  std::fprintf(stderr, "[dvslam-sim] wrote %s/{metrics.json,comparison.md,trajectory.csv%s}\n", opt.out.c_str(),
               opt.no_plots ? "" : ",trajectory.png,rmse.png,nees.png,psi.png");
  return 0;
}

int run_export(const SimAppOptions& opt, Config& cfg) {
  sim::PaperRun run = sim::generate_paper_run(cfg.scenario, opt.seed);
  sim::ExportedScenario s;
  s.sequence = std::move(run.sequence);
  s.noise = run.assumed_noise;
  s.control_period_s = cfg.scenario.dt;
  s.scenario = opt.scenario;
  s.seed = opt.seed;
  check(sim::export_scenario(opt.export_dir, s));
  std::fprintf(stderr, "[dvslam-sim] exported %s (seed %llu, %zu controls, %zu frames) to %s\n", opt.scenario.c_str(),
               static_cast<unsigned long long>(opt.seed), s.sequence.controls.size(), s.sequence.frames.size(), opt.export_dir.c_str());
  return 0;
}

int run_mrclam(const SimAppOptions& opt, Config& cfg, const FilterRegistry& reg) {
  const std::string path = opt.dataset.substr(std::string("mrclam:").size());
  auto ds = datasets::read_mrclam_dataset(path);
  if (!ds.ok()) throw std::runtime_error(ds.error().detail);
  std::vector<int> robots;
  for (const auto& r : opt.robots) {
    if (r == "all") {
      for (int i = 1; i <= datasets::MrclamDataset::kRobots; ++i) robots.push_back(i);
      continue;
    }
    int v = 0;
    try {
      v = std::stoi(r);
    } catch (const std::exception&) {
      v = 0;
    }
    if (v < 1 || v > datasets::MrclamDataset::kRobots) throw std::invalid_argument("--robot must be 1..5 or all, got '" + r + "'");
    robots.push_back(v);
  }
  if (robots.empty()) robots.push_back(1);
  auto model = std::make_shared<estimation::RangeBearingModel>(1e-3, cfg.mrclam.max_init_range);
  std::vector<std::string> filters = resolve_filters(opt.filters, reg);
  if (std::find(filters.begin(), filters.end(), "odometry") == filters.end()) filters.insert(filters.begin(), "odometry");
  const std::string dataset_name = "mrclam:" + fs::path(path).filename().string();
  nlohmann::json all = nlohmann::json::array();
  std::vector<eval::FilterSummary> all_rows;
  for (int robot : robots) {
    auto rd = datasets::read_mrclam_robot(*ds, robot);
    if (!rd.ok()) throw std::runtime_error(rd.error().detail);
    auto seq = datasets::mrclam_sequence(*ds, *rd, cfg.mrclam);
    if (!seq.ok()) throw std::runtime_error(seq.error().detail);
    std::fprintf(stderr, "[dvslam-sim] MRCLAM robot %d: %zu odometry, %zu measurement frames (%d robot / %d unknown-barcode readings skipped)\n",
                 robot, seq->controls.size(), seq->frames.size(), rd->skipped_robot_measurements, rd->skipped_unknown_barcodes);
    Evaluation ev;
    ev.filters = filters;
    eval::ErrorOptions eopt;
    eopt.max_truth_gap_s = 0.5;
    Sequence s = opt.association == "nn" ? strip_ids(*seq) : *seq;
    run_filters_on(ev, cfg, reg, s, model, cfg.common_mrclam, true, eopt, true);
    const std::string out = robots.size() == 1 ? opt.out : opt.out + "/robot" + std::to_string(robot);
    auto rows = write_outputs(ev, out, dataset_name, "MRCLAM robot " + std::to_string(robot), !opt.no_plots, [&](eval::FilterSummary& s2) {
      s2.dataset = dataset_name;
      s2.robot = robot;
      s2.extra["association"] = opt.association;
    });
    print_table(rows);
    for (auto& r : rows) {
      all.push_back(eval::to_json(r));
      all_rows.push_back(r);
    }
  }
  check(ensure_dir(opt.out));
  check(eval::write_json(opt.out + "/metrics.json", all));
  check(eval::write_text(opt.out + "/comparison.md", eval::comparison_markdown(all_rows, dataset_name)));
  std::fprintf(stderr, "[dvslam-sim] wrote %s/metrics.json and comparison.md\n", opt.out.c_str());
  return 0;
}

/// The offline run of --world / --sequence as the options and the config say (make_filter refers to
/// cfg and reg: they must outlive the run).
offline::OfflineOptions world_options(const SimAppOptions& opt, Config& cfg, const FilterRegistry& reg) {
  offline::OfflineOptions o;
  o.world = opt.world.empty() ? sim::World::default_name() : opt.world;
  if (opt.sequence.rfind("kitti:", 0) == 0) o.kitti = opt.sequence.substr(6);
  else o.sequence = opt.sequence;
  if (o.kitti.empty() && opt.sequence.rfind("kitti", 0) == 0 && opt.sequence.find(':') == std::string::npos && !fs::exists(opt.sequence))
    throw std::invalid_argument("--sequence: write kitti:DIR for a KITTI folder");
  o.odometry_source = opt.odometry;
  o.extrinsics = opt.extrinsics;
  for (const auto& d : opt.odometry_dropouts) {
    const auto colon = d.find(':');
    double a = 0, b = 0;
    try {
      if (colon == std::string::npos) throw std::invalid_argument(d);
      a = std::stod(d.substr(0, colon));
      b = std::stod(d.substr(colon + 1));
    } catch (const std::exception&) {
      throw std::invalid_argument("--odometry-dropout: expected A:B in seconds, got '" + d + "'");
    }
    if (!(b > a)) throw std::invalid_argument("--odometry-dropout: B must exceed A in '" + d + "'");
    o.odometry_dropouts.emplace_back(a, b);
  }
  o.oxts = cfg.oxts;
  o.point_errors_csv = opt.point_errors;
  o.laps = opt.laps;
  if (opt.no_moving_objects) o.moving_objects = false;
  o.mono = opt.mono;
  o.seconds = opt.seconds;
  o.filters = resolve_filters(opt.filters, reg);
  o.frontend = cfg.frontend;
  o.pipeline = cfg.pipeline;
  if (!o.kitti.empty()) {
    // A real road: its pipeline defaults, under the config's `pipeline:` keys.
    o.pipeline = offline::OfflineOptions::road_pipeline_options();
    if (cfg.root.has("pipeline")) {
      auto n = cfg.root.child("pipeline");
      o.pipeline.load(n);
    }
  }
  o.filter = cfg.common;
  if (cfg.world_gate_known_ids) o.filter.gate_known_ids = true;
  // SVSF / ASVSF run the library's covariance-weighted pseudo-inverse here: with the Moore–Penrose H⁺
  // a measurement corrects pose and landmark alike, and the runs drift (ASVSF: 10 m RMSE on office_loop).
  o.make_filter = [&cfg, &reg, filter = o.filter](const std::string& kind, std::shared_ptr<const estimation::MeasurementModel> model) {
    return create_filter(cfg, reg, kind, std::move(model), filter);
  };
  return o;
}

int run_world(const SimAppOptions& opt, Config& cfg, const FilterRegistry& reg) {
  const offline::OfflineOptions o = world_options(opt, cfg, reg);
  if (opt.relocalize_trials > 0) return run_relocalize_trials(opt, o);
  offline::OfflineRunner runner(o);
  const std::string what = opt.sequence.empty() ? "world " + o.world : "sequence " + opt.sequence;
  std::size_t last_pct = 101;
  runner.set_progress([&](std::size_t done, std::size_t total) {
    const std::size_t pct = 100 * done / std::max<std::size_t>(1, total);
    if ((pct == last_pct || pct % 5 != 0) && done != total) return;
    last_pct = pct;
    std::fprintf(stderr, "\r[dvslam-sim] %s: frame %zu/%zu (%3zu %%)", what.c_str(), done, total, pct);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  });
  auto res = runner.run();
  if (!res) throw std::runtime_error(res.error().kind + ": " + res.error().detail);
  offline::ReportOptions ro;
  ro.plots = !opt.no_plots;
  check(offline::write_report(*res, opt.out, ro));
  const auto rows = offline::summaries(*res);
  print_table(rows);
  for (const auto& r : rows)
    std::fprintf(stderr, "[dvslam-sim] %-8s landmarks %5zu  filter %.2f ms median, %.2f ms at the end  front-end %.1f ms median\n",
                 r.filter.c_str(), r.extra.value("landmarks", std::size_t{0}), r.extra.value("filter_ms_median", 0.0),
                 r.extra.value("filter_ms_last_50_frames", 0.0), r.extra.value("frontend_ms_median", 0.0));
  std::fprintf(stderr, "[dvslam-sim] %.1f s; wrote %s/{metrics.json,comparison.md,trajectory.csv,frames.csv,frontend.csv%s}\n",
               res->wall_s, opt.out.c_str(), opt.no_plots ? "" : ",trajectory.png,rmse.png");
  return 0;
}

}  // namespace

int run_sim_app(const SimAppOptions& opt) {
  core::set_log_level(opt.log_level);
  const FilterRegistry reg = estimation::builtin_filters();
  Config cfg = load_config(opt, reg);
  const int modes = !opt.export_dir.empty() + !opt.from_dir.empty() + !opt.dataset.empty() + !opt.world.empty() +
                    !opt.sequence.empty();
  if (modes > 1) throw std::invalid_argument("--export, --from, --dataset, --world and --sequence are exclusive");
  if (opt.relocalize_trials > 0 && opt.world.empty() && opt.sequence.rfind("kitti:", 0) != 0)
    throw std::invalid_argument("--relocalize-trials needs --world W or --sequence kitti:DIR (map, save, come back)");
  if (!opt.world.empty() || !opt.sequence.empty()) return run_world(opt, cfg, reg);
  if (opt.mono || opt.laps || opt.seconds > 0 || opt.no_moving_objects)
    throw std::invalid_argument("--mono, --laps, --seconds and --no-moving-objects need --world or --sequence");
  if (!opt.odometry.empty() || !opt.odometry_dropouts.empty())
    throw std::invalid_argument("--odometry and --odometry-dropout need --world or --sequence");
  if (!opt.export_dir.empty()) return run_export(opt, cfg);
  if (!opt.dataset.empty()) {
    if (opt.dataset.rfind("mrclam:", 0) != 0) throw std::invalid_argument("--dataset must be mrclam:PATH, got '" + opt.dataset + "'");
    return run_mrclam(opt, cfg, reg);
  }
  if (!opt.robots.empty()) throw std::invalid_argument("--robot needs --dataset mrclam:PATH");
  return run_simulation(opt, cfg, reg);
}

}  // namespace dvslam::tools
