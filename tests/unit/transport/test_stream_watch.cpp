// StreamWatch: which readers have had no writer for longer than the grace period (the diagnosis of a
// deployment whose services do not discover each other). Pure logic with explicit time points: no DDS.
#include <gtest/gtest.h>

#include "dvslam/transport/stream_watch.hpp"

using namespace dvslam::transport;
using namespace std::chrono_literals;

namespace {
const StreamWatch::Clock::time_point t0{};
}

TEST(StreamWatch, ReportsAReaderWithoutWriterOnlyAfterTheGrace) {
  StreamWatch w(5s);
  w.add("rt/dvslam/odom", t0);
  EXPECT_TRUE(w.check(t0 + 4900ms).without_writer.empty());
  const auto c = w.check(t0 + 5s);
  ASSERT_EQ(c.without_writer.size(), 1u);
  EXPECT_EQ(c.without_writer[0].topic, "rt/dvslam/odom");
  EXPECT_DOUBLE_EQ(c.without_writer[0].waited_s, 5.0);
  ASSERT_EQ(c.newly_without_writer.size(), 1u);
  // Still without writer: listed at every check, "newly" only once (the log warns once).
  const auto c2 = w.check(t0 + 8s);
  ASSERT_EQ(c2.without_writer.size(), 1u);
  EXPECT_DOUBLE_EQ(c2.without_writer[0].waited_s, 8.0);
  EXPECT_TRUE(c2.newly_without_writer.empty());
  EXPECT_EQ(StreamWatch::describe(c2.without_writer), "rt/dvslam/odom (8 s)");
}

TEST(StreamWatch, AMatchedReaderIsNeverReportedAndRecoveryIsReportedOnce) {
  StreamWatch w(5s);
  const auto odom = w.add("rt/dvslam/odom", t0);
  const auto gt = w.add("rt/dvslam/ground_truth/pose", t0);
  w.matched(odom, 1, t0 + 1s);
  auto c = w.check(t0 + 6s);
  ASSERT_EQ(c.without_writer.size(), 1u);
  EXPECT_EQ(c.without_writer[0].topic, "rt/dvslam/ground_truth/pose");
  w.matched(gt, 2, t0 + 9s);
  c = w.check(t0 + 10s);
  EXPECT_TRUE(c.without_writer.empty());
  ASSERT_EQ(c.recovered.size(), 1u);
  EXPECT_EQ(c.recovered[0].topic, "rt/dvslam/ground_truth/pose");
  EXPECT_DOUBLE_EQ(c.recovered[0].waited_s, 9.0);
  EXPECT_TRUE(w.check(t0 + 11s).recovered.empty());
}

TEST(StreamWatch, ALostWriterCountsFromWhenItWentAway) {
  StreamWatch w(5s);
  const auto id = w.add("rt/dvslam/features", t0);
  w.matched(id, 1, t0 + 1s);
  w.matched(id, 0, t0 + 20s);
  EXPECT_TRUE(w.check(t0 + 24s).without_writer.empty());
  const auto c = w.check(t0 + 26s);
  ASSERT_EQ(c.without_writer.size(), 1u);
  EXPECT_DOUBLE_EQ(c.without_writer[0].waited_s, 6.0);
  EXPECT_EQ(c.newly_without_writer.size(), 1u);
  // One of two writers going away is not a lost stream.
  w.matched(id, 2, t0 + 30s);
  w.matched(id, 1, t0 + 31s);
  EXPECT_TRUE(w.check(t0 + 60s).without_writer.empty());
}

TEST(StreamWatch, ATopicWithSeveralReadersIsListedOnceAndHasAWriterIfAnyReaderHasOne) {
  StreamWatch w(2s);
  const auto a = w.add("rt/dvslam/features", t0);
  w.add("rt/dvslam/features", t0 + 1s);
  w.add("rt/dvslam/odom", t0);
  auto c = w.check(t0 + 4s);
  ASSERT_EQ(c.without_writer.size(), 2u);
  EXPECT_EQ(c.without_writer[0].topic, "rt/dvslam/features");  // sorted by topic
  EXPECT_DOUBLE_EQ(c.without_writer[0].waited_s, 4.0);         // the longest wait
  EXPECT_EQ(c.newly_without_writer.size(), 2u);
  EXPECT_EQ(StreamWatch::describe(c.without_writer), "rt/dvslam/features (4 s), rt/dvslam/odom (4 s)");
  w.matched(a, 1, t0 + 5s);  // the other features reader may still be matching
  c = w.check(t0 + 6s);
  ASSERT_EQ(c.without_writer.size(), 1u);
  EXPECT_EQ(c.without_writer[0].topic, "rt/dvslam/odom");
}

TEST(StreamWatch, ARemovedReaderIsForgottenAndUnknownHandlesAreIgnored) {
  StreamWatch w(1s);
  const auto id = w.add("rt/dvslam/place/match", t0);
  w.remove(id);
  w.remove(12345);
  w.matched(12345, 1, t0);
  EXPECT_TRUE(w.check(t0 + 10s).without_writer.empty());
}

TEST(StreamWatch, ZeroGraceReportsAtTheFirstCheck) {
  StreamWatch w(0s);
  w.add("rt/dvslam/odom", t0);
  EXPECT_EQ(w.check(t0).without_writer.size(), 1u);
}
