// dvslam-features end to end: the three subcommands on the real data, their outputs and their errors.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "vision_test_util.hpp"

using namespace dvslam::vision::testing;

namespace {
int run_bin(const std::string& binary, const std::string& args) {
  const std::string cmd = dvslam::test::bin(binary) + " " + args + " 2>/dev/null";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
int run(const std::string& args) { return run_bin("dvslam-features", args); }
nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in);
}
}  // namespace

TEST(FeaturesTool, StereoWritesPlyMatchImageAndSummary) {
  const auto out = dvslam::test::scratch_dir("features-stereo");
  ASSERT_EQ(run("stereo --pair " + kitti("seq06_pyslam/kitti06-12.png") + " " + kitti("seq06_pyslam/kitti06-12-R.png") +
                " --calib " + kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt") + " --out " + out),
            0);
  std::ifstream ply(out + "/points.ply");
  std::string line;
  std::size_t vertices = 0, body = 0;
  bool header = true;
  while (std::getline(ply, line)) {
    if (header) {
      if (line.rfind("element vertex ", 0) == 0) vertices = std::stoul(line.substr(15));
      if (line == "end_header") header = false;
      continue;
    }
    std::stringstream ss(line);
    double x, y, z;
    ASSERT_TRUE(static_cast<bool>(ss >> x >> y >> z)) << line;
    EXPECT_GT(z, 0.0);
    ++body;
  }
  EXPECT_GT(vertices, 200u);
  EXPECT_EQ(body, vertices);
  EXPECT_FALSE(load_gray(out + "/matches.png").empty());
  const auto s = read_json(out + "/summary.json");
  EXPECT_EQ(s["points"].get<std::size_t>(), vertices);
  EXPECT_GT(s["median_depth_m"].get<double>(), 3.0);
  // Errors: a missing file, an unreadable calibration.
  EXPECT_NE(run("stereo --pair nope.png nope.png --calib nope --out " + out), 0);
  std::ofstream(out + "/bad.yaml") << "dvslam_stereo_calibration: 1\n";
  EXPECT_NE(run("stereo --pair " + kitti("seq06_pyslam/kitti06-12.png") + " " + kitti("seq06_pyslam/kitti06-12-R.png") +
                " --calib " + out + "/bad.yaml --out " + out),
            0);
  EXPECT_EQ(run("--help"), 0);
}

TEST(FeaturesTool, BenchAndFrontendJsonHaveTheDocumentedFields) {
  const auto out = dvslam::test::scratch_dir("features-bench");
  ASSERT_EQ(
      run("bench --images " + kitti("seq06_pyslam") + " --max-images 1 --repeats 1 --out " + out + "/features.json"),
      0);
  const auto j = read_json(out + "/features.json");
  ASSERT_TRUE(j.is_array());
  std::set<std::string> detectors;
  for (const auto& row : j) {
    detectors.insert(row["detector"].get<std::string>());
    EXPECT_EQ(row["image_set"], "kitti_snippets/seq06_pyslam");
    EXPECT_GT(row["ms_median"].get<double>(), 0.0);
    EXPECT_GT(row["keypoints"].get<double>(), 100.0);
    const double r = row["stereo_inlier_ratio"].get<double>();  // the set has the 12 / 12-R pair
    EXPECT_GT(r, 0.3);
    EXPECT_LE(r, 1.0);
  }
  EXPECT_EQ(detectors, (std::set<std::string>{"surf", "usurf", "surf128", "usurf128", "sift", "orb", "akaze"}));
  ASSERT_EQ(
      run("frontend --pair " + kitti("seq06_pyslam/kitti06-12.png") + " " + kitti("seq06_pyslam/kitti06-12-R.png") +
          " --calib " + kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt") + " --size 640x480 --frames 3 --out " +
          out + "/frontend.json"),
      0);
  const auto f = read_json(out + "/frontend.json");
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0]["width"], 640);
  EXPECT_EQ(f[0]["height"], 480);
  EXPECT_GT(f[0]["stereo_points_median"].get<double>(), 100.0);
  EXPECT_NE(run("frontend --frames 3 --out " + out + "/x.json"), 0);  // no input
}

// `dvslam-features bench` and `frontend` are aliases of dvslam-bench-features detectors / frontend
// (bench/features): the same JSON from the benchmark binary itself.
TEST(FeaturesTool, BenchAndFrontendAreAliasesOfDvslamBenchFeatures) {
  const auto out = dvslam::test::scratch_dir("features-bench-alias");
  const std::string args = "--images " + kitti("seq06_pyslam") + " --max-images 1 --repeats 1 --out ";
  ASSERT_EQ(run("bench " + args + out + "/alias.json"), 0);
  ASSERT_EQ(run_bin("dvslam-bench-features", "detectors " + args + out + "/direct.json"), 0);
  const auto a = read_json(out + "/alias.json"), d = read_json(out + "/direct.json");
  ASSERT_EQ(a.size(), d.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i]["detector"], d[i]["detector"]);
    EXPECT_EQ(a[i]["keypoints"], d[i]["keypoints"]);
  }
  EXPECT_NE(run_bin("dvslam-bench-features", "frontend --frames 3 --out " + out + "/x.json"), 0);  // no input
  EXPECT_EQ(run("frontend --help"), 0);
}
