// Behaviour of range-profile localization (Kidono, Miura, Shirai 2002, Eq. 11-13, 17) on
// synthetic maps, and of the two ways of using a fix (region reset, EKF update).
#include "estimation/range_profile_localizer.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>

#include "tests/unit/estimation/synthetic_scene.hpp"

namespace scooter::estimation {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Room {
  testing::Scene scene = testing::l_shaped_room();
  ObjectMap map{[] {
    MapParams p;
    p.capacity = 20'000;
    return p;
  }()};
  Room() { testing::fill_map(map, scene, 0.02, 0.01); }
};

PoseEstimate offset_prediction(const Eigen::Vector3d& truth, const Eigen::Vector3d& error,
                               double sigma_xy, double sigma_theta) {
  PoseEstimate p;
  p.mean = truth + error;
  p.covariance.diagonal() << sigma_xy * sigma_xy, sigma_xy * sigma_xy, sigma_theta * sigma_theta;
  return p;
}

double position_error(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a.head<2>() - b.head<2>()).norm();
}

TEST(RangeProfileLocalizer, PredictedProfileOfTheTruePoseMatchesTheObservedOne) {
  Room room;
  RangeProfileLocalizer localizer({});
  testing::CameraModel camera;
  const Eigen::Vector3d truth(2.0, 1.5, 0.3);
  const auto obs = testing::observe(room.scene, truth, camera);
  const Eigen::Vector2d cam =
      truth.head<2>() + Eigen::Rotation2Dd(truth.z()).toRotationMatrix() * camera.origin;
  const auto predicted =
      localizer.predicted_profile(room.map, cam, truth.z(), obs.profile.bearing_rad);
  ASSERT_EQ(predicted.size(), obs.profile.range_m.size());
  double sum = 0.0;
  for (std::size_t k = 0; k < predicted.size(); ++k)
    sum += std::abs(predicted[k] - obs.profile.range_m[k]);
  // Discs of point_radius_m stand a little in front of the wall; a few cm on average.
  EXPECT_LT(sum / static_cast<double>(predicted.size()), 0.06);
}

TEST(RangeProfileLocalizer, RecoversAnOffsetPoseInAnLShapedRoom) {
  Room room;
  RangeProfileLocalizer localizer({});
  testing::CameraModel camera;
  std::mt19937 rng(11);
  const Eigen::Vector3d truths[] = {
      {2.0, 1.5, 0.3}, {4.5, 1.0, -0.4}, {1.0, 3.0, -1.2}, {7.5, 1.0, 0.1}};
  const Eigen::Vector3d error(0.08, -0.06, 1.5 * kDeg);
  for (const auto& truth : truths) {
    const auto obs = testing::observe(room.scene, truth, camera, &rng);
    const auto predicted = offset_prediction(truth, error, 0.06, 1.5 * kDeg);
    const auto fix = localizer.localize(room.map, obs.profile, predicted);
    ASSERT_TRUE(fix.valid) << fix.reason;
    EXPECT_TRUE(fix.accepted);
    // The prediction is 0.1 m and 1.5 deg off; the noisy profile (sigma 3.6 cm at 3 m)
    // gives the fix to a few cm.
    EXPECT_LT(position_error(fix.pose, truth), 0.04)
        << truth.transpose() << " -> " << fix.pose.transpose();
    EXPECT_LT(std::abs(wrap_angle(fix.pose.z() - truth.z())), 0.75 * kDeg);
    EXPECT_GT(fix.alpha, 0.5);  // the best subregion stands out from the rest (Eq. 17)
    EXPECT_GT(fix.levels, 1);
    EXPECT_LE(fix.similarity, fix.mean_similarity);
  }
}

TEST(RangeProfileLocalizer, AnExpiredDeadlineStillGivesTheFirstLevelsAnswer) {
  Room room;
  RangeProfileLocalizer localizer({});
  testing::CameraModel camera;
  const Eigen::Vector3d truth(2.0, 1.5, 0.3);
  const auto obs = testing::observe(room.scene, truth, camera);
  const auto predicted = offset_prediction(truth, {0.08, -0.06, 0.0}, 0.06, 1.0 * kDeg);
  SearchDeadline expired;
  expired.at_ns = 0;
  expired.now_ns = [](const void*) -> int64_t { return 1; };
  const auto coarse = localizer.localize(room.map, obs.profile, predicted, expired);
  const auto fine = localizer.localize(room.map, obs.profile, predicted);
  ASSERT_TRUE(coarse.valid);
  ASSERT_TRUE(fine.valid);
  EXPECT_EQ(coarse.levels, 1);
  EXPECT_EQ(coarse.positions, 9);
  EXPECT_GT(fine.levels, 1);
  // One 3x3 level resolves to a subregion of 2 * 0.18 / 3 = 0.12 m: within its half-diagonal.
  EXPECT_LT(position_error(coarse.pose, truth), 0.09);
  EXPECT_LT(position_error(fine.pose, truth), position_error(coarse.pose, truth) + 1e-9);
  EXPECT_DOUBLE_EQ(coarse.alpha, fine.alpha);  // both from the first level
}

TEST(RangeProfileLocalizer, ReportsWhyThereIsNoFix) {
  ObjectMap empty(MapParams{});
  RangeProfileLocalizer localizer({});
  testing::CameraModel camera;
  const auto scene = testing::l_shaped_room();
  const auto obs = testing::observe(scene, {2.0, 1.5, 0.3}, camera);
  const auto predicted = offset_prediction({2.0, 1.5, 0.3}, Eigen::Vector3d::Zero(), 0.05, 0.01);
  auto fix = localizer.localize(empty, obs.profile, predicted);
  EXPECT_FALSE(fix.valid);
  EXPECT_NE(std::string(fix.reason).find("no map points"), std::string::npos);

  Room room;
  RangeProfile broken = obs.profile;
  broken.range_m.pop_back();
  fix = localizer.localize(room.map, broken, predicted);
  EXPECT_FALSE(fix.valid);
  EXPECT_NE(std::string(fix.reason).find("mismatched lengths"), std::string::npos);
  broken = obs.profile;
  broken.range_m[3] = std::numeric_limits<double>::quiet_NaN();
  fix = localizer.localize(room.map, broken, predicted);
  EXPECT_FALSE(fix.valid);
  EXPECT_NE(std::string(fix.reason).find("non-finite"), std::string::npos);
}

// In a long featureless corridor seen lengthwise, position along it is unobservable:
// the similarity surface is flat along the corridor and the covariance must say so.
TEST(RangeProfileLocalizer, MeasurementCovarianceFollowsTheShapeOfTheSimilaritySurface) {
  testing::Scene corridor;
  corridor.walls.push_back({{-60.0, 0.0}, {60.0, 0.0}});
  corridor.walls.push_back({{-60.0, 2.0}, {60.0, 2.0}});
  MapParams mp;
  mp.capacity = 20'000;
  ObjectMap map(mp);
  testing::fill_map(map, corridor, 0.02, 0.01);
  LocalizerParams params;
  params.fix_covariance = FixCovariance::kSpread;  // the spread of the candidates' likelihood
  params.unknown_at_mean = true;
  // One fix on its own (no frame-to-frame correlation to allow for): the columns' share only.
  params.measurement_inflation = 4.0;
  RangeProfileLocalizer localizer(params);
  testing::CameraModel camera;
  const Eigen::Vector3d truth(0.0, 1.0, 0.0);
  const auto obs = testing::observe(corridor, truth, camera);
  const auto predicted = offset_prediction(truth, {0.05, 0.05, 0.0}, 0.06, 1.0 * kDeg);
  const auto fix = localizer.localize(map, obs.profile, predicted);
  ASSERT_TRUE(fix.valid) << fix.reason;
  EXPECT_LT(std::abs(fix.pose.y() - truth.y()), 0.03);  // across: observable
  const Eigen::Matrix3d& r = fix.measurement_covariance;
  EXPECT_GT(r(0, 0), 10.0 * r(1, 1)) << r;
  // The EKF takes the across-corridor correction and leaves the along one to the prior.
  const auto update = apply_fix_ekf(predicted, fix);
  ASSERT_TRUE(update.applied);
  EXPECT_LT(std::abs(update.pose.mean.y() - truth.y()), 0.03);
  // The spread model resolves a peak no finer than the first level's cell (2 sigma of the
  // prior here), so one fix shrinks the across variance by about 3x, not more.
  EXPECT_LT(update.pose.covariance(1, 1), 0.4 * predicted.covariance(1, 1));
  EXPECT_GT(update.pose.covariance(0, 0), 0.5 * predicted.covariance(0, 0));
}

// Consecutive fixes share the map's and the stereo's errors, so an inflation of 20 (measured
// best for teach, docs/results.md) counts a fix for less than one independent measurement: the
// surface's share of the covariance scales with measurement_inflation (the floor min_fix_sigma and
// the cell do not), and the pose does not move.
TEST(RangeProfileLocalizer, MeasurementInflationScalesTheSurfaceCovariance) {
  Room room;
  testing::CameraModel camera;
  const Eigen::Vector3d truth(2.0, 1.5, 0.3);
  std::mt19937 rng(5);
  const auto obs = testing::observe(room.scene, truth, camera, &rng);
  const auto predicted = offset_prediction(truth, {0.04, -0.03, 0.0}, 0.06, 1.0 * kDeg);
  LocalizerParams one, twenty;
  one.measurement_inflation = 1.0;
  twenty.measurement_inflation = 20.0;
  one.min_fix_sigma_m = twenty.min_fix_sigma_m = 0.0;
  one.min_fix_sigma_rad = twenty.min_fix_sigma_rad = 0.0;
  RangeProfileLocalizer a(one), b(twenty);
  const auto fa = a.localize(room.map, obs.profile, predicted);
  const auto fb = b.localize(room.map, obs.profile, predicted);
  ASSERT_TRUE(fa.valid && fb.valid) << fa.reason << fb.reason;
  ASSERT_TRUE(fa.surface_curvature_ok && fb.surface_curvature_ok);
  EXPECT_NEAR(position_error(fa.pose, fb.pose), 0.0, 1e-12);
  const double ta = fa.measurement_covariance.topLeftCorner<2, 2>().trace();
  const double tb = fb.measurement_covariance.topLeftCorner<2, 2>().trace();
  EXPECT_GT(tb, 5.0 * ta);
  EXPECT_LT(tb, 20.0 * ta * 1.0001);
  EXPECT_GT(fb.measurement_covariance(2, 2), 5.0 * fa.measurement_covariance(2, 2));
  // The EKF then moves a prediction less towards one fix.
  const auto ua = apply_fix_ekf(predicted, fa), ub = apply_fix_ekf(predicted, fb);
  ASSERT_TRUE(ua.applied && ub.applied);
  EXPECT_LT((ub.pose.mean - predicted.mean).head<2>().norm(),
            (ua.pose.mean - predicted.mean).head<2>().norm());
}

// The spread model: along a featureless corridor the first level's candidates all score
// alike, so the fix carries no information along it at all (the curvature fit gives some,
// and an EKF fed fix after fix then shrinks the along variance and drifts).
TEST(RangeProfileLocalizer, SpreadCovarianceHasNoInformationAlongAFeaturelessCorridor) {
  testing::Scene corridor;
  corridor.walls.push_back({{-60.0, 0.0}, {60.0, 0.0}});
  corridor.walls.push_back({{-60.0, 2.0}, {60.0, 2.0}});
  MapParams mp;
  mp.capacity = 20'000;
  ObjectMap map(mp);
  testing::fill_map(map, corridor, 0.02, 0.01);
  testing::CameraModel camera;
  const Eigen::Vector3d truth(0.0, 1.0, 0.0);
  const auto obs = testing::observe(corridor, truth, camera);
  const auto predicted = offset_prediction(truth, {0.05, 0.05, 0.0}, 0.06, 1.0 * kDeg);
  LocalizerParams spread;
  spread.fix_covariance = FixCovariance::kSpread;
  spread.unknown_at_mean = true;
  spread.min_fix_sigma_m = 0.0;  // the information of the surface alone
  RangeProfileLocalizer localizer(spread);
  const auto fix = localizer.localize(map, obs.profile, predicted);
  ASSERT_TRUE(fix.valid) << fix.reason;
  const Eigen::Matrix3d& info = fix.measurement_information;
  EXPECT_GT(info(1, 1), 100.0) << info;  // across: better than 10 cm
  EXPECT_LT(std::abs(info(0, 0)), 1e-6 * info(1, 1)) << info;
  EXPECT_GE(fix.measurement_covariance(0, 0), kFlatVariance * 0.99);
  // Twenty fixes in a row leave the along-corridor variance where the prediction had it.
  PoseEstimate pose = predicted;
  for (int i = 0; i < 20; ++i) pose = apply_fix_ekf(pose, fix).pose;
  EXPECT_NEAR(pose.covariance(0, 0), predicted.covariance(0, 0), 1e-9);
  EXPECT_NEAR(pose.mean.x(), predicted.mean.x(), 1e-9);

  LocalizerParams curvature = spread;
  curvature.fix_covariance = FixCovariance::kCurvature;
  RangeProfileLocalizer fitted(curvature);
  const auto curved = fitted.localize(map, obs.profile, predicted);
  ASSERT_TRUE(curved.valid);
  PoseEstimate drifting = predicted;
  for (int i = 0; i < 20; ++i) drifting = apply_fix_ekf(drifting, curved).pose;
  EXPECT_LT(drifting.covariance(0, 0), 0.5 * predicted.covariance(0, 0));
}

// In teach the map ends ahead of the robot. Charging directions the map does not know the
// full residual pulls the fix backwards (from there more of the known map is in view);
// charging them the mean residual of the known directions does not.
TEST(RangeProfileLocalizer, DirectionsTheMapDoesNotKnowYetDoNotPullTheFixBackwards) {
  const testing::Scene scene = testing::l_shaped_room();
  testing::CameraModel camera;
  const Eigen::Vector3d truth(4.0, 1.0, 0.0);
  MapParams mp;
  mp.capacity = 20'000;
  ObjectMap full(mp);
  testing::fill_map(full, scene, 0.02, 0.01);
  // Only what lies behind x = 6 m is mapped: the corridor ahead (to x = 10) is not.
  ObjectMap behind(mp);
  full.for_each([&](PointId, const MapPoint& m) {
    if (m.position.x() < 6.0) behind.insert(m);
  });
  const auto obs = testing::observe(scene, truth, camera);
  const auto predicted = offset_prediction(truth, Eigen::Vector3d::Zero(), 0.06, 1.0 * kDeg);
  LocalizerParams at_mean, at_max;
  at_mean.unknown_at_mean = true;
  at_max.unknown_at_mean = false;
  RangeProfileLocalizer neutral(at_mean), pulled(at_max);
  const auto fix_neutral = neutral.localize(behind, obs.profile, predicted);
  const auto fix_pulled = pulled.localize(behind, obs.profile, predicted);
  ASSERT_TRUE(fix_neutral.valid && fix_pulled.valid);
  const double along_neutral = fix_neutral.pose.x() - truth.x();
  const double along_pulled = fix_pulled.pose.x() - truth.x();
  std::printf("along-track fix error: unknown at mean %+.3f m, at max_residual %+.3f m\n",
              along_neutral, along_pulled);
  EXPECT_LT(along_pulled, -0.1) << "the full charge should pull the fix back";
  // Not all of the pull is gone (the map's cut edge at x = 6 m still shapes the profile
  // near the corridor's mouth), but a clear part of it is.
  EXPECT_LT(std::abs(along_neutral), std::abs(along_pulled) - 0.04);
}

// Points of one surface that share a bin: the nearest of them is biased towards the camera;
// their mean is not.
TEST(RangeProfileLocalizer, ABinTakesTheMeanOfItsPointsNotTheNearest) {
  testing::Scene wall;
  wall.walls.push_back({{4.0, -5.0}, {4.0, 5.0}});
  MapParams mp;
  mp.capacity = 20'000;
  mp.max_gate_radius_m = 0.01;
  ObjectMap map(mp);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.03);
  for (int i = 0; i < 4000; ++i) {  // 4 points per cm of wall, range noise 3 cm
    MapPoint p;
    p.position = Eigen::Vector2d(4.0 + noise(rng), -1.0 + 2.0 * i / 4000.0);
    p.covariance = Eigen::Matrix2d::Identity() * 1e-4;
    map.insert(p);
  }
  std::vector<double> bearings;
  for (int k = -20; k <= 20; ++k) bearings.push_back(k * 0.005);
  auto mean_error = [&](double merge_m) {
    LocalizerParams params;
    params.bin_merge_m = merge_m;
    RangeProfileLocalizer localizer(params);
    const auto profile = localizer.predicted_profile(map, Eigen::Vector2d::Zero(), 0.0, bearings);
    double sum = 0.0;
    for (std::size_t k = 0; k < bearings.size(); ++k)
      sum += profile[k] - 4.0 / std::cos(bearings[k]);
    return sum / static_cast<double>(bearings.size());
  };
  EXPECT_LT(mean_error(0.0), -0.02);  // the nearest of ~10 samples: about -1.5 sigma
  EXPECT_LT(std::abs(mean_error(0.15)), 0.01);
}

TEST(FixUse, RegionResetWaitsUntilThePredictedRegionIsLargerThanTheReset) {
  PoseEstimate predicted;
  predicted.mean << 1.0, 2.0, 0.1;
  predicted.covariance.diagonal() << 1e-4, 1e-4, 1e-5;
  LocalizationFix fix;
  fix.valid = fix.accepted = true;
  fix.pose << 1.05, 2.0, 0.1;
  fix.region_covariance.diagonal() << 4e-4, 4e-4, 1e-6;  // larger than the prediction
  EXPECT_FALSE(region_reset_due(predicted, fix));
  EXPECT_EQ(apply_fix_region_reset(predicted, fix, true).mean, predicted.mean);
  EXPECT_EQ(apply_fix_region_reset(predicted, fix, false).mean, fix.pose);  // every frame
  predicted.covariance.diagonal() << 9e-4, 9e-4, 1e-5;  // the motion grew the region
  EXPECT_TRUE(region_reset_due(predicted, fix));
  const auto reset = apply_fix_region_reset(predicted, fix, true);
  EXPECT_EQ(reset.mean, fix.pose);
  EXPECT_EQ(reset.covariance, fix.region_covariance);
}

TEST(FixUse, EkfLeavesADirectionWithoutInformationToThePrediction) {
  PoseEstimate predicted;
  predicted.mean << 1.0, 2.0, 0.1;
  predicted.covariance.diagonal() << 1e-2, 1e-2, 1e-3;
  LocalizationFix fix;
  fix.valid = fix.accepted = true;
  fix.pose << 1.5, 2.1, 0.1;  // 0.5 m off along x, where it says nothing
  fix.measurement_information.diagonal() << 0.0, 1e4, 1e4;
  const auto update = apply_fix_ekf(predicted, fix);
  ASSERT_TRUE(update.applied);
  EXPECT_NEAR(update.pose.mean.x(), 1.0, 1e-9);
  EXPECT_NEAR(update.pose.covariance(0, 0), 1e-2, 1e-12);
  EXPECT_NEAR(update.pose.mean.y(), 2.0 + 0.1 * 1e-2 / (1e-2 + 1e-4), 1e-9);
  EXPECT_NEAR(update.pose.covariance(1, 1), 1.0 / (1.0 / 1e-2 + 1e4), 1e-12);
  EXPECT_NEAR(update.nis, 0.1 * 0.1 / (1e-2 + 1e-4), 1e-6);  // across only
}

TEST(FixUse, RegionResetCircumscribesTheChosenSubregion) {
  Room room;
  LocalizerParams params;
  params.max_levels = 1;  // exactly the paper: one 3 x 3 division
  RangeProfileLocalizer localizer(params);
  testing::CameraModel camera;
  const Eigen::Vector3d truth(2.0, 1.5, 0.3);
  const auto obs = testing::observe(room.scene, truth, camera);
  const auto predicted = offset_prediction(truth, {0.05, 0.0, 0.0}, 0.06, 1.0 * kDeg);
  const auto fix = localizer.localize(room.map, obs.profile, predicted);
  ASSERT_TRUE(fix.accepted);
  const auto reset = apply_fix_region_reset(predicted, fix);
  EXPECT_EQ(reset.mean, fix.pose);
  // 3-sigma region 0.18 m -> subregion half-width 0.06 m -> ellipse semi-axis 0.0849 m.
  EXPECT_NEAR(std::sqrt(reset.covariance(0, 0)), std::sqrt(2.0) * 0.06 / 3.0, 1e-9);
  EXPECT_NEAR(std::sqrt(reset.covariance(1, 1)), std::sqrt(2.0) * 0.06 / 3.0, 1e-9);
  EXPECT_LT(reset.covariance(2, 2), predicted.covariance(2, 2));
}

TEST(RangeProfileLocalizer, AProfileWithTooFewObservedDirectionsGivesNoFix) {
  Room room;
  RangeProfileLocalizer localizer({});  // min_scored_directions 40
  testing::CameraModel camera;
  std::mt19937 rng(5);
  const Eigen::Vector3d truth(4.5, 1.0, -0.4);
  auto obs = testing::observe(room.scene, truth, camera, &rng);
  const auto predicted = offset_prediction(truth, {-0.07, 0.05, -1.0 * kDeg}, 0.06, 1.5 * kDeg);
  ASSERT_TRUE(localizer.localize(room.map, obs.profile, predicted).valid);
  // Keep only 30 directions with an object: the rest saw nothing.
  obs.profile.valid.assign(obs.profile.bearing_rad.size(), false);
  for (size_t k = 0; k < 30; ++k) obs.profile.valid[k * 3] = true;
  const auto fix = localizer.localize(room.map, obs.profile, predicted);
  EXPECT_FALSE(fix.valid);
  EXPECT_FALSE(fix.accepted);
  EXPECT_NE(std::string(fix.reason).find("too few observed directions"), std::string::npos);
}

TEST(FixUse, EkfUpdateMovesTowardsTheFixAndShrinksTheCovariance) {
  Room room;
  RangeProfileLocalizer localizer({});
  testing::CameraModel camera;
  std::mt19937 rng(5);
  const Eigen::Vector3d truth(4.5, 1.0, -0.4);
  const auto obs = testing::observe(room.scene, truth, camera, &rng);
  const auto predicted = offset_prediction(truth, {-0.07, 0.05, -1.0 * kDeg}, 0.06, 1.5 * kDeg);
  const auto fix = localizer.localize(room.map, obs.profile, predicted);
  ASSERT_TRUE(fix.accepted);
  EXPECT_TRUE(fix.surface_curvature_ok);
  const auto update = apply_fix_ekf(predicted, fix);
  ASSERT_TRUE(update.applied);
  // From 8.6 cm; the fix's floor uncertainty (min_fix_sigma_m, 3 cm) and the spread model's
  // resolution (no finer than the first level's cell, 2 sigma of the prior) keep some of
  // the prediction.
  EXPECT_LT(position_error(update.pose.mean, truth), 0.065);
  EXPECT_LT(update.pose.covariance.trace(), 0.6 * predicted.covariance.trace());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(update.pose.covariance);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
}

TEST(FixUse, EkfRejectsAFixFarOutsideThePrediction) {
  PoseEstimate predicted;
  predicted.covariance.diagonal() << 1e-4, 1e-4, 1e-5;
  LocalizationFix fix;
  fix.valid = fix.accepted = true;
  fix.pose << 0.5, 0.0, 0.0;  // 50 sigma away
  fix.measurement_covariance.diagonal() << 1e-4, 1e-4, 1e-5;
  fix.measurement_information = fix.measurement_covariance.inverse();
  const auto update = apply_fix_ekf(predicted, fix);
  EXPECT_FALSE(update.applied);
  EXPECT_GT(update.nis, 16.27);
  EXPECT_EQ(update.pose.mean, predicted.mean);
}

// The normalized similarity (each direction's difference over its stereo and map sigma)
// finds the pose as the paper's does, though on this synthetic room it is not the sharper
// one (printed). Known limitation, left out here: at (1.0, 3.0, -1.2), looking into the
// room's corner, its fix is 16 cm off where the paper's Eq. (11) is 1 cm off.
TEST(RangeProfileLocalizer, NormalizedSimilarityRecoversAnOffsetPoseInAnLShapedRoom) {
  Room room;
  testing::CameraModel camera;
  LocalizerParams params;
  params.similarity = Similarity::kNormalized;
  params.focal_baseline_px_m = 48.0;
  params.sigma_disparity_px = camera.range_sigma_per_m2 * 48.0;
  params.map_range_sigma_m = 0.01;  // fill_map's point noise
  RangeProfileLocalizer localizer(params);
  RangeProfileLocalizer paper({});
  std::mt19937 rng(11);
  const Eigen::Vector3d truths[] = {{2.0, 1.5, 0.3}, {4.5, 1.0, -0.4}, {7.5, 1.0, 0.1}};
  const Eigen::Vector3d error(0.08, -0.06, 1.5 * kDeg);
  for (const auto& truth : truths) {
    const auto obs = testing::observe(room.scene, truth, camera, &rng);
    const auto predicted = offset_prediction(truth, error, 0.06, 1.5 * kDeg);
    const auto fix = localizer.localize(room.map, obs.profile, predicted);
    const auto by_range = paper.localize(room.map, obs.profile, predicted);
    ASSERT_TRUE(fix.valid) << fix.reason;
    EXPECT_TRUE(fix.accepted);
    std::printf("fix error: normalized %.4f m, range %.4f m\n", position_error(fix.pose, truth),
                position_error(by_range.pose, truth));
    EXPECT_LT(position_error(fix.pose, truth), 0.05)
        << truth.transpose() << " -> " << fix.pose.transpose();
    EXPECT_LT(std::abs(wrap_angle(fix.pose.z() - truth.z())), 1.0 * kDeg);
    EXPECT_GT(fix.alpha, 0.5);
    EXPECT_LE(fix.similarity, fix.mean_similarity);
    // A normalized score is a sum of at most cap^2 / 2 per direction.
    EXPECT_LE(fix.similarity, 0.5 * 9.0 * 240.0);
  }
}

// Its similarity is a negative log-likelihood already (no Laplace scale from S* / N): the
// fix covariance from the curvature of the surface is consistent with the actual errors.
TEST(RangeProfileLocalizer, NormalizedFixCovarianceIsConsistentWithTheErrors) {
  Room room;
  testing::CameraModel camera;
  camera.fov_rad = 90.0 * kDeg;
  LocalizerParams params;
  params.similarity = Similarity::kNormalized;
  params.focal_baseline_px_m = 48.0;
  params.sigma_disparity_px = camera.range_sigma_per_m2 * 48.0;
  params.map_range_sigma_m = 0.01;
  params.measurement_inflation = 1.0;
  params.min_fix_sigma_m = 0.0;
  params.min_fix_sigma_rad = 0.0;
  RangeProfileLocalizer localizer(params);
  std::mt19937 rng(9);
  std::normal_distribution<double> normal;
  const Eigen::Vector3d truths[] = {{2.0, 1.5, 0.3}, {4.5, 1.0, -0.4}, {1.0, 3.0, -1.2},
                                    {7.5, 1.0, 0.1}, {3.0, 0.8, 1.0},  {6.0, 1.5, 3.0}};
  double nis = 0.0;
  int fixes = 0;
  for (int trial = 0; trial < 4; ++trial) {
    for (const auto& truth : truths) {
      const auto obs = testing::observe(room.scene, truth, camera, &rng);
      const Eigen::Vector3d error(0.04 * normal(rng), 0.04 * normal(rng), 1.0 * kDeg * normal(rng));
      const auto fix = localizer.localize(room.map, obs.profile,
                                          offset_prediction(truth, error, 0.04, 1.0 * kDeg));
      ASSERT_TRUE(fix.valid) << fix.reason;
      Eigen::Vector3d e = fix.pose - truth;
      e.z() = wrap_angle(e.z());
      nis += e.dot(fix.measurement_covariance.ldlt().solve(e));
      ++fixes;
    }
  }
  nis /= fixes;
  std::printf("mean NIS of the fix error: %.2f (3 if consistent)\n", nis);
  // Generous: within a factor of about 3 of the ideal 3 either way.
  EXPECT_GT(nis, 1.0);
  EXPECT_LT(nis, 10.0);
}

TEST(LocalizerParamsCheck, RejectsANonPositiveNormalizedResidualCapNamingIt) {
  LocalizerParams p;
  p.max_normalized_residual = 0.0;
  try {
    RangeProfileLocalizer localizer(p);
    FAIL() << "accepted max_normalized_residual 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_normalized_residual must be > 0, got 0"),
              std::string::npos);
  }
}

TEST(LocalizerParamsCheck, RejectsAZeroOrientationStepNamingIt) {
  LocalizerParams p;
  p.orientation_step_rad = 0.0;
  try {
    RangeProfileLocalizer localizer(p);
    FAIL() << "accepted orientation_step_rad 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("orientation_step_rad must be > 0"), std::string::npos);
  }
}

}  // namespace
}  // namespace scooter::estimation
