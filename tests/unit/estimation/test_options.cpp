// The estimators' options in the one config idiom (core/options.hpp): defaults in range, programmatic
// options refused by the constructors with the key named, and the library defaults equal to what the
// deployments run (deploy/config/estimator_*.yaml) except the deviations listed here with their reason.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>

#include "dvslam/core/options.hpp"
#include "dvslam/estimation/asvsf.hpp"
#include "dvslam/estimation/ekf.hpp"
#include "dvslam/estimation/eif.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/seif.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/estimation/svsf.hpp"
#include "test_support.hpp"

namespace dvslam::estimation {
namespace {

/// Every field's value as text, by key (the fields() list is the only place the keys are written).
struct Recorder {
  std::map<std::string, std::string> values;
  std::string prefix;
  template <class T>
  static std::string text(const T& v) {
    std::ostringstream s;
    if constexpr (std::is_enum_v<T>) {
      s << static_cast<long long>(v);
    } else if constexpr (std::is_arithmetic_v<T>) {
      s << v;
    } else {
      for (const auto& x : v) s << x << ',';
    }
    return s.str();
  }
  template <class T>
  void operator()(const char* key, const T& v) { values[prefix + key] = text(v); }
  template <class T, class R>
  void operator()(const char* key, const T& v, const R&) { values[prefix + key] = text(v); }
  void seconds(const char* key, const core::TimeNs& ns, const core::Range&) { values[prefix + key] = text(ns); }
  template <class O>
  void child(const char* key, O& o) {
    Recorder r;
    r.prefix = prefix + key + ".";
    o.fields(r);
    values.insert(r.values.begin(), r.values.end());
  }
  void require(bool, const char*, const std::string&) const {}
};

template <class O>
std::map<std::string, std::string> record(O o) {
  Recorder r;
  o.fields(r);
  return r.values;
}

/// The keys whose values differ between a and b.
std::set<std::string> differing(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  std::set<std::string> out;
  for (const auto& [k, v] : a)
    if (b.at(k) != v) out.insert(k);
  return out;
}

TEST(EstimationOptions, EveryDefaultIsInItsRange) {
  EXPECT_NO_THROW(core::check_options(FilterOptions{}, "filter"));
  EXPECT_NO_THROW(core::check_options(EkfOptions{}, "ekf"));
  EXPECT_NO_THROW(SvsfOptions{}.validate());
  EXPECT_NO_THROW(AsvsfOptions{}.validate());
  EXPECT_NO_THROW(SeifOptions{}.validate());
  EXPECT_NO_THROW(SlamPipelineOptions{}.validate());
  EXPECT_NO_THROW(core::check_options(VisualMotionOptions{}, "visual"));
}

std::string refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(EstimationOptions, ConstructorsRefuseOptionsOutOfRangeNamingTheKey) {
  auto model = std::make_shared<StereoPointModel>();
  SeifOptions seif;
  seif.max_active = 0;
  EXPECT_NE(refusal([&] { Seif s(model, {}, seif); }).find("'max_active'"), std::string::npos);
  AsvsfOptions asvsf;
  asvsf.psi_min = 40.0;  // above psi_max = 30: a relation, not a range
  EXPECT_NE(refusal([&] { AsvsfSlam a(model, {}, asvsf); }).find("'psi_max'"), std::string::npos);
  SvsfOptions svsf;
  svsf.psi = {0.1, -1.0, 0.1};
  EXPECT_NE(refusal([&] { SvsfSlam s(model, {}, svsf); }).find("'psi'"), std::string::npos);
  FilterOptions common;
  common.association_gate_probability = 1.0;
  EXPECT_NE(refusal([&] { EkfSlam e(model, common); }).find("'association_gate_probability'"), std::string::npos);
  common = {};
  common.motion.q_floor_xy = -1.0;
  EXPECT_NE(refusal([&] { Eif e(model, common); }).find("eif.motion"), std::string::npos);
  SlamPipelineOptions pipeline;
  pipeline.max_observations = 0;
  EXPECT_NE(refusal([&] { SlamPipeline p(make_filter("ekf", model), pipeline); }).find("'max_observations'"),
            std::string::npos);
  pipeline = {};
  pipeline.visual.min_points = 3;
  EXPECT_NE(refusal([&] { SlamPipeline p(make_filter("ekf", model), pipeline); }).find("pipeline.visual"),
            std::string::npos);
}

TEST(EstimationOptions, SeifModesAreEnumsReadByName) {
  auto n = core::ConfigNode::from_string(
      "sparsification: eseif\nmean_recovery: exact\nrecovery_block: coordinate\nrefine: joint\n"
      "deactivation: weakest\npose_covariance: blanket\n");
  SeifOptions o;
  o.load(n);
  n.finish();
  EXPECT_EQ(o.sparsification, SeifOptions::Sparsification::kEseif);
  EXPECT_EQ(o.mean_recovery, SeifOptions::MeanRecovery::kExact);
  EXPECT_EQ(o.recovery_block, SeifOptions::RecoveryBlock::kCoordinate);
  EXPECT_EQ(o.refine, SeifOptions::Refine::kJoint);
  EXPECT_EQ(o.deactivation, SeifOptions::Deactivation::kWeakest);
  EXPECT_EQ(o.pose_covariance, SeifOptions::PoseCovariance::kBlanket);
  auto bad = core::ConfigNode::from_string("refine: sometimes\n", "seif.yaml");
  SeifOptions b;
  const std::string e = refusal([&] { b.load(bad); });
  EXPECT_NE(e.find("seif.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("coordinate"), std::string::npos) << e;
}

/// What a deployment may run differently from the library, and why (each is measured in the config's
/// comments): the live SEIF's real-time budget, and the SVSF / ASVSF's longer error memory on live
/// features (the offline runs and the paper use γ = 0.1).
const std::map<std::string, std::set<std::string>> kDeploymentChoices{
    {"seif", {"landmark_noise", "pose_covariance", "max_active", "refine"}},
    {"svsf", {"gamma"}},
    {"asvsf", {"gamma"}},
};

TEST(EstimationOptions, TheLibraryDefaultsAreWhatTheDeploymentsRun) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(test::source_dir()) / "deploy" / "config";
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("estimator_", 0) != 0) continue;
    ++files;
    auto root = core::ConfigNode::load_file(entry.path().string());
    auto est = root.child("estimator");
    std::string kind;
    est.get("filter", kind);
    auto common_node = est.child("common");
    FilterOptions common;
    load_filter_options(common_node, common);
    EXPECT_EQ(differing(record(common), record(FilterOptions{})), std::set<std::string>{})
        << name << ": its common options differ from the library's";
    auto fo = est.child("filter_options");
    std::set<std::string> diff;
    if (kind == "seif") {
      SeifOptions o;
      o.load(fo);
      diff = differing(record(o), record(SeifOptions{}));
    } else if (kind == "svsf") {
      SvsfOptions o;
      o.load(fo);
      diff = differing(record(o), record(SvsfOptions{}));
    } else if (kind == "asvsf") {
      AsvsfOptions o;
      o.load(fo);
      diff = differing(record(o), record(AsvsfOptions{}));
    } else if (kind == "ekf") {
      EkfOptions o;
      o.load(fo);
      diff = differing(record(o), record(EkfOptions{}));
    }
    const auto it = kDeploymentChoices.find(kind);
    for (const auto& k : diff)
      EXPECT_TRUE(it != kDeploymentChoices.end() && it->second.count(k)) << name << ": filter_options." << k
                                                                          << " differs from the library default";
  }
  EXPECT_GE(files, 10);
}

}  // namespace
}  // namespace dvslam::estimation
