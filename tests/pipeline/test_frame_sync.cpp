// Causal frame selection on hand-made stamp sequences.
#include <gtest/gtest.h>

#include "semfuse/pipeline/frame_sync.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::pipeline {
namespace {

TEST(FrameSync, TakesTheLatestFrameNotNewerThanTheScanWithinTheAge) {
  // A 30 Hz camera starting at 13 ms, a dropped frame at 0.113 s.
  const std::vector<double> cam = {0.013, 0.0463, 0.0797, 0.1463, 0.1797};
  FrameSyncStats st;
  EXPECT_EQ(latestFrameWithin(cam, 0.0, 0.1, &st), std::nullopt);   // nothing yet
  EXPECT_EQ(latestFrameWithin(cam, 0.013, 0.1, &st), 0u);           // a frame at the stamp itself
  EXPECT_EQ(latestFrameWithin(cam, 0.1, 0.1, &st), 2u);             // the past frame, never the nearer future one
  // After the dropped frame the latest one is 60 ms old: too old for 50 ms, fine for 100 ms.
  EXPECT_EQ(latestFrameWithin(cam, 0.14, 0.05, &st), std::nullopt);
  EXPECT_EQ(latestFrameWithin(cam, 0.14, 0.1, &st), 2u);
  EXPECT_EQ(st.matched, 3u);
  EXPECT_EQ(st.none_yet, 1u);
  EXPECT_EQ(st.too_old, 1u);
}

TEST(FrameSync, FramesOlderThanTheMaximumAgeAreNotUsed) {
  const std::vector<double> cam = {0.0, 0.1, 0.2};
  FrameSyncStats st;
  EXPECT_EQ(latestFrameWithin(cam, 0.25, 0.05, &st), 2u);
  EXPECT_EQ(latestFrameWithin(cam, 0.26, 0.05, &st), std::nullopt);  // the camera stopped: LiDAR-only
  EXPECT_EQ(latestFrameWithin(cam, 5.0, 0.05, &st), std::nullopt);
  EXPECT_EQ(st.too_old, 2u);
  EXPECT_EQ(latestFrameWithin({}, 1.0, 1.0, &st), std::nullopt);   // a missing sensor
  EXPECT_EQ(st.none_yet, 1u);
  EXPECT_EQ(latestFrameWithin({0.0, 0.1, 0.1, 0.2}, 0.15, 1.0), 2u);  // duplicates: the last of them
}

TEST(FrameSync, OutOfOrderStampsAreAnErrorNamingTheIndex) {
  SEMFUSE_EXPECT_THROW_WITH(latestFrameWithin({0.0, 0.2, 0.1, 0.3}, 0.25, 1.0), "out of order at index 2");
  SEMFUSE_EXPECT_THROW_WITH(latestFrameWithin({0.0}, 0.1, -1.0), "max_age_s");
}

}  // namespace
}  // namespace semfuse::pipeline
