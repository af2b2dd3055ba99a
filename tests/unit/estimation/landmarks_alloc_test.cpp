// The landmark work runs in the localize stage: after construction, plane detection, boundary
// edges, extraction, ranking and the store must not allocate (not even on the first pair or
// on refused input).
#include <gtest/gtest.h>

#include "estimation/dense_disparity.hpp"
#include "estimation/landmarks.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

TEST(LandmarksRealTime, DetectionExtractionAndStoreDoNotAllocateAfterConstruction) {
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
  std::vector<ReferencePlane> planes(2);
  planes[0].m1.position = {3.0, 0.7};
  planes[0].m2.position = {3.0, -0.5};
  planes[0].m1.covariance = planes[0].m2.covariance = 1e-4 * Eigen::Matrix2d::Identity();
  planes[0].normal = {1.0, 0.0};
  planes[1] = planes[0];
  planes[1].m1.position.x() = planes[1].m2.position.x() = 6.0;
  RobotState state;
  state.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-5, 1e-6).asDiagonal();
  LandmarkParams params;
  params.min_plane_pixels = 100;
  params.edge_min_rows = 15;

  DenseDisparity dense(DenseDisparityParams{48, 15, 10, 10}, 320, 240);
  const cv::Mat& disparity = dense.compute(pair.left, pair.right);  // also allocation-free, own test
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
