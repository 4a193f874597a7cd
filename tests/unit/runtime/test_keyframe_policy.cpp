// The place-recognition service's keyframe policy (runtime::KeyframePolicy): every N-th frame, the
// travel since the last keyframe, and the revisit skip after a verified match.
#include <gtest/gtest.h>

#include "dvslam/runtime/keyframe_policy.hpp"

using namespace dvslam;

TEST(KeyframePolicy, EveryNthFrameAndAfterTravel) {
  runtime::KeyframePolicy every3({3, 0.0, false});
  std::vector<int> picked;
  for (int i = 1; i <= 9; ++i)
    if (every3.candidate(std::nullopt)) picked.push_back(i);
  EXPECT_EQ(picked, (std::vector<int>{1, 4, 7})) << "the first frame, then every third";

  runtime::KeyframePolicy travel({100, 1.0, false});
  EXPECT_TRUE(travel.candidate(core::Pose2{0, 0, 0}));
  travel.offered(core::Pose2{0, 0, 0}, true);
  EXPECT_FALSE(travel.candidate(core::Pose2{0.6, 0.6, 0})) << "0.85 m from the last keyframe";
  EXPECT_TRUE(travel.candidate(core::Pose2{0.8, 0.6, 0})) << "1.0 m";
  travel.offered(core::Pose2{0.8, 0.6, 0}, false);  // the database refused it: the travel keeps counting
  EXPECT_TRUE(travel.candidate(core::Pose2{0.8, 0.7, 0}));
  EXPECT_FALSE(travel.candidate(std::nullopt)) << "no odometry: only the frame count";
}

TEST(KeyframePolicy, ACandidateAfterAMatchIsOfferedAsARevisitOnce) {
  runtime::KeyframePolicy p({1, 0.0, true});
  EXPECT_TRUE(p.candidate(std::nullopt));
  EXPECT_FALSE(p.skip_revisit());
  p.matched();
  EXPECT_TRUE(p.skip_revisit());
  p.skipped(std::nullopt);
  EXPECT_FALSE(p.skip_revisit()) << "until the next match";
  p.matched();
  p.offered(std::nullopt, true);  // the database would not skip it: added instead
  EXPECT_FALSE(p.skip_revisit());
  runtime::KeyframePolicy off({1, 0.0, false});
  off.matched();
  EXPECT_FALSE(off.skip_revisit()) << "skip_revisit_keyframes: false";
}
