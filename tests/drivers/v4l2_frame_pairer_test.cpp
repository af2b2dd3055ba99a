// Timestamp pairing of left and right frames, with numbers: tolerance, newest pair only,
// frames that can no longer find a partner, the hold limit.
#include <gtest/gtest.h>

#include "drivers/v4l2/frame_pairer.hpp"

namespace scooter::drivers::v4l2 {
namespace {

constexpr int64_t kMs = 1'000'000;

HeldFrame at(uint32_t index, int64_t t_ms) {
  return HeldFrame{index, t_ms * kMs, index};
}

size_t released_count(const FramePairer& pairer, Side side) {
  size_t n = 0;
  for (const auto& r : pairer.released()) n += r.side == side ? 1 : 0;
  return n;
}

TEST(FramePairer, PairsFramesWithinTheTolerance) {
  FramePairer pairer;
  pairer.reset(3, 5 * kMs);
  pairer.add(Side::kLeft, at(0, 100));
  EXPECT_FALSE(pairer.has_pair());
  pairer.add(Side::kRight, at(7, 104));
  ASSERT_TRUE(pairer.has_pair());
  auto pair = pairer.take();
  ASSERT_TRUE(pair.has_value());
  EXPECT_EQ(pair->left.index, 0u);
  EXPECT_EQ(pair->right.index, 7u);
  EXPECT_EQ(pair->number, 1u);
  EXPECT_EQ(pair->timestamp_ns(), 102 * kMs);
  EXPECT_FALSE(pairer.take().has_value());
  EXPECT_TRUE(pairer.released().empty());
}

TEST(FramePairer, ToleranceIsInclusiveAndOneNanosecondMoreIsNoPair) {
  FramePairer pairer;
  pairer.reset(3, 5 * kMs);
  pairer.add(Side::kLeft, HeldFrame{0, 0, 0});
  pairer.add(Side::kRight, HeldFrame{0, 5 * kMs, 0});
  EXPECT_TRUE(pairer.take().has_value());
  pairer.add(Side::kLeft, HeldFrame{1, 100 * kMs, 1});
  pairer.add(Side::kRight, HeldFrame{1, 105 * kMs + 1, 1});
  EXPECT_FALSE(pairer.take().has_value());
  EXPECT_EQ(pairer.pairing_failures(), 1u);  // the left frame: the right one is later
  EXPECT_EQ(released_count(pairer, Side::kLeft), 1u);
  EXPECT_EQ(pairer.held(Side::kRight), 1u);  // it may still meet a later left frame
}

TEST(FramePairer, KeepsTheNewestPairAndReleasesTheOlderOnes) {
  FramePairer pairer;
  pairer.reset(3, 5 * kMs);
  for (uint32_t i = 0; i < 3; ++i) pairer.add(Side::kLeft, at(i, 50 * i));
  for (uint32_t i = 0; i < 3; ++i) pairer.add(Side::kRight, at(i, 50 * i + 1));
  auto pair = pairer.take();
  ASSERT_TRUE(pair.has_value());
  EXPECT_EQ(pair->left.index, 2u);
  EXPECT_EQ(pair->right.index, 2u);
  EXPECT_EQ(pair->number, 3u);
  EXPECT_EQ(pairer.dropped_pairs(), 2u);
  EXPECT_EQ(released_count(pairer, Side::kLeft), 2u);
  EXPECT_EQ(released_count(pairer, Side::kRight), 2u);
  EXPECT_EQ(pairer.pairing_failures(), 0u);
}

TEST(FramePairer, AFrameWithoutPartnerFailsOnceTheOtherCameraHasMovedOn) {
  FramePairer pairer;
  pairer.reset(3, 5 * kMs);
  pairer.add(Side::kLeft, at(0, 0));
  pairer.add(Side::kLeft, at(1, 50));  // the right camera missed this one
  pairer.add(Side::kLeft, at(2, 100));
  pairer.add(Side::kRight, at(0, 1));
  pairer.add(Side::kRight, at(1, 101));
  auto pair = pairer.take();
  ASSERT_TRUE(pair.has_value());
  EXPECT_EQ(pair->left.index, 2u);
  EXPECT_EQ(pairer.pairing_failures(), 1u);
  EXPECT_EQ(pairer.dropped_pairs(), 1u);
}

TEST(FramePairer, HoldsNoMoreThanItsCapacityPerSide) {
  FramePairer pairer;
  pairer.reset(2, 5 * kMs);
  for (uint32_t i = 0; i < 5; ++i) pairer.add(Side::kLeft, at(i, 50 * i));
  EXPECT_EQ(pairer.held(Side::kLeft), 2u);
  EXPECT_EQ(pairer.pairing_failures(), 3u);
  // An untaken pair makes room for newer frames before any waiting frame is given up.
  pairer.add(Side::kRight, at(0, 200));
  ASSERT_TRUE(pairer.has_pair());
  pairer.clear_released();
  pairer.add(Side::kLeft, at(5, 250));
  pairer.add(Side::kLeft, at(6, 300));  // 2 waiting + the pair would be 3 > 2
  EXPECT_FALSE(pairer.has_pair());
  EXPECT_EQ(pairer.dropped_pairs(), 1u);
  EXPECT_EQ(pairer.held(Side::kLeft), 2u);
}

TEST(FramePairer, ReleaseAllReturnsEveryHeldBuffer) {
  FramePairer pairer;
  pairer.reset(3, 5 * kMs);
  pairer.add(Side::kLeft, at(0, 0));
  pairer.add(Side::kRight, at(0, 0));
  pairer.add(Side::kLeft, at(1, 50));
  pairer.clear_released();
  pairer.release_all();
  EXPECT_EQ(released_count(pairer, Side::kLeft), 2u);
  EXPECT_EQ(released_count(pairer, Side::kRight), 1u);
  EXPECT_FALSE(pairer.has_pair());
  EXPECT_EQ(pairer.held(Side::kLeft), 0u);
}

}  // namespace
}  // namespace scooter::drivers::v4l2
