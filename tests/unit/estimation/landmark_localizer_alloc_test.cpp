// The landmark tracker on a rendered partition (issue 9 item 6): landmarks stored from one pair
// correct a pose estimate that is off when the pair is seen again, and after construction and
// the first pair the whole chain (segments, plane, edges, extraction, association, EKF, store)
// does not allocate, the dense disparity included (our own SAD matcher, which replaced
// cv::StereoBM and its per-call scratch buffers).
#include <gtest/gtest.h>

#include "estimation/landmark_localizer.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/estimation/partition_scene.hpp"

namespace scooter::estimation {
namespace {

TEST(LandmarkTracker, ReObservedLandmarksCorrectThePoseWithoutAllocating) {
  const testing::RenderedPartition scene = testing::render_partition();
  const StereoParams& stereo = scene.stereo;
  const testing::RenderedPair& pair = scene.pair;
  const std::vector<ReferencePlane> planes{scene.plane};
  LandmarkTrackerParams params;
  params.landmarks = testing::partition_landmark_params();
  params.dense = testing::partition_dense_params();
  LandmarkTracker tracker(stereo, VerticalSegmentParams{}, params);

  // Pair 1 at the true pose (the origin): landmarks stored, nothing to re-observe yet.
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  EXPECT_EQ(tracker.update(pair.left, pair.right, 0.0, 1, planes, state), 0);
  ASSERT_GT(tracker.stats().extracted, 0u);
  ASSERT_GT(tracker.store().size(), 0);
  EXPECT_EQ(tracker.last_plane(), 0);
  EXPECT_NEAR(state.mean.norm(), 0.0, 1e-12);  // no measurement from its own pair

  // The same view again, the estimate 6 cm off to the side: the re-observed landmarks pull
  // it back, and this costs no allocation.
  const double off = 0.06;
  int used = 0;
  {
    const scooter::test::AllocationScope scope;
    for (int i = 0; i < 2; ++i) {
      state.mean = MotionState(0.0, off, 0.0, 0.0);
      state.covariance = Eigen::Vector4d(4e-3, 4e-3, 1e-5, 1e-6).asDiagonal();
      used = tracker.update(pair.left, pair.right, 0.0, 2 + i, planes, state);
    }
    {
      scooter::test::ExpectNoAllocations guard("landmark tracker update without planes");
      EXPECT_EQ(tracker.update(pair.left, pair.right, 0.0, 9, {}, state), 0);
    }
    EXPECT_EQ(scope.count(), 0u) << "allocations in two tracker updates";
  }
  EXPECT_GT(used, 0);
  EXPECT_LE(used, params.max_fused_per_pair);
  EXPECT_LT(std::abs(state.mean(1)), 0.5 * off) << state.mean.transpose();
  EXPECT_LT(state.covariance(1, 1), 4e-3);
  const LandmarkTrackerStats& st = tracker.stats();
  EXPECT_GE(st.reobserved, st.used);
  EXPECT_GT(st.fixes, 0u);
  EXPECT_LE(st.fixes, 2u);
  tracker.reset();
  EXPECT_EQ(tracker.store().size(), 0);
  EXPECT_EQ(tracker.stats().extracted, 0u);
}

}  // namespace
}  // namespace scooter::estimation
