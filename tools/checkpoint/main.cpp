// dvslam-checkpoint: what is in an estimator checkpoint, and would a restart resume from it?
//   dvslam-checkpoint info FILE            one file: summary as JSON (exit 1 if it does not load)
//   dvslam-checkpoint info DIR --prefix P  the newest usable file of P in DIR, and the newer ones skipped
//   --ids                                  also list the landmark ids (filter + archived)
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "dvslam/checkpoint/checkpoint.hpp"

using namespace dvslam;
using nlohmann::json;

namespace {

json summary(const checkpoint::Checkpoint& c, bool ids) {
  json j;
  j["filter"] = c.filter;
  j["instance"] = c.instance;
  j["sequence"] = c.sequence;
  j["stamp_s"] = c.stamp_ns == estimation::SlamPipeline::kNoFrame ? json(nullptr) : json(static_cast<double>(c.stamp_ns) * 1e-9);
  j["last_odometry_stamp_s"] = static_cast<double>(c.last_odometry_stamp_ns) * 1e-9;
  j["last_odometry_sequence"] = c.last_odometry_sequence;
  j["frames"] = c.pipeline.frames;
  j["nominal_odometry_dt_s"] = c.pipeline.nominal_dt;
  j["state_dim"] = c.filter_state.mean.size();
  if (c.filter_state.mean.size() >= 3) j["pose"] = {c.filter_state.mean(0), c.filter_state.mean(1), c.filter_state.mean(2)};
  j["landmarks_in_filter"] = c.filter_state.landmarks.size();
  j["landmarks_archived"] = c.pipeline.archive.size();
  j["aliases"] = c.pipeline.aliases.size();
  j["pending_tracks"] = c.pipeline.pending_tracks.size();
  j["descriptors"] = c.has_descriptors ? json(c.descriptors.size()) : json(nullptr);
  if (ids) {
    std::vector<std::uint64_t> v;
    for (const auto& s : c.filter_state.landmarks) v.push_back(s.id);
    for (const auto& a : c.pipeline.archive) v.push_back(a.id);
    std::sort(v.begin(), v.end());
    j["landmark_ids"] = v;
  }
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dvslam-checkpoint: inspect estimator checkpoints (<dir>/<instance>-<seq>.ckpt)"};
  app.require_subcommand(1);
  auto* info = app.add_subcommand("info", "summary of a checkpoint file, or of the newest usable one in a folder (JSON on stdout)");
  std::string path, prefix;
  bool ids = false;
  info->add_option("path", path, "a .ckpt file, or a state folder (with --prefix)")->required();
  info->add_option("--prefix", prefix, "instance name of the files in the folder (e.g. ekf)");
  info->add_flag("--ids", ids, "list the landmark ids (filter and archived)");
  CLI11_PARSE(app, argc, argv);

  if (std::filesystem::is_directory(path)) {
    if (prefix.empty()) {
      std::cerr << "dvslam-checkpoint: " << path << " is a folder: give --prefix <instance>\n";
      return 2;
    }
    auto r = checkpoint::newest_valid_checkpoint(path, prefix);
    if (!r) {
      std::cerr << "dvslam-checkpoint: " << r.error().detail << "\n";
      return 1;
    }
    json j = summary(r->checkpoint, ids);
    j["path"] = r->path;
    j["skipped"] = json::array();
    for (const auto& s : r->skipped) j["skipped"].push_back({{"path", s.path}, {"kind", s.error.kind}, {"detail", s.error.detail}});
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  auto c = checkpoint::load_checkpoint(path);
  if (!c) {
    std::cerr << "dvslam-checkpoint: " << path << ": " << c.error().kind << ": " << c.error().detail << "\n";
    return 1;
  }
  json j = summary(*c, ids);
  j["path"] = path;
  std::cout << j.dump(2) << "\n";
  return 0;
}
