#pragma once
/// place_recognition: the keyframe database as a service (ALGORITHMS.md §9, thesis ch. 3.4). Every
/// FeatureFrame is queried against the older keyframes; a verified loop is published as a PlaceMatch
/// (query feature → old landmark correspondences) on rt/dvslam/place/match. Every `keyframe_every`-th
/// frame (or after `keyframe_travel_m` of odometry travel) becomes a keyframe. The database is saved
/// atomically every `save_every` keyframes and on shutdown, and loaded on start.
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::place_recognition {

struct Options {
  std::string vocabulary;       ///< vocabulary file (dvslam-place train); relative to the config file
  std::string database;         ///< database file to load on start and save to (empty: in memory only)
  int save_every{50};           ///< keyframes between saves (0: only on shutdown)
  int keyframe_every{5};        ///< every n-th frame is a keyframe ...
  double keyframe_travel_m{0};  ///< ... or after this much odometry travel (m; 0 = off)
  bool query_every_frame{true}; ///< query all frames (false: keyframes only)
  place::PlaceDatabaseOptions db;  ///< child `database_options`

  void load(core::ConfigNode& n);
};

class PlaceRecognition final : public service::Service {
 public:
  PlaceRecognition(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
  std::shared_ptr<const place::Vocabulary> vocabulary_;
  std::unique_ptr<place::PlaceDatabase> db_;
};

}  // namespace dvslam::place_recognition
