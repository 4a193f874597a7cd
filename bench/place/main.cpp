// dvslam-bench-place: the place-recognition benchmark (bench/bench_place.sh; `dvslam-place bench` runs it
// too): query time with N keyframes in the database, vocabulary load time, each against a baseline
// measured in the same run.
//   dvslam-bench-place --images DIR... --out place.json [--keyframes 1000 --features 400]
// JSON result on stdout (or --out), progress on stderr.
#include <unistd.h>
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "bench.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/place/extractor.hpp"

namespace {

using namespace dvslam;

int fail(const core::Error& e) {
  std::fprintf(stderr, "dvslam-bench-place: error: %s: %s\n", e.kind.c_str(), e.detail.c_str());
  return 1;
}

struct BenchArgs {
  place::tool::BenchOptions bo;
  std::string out;
};

void add_options(CLI::App& bench, BenchArgs& ba) {
  place::tool::BenchOptions& bo = ba.bo;
  bo.work_dir =
      (std::filesystem::temp_directory_path() / ("dvslam-place-bench-" + std::to_string(::getpid()))).string();
  bench.add_option("--images", bo.images, "real image directories (descriptor source)")->required();
  bench.add_option("--out", ba.out, "JSON output file (default: stdout)");
  bench.add_option("--detector", bo.detector, "descriptor source")
      ->capture_default_str()
      ->check(CLI::IsMember(place::extractor_names()));
  bench.add_option("--max-features", bo.max_features, "strongest features extracted per image")
      ->capture_default_str()
      ->check(CLI::Range(10, 100000));
  bench.add_option("--keyframes", bo.keyframes, "keyframes in the database")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  bench.add_option("--features", bo.features_per_keyframe, "features per keyframe")
      ->capture_default_str()
      ->check(CLI::Range(10, 100000));
  bench.add_option("--queries", bo.queries, "timed queries")->capture_default_str()->check(CLI::Range(1, 1000000));
  bench.add_option("--k", bo.branching, "vocabulary branching")->capture_default_str()->check(CLI::Range(2, 255));
  bench.add_option("--levels", bo.levels, "vocabulary depth")->capture_default_str()->check(CLI::Range(1, 16));
  bench
      .add_option("--full-tree-descriptors", bo.full_tree_descriptors,
                  "also time loading a full k^L tree trained on this many synthetic descriptors (0 = skip)")
      ->capture_default_str();
  bench.add_option("--work-dir", bo.work_dir, "directory for the temporary files")->capture_default_str();
}

int run(const BenchArgs& ba) {
  auto r = place::tool::run_bench(ba.bo);
  std::error_code ec;
  std::filesystem::remove_all(ba.bo.work_dir, ec);
  if (!r) return fail(r.error());
  if (ba.out.empty() || ba.out == "-") {
    std::cout << r->dump(2) << "\n";
    return 0;
  }
  const std::filesystem::path p(ba.out);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  if (auto st = eval::write_json(ba.out, *r); !st) return fail(core::make_error("io", "cannot write " + ba.out));
  std::fprintf(stderr, "dvslam-bench-place: wrote %s\n", ba.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "dvslam-bench-place: query time with N keyframes, vocabulary load time, against baselines "
      "(ALGORITHMS.md §9). Descriptors: our 64-D U-SURF (common/vision) by default."};
  BenchArgs ba;
  add_options(app, ba);
  CLI11_PARSE(app, argc, argv);
  try {
    return run(ba);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvslam-bench-place: error: %s\n", e.what());
    return 1;
  }
}
