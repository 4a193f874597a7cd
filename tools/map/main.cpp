// dvslam-map: saved SLAM maps (issue 20; common/checkpoint map_file.hpp).
//   dvslam-map save --checkpoint FILE|DIR [--prefix P] --out MAP [--frame-id F]
//       the map of an estimator checkpoint (every landmark of the filter and the archive, with its
//       marginal covariance and descriptor) as a map file; DIR: the newest usable checkpoint of P
//   dvslam-map info MAP [--ids]   what a map file holds, as JSON on stdout (exit 1 if it does not load)
//   dvslam-map merge A B --out C [--align auto|none]
//       B registered into A's frame (descriptor matches + planar RANSAC; none: the same frame already)
//       and fused into one map (localization/map_merge.hpp); the report as JSON on stdout
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/localization/map_merge.hpp"

using namespace dvslam;
using nlohmann::json;

namespace {

json summary_json(const checkpoint::SlamMap& m, std::uint64_t file_size, bool ids) {
  const auto s = checkpoint::summarize(m);
  json j;
  j["frame_id"] = s.frame_id;
  j["source_filter"] = s.source_filter;
  j["source_instance"] = s.source_instance;
  j["stamp_s"] = static_cast<double>(s.stamp_ns) * 1e-9;
  j["landmarks"] = s.landmarks;
  j["point2"] = s.point2;
  j["point3"] = s.point3;
  j["inverse_depth"] = s.inverse_depth;
  j["active"] = s.active;
  j["with_descriptor"] = s.with_descriptor;
  j["bounding_box_m"] = {{"min", {s.min_xyz[0], s.min_xyz[1], s.min_xyz[2]}}, {"max", {s.max_xyz[0], s.max_xyz[1], s.max_xyz[2]}}};
  j["median_sigma_m"] = s.median_sigma_m;
  j["file_bytes"] = file_size;
  if (ids) {
    std::vector<std::uint64_t> v;
    for (const auto& l : m.landmarks) v.push_back(l.id);
    j["landmark_ids"] = v;
  }
  return j;
}

/// The measurement model a checkpoint's landmarks were estimated with (by their kind).
core::Result<std::shared_ptr<const estimation::MeasurementModel>> model_of(const checkpoint::Checkpoint& c) {
  estimation::LandmarkKind kind = estimation::LandmarkKind::kPoint3;
  if (!c.filter_state.landmarks.empty()) kind = c.filter_state.landmarks.front().kind;
  else if (!c.pipeline.archive.empty()) kind = c.pipeline.archive.front().kind;
  if (kind == estimation::LandmarkKind::kPoint3) return std::shared_ptr<const estimation::MeasurementModel>(std::make_shared<estimation::StereoPointModel>());
  if (kind == estimation::LandmarkKind::kPoint2)
    return std::shared_ptr<const estimation::MeasurementModel>(std::make_shared<estimation::RangeBearingModel>());
  return core::make_error("unsupported", "a monocular (inverse-depth) checkpoint: its camera is not in the checkpoint");
}

int save(const std::string& from, const std::string& prefix, const std::string& out, const std::string& frame_id) {
  checkpoint::Checkpoint c;
  if (std::filesystem::is_directory(from)) {
    auto r = checkpoint::newest_valid_checkpoint(from, prefix);
    if (!r) {
      std::cerr << "dvslam-map: " << r.error().kind << ": " << r.error().detail << "\n";
      return 1;
    }
    c = std::move(r->checkpoint);
  } else {
    auto r = checkpoint::load_checkpoint(from);
    if (!r) {
      std::cerr << "dvslam-map: " << from << ": " << r.error().kind << ": " << r.error().detail << "\n";
      return 1;
    }
    c = std::move(*r);
  }
  auto model = model_of(c);
  if (!model) {
    std::cerr << "dvslam-map: " << model.error().detail << "\n";
    return 1;
  }
  estimation::SlamPipeline pipeline(estimation::make_filter(c.filter, *model), {});
  if (auto ok = checkpoint::restore(c, pipeline); !ok) {
    std::cerr << "dvslam-map: cannot restore the checkpoint: " << ok.error().detail << "\n";
    return 1;
  }
  auto map = checkpoint::map_of(pipeline, frame_id);
  map.source_instance = c.instance;
  if (auto ok = checkpoint::save_map(out, map); !ok) {
    std::cerr << "dvslam-map: " << out << ": " << ok.error().kind << ": " << ok.error().detail << "\n";
    return 1;
  }
  std::cout << summary_json(map, std::filesystem::file_size(out), false).dump(2) << "\n";
  return 0;
}

int merge(const std::string& a_path, const std::string& b_path, const std::string& out, const std::string& align) {
  auto a = checkpoint::load_map(a_path);
  if (!a) {
    std::cerr << "dvslam-map: " << a_path << ": " << a.error().kind << ": " << a.error().detail << "\n";
    return 1;
  }
  auto b = checkpoint::load_map(b_path);
  if (!b) {
    std::cerr << "dvslam-map: " << b_path << ": " << b.error().kind << ": " << b.error().detail << "\n";
    return 1;
  }
  localization::MergeOptions o;
  o.align = align == "none" ? localization::MergeOptions::Align::kNone : localization::MergeOptions::Align::kAuto;
  localization::MergeReport r;
  auto m = localization::merge_maps(*a, *b, o, &r);
  if (!m) {
    std::cerr << "dvslam-map: merge " << a_path << " + " << b_path << ": " << m.error().kind << ": " << m.error().detail << "\n";
    return 1;
  }
  if (auto ok = checkpoint::save_map(out, *m); !ok) {
    std::cerr << "dvslam-map: " << out << ": " << ok.error().kind << ": " << ok.error().detail << "\n";
    return 1;
  }
  json j;
  j["a_landmarks"] = r.a_landmarks;
  j["b_landmarks"] = r.b_landmarks;
  j["descriptor_matches"] = r.matches;
  j["inliers"] = r.inliers;
  j["T_A_B"] = {r.T_A_B.x, r.T_A_B.y, r.T_A_B.theta};
  j["inlier_rmse_m"] = r.inlier_rmse_m;
  j["fused"] = r.fused;
  j["added"] = r.added;
  j["renumbered"] = r.renumbered;
  j["merged"] = summary_json(*m, std::filesystem::file_size(out), false);
  std::cout << j.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dvslam-map: save an estimator's map to a map file, and say what a map file holds"};
  app.require_subcommand(1);
  std::string from, prefix = "estimator", out, frame_id = "map", path;
  bool ids = false;
  auto* s = app.add_subcommand("save", "write the map of an estimator checkpoint (file, or the newest usable one of --prefix in a folder)");
  s->add_option("--checkpoint", from, "checkpoint file or folder")->required();
  s->add_option("--prefix", prefix, "checkpoint file prefix in a folder (the estimator instance)")->capture_default_str();
  s->add_option("--out", out, "map file to write (atomically)")->required();
  s->add_option("--frame-id", frame_id, "name of the frame the landmarks are in")->capture_default_str();
  auto* i = app.add_subcommand("info", "what a map file holds, as JSON (exit 1 if it does not load)");
  i->add_option("map", path, "map file")->required();
  i->add_flag("--ids", ids, "also list the landmark ids");
  std::string a_path, b_path, align = "auto";
  auto* g = app.add_subcommand("merge", "register map B into map A's frame and fuse them into one map (the report as JSON)");
  g->add_option("a", a_path, "map A (its frame is the merged map's)")->required();
  g->add_option("b", b_path, "map B")->required();
  g->add_option("--out", out, "merged map file to write (atomically)")->required();
  g->add_option("--align", align, "auto: register B by descriptor matches + RANSAC; none: B is in A's frame already")
      ->check(CLI::IsMember({"auto", "none"}))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (s->parsed()) return save(from, prefix, out, frame_id);
  if (g->parsed()) return merge(a_path, b_path, out, align);
  auto m = checkpoint::load_map(path);
  if (!m) {
    std::cerr << "dvslam-map: " << path << ": " << m.error().kind << ": " << m.error().detail << "\n";
    return 1;
  }
  std::cout << summary_json(*m, std::filesystem::file_size(path), ids).dump(2) << "\n";
  return 0;
}
