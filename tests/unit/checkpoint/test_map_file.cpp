// Map files (common/checkpoint map_file.hpp) and dvslam-map: a pipeline's map round-trips bit for bit,
// bad files are refused with the reason, and the tool saves the map of a checkpoint.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/persist/file.hpp"
#include "ring_scenario.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

using dvslam::test::slurp;
using dvslam::test::spit;

/// A pipeline after 12 s of the ring: landmarks in the filter and in the archive.
std::unique_ptr<SlamPipeline> mapped_pipeline() {
  test::RingScenario sc;
  auto p = test::make_pipeline("ekf");
  p->initialize({0, 0, 0}, Eigen::Matrix3d::Identity() * 1e-6);
  test::drive(sc, *p, 1, 12);
  return p;
}

checkpoint::SlamMap small_map() {
  checkpoint::SlamMap m;
  m.frame_id = "office";
  m.source_filter = "ekf";
  m.stamp_ns = 42;
  for (std::uint64_t id : {3, 9}) {
    LandmarkEstimate l;
    l.id = id;
    l.kind = LandmarkKind::kPoint3;
    l.mean = Eigen::Vector3d(1.0 * id, -2.0, 0.5);
    l.covariance = Eigen::Matrix3d::Identity() * 0.01;
    l.observations = 4;
    m.landmarks.push_back(l);
  }
  core::Descriptor d{};
  for (std::size_t k = 0; k < d.size(); ++k) d[k] = 0.01f * static_cast<float>(k) - 0.3f;
  m.descriptors.emplace_back(9, d);
  return m;
}

TEST(MapFile, APipelinesMapRoundTripsBitForBit) {
  const auto p = mapped_pipeline();
  const auto map = checkpoint::map_of(*p, "W");
  ASSERT_GT(map.landmarks.size(), 10u);
  ASSERT_GT(p->archived_landmarks(), 0u) << "the archive must be in the map too";
  EXPECT_EQ(map.landmarks.size(), p->map().size());
  EXPECT_EQ(map.source_filter, "ekf");
  const std::string path = test::scratch_dir("map_file") + "/a.map";
  ASSERT_TRUE(checkpoint::save_map(path, map));
  const auto back = checkpoint::load_map(path);
  ASSERT_TRUE(back) << back.error().detail;
  EXPECT_EQ(back->frame_id, "W");
  EXPECT_EQ(back->stamp_ns, map.stamp_ns);
  ASSERT_EQ(back->landmarks.size(), map.landmarks.size());
  for (std::size_t i = 0; i < map.landmarks.size(); ++i) {
    EXPECT_EQ(back->landmarks[i].id, map.landmarks[i].id);
    EXPECT_EQ(back->landmarks[i].kind, map.landmarks[i].kind);
    EXPECT_EQ(back->landmarks[i].mean, map.landmarks[i].mean);
    EXPECT_EQ(back->landmarks[i].covariance, map.landmarks[i].covariance);
    EXPECT_EQ(back->landmarks[i].observations, map.landmarks[i].observations);
    if (i > 0) {
      EXPECT_LT(map.landmarks[i - 1].id, map.landmarks[i].id);
    }
  }
}

TEST(MapFile, DescriptorsRoundTripAndTheSummarySaysWhatIsInIt) {
  const auto m = small_map();
  const std::string path = test::scratch_dir("map_file") + "/d.map";
  ASSERT_TRUE(checkpoint::save_map(path, m));
  const auto back = checkpoint::load_map(path);
  ASSERT_TRUE(back) << back.error().detail;
  ASSERT_EQ(back->descriptors.size(), 1u);
  EXPECT_EQ(back->descriptors[0].first, 9u);
  EXPECT_EQ(back->descriptors[0].second, m.descriptors[0].second);
  const auto s = checkpoint::summarize(*back);
  EXPECT_EQ(s.landmarks, 2u);
  EXPECT_EQ(s.point3, 2u);
  EXPECT_EQ(s.with_descriptor, 1u);
  EXPECT_DOUBLE_EQ(s.min_xyz[0], 3.0);
  EXPECT_DOUBLE_EQ(s.max_xyz[0], 9.0);
  EXPECT_NEAR(s.median_sigma_m, 0.1, 1e-12);
}

TEST(MapFile, InvalidMapsAreNotWritten) {
  auto nan = small_map();
  nan.landmarks[0].mean(1) = std::numeric_limits<double>::quiet_NaN();
  auto dup = small_map();
  dup.landmarks[1].id = dup.landmarks[0].id;
  auto orphan = small_map();
  orphan.descriptors[0].first = 77;
  auto asym = small_map();
  asym.landmarks[0].covariance(0, 1) = 0.5;
  const std::string dir = test::scratch_dir("map_file");
  for (const auto* m : {&nan, &dup, &orphan, &asym}) {
    const auto st = checkpoint::save_map(dir + "/bad.map", *m);
    ASSERT_FALSE(st);
    EXPECT_EQ(st.error().kind, "invalid") << st.error().detail;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.map"));
}

TEST(MapFile, CorruptTruncatedForeignAndNewerFilesAreRefusedWithTheReason) {
  const std::string dir = test::scratch_dir("map_file");
  const std::string good = dir + "/good.map";
  ASSERT_TRUE(checkpoint::save_map(good, small_map()));
  const std::string bytes = slurp(good);
  auto kind_of = [](const std::string& path) {
    const auto r = checkpoint::load_map(path);
    return r ? std::string("ok") : r.error().kind;
  };
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x5a;
  spit(dir + "/flipped.map", flipped);
  EXPECT_EQ(kind_of(dir + "/flipped.map"), "checksum");
  spit(dir + "/truncated.map", bytes.substr(0, bytes.size() - 9));
  EXPECT_EQ(kind_of(dir + "/truncated.map"), "truncated");
  spit(dir + "/foreign.map", "not a map at all, just text\n");
  EXPECT_EQ(kind_of(dir + "/foreign.map"), "bad_magic");
  EXPECT_EQ(kind_of(dir + "/missing.map"), "io");
  // A checkpoint is a dvslam file, but not a map.
  ASSERT_TRUE(persist::write_file_atomic(dir + "/ckpt.map", checkpoint::kFileKind, checkpoint::kSchemaVersion, "x"));
  EXPECT_EQ(kind_of(dir + "/ckpt.map"), "wrong_kind");
  // Written by a newer program (a version this one does not know): refused, not misread.
  const auto payload = checkpoint::encode_map(small_map());
  ASSERT_TRUE(payload);
  ASSERT_TRUE(persist::write_file_atomic(dir + "/v2.map", checkpoint::kMapFileKind, checkpoint::kMapSchemaVersion + 1, *payload));
  EXPECT_EQ(kind_of(dir + "/v2.map"), "version");
  // The right envelope around a payload that is not a map.
  ASSERT_TRUE(persist::write_file_atomic(dir + "/junk.map", checkpoint::kMapFileKind, checkpoint::kMapSchemaVersion, "\xff\xff\xff"));
  EXPECT_EQ(kind_of(dir + "/junk.map"), "parse");
  EXPECT_EQ(kind_of(good), "ok");
}

test::ToolRun run_map_tool(const std::string& args) { return test::run_bin("dvslam-map", args); }

TEST(MapTool, SavesTheMapOfACheckpointAndSaysWhatIsInIt) {
  const auto p = mapped_pipeline();
  auto c = checkpoint::capture(*p);
  c.instance = "estimator_ekf";
  const std::string dir = test::scratch_dir("map_tool");
  ASSERT_TRUE(checkpoint::save_checkpoint(dir + "/c.ckpt", c));
  const test::ToolRun s = run_map_tool("save --checkpoint " + dir + "/c.ckpt --out " + dir + "/m.map --frame-id office");
  ASSERT_EQ(s.code, 0) << s.out;
  const test::ToolRun i = run_map_tool("info " + dir + "/m.map --ids");
  ASSERT_EQ(i.code, 0) << i.out;
  const auto j = nlohmann::json::parse(i.out);
  EXPECT_EQ(j["landmarks"].get<std::size_t>(), p->map().size());
  EXPECT_EQ(j["frame_id"], "office");
  EXPECT_EQ(j["source_filter"], "ekf");
  EXPECT_EQ(j["source_instance"], "estimator_ekf");
  EXPECT_EQ(j["landmark_ids"].size(), p->map().size());
  EXPECT_GT(j["file_bytes"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(run_map_tool("info " + dir + "/c.ckpt").code, 1);  // a checkpoint is not a map
  // merge: a map with itself registers at the identity and fuses every landmark with a descriptor;
  // with a map of another place the merge is refused and nothing is written.
  const test::ToolRun g = run_map_tool("merge " + dir + "/m.map " + dir + "/m.map --out " + dir + "/mm.map");
  ASSERT_EQ(g.code, 0) << g.out;
  const auto r = nlohmann::json::parse(g.out);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(r["T_A_B"][k].get<double>(), 0.0, 1e-6);
  EXPECT_EQ(r["fused"].get<std::size_t>(), j["with_descriptor"].get<std::size_t>());
  EXPECT_EQ(r["merged"]["landmarks"].get<std::size_t>(), p->map().size() + r["added"].get<std::size_t>());
  EXPECT_EQ(run_map_tool("info " + dir + "/mm.map").code, 0);
  ASSERT_TRUE(checkpoint::save_map(dir + "/small.map", small_map()));
  EXPECT_EQ(run_map_tool("merge " + dir + "/m.map " + dir + "/small.map --out " + dir + "/no.map").code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir + "/no.map"));
  EXPECT_EQ(run_map_tool("save --checkpoint " + dir + "/none.ckpt --out " + dir + "/x.map").code, 1);
}

}  // namespace
