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

// Moon et al. sec. 5: between extractions the landmarks in use are only re-observed: the pose
// is corrected by them, but no new landmark enters the store, and that allocates nothing too.
TEST(LandmarkTracker, ReObservingOnlyAddsNoLandmarksAndAllocatesNothing) {
  StereoParams stereo;
  stereo.camera.width = 320;
  stereo.camera.height = 240;
  stereo.camera.focal_px = 250.0;
  stereo.camera.cx_px = 159.5;
  stereo.camera.cy_px = 119.5;
  stereo.camera.baseline_m = 0.24;
  stereo.max_disparity_px = 47;
  testing::Scene scene;
  scene.planes.push_back(testing::vertical_wall(-0.7, 3.0, 0.5, 3.0, 1.0, 1.8, 21));
  scene.planes.push_back(testing::vertical_wall(-4.0, 6.0, 4.0, 6.0, 1.0, 2.4, 22));
  scene.planes.push_back(testing::floor_plane(1.0, 23));
  for (auto& p : scene.planes) p.scale_m = 0.06, p.contrast = 0.6;
  const testing::RenderedPair pair = testing::render(scene, stereo.camera);
  std::vector<ReferencePlane> planes(1);
  planes[0].m1.position = {3.0, 0.7};
  planes[0].m2.position = {3.0, -0.5};
  planes[0].m1.covariance = planes[0].m2.covariance = 1e-4 * Eigen::Matrix2d::Identity();
  planes[0].normal = {1.0, 0.0};
  LandmarkTrackerParams params;
  params.landmarks.min_plane_pixels = 100;
  params.landmarks.edge_min_rows = 15;
  params.dense = DenseDisparityParams{48, 15, 10, 10};
  LandmarkTracker tracker(stereo, VerticalSegmentParams{}, params);
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  // Re-observing with an empty store: the pair is processed, nothing is stored.
  EXPECT_EQ(tracker.update(pair.left, pair.right, 0.0, 1, planes, state, false), 0);
  EXPECT_GT(tracker.last_extracted(), 0);
  EXPECT_EQ(tracker.store().size(), 0);
  EXPECT_EQ(tracker.stats().extractions, 0u);
  // An extraction on the preferred plane fills it, through the plane's attentive edge.
  EXPECT_EQ(tracker.update(pair.left, pair.right, 0.0, 2, planes, state, true, 0), 0);
  const int stored = tracker.store().size();
  ASSERT_GT(stored, 0);
  EXPECT_EQ(tracker.stats().extractions, 1u);
  EXPECT_EQ(tracker.last_plane(), 0);
  EXPECT_GE(tracker.last_attentive_edge(), 0);
  // Re-observed from a pose 6 cm off: corrected, the store keeps its landmarks (fused), no new.
  int used = 0;
  {
    const scooter::test::AllocationScope scope;
    for (int i = 0; i < 2; ++i) {
      state.mean = MotionState(0.0, 0.06, 0.0, 0.0);
      state.covariance = Eigen::Vector4d(4e-3, 4e-3, 1e-5, 1e-6).asDiagonal();
      used = tracker.update(pair.left, pair.right, 0.0, 3 + i, planes, state, false, 0);
    }
    EXPECT_EQ(scope.count(), 0u) << "allocations in two re-observing updates";
  }
  EXPECT_GT(used, 0);
  EXPECT_LT(std::abs(state.mean(1)), 0.03) << state.mean.transpose();
  EXPECT_EQ(tracker.store().size(), stored);
  EXPECT_EQ(tracker.stats().extractions, 1u);
  // A preferred plane out of range is ignored, not an error.
  EXPECT_GE(tracker.update(pair.left, pair.right, 0.0, 9, planes, state, false, 7), 0);
}

// The anytime update (a deadline): stopping, keeping its own copy of the pair and resuming
// call after call allocate nothing either.
int64_t ticking_now(const void* context) {
  auto* now = const_cast<int64_t*>(static_cast<const int64_t*>(context));
  return *now += 100'000;
}

TEST(LandmarkTracker, DeferringAndResumingAPairAllocatesNothing) {
  const testing::RenderedPartition scene = testing::render_partition();
  const std::vector<ReferencePlane> planes{scene.plane};
  LandmarkTrackerParams params;
  params.landmarks = testing::partition_landmark_params();
  params.dense = testing::partition_dense_params();
  LandmarkTracker tracker(scene.stereo, VerticalSegmentParams{}, params);
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  tracker.update(scene.pair.left, scene.pair.right, 0.0, 1, planes, state);  // warm-up
  int64_t now = 0;
  int calls = 0;
  {
    const scooter::test::AllocationScope scope;
    LandmarkProgress p =
        tracker.update(scene.pair.left, scene.pair.right, 0.0, 2, planes, state, true, -1,
                       SearchDeadline{now + 1'000'000, &ticking_now, &now});
    for (calls = 1; p == LandmarkProgress::kDeferred && calls < 500; ++calls)
      p = tracker.resume(planes, state, SearchDeadline{now + 1'000'000, &ticking_now, &now});
    EXPECT_EQ(p, LandmarkProgress::kDone);
    EXPECT_EQ(scope.count(), 0u) << "allocations in a deferred and resumed pair";
  }
  EXPECT_GT(calls, 2);
  EXPECT_GT(tracker.stats().deferred, 0u);
  EXPECT_GT(tracker.last_extracted(), 0);
}

}  // namespace
}  // namespace scooter::estimation
