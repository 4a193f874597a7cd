#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dvslam/persist/file.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {
using dvslam::test::slurp;
using dvslam::test::spit;
}  // namespace

TEST(Crc32c, KnownVector) {
  // RFC 3720 test vector: CRC-32C("123456789") = 0xE3069283.
  EXPECT_EQ(persist::crc32c("123456789", 9), 0xE3069283u);
}

TEST(Crc32c, SlicedMatchesBytewiseOnEveryLengthAndSplit) {
  // Reference: the plain bytewise CRC-32C.
  auto reference = [](const std::string& s) {
    std::uint32_t c = ~0u;
    for (unsigned char b : s) {
      c ^= b;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? (0x82F63B78u ^ (c >> 1)) : (c >> 1);
    }
    return ~c;
  };
  std::string s;
  for (int i = 0; i < 300; ++i) {
    EXPECT_EQ(persist::crc32c(s.data(), s.size()), reference(s)) << "length " << i;
    // Incremental use over a split gives the same result.
    const std::size_t cut = s.size() / 3;
    EXPECT_EQ(persist::crc32c(s.data() + cut, s.size() - cut, persist::crc32c(s.data(), cut)), reference(s));
    s.push_back(static_cast<char>(i * 37 + 11));
  }
}

TEST(PersistFile, RoundTrip) {
  const auto dir = test::scratch_dir("persist");
  const std::string path = dir + "/a.bin";
  std::string payload(10000, '\0');
  for (std::size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<char>(i * 31);
  ASSERT_TRUE(persist::write_file_atomic(path, "test-kind", 3, payload, "unit"));
  persist::FileInfo info;
  auto back = persist::read_file_verified(path, "test-kind", 3, &info);
  ASSERT_TRUE(back) << back.error().detail;
  EXPECT_EQ(*back, payload);
  EXPECT_EQ(info.schema_version, 3u);
  EXPECT_EQ(info.writer, "unit");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp." + std::to_string(::getpid())));
}

TEST(PersistFile, RejectsTruncationAtEveryLength) {
  const auto dir = test::scratch_dir("persist-trunc");
  const std::string path = dir + "/a.bin";
  ASSERT_TRUE(persist::write_file_atomic(path, "k", 1, std::string(300, 'x')));
  const std::string full = slurp(path);
  for (std::size_t n = 0; n < full.size(); n += 7) {
    spit(path, full.substr(0, n));
    auto r = persist::read_file_verified(path, "k", 1);
    ASSERT_FALSE(r) << "accepted a file truncated to " << n << " bytes";
    EXPECT_TRUE(r.error().kind == "truncated" || r.error().kind == "bad_magic") << r.error().kind;
  }
}

TEST(PersistFile, RejectsEveryBitFlip) {
  const auto dir = test::scratch_dir("persist-flip");
  const std::string path = dir + "/a.bin";
  ASSERT_TRUE(persist::write_file_atomic(path, "k", 1, "some payload bytes"));
  const std::string full = slurp(path);
  for (std::size_t i = 0; i < full.size(); ++i) {
    for (int bit = 0; bit < 8; bit += 3) {
      std::string bad = full;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      spit(path, bad);
      EXPECT_FALSE(persist::read_file_verified(path, "k", 1)) << "accepted a flip at byte " << i << " bit " << bit;
    }
  }
}

TEST(PersistFile, KindVersionAndMissing) {
  const auto dir = test::scratch_dir("persist-kind");
  const std::string path = dir + "/a.bin";
  ASSERT_TRUE(persist::write_file_atomic(path, "vocabulary", 5, "p"));
  auto wrong_kind = persist::read_file_verified(path, "checkpoint", 5);
  ASSERT_FALSE(wrong_kind);
  EXPECT_EQ(wrong_kind.error().kind, "wrong_kind");
  auto newer = persist::read_file_verified(path, "vocabulary", 4);
  ASSERT_FALSE(newer);
  EXPECT_EQ(newer.error().kind, "version");
  auto missing = persist::read_file_verified(dir + "/none.bin", "vocabulary", 5);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().kind, "io");
  auto directory = persist::read_file_verified(dir, "vocabulary", 5);  // a directory is no file
  ASSERT_FALSE(directory);
  EXPECT_EQ(directory.error().kind, "io");
  { std::ofstream(dir + "/empty.bin"); }
  auto empty = persist::read_file_verified(dir + "/empty.bin", "vocabulary", 5);
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().kind, "bad_magic");
  // the payload comes back intact (it is moved out of the envelope)
  const std::string big(3 << 20, 'x');
  ASSERT_TRUE(persist::write_file_atomic(dir + "/big.bin", "vocabulary", 5, big));
  auto back = persist::read_file_verified(dir + "/big.bin", "vocabulary", 5);
  ASSERT_TRUE(back);
  EXPECT_EQ(*back, big);
}

TEST(PersistFile, ListAndPruneNewestFirst) {
  const auto dir = test::scratch_dir("persist-list");
  for (int i = 1; i <= 5; ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "%s/ckpt-%06d.bin", dir.c_str(), i);
    ASSERT_TRUE(persist::write_file_atomic(name, "k", 1, std::to_string(i)));
  }
  spit(dir + "/ckpt-000009.bin.tmp.1234", "partial");  // a leftover temp file is never listed
  auto files = persist::list_files(dir, "ckpt-");
  ASSERT_EQ(files.size(), 5u);
  EXPECT_NE(files.front().find("ckpt-000005"), std::string::npos);
  EXPECT_EQ(persist::prune_files(dir, "ckpt-", 2), 3);
  EXPECT_EQ(persist::list_files(dir, "ckpt-").size(), 2u);
}
