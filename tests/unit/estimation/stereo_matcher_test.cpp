// Edge-point stereo against ray-cast ground truth: accuracy on fronto-parallel, slanted
// and occluding planes, agreement of the AVX2 and scalar paths, the SAD against Eq. (1)
// from its definition, the StereoBM-style disparity image, and rejection of bad matches.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "estimation/edge_stereo.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

using testing::RenderedPair;
using testing::Scene;

StereoParams default_params() {
  StereoParams p;
  p.camera = testing::small_camera();
  p.max_disparity_px = 64;
  // These tests judge every match the matcher gives, floor and far walls included.
  p.check_unused_matches = true;
  return p;
}

struct ErrorSummary {
  int compared = 0;
  int gross = 0;  // |error| > 1 px
  double mean_abs = 0.0;
};

ErrorSummary compare_with_truth(const EdgeStereoMatcher& matcher, const RenderedPair& pair,
                                const CameraModel& cam) {
  ErrorSummary s;
  for (const StereoMatch& m : matcher.matches()) {
    const double z = pair.depth_right.at<double>(m.y, m.x_right);
    if (z <= 0.0) continue;
    const double truth = cam.focal_px * cam.baseline_m / z;
    const double error = std::abs(double{m.disparity_px} - truth);
    ++s.compared;
    s.gross += error > 1.0 ? 1 : 0;
    s.mean_abs += error;
  }
  if (s.compared > 0) s.mean_abs /= s.compared;
  return s;
}

Scene wall_at(double z, const StereoParams& p) {
  Scene scene;
  scene.planes.push_back(testing::vertical_wall(-20.0, z, 20.0, z, p.camera_height_m, 3.0, 3));
  return scene;
}

TEST(EdgeStereoMatcher, FrontoParallelPlanesMatchTheTrueDisparity) {
  const StereoParams p = default_params();
  EdgeStereoMatcher matcher(p);
  for (double z : {1.2, 2.5, 4.0, 5.8}) {
    const RenderedPair pair = testing::render(wall_at(z, p), p.camera);
    matcher.match(pair.left, pair.right);
    const ErrorSummary s = compare_with_truth(matcher, pair, p.camera);
    SCOPED_TRACE("wall at " + std::to_string(z) + " m");
    EXPECT_GT(s.compared, 1000);
    EXPECT_LE(s.gross, s.compared / 50);  // at most 2 % off by more than 1 px
    EXPECT_LT(s.mean_abs, 0.25);
  }
}

TEST(EdgeStereoMatcher, SlantedPlaneAndOcclusionBoundaryStayWithinTwoPercentGross) {
  const StereoParams p = default_params();
  Scene scene;
  scene.planes.push_back(testing::vertical_wall(-4.0, 1.5, 4.0, 6.0, p.camera_height_m, 3.0, 5));
  scene.planes.push_back(testing::vertical_wall(-0.5, 1.3, 0.2, 1.3, p.camera_height_m, 1.4, 9));
  scene.planes.push_back(testing::floor_plane(p.camera_height_m, 11));
  const RenderedPair pair = testing::render(scene, p.camera);
  EdgeStereoMatcher matcher(p);
  matcher.match(pair.left, pair.right);
  const ErrorSummary s = compare_with_truth(matcher, pair, p.camera);
  EXPECT_GT(s.compared, 2000);
  EXPECT_LE(s.gross, s.compared / 50);
  EXPECT_LT(s.mean_abs, 0.3);
}

TEST(EdgeStereoMatcher, LeftRightCheckRemovesMatchesButNotAccuracy) {
  StereoParams p = default_params();
  Scene scene = wall_at(5.0, p);
  scene.planes.push_back(testing::vertical_wall(-0.6, 1.5, 0.4, 1.5, p.camera_height_m, 2.0, 4));
  const RenderedPair pair = testing::render(scene, p.camera);
  p.left_right_check = false;
  EdgeStereoMatcher plain(p);
  plain.match(pair.left, pair.right);
  p.left_right_check = true;
  EdgeStereoMatcher checked(p);
  checked.match(pair.left, pair.right);
  EXPECT_GT(checked.stats().rejected_lr, 0);
  EXPECT_LT(checked.stats().matched, plain.stats().matched);
  const ErrorSummary a = compare_with_truth(plain, pair, p.camera);
  const ErrorSummary b = compare_with_truth(checked, pair, p.camera);
  EXPECT_LE(b.gross * a.compared, a.gross * b.compared);  // gross fraction does not grow
}

class VectorAndScalar : public ::testing::TestWithParam<bool> {};

TEST_P(VectorAndScalar, PathsGiveIdenticalMatches) {
  StereoParams p = default_params();
  p.check_unused_matches = GetParam();
  Scene scene = wall_at(3.0, p);
  scene.planes.push_back(testing::vertical_wall(-0.6, 1.5, 0.4, 1.5, p.camera_height_m, 2.0, 4));
  scene.planes.push_back(testing::floor_plane(p.camera_height_m, 6));
  const RenderedPair pair = testing::render(scene, p.camera);
  EdgeStereoMatcher scalar(p, SimdLevel::kScalar);
  scalar.match(pair.left, pair.right);
  ASSERT_GT(scalar.matches().size(), 1000u);
  int levels = 0;
  for (SimdLevel level : {SimdLevel::kAvx2}) {
    EdgeStereoMatcher simd(p, level);
    if (simd.simd_level() != level) continue;  // this CPU lacks it
    ++levels;
    simd.match(pair.left, pair.right);
    ASSERT_EQ(simd.matches().size(), scalar.matches().size());
    for (size_t i = 0; i < simd.matches().size(); ++i) {
      EXPECT_EQ(simd.matches()[i].x_right, scalar.matches()[i].x_right);
      EXPECT_EQ(simd.matches()[i].y, scalar.matches()[i].y);
      EXPECT_EQ(simd.matches()[i].cost, scalar.matches()[i].cost);
      EXPECT_EQ(simd.matches()[i].disparity_px, scalar.matches()[i].disparity_px);
    }
    EXPECT_EQ(cv::countNonZero(simd.disparity() != scalar.disparity()), 0);
    EXPECT_EQ(simd.stats().rejected_lr, scalar.stats().rejected_lr);
    EXPECT_EQ(simd.stats().rejected_unique, scalar.stats().rejected_unique);
    EXPECT_EQ(simd.stats().unchecked_unused, scalar.stats().unchecked_unused);
  }
  if (levels == 0) GTEST_SKIP() << "this CPU has no AVX2: scalar only";
}

INSTANTIATE_TEST_SUITE_P(EdgeStereoMatcher, VectorAndScalar, ::testing::Bool(),
                         [](const auto& param_info) {
                           return param_info.param ? std::string("EveryMatchChecked")
                                                   : std::string("VotingMatchesChecked");
                         });

TEST(EdgeStereoMatcher, MatchCostIsTheSmallestSadOfEquationOneOverTheRange) {
  const StereoParams p = default_params();
  const RenderedPair pair = testing::render(wall_at(2.0, p), p.camera);
  EdgeStereoMatcher matcher(p);
  matcher.match(pair.left, pair.right);
  ASSERT_GT(matcher.matches().size(), 100u);
  for (size_t i = 0; i < matcher.matches().size(); i += 37) {
    const StereoMatch& m = matcher.matches()[i];
    const int d_last = std::min(p.max_disparity_px, p.camera.width - 3 - m.x_right);
    int best = 1 << 30;
    for (int d = p.min_disparity_px; d <= d_last; ++d) {
      best = std::min(best,
                      EdgeStereoMatcher::reference_sad(pair.left, pair.right, m.x_right, m.y, d));
    }
    EXPECT_EQ(int{m.cost}, best) << "at x=" << m.x_right << " y=" << m.y;
  }
}

TEST(EdgeStereoMatcher, DisparityImageHoldsEachMatchAtItsLeftColumnTimesSixteen) {
  const StereoParams p = default_params();
  const RenderedPair pair = testing::render(wall_at(3.0, p), p.camera);
  EdgeStereoMatcher matcher(p);
  matcher.match(pair.left, pair.right);
  cv::Mat expected = cv::Mat::zeros(p.camera.height, p.camera.width, CV_16SC1);
  for (const StereoMatch& m : matcher.matches()) {
    const int x_left = m.x_right + static_cast<int>(std::lround(m.disparity_px));
    expected.at<int16_t>(m.y, x_left) = static_cast<int16_t>(std::lround(m.disparity_px * 16));
  }
  EXPECT_EQ(matcher.disparity().type(), CV_16SC1);
  EXPECT_EQ(cv::countNonZero(matcher.disparity() != expected), 0);
  EXPECT_GT(cv::countNonZero(matcher.disparity()), 1000);
}

TEST(EdgeStereoMatcher, DisparityImageHoldsOnlyTheLatestPairsMatches) {
  // The image is cleared match by match, not as a whole: a second pair must leave nothing
  // of the first behind.
  const StereoParams p = default_params();
  const RenderedPair near = testing::render(wall_at(1.5, p), p.camera);
  const RenderedPair far = testing::render(wall_at(4.5, p), p.camera);
  EdgeStereoMatcher reused(p), fresh(p);
  reused.match(near.left, near.right);
  ASSERT_GT(cv::countNonZero(reused.disparity()), 1000);
  reused.match(far.left, far.right);
  fresh.match(far.left, far.right);
  EXPECT_EQ(cv::countNonZero(reused.disparity() != fresh.disparity()), 0);
  Scene blank = wall_at(2.0, p);
  blank.planes[0].plain = true;
  const RenderedPair nothing = testing::render(blank, p.camera);
  reused.match(nothing.left, nothing.right);
  EXPECT_EQ(cv::countNonZero(reused.disparity()), 0);
}

TEST(EdgeStereoMatcher, FeaturesComeFromEveryNthRowOnly) {
  StereoParams p = default_params();
  const RenderedPair pair = testing::render(wall_at(2.0, p), p.camera);
  p.feature_row_step = 1;
  EdgeStereoMatcher every_row(p);
  every_row.match(pair.left, pair.right);
  for (int step : {2, 3}) {
    p.feature_row_step = step;
    EdgeStereoMatcher matcher(p);
    matcher.match(pair.left, pair.right);
    SCOPED_TRACE("row step " + std::to_string(step));
    ASSERT_GT(matcher.matches().size(), 500u);
    for (const StereoMatch& m : matcher.matches()) ASSERT_EQ((m.y - 2) % step, 0) << m.y;
    // About 1/step of the features of every row (generous: texture differs per row).
    EXPECT_GT(matcher.stats().features, every_row.stats().features / step * 8 / 10);
    EXPECT_LT(matcher.stats().features, every_row.stats().features / step * 12 / 10);
  }
}

TEST(EdgeStereoMatcher, BlankWallGivesNoFeaturesAndNoMatches) {
  const StereoParams p = default_params();
  Scene scene = wall_at(2.0, p);
  scene.planes[0].plain = true;
  const RenderedPair pair = testing::render(scene, p.camera);
  EdgeStereoMatcher matcher(p);
  matcher.match(pair.left, pair.right);
  EXPECT_EQ(matcher.stats().features, 0);
  EXPECT_TRUE(matcher.matches().empty());
  EXPECT_EQ(cv::countNonZero(matcher.disparity()), 0);
}

TEST(EdgeStereoMatcher, PeriodicStripesAreRejectedAsAmbiguous) {
  const StereoParams p = default_params();
  cv::Mat right(p.camera.height, p.camera.width, CV_8UC1);
  cv::Mat left(p.camera.height, p.camera.width, CV_8UC1);
  for (int y = 0; y < right.rows; ++y) {
    for (int x = 0; x < right.cols; ++x) {
      right.at<uint8_t>(y, x) = (x / 5) % 2 ? 200 : 40;       // period 10 px
      left.at<uint8_t>(y, x) = ((x + 7) / 5) % 2 ? 200 : 40;  // shifted 3 px (mod 10)
    }
  }
  EdgeStereoMatcher matcher(p);
  matcher.match(left, right);
  EXPECT_GT(matcher.stats().features, 1000);
  EXPECT_GT(matcher.stats().rejected_unique, matcher.stats().features * 9 / 10);
  EXPECT_LT(matcher.stats().matched, matcher.stats().features / 20);
}

// Stripes of period 7.3 px with soft edges, seen at a disparity of 13.5 px, each image with
// its own noise: the true match is half a pixel off the integer grid, while period-shifted
// candidates (28.1, 35.4 px ...) fall nearer to it and cost less; which one is cheapest is
// decided by a few tens of SAD units, often more than 15 % of a low best cost. As on the
// simulator worlds' stripes and checkers (docs/results.md), the ratio test alone keeps
// most of those wrong matches; the distinctness margin rejects them.
TEST(EdgeStereoMatcher, NoisyPeriodicTextureIsRejectedByTheDistinctnessMargin) {
  StereoParams p = default_params();
  auto stripes = [](double x) {
    const double period = 7.3;
    const double phase = std::fmod(x + 100.0 * period, period);
    const double ramp =
        std::clamp(std::min(phase, period - phase) - period / 4.0, -1.0, 1.0);  // soft
    return 120.0 + 60.0 * ramp;
  };
  cv::Mat right(p.camera.height, p.camera.width, CV_8UC1);
  cv::Mat left(p.camera.height, p.camera.width, CV_8UC1);
  cv::RNG rng(5);
  for (int y = 0; y < right.rows; ++y) {
    for (int x = 0; x < right.cols; ++x) {
      right.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(stripes(x + 0.5) + rng.gaussian(3.0));
      // The left pixel x shows what the right one shows at x - 13.5.
      left.at<uint8_t>(y, x) =
          cv::saturate_cast<uint8_t>(stripes(x - 13.5 + 0.5) + rng.gaussian(3.0));
    }
  }
  auto wrong_matches = [&](int margin) {
    p.distinct_margin = margin;
    EdgeStereoMatcher matcher(p);
    matcher.match(left, right);
    EXPECT_GT(matcher.stats().features, 2000);
    int wrong = 0;
    for (const StereoMatch& m : matcher.matches())
      wrong += std::abs(double{m.disparity_px} - 13.5) > 1.0;
    return std::pair{wrong, matcher.stats().features};
  };
  const auto [wrong_ratio_only, features] = wrong_matches(0);
  const auto [wrong_default, features_default] = wrong_matches(StereoParams{}.distinct_margin);
  // Measured: 6506 of 10148 features matched wrongly with the ratio alone, 96 with the
  // default margin (60).
  EXPECT_GT(wrong_ratio_only, features / 5) << "the ratio test alone should let many through";
  EXPECT_LT(wrong_default, features_default / 50);
  EXPECT_LT(wrong_default * 20, wrong_ratio_only);
}

TEST(EdgeStereoMatcher, FeatureBudgetIsRespectedAndCounted) {
  StereoParams p = default_params();
  p.max_features = 500;
  const RenderedPair pair = testing::render(wall_at(2.0, p), p.camera);
  EdgeStereoMatcher matcher(p);
  matcher.match(pair.left, pair.right);
  EXPECT_EQ(matcher.stats().features, 500);
  EXPECT_GT(matcher.stats().dropped_features, 0);
  EXPECT_LE(matcher.matches().size(), 500u);
}

TEST(StereoParams, InvalidValuesNameTheFieldAndTheExpectedRange) {
  StereoParams p = default_params();
  p.max_disparity_px = 0;
  try {
    p.validate();
    FAIL() << "max_disparity_px = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_disparity_px = 0"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected"), std::string::npos) << e.what();
  }
  p = default_params();
  p.camera.focal_px = std::nan("");
  EXPECT_THROW(EdgeStereoMatcher{p}, std::invalid_argument);
  p = default_params();
  p.ceiling_limit_m = 0.0;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = default_params();
  p.distinct_margin = -1;
  try {
    p.validate();
    FAIL() << "distinct_margin = -1 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("distinct_margin = -1: expected 0..6375"),
              std::string::npos)
        << e.what();
  }
  p = default_params();
  p.feature_row_step = 0;
  try {
    p.validate();
    FAIL() << "feature_row_step = 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("feature_row_step = 0: expected 1..8"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace scooter::estimation
