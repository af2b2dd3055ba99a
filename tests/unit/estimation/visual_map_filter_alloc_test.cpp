// The visual-map filter's localize-stage work adds no heap allocation of its own after set-up
// (DESIGN.md section 3): predict allocates nothing, and update allocates exactly what the
// attention operator (issue 10 item 1) does on the same image, OpenCV's Sobel and dilation
// scratch, which is that operator's to remove.
#include <gtest/gtest.h>

#include "estimation/attention.hpp"
#include "estimation/visual_map_filter.hpp"
#include "rt/clock.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/estimation/visual_map_filter_scene.hpp"

namespace scooter::estimation {
namespace {

TEST(VisualMapFilterAllocation, PredictNeverAndUpdateOnlyInTheAttentionOperator) {
  const test::BlobScene scene;
  PoseEstimate start;
  start.mean = Eigen::Vector3d(0.5, 0.0, 0.0);
  start.covariance = Eigen::Vector3d(0.01, 0.01, 0.003).asDiagonal();
  VisualMapFilter f = scene.trained(start);
  ASSERT_GT(f.usable_landmarks(), 5);
  rt::VirtualClock clock;
  const rt::Deadline later(clock, 1'000'000'000);
  const Eigen::Vector3d truth(0.52, 0.04, 0.0);
  const cv::Mat a = scene.render(f.camera_position(truth), 0.0);
  const cv::Mat b = scene.render(f.camera_position(truth + Eigen::Vector3d(0.05, 0, 0)), 0.0);
  f.update(a, 0.0, later);  // warm-up

  AttentionOperator attention(f.params().attention, a.cols, a.rows);
  attention.detect(a);
  uint64_t attention_count = 0;
  {
    const ::scooter::test::AllocationScope scope;
    attention.detect(a);
    attention.detect(b);
    attention_count = scope.count();
  }
  {
    ::scooter::test::ExpectNoAllocations guard("predict");
    for (int i = 0; i < 4; ++i) f.predict(MotionInput(0.01, 0.02, 0.0));
  }
  int updated = 0;
  uint64_t update_count = 0;
  {
    const ::scooter::test::AllocationScope scope;
    for (const cv::Mat* im : {&a, &b}) {
      const FilterUpdateStats s = f.update(*im, 0.0, later);
      updated += s.status == FilterStatus::kUpdated ? 1 : 0;
    }
    update_count = scope.count();
  }
  EXPECT_EQ(updated, 2);
  EXPECT_EQ(update_count, attention_count)
      << "the filter allocates beyond its attention operator's detection";
}

}  // namespace
}  // namespace scooter::estimation
