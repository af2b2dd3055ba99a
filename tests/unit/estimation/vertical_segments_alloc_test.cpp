// Vertical segments run in the stereo stage, in the real-time path: after construction,
// processing a pair (even the first one, even a refused one) must not allocate.
#include <gtest/gtest.h>

#include "estimation/vertical_segments.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/estimation/segment_truth.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

TEST(VerticalSegmentsRealTime, ProcessDoesNotAllocateAfterConstruction) {
  StereoParams p;
  p.camera = testing::small_camera();
  p.max_disparity_px = 48;
  const testing::RenderedPair boxes = testing::render(testing::box_room(2, 1.0), p.camera);
  const testing::RenderedPair texture = testing::render(testing::random_room(3, 1.0), p.camera);
  const cv::Mat empty;
  VerticalSegmentStereo stereo(p, VerticalSegmentParams{});
  {
    scooter::test::ExpectNoAllocations guard("VerticalSegmentStereo::process");
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(stereo.process(boxes.left, boxes.right, 0.1 * i), StereoStatus::kOk);
      EXPECT_EQ(stereo.process(texture.left, texture.right, 0.2), StereoStatus::kOk);
      EXPECT_EQ(stereo.process(empty, texture.right, 0.0), StereoStatus::kEmptyImage);
    }
  }
  stereo.process(texture.left, texture.right, 0.2);
  EXPECT_GT(stereo.stats().right_segments, 10);  // it did real work
  EXPECT_GT(stereo.matches().size(), 3u);
}

}  // namespace
}  // namespace scooter::estimation
