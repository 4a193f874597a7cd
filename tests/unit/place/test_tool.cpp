// dvslam-place end to end: train on a few real images, inspect the file, query, clear errors.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace {

using dvslam::test::run_bin;
using dvslam::test::ToolRun;

ToolRun run(const std::string& args) { return run_bin("dvslam-place", args); }

TEST(PlaceTool, TrainInfoQueryAndErrors) {
  const std::string dir = dvslam::test::scratch_dir("place_tool");
  const std::string img = dvslam::test::data_path("kitti_snippets/seq00_slambook2");
  const ToolRun t = run("train --images " + img + "/000001.png " + img + "/000002.png " + img + "/000003.png " + img +
                        "/000004.png --max-features 300 --k 5 --levels 3 --out " + dir + "/v.pb");  // default: our SURF
  ASSERT_EQ(t.code, 0) << t.out;
  const auto tj = nlohmann::json::parse(t.out);
  EXPECT_EQ(tj["images"], 4);
  EXPECT_EQ(tj["descriptor_type"], "surf64");
  EXPECT_GT(tj["words"].get<int>(), 20);
  EXPECT_LE(tj["words"].get<int>(), 125);

  const ToolRun i = run("info " + dir + "/v.pb");
  ASSERT_EQ(i.code, 0) << i.out;
  const auto ij = nlohmann::json::parse(i.out);
  EXPECT_EQ(ij["kind"], "vocabulary");
  EXPECT_EQ(ij["words"], tj["words"]);
  EXPECT_EQ(ij["fingerprint"], tj["fingerprint"]);

  // query the same frames in sequence; 000005 is most like 000004, its neighbour
  const ToolRun q = run("query --vocab " + dir + "/v.pb --max-features 300 --gap 1 --images " + img + "/000001.png " +
                        img + "/000002.png " + img + "/000004.png " + img + "/000005.png --save-db " + dir + "/db.pb");
  ASSERT_EQ(q.code, 0) << q.out;
  const auto qj = nlohmann::json::parse(q.out);
  ASSERT_EQ(qj["results"].size(), 4u);
  const auto& last = qj["results"][3]["best"];
  ASSERT_FALSE(last.empty());
  EXPECT_NE(last[0]["image"].get<std::string>().find("000004.png"), std::string::npos);
  const ToolRun di = run("info " + dir + "/db.pb --vocab " + dir + "/v.pb");
  ASSERT_EQ(di.code, 0) << di.out;
  EXPECT_EQ(nlohmann::json::parse(di.out)["keyframes"], 4);

  // clear errors, non-zero exit codes
  EXPECT_NE(run("query --vocab " + dir + "/v.pb --detector kaze --images " + img).code, 0);  // wrong descriptor type
  EXPECT_NE(run("info " + dir + "/missing.pb").code, 0);
  { std::ofstream(dir + "/junk.pb") << "not a dvslam file"; }
  EXPECT_NE(run("info " + dir + "/junk.pb").code, 0);
  EXPECT_NE(run("train --images /nonexistent --out " + dir + "/x.pb").code, 0);
  EXPECT_NE(run("train --images " + img + " --out " + dir + "/x.pb --detector sift").code, 0);
  EXPECT_EQ(run("--help").code, 0);
  EXPECT_EQ(run("train --help").code, 0);
  std::filesystem::remove_all(dir);
}

// train --world and eval --world on the first 4 s of the default world: the JSON carries every figure,
// both SLAM runs see the same frames, and with no place match (no loop yet) loop closure changes nothing.
TEST(PlaceTool, TrainAndEvalOnARenderedWorld) {
  const std::string dir = dvslam::test::scratch_dir("place_tool_world");
  const ToolRun t = run(
      "train --world office_loop --rate 2 --max-images 10 --max-features 300 --k 6 --levels 3 --out " + dir + "/v.pb");
  ASSERT_EQ(t.code, 0) << t.out;
  const auto tj = nlohmann::json::parse(t.out);
  EXPECT_EQ(tj["images"], 10);
  EXPECT_EQ(tj["descriptor_type"], "surf64");
  EXPECT_EQ(tj["source"]["world"], "office_loop");
  EXPECT_GT(tj["descriptors"].get<int>(), 1000);

  const ToolRun e = run("eval --world office_loop --vocab " + dir + "/v.pb --max-frames 40 --filters ekf --figures " +
                        dir + "/fig --slam-csv " + dir + "/slam.csv");
  ASSERT_EQ(e.code, 0) << e.out;
  const auto ej = nlohmann::json::parse(e.out);
  const auto& p = ej["place"];
  EXPECT_EQ(p["queries"], 40);
  EXPECT_EQ(p["keyframes"], 40);
  EXPECT_EQ(p["revisits"], 0);  // 2.4 m driven: nothing is 10 m of travel behind
  EXPECT_EQ(p["reported"], 0);
  EXPECT_GT(p["query_time"]["p50_ms"].get<double>(), 0.0);
  EXPECT_TRUE(p["query_time"].contains("p99_ms"));
  ASSERT_EQ(ej["slam"]["runs"].size(), 2u);
  const auto& with = ej["slam"]["runs"][0];
  const auto& without = ej["slam"]["runs"][1];
  EXPECT_TRUE(with["loop_closure"].get<bool>());
  EXPECT_FALSE(without["loop_closure"].get<bool>());
  // frame 0 (stamp 0) is not taken by SlamPipeline; the other 39 are
  EXPECT_EQ(with["frames"].get<int>() + ej["slam"]["frames_not_processed"].get<int>(), 40);
  EXPECT_EQ(with["frames"], without["frames"]);
  EXPECT_EQ(with["position_rmse_m"], without["position_rmse_m"]);
  EXPECT_EQ(with["final_pose_covariance_trace"], without["final_pose_covariance_trace"]);
  EXPECT_LT(with["position_rmse_m"].get<double>(), 0.1);  // 4 s of visual odometry + wheels
  EXPECT_GT(with["final_landmarks_active"].get<int>(), 20);
  for (const char* f : {"place_matches.png", "place_query_time.png", "loop_closure.png"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/fig/" + f)) << f;
  EXPECT_TRUE(std::filesystem::exists(dir + "/slam.csv"));

  // The deployed estimator's options (--estimator-config): the SEIF's pipeline limits and filter options.
  const ToolRun s = run("eval --world office_loop --vocab " + dir + "/v.pb --max-frames 12 --filters seif "
                        "--estimator-config " + dvslam::test::source_dir() + "/deploy/config/estimator_seif.yaml");
  ASSERT_EQ(s.code, 0) << s.out;
  const auto sj = nlohmann::json::parse(s.out);
  EXPECT_EQ(sj["slam"]["pipeline"]["max_observations"], 20);
  EXPECT_EQ(sj["slam"]["pipeline"]["max_new_landmarks"], 4);
  EXPECT_EQ(sj["slam"]["pipeline"]["max_active_landmarks"], 300);
  EXPECT_EQ(ej["slam"]["pipeline"]["max_observations"], 60);  // the library defaults without it
  const int seif_landmarks = sj["slam"]["runs"][0]["final_landmarks_active"].get<int>();
  EXPECT_GT(seif_landmarks, 0);
  EXPECT_LE(seif_landmarks, 4 * 11);  // at most 4 new landmarks per processed frame
  EXPECT_NE(run("eval --world office_loop --vocab " + dir + "/v.pb --max-frames 2 --estimator-config " + dir +
                "/no_such.yaml")
                .code,
            0);

  // clear errors
  EXPECT_NE(run("eval --world no_such_world --vocab " + dir + "/v.pb --max-frames 2").code, 0);
  EXPECT_NE(run("eval --world office_loop --vocab " + dir + "/v.pb --max-frames 2 --filters nofilter").code, 0);
  EXPECT_NE(run("eval --world office_loop --vocab " + dir + "/missing.pb").code, 0);
  EXPECT_NE(run("train --world office_loop --images " + dir + " --out " + dir + "/x.pb").code, 0);  // both sources
  std::filesystem::remove_all(dir);
}

}  // namespace

// `dvslam-place bench` is an alias of dvslam-bench-place (bench/place): same options, same JSON.
TEST(PlaceTool, BenchRunsDvslamBenchPlace) {
  const std::string img = dvslam::test::data_path("kitti_snippets/seq00_slambook2");
  const std::string args =
      "--images " + img + " --keyframes 5 --features 20 --queries 2 --k 3 --levels 2 --max-features 50";
  const ToolRun alias = run("bench " + args);
  ASSERT_EQ(alias.code, 0) << alias.out;
  const ToolRun direct = run_bin("dvslam-bench-place", args);
  ASSERT_EQ(direct.code, 0) << direct.out;
  const auto a = nlohmann::json::parse(alias.out), d = nlohmann::json::parse(direct.out);
  std::vector<std::string> keys_a, keys_d;
  for (const auto& [k, v] : a.items()) keys_a.push_back(k);
  for (const auto& [k, v] : d.items()) keys_d.push_back(k);
  EXPECT_EQ(keys_a, keys_d);
  EXPECT_EQ(a["descriptors"], d["descriptors"]);
  EXPECT_EQ(a["database"]["keyframes"], 5);
  EXPECT_EQ(a["database"]["keyframes"], d["database"]["keyframes"]);
  EXPECT_NE(run("bench " + args + " --keyframes 0").code, 0);  // the options are the benchmark's
  EXPECT_EQ(run("bench --help").code, 0);
}
