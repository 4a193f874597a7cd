// The estimator's options: the map written at shutdown (map: {save_on_exit, file, frame_id}), and every
// deployment's estimator config loads.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "dvslam/estimator/estimator.hpp"
#include "test_support.hpp"

namespace dvslam {
namespace {

estimator::Options load(const std::string& yaml) {
  auto n = core::ConfigNode::from_string(yaml, "<test>");
  estimator::Options o;
  o.load(n);
  return o;
}

TEST(EstimatorOptions, TheMapAtShutdownIsOffByDefaultAndReadFromTheMapSection) {
  const auto d = load("{filter: ekf}");
  EXPECT_FALSE(d.map.save_on_exit);
  EXPECT_TRUE(d.map.file.empty());
  EXPECT_EQ(d.map.frame_id, "map");
  const auto o = load("{filter: ekf, map: {save_on_exit: true, file: office.map, frame_id: office}}");
  EXPECT_TRUE(o.map.save_on_exit);
  EXPECT_EQ(o.map.file, "office.map");
  EXPECT_EQ(o.map.frame_id, "office");
  EXPECT_THROW(load("{filter: ekf, map: {frame_id: ''}}"), core::ConfigError);
  EXPECT_THROW(load("{filter: ekf, map: {save_on_exit: maybe}}"), core::ConfigError);
}

TEST(EstimatorOptions, EveryDeploymentsEstimatorConfigLoadsAndTheLiveOnesSaveTheirMap) {
  namespace fs = std::filesystem;
  int files = 0, saving = 0;
  for (const auto& e : fs::directory_iterator(fs::path(test::source_dir()) / "deploy" / "config")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("estimator_", 0) != 0) continue;
    ++files;
    auto root = core::ConfigNode::load_file(e.path().string());
    auto est = root.child("estimator");
    estimator::Options o;
    EXPECT_NO_THROW(o.load(est)) << name;
    if (o.map.save_on_exit) ++saving;
  }
  EXPECT_GE(files, 10);
  EXPECT_GE(saving, 7);  // the default world's stereo and mono estimators
}

}  // namespace
}  // namespace dvslam
