// The whole stereo stage on ray-cast pairs: object points within their predicted 3-sigma
// range error, floor and ceiling removed, finite output on a blank wall and on noise, the
// range profile against the true distances, and clear errors for bad input.
#include "estimation/stereo_pipeline.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

using testing::Scene;

StereoParams small_params() {
  StereoParams p;
  p.camera = testing::small_camera();
  p.camera_height_m = 1.0;
  p.head_offset_m = Eigen::Vector2d(0.25, -0.05);
  return p;
}

TEST(StereoPipeline, ObjectPointsLieWithinTheirThreeSigmaRangeErrorInRoomsOneToSixMetres) {
  const StereoParams p = small_params();
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  for (uint32_t seed : {1u, 2u, 11u, 12u, 13u}) {
    const Scene scene = testing::random_room(seed, p.camera_height_m);
    const testing::RenderedPair pair = testing::render(scene, p.camera);
    ASSERT_EQ(pipeline.process(pair.left, pair.right, 0.35, 1000, obs), StereoStatus::kOk);
    const testing::Accuracy a = testing::check_points(obs, p, scene);
    SCOPED_TRACE("room seed " + std::to_string(seed));
    EXPECT_GT(a.points, p.camera.width / 2);
    EXPECT_EQ(a.non_finite, 0);
    EXPECT_GE(a.within_3_sigma, a.points * 97 / 100);
    EXPECT_LE(a.beyond_20cm, a.points * 3 / 100);
    EXPECT_EQ(obs.pan_rad, 0.35);
    EXPECT_EQ(obs.timestamp_ns, 1000);
  }
}

TEST(StereoPipeline, FloorAndCeilingGiveNoObjectPoints) {
  const StereoParams p = small_params();
  Scene scene;
  scene.planes.push_back(testing::floor_plane(p.camera_height_m, 3));
  testing::TexturedPlane ceiling = testing::floor_plane(p.camera_height_m, 4);
  ceiling.origin = Eigen::Vector3d(0.0, -(2.4 - p.camera_height_m), 0.0);
  scene.planes.push_back(ceiling);
  const testing::RenderedPair pair = testing::render(scene, p.camera);
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  ASSERT_EQ(pipeline.process(pair.left, pair.right, 0.0, 0, obs), StereoStatus::kOk);
  EXPECT_GT(pipeline.matcher().stats().matched, 1000);  // plenty of texture was matched
  EXPECT_GT(pipeline.extractor().stats().floor, 500);
  EXPECT_GT(pipeline.extractor().stats().ceiling, 500);
  EXPECT_LE(obs.points.size(), static_cast<size_t>(p.camera.width / 100));
}

void expect_finite(const StereoObservation& obs) {
  for (const ObjectPoint& o : obs.points) {
    EXPECT_TRUE(o.position.allFinite());
    EXPECT_TRUE(o.covariance.allFinite());
    EXPECT_TRUE(std::isfinite(o.disparity_px));
  }
  for (size_t i = 0; i < obs.profile.range_m.size(); ++i) {
    EXPECT_TRUE(std::isfinite(obs.profile.range_m[i]));
    EXPECT_TRUE(std::isfinite(obs.profile.bearing_rad[i]));
    EXPECT_LE(obs.profile.range_m[i], obs.profile.max_range_m);
  }
}

TEST(StereoPipeline, SkippingTheCheckOfMatchesThatCannotVoteChangesNoObjectPoint) {
  // Rooms with floor, walls above the ceiling limit and beyond max range: the matcher
  // leaves those matches unchecked by default, and every object point and profile bin
  // must come out exactly as with every match checked.
  StereoParams all = small_params();
  all.check_unused_matches = true;
  const StereoParams some = small_params();
  StereoPipeline checked_all(all), checked_some(some);
  StereoObservation a, b;
  checked_all.prepare(a);
  checked_some.prepare(b);
  for (uint32_t seed : {1u, 2u, 13u}) {
    Scene scene = testing::random_room(seed, some.camera_height_m);
    scene.planes.push_back(testing::floor_plane(some.camera_height_m, 40 + seed));
    const testing::RenderedPair pair = testing::render(scene, some.camera);
    ASSERT_EQ(checked_all.process(pair.left, pair.right, 0.2, 0, a), StereoStatus::kOk);
    ASSERT_EQ(checked_some.process(pair.left, pair.right, 0.2, 0, b), StereoStatus::kOk);
    SCOPED_TRACE("room seed " + std::to_string(seed));
    EXPECT_EQ(checked_all.matcher().stats().unchecked_unused, 0);
    EXPECT_GT(checked_some.matcher().stats().unchecked_unused, 100);
    EXPECT_LT(checked_all.matcher().stats().matched, checked_some.matcher().stats().matched);
    ASSERT_GT(a.points.size(), 50u);
    ASSERT_EQ(a.points.size(), b.points.size());
    for (size_t i = 0; i < a.points.size(); ++i) {
      EXPECT_EQ(a.points[i].column, b.points[i].column);
      EXPECT_EQ(a.points[i].disparity_px, b.points[i].disparity_px);
      EXPECT_EQ(a.points[i].position, b.points[i].position);
      EXPECT_EQ(a.points[i].covariance, b.points[i].covariance);
    }
    EXPECT_EQ(a.profile.range_m, b.profile.range_m);
    EXPECT_EQ(a.profile.valid, b.profile.valid);
  }
}

TEST(StereoPipeline, BlankWallGivesAnEmptyFiniteProfileAtMaxRange) {
  const StereoParams p = small_params();
  Scene scene;
  scene.planes.push_back(testing::vertical_wall(-9, 2.0, 9, 2.0, p.camera_height_m, 3.0, 1));
  scene.planes[0].plain = true;
  const testing::RenderedPair pair = testing::render(scene, p.camera);
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  ASSERT_EQ(pipeline.process(pair.left, pair.right, -0.2, 0, obs), StereoStatus::kOk);
  EXPECT_TRUE(obs.points.empty());
  ASSERT_FALSE(obs.profile.range_m.empty());
  for (size_t i = 0; i < obs.profile.range_m.size(); ++i) {
    EXPECT_EQ(obs.profile.range_m[i], p.max_range_m);
    EXPECT_FALSE(obs.profile.valid[i]);
  }
  expect_finite(obs);
}

TEST(StereoPipeline, PureNoiseNeverProducesNonFiniteOutput) {
  const StereoParams p = small_params();
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  for (int seed = 0; seed < 3; ++seed) {
    cv::Mat left(p.camera.height, p.camera.width, CV_8UC1);
    cv::Mat right(p.camera.height, p.camera.width, CV_8UC1);
    cv::theRNG().state = static_cast<uint64_t>(seed + 1);
    cv::randu(left, 0, 256);
    cv::randu(right, 0, 256);
    ASSERT_EQ(pipeline.process(left, right, 0.1, 0, obs), StereoStatus::kOk);
    EXPECT_GT(pipeline.matcher().stats().features, 1000);
    expect_finite(obs);
    // Unrelated images: a few chance matches at most, hardly any column reaches the threshold.
    EXPECT_LT(obs.points.size(), static_cast<size_t>(p.camera.width / 10));
  }
}

TEST(StereoPipeline, RangeProfileFollowsTheTrueDistances) {
  const StereoParams p = small_params();
  const Scene scene = testing::random_room(5, p.camera_height_m);
  const testing::RenderedPair pair = testing::render(scene, p.camera);
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  ASSERT_EQ(pipeline.process(pair.left, pair.right, 0.0, 0, obs), StereoStatus::kOk);
  const RangeProfile& prof = obs.profile;
  int valid = 0, close = 0;
  for (size_t i = 0; i < prof.range_m.size(); ++i) {
    if (!prof.valid[i]) continue;
    ++valid;
    const double b = prof.bearing_rad[i];  // pan 0: head frame
    const double truth = testing::true_range(scene, Eigen::Vector2d(-std::sin(b), std::cos(b)));
    close += std::abs(prof.range_m[i] - truth) < 0.1 * truth ? 1 : 0;
  }
  EXPECT_GT(valid, static_cast<int>(prof.range_m.size()) * 7 / 10);
  EXPECT_GE(close, valid * 95 / 100);
  expect_finite(obs);
}

TEST(StereoPipeline, ColourPairsAreConvertedToGreyWithTheSameResult) {
  const StereoParams p = small_params();
  const Scene scene = testing::random_room(2, p.camera_height_m);
  const testing::RenderedPair pair = testing::render(scene, p.camera);
  cv::Mat left_bgr, right_bgra;
  cv::cvtColor(pair.left, left_bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(pair.right, right_bgra, cv::COLOR_GRAY2BGRA);
  StereoPipeline pipeline(p);
  StereoObservation grey, colour;
  pipeline.prepare(grey);
  pipeline.prepare(colour);
  ASSERT_EQ(pipeline.process(pair.left, pair.right, 0.0, 0, grey), StereoStatus::kOk);
  ASSERT_EQ(pipeline.process(left_bgr, right_bgra, 0.0, 0, colour), StereoStatus::kOk);
  ASSERT_EQ(grey.points.size(), colour.points.size());
  for (size_t i = 0; i < grey.points.size(); ++i) {
    EXPECT_EQ(grey.points[i].column, colour.points[i].column);
    EXPECT_NEAR((grey.points[i].position - colour.points[i].position).norm(), 0.0, 1e-12);
  }
}

TEST(StereoPipeline, BadPairsAreRefusedWithAStatusAndAMessageNamingTheProblem) {
  const StereoParams p = small_params();
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  const cv::Mat good(p.camera.height, p.camera.width, CV_8UC1, cv::Scalar(100));
  const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(100));
  const cv::Mat wide16(p.camera.height, p.camera.width, CV_16UC1, cv::Scalar(100));
  const cv::Mat two(p.camera.height, p.camera.width, CV_8UC2, cv::Scalar(100, 100));
  struct Case {
    const cv::Mat& left;
    const cv::Mat& right;
    StereoStatus status;
    const char* words;
  };
  const cv::Mat empty;
  const Case cases[] = {
      {empty, good, StereoStatus::kEmptyImage, "left empty"},
      {good, empty, StereoStatus::kEmptyImage, "right empty"},
      {good, small, StereoStatus::kSizeMismatch, "differ in size"},
      {small, small, StereoStatus::kWrongSize, "configured camera size"},
      {good, wide16, StereoStatus::kUnsupportedDepth, "CV_16UC1"},
      {two, good, StereoStatus::kUnsupportedChannels, "CV_8UC2"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(pipeline.process(c.left, c.right, 0.0, 0, obs), c.status) << c.words;
    EXPECT_TRUE(obs.points.empty());
    expect_finite(obs);
    const std::string message = describe_pair_problem(c.left, c.right, p.camera);
    EXPECT_NE(message.find(c.words), std::string::npos) << message;
    if (c.status != StereoStatus::kEmptyImage) {
      EXPECT_NE(message.find("expected 320x240"), std::string::npos) << message;
    }
  }
  EXPECT_TRUE(describe_pair_problem(good, good, p.camera).empty());
}

}  // namespace
}  // namespace scooter::estimation
