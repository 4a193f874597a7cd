#include "fuzz_common.hpp"

#include <cstring>
#include <memory>
#include <optional>

#include "dvslam/core/config.hpp"
#include "dvslam/datasets/mrclam_sequence.hpp"
#include "dvslam/estimation/asvsf.hpp"
#include "dvslam/estimation/ekf.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/estimation/svsf.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/landmark_store.hpp"
#include "dvslam/place/verification.hpp"
#include "dvslam/place/vocabulary.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/paper_scenario.hpp"
#include "dvslam/sim/texture.hpp"
#include "dvslam/transport/participant.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/frontend.hpp"
#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/motion.hpp"
#include "dvslam/vision/stereo.hpp"
#include "dvslam/vision/surf.hpp"
#include "dvslam/vision/tracking.hpp"

namespace dvslam::fuzz {
using namespace detail;

namespace {

// -------------------------------------------------------------------------------------------- config
template <class Options>
void load_section(core::ConfigNode& root, const std::string& key) {
  try {
    auto n = root.child(key);
    Options o;
    o.load(n);
    n.finish();
    if (root.has(key)) note_accepted();
  } catch (const core::ConfigError& e) {
    check(std::strlen(e.what()) > 0, key + ": empty ConfigError");
  }
}

void config_filter(core::ConfigNode& root) {
  try {
    std::string kind = "ekf";
    root.get("filter", kind);
    auto common = root.child("filter_common");
    estimation::FilterOptions fo;
    estimation::load_filter_options(common, fo);
    auto own = root.child("filter_options");
    try {
      auto f = estimation::make_filter(kind, std::make_shared<estimation::StereoPointModel>(), fo, &own);
      check(f != nullptr, "make_filter returned null");
    } catch (const std::invalid_argument&) {
      // documented: unknown kind
    }
  } catch (const core::ConfigError&) {
  }
}

}  // namespace

int config(const std::uint8_t* data, std::size_t size) {
  const std::string text = bytes_of(data, size);
  std::optional<core::ConfigNode> root;
  try {
    root = core::ConfigNode::from_string(text, "<fuzz>");
  } catch (const core::ConfigError&) {
    return 0;  // unparsable YAML: a clean error
  }
  const auto accepted_before = accepted();
  config_filter(*root);
  load_section<estimation::EkfOptions>(*root, "ekf");
  load_section<estimation::SvsfOptions>(*root, "svsf");
  load_section<estimation::AsvsfOptions>(*root, "asvsf");
  load_section<estimation::SlamPipelineOptions>(*root, "pipeline");
  load_section<place::VocabularyOptions>(*root, "vocabulary");
  load_section<place::PlaceDatabaseOptions>(*root, "database");
  load_section<place::VerificationOptions>(*root, "verification");
  load_section<place::LandmarkStoreOptions>(*root, "landmark_store");
  load_section<sim::OdometryOptions>(*root, "odometry");
  load_section<sim::PaperScenarioOptions>(*root, "paper");
  load_section<sim::TextureStyle>(*root, "texture");
  load_section<datasets::MrclamSequenceOptions>(*root, "mrclam");
  load_section<vision::RectifyOptions>(*root, "rectify");
  load_section<vision::StereoFrontendOptions>(*root, "frontend");
  load_section<vision::MatchOptions>(*root, "matching");
  load_section<vision::FlannOptions>(*root, "flann");
  load_section<vision::PnpOptions>(*root, "pnp");
  load_section<vision::StereoMatchOptions>(*root, "stereo");
  load_section<vision::TriangulationOptions>(*root, "triangulation");
  load_section<vision::SurfOptions>(*root, "surf");
  load_section<vision::TrackerOptions>(*root, "tracker");
  load_section<transport::ParticipantOptions>(*root, "participant");
  try {
    root->finish();
  } catch (const core::ConfigError&) {
  }
  if (accepted() > accepted_before) accepted() = accepted_before + 1;  // one per input, not per section
  try {
    (void)root->effective();
  } catch (const core::ConfigError&) {
  }
  return 0;
}


namespace detail {

Seeds seeds_config() {
  Seeds out;
    out.emplace_back("filters.yaml",
                     "filter: asvsf\nfilter_common:\n  association_gate_probability: 0.99\n  motion: {exact_arc: true}\n"
                     "filter_options: {}\nekf: {}\nsvsf: {}\nasvsf: {}\npipeline:\n  max_observations: 40\n  min_track_length: 3\n");
    out.emplace_back("place.yaml", "vocabulary: {branching: 8, levels: 4}\ndatabase:\n  verification: {}\nlandmark_store: {max_views: 4}\n");
    out.emplace_back("vision.yaml", "surf: {}\nmatching: {}\nflann: {}\nstereo: {}\ntriangulation: {}\ntracker: {}\npnp: {}\nfrontend: {}\nrectify: {}\n");
    out.emplace_back("sim.yaml", "odometry: {}\npaper: {}\ntexture: {}\nmrclam: {}\nparticipant: {}\n");
  return out;
}

}  // namespace detail
}  // namespace dvslam::fuzz
