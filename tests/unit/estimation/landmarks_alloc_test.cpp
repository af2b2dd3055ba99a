// The landmark work runs in the localize stage: after construction, plane detection, boundary
// edges, extraction, ranking and the store must not allocate (not even on the first pair or
// on refused input).
#include <gtest/gtest.h>

#include "estimation/dense_disparity.hpp"
#include "estimation/landmarks.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/estimation/partition_scene.hpp"

namespace scooter::estimation {
namespace {

TEST(LandmarksRealTime, DetectionExtractionAndStoreDoNotAllocateAfterConstruction) {
  const testing::RenderedPartition scene = testing::render_partition();
  const StereoParams& stereo = scene.stereo;
  const testing::RenderedPair& pair = scene.pair;
  // The partition, and a plane at 6 m (the wall behind it) as a second candidate.
  std::vector<ReferencePlane> planes(2, scene.plane);
  planes[1].m1.position.x() = planes[1].m2.position.x() = 6.0;
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  const LandmarkParams params = testing::partition_landmark_params();

  DenseDisparity dense(testing::partition_dense_params(), 320, 240);
  const cv::Mat& disparity =
      dense.compute(pair.left, pair.right);  // also allocation-free, own test
  VerticalSegmentStereo segments(stereo, VerticalSegmentParams{});
  ASSERT_EQ(segments.process(pair.left, pair.right, 0.0), StereoStatus::kOk);
  LandmarkExtractor extractor(stereo, params);
  LandmarkMap store(params);
  const cv::Mat empty;
  int extracted = 0;
  {
    scooter::test::ExpectNoAllocations guard("landmark detection, extraction and store");
    for (int i = 0; i < 3; ++i) {
      int order[4];
      const int ranked = rank_reference_planes(planes, state, stereo, params, order);
      for (int r = 0; r < ranked; ++r) {
        const ReferencePlane& plane = planes[static_cast<size_t>(order[r])];
        if (extractor.detect_plane(disparity, state, plane, order[r]).status != PlaneStatus::kOk)
          continue;
        extracted += extractor.extract(disparity, segments, plane);
        for (const ExtractedLandmark& lm : extractor.landmarks()) store.observe(lm, i);
      }
      EXPECT_EQ(extractor.detect_plane(empty, state, planes[0], 0).status, PlaneStatus::kBadInput);
      EXPECT_EQ(extractor.extract(empty, segments, planes[0]), 0);
      LandmarkObservation history[4];
      if (store.size() > 0) store.history(store.slots()[0].id, history);
    }
  }
  EXPECT_GT(extracted, 0);  // it did real work
  EXPECT_GT(store.size(), 0);
}

}  // namespace
}  // namespace scooter::estimation
