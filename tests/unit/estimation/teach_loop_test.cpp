// The teach loop end to end on a synthetic L-shaped room: biased, noisy odometry through
// the motion model, range-profile localization against the map being built, map
// integration at the corrected pose. Localization must keep the pose far better than
// dead reckoning (issue 6), with either use of the fix.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "estimation/motion_model.hpp"
#include "estimation/object_map.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/viewpoint_history.hpp"
#include "tests/unit/estimation/synthetic_scene.hpp"

namespace scooter::estimation {
namespace {

enum class Use { kOdometryOnly, kRegionReset, kEkf };

struct TeachResult {
  double loc_error_mean_m = 0, loc_error_max_m = 0, final_error_m = 0, map_error_mean_m = 0;
  std::size_t map_points = 0, viewpoints = 0;
  int ekf_rejected = 0;  // fixes the EKF gate refused
};

TeachResult teach(Use use, unsigned seed) {
  const auto scene = testing::l_shaped_room();
  testing::CameraModel camera;
  MotionParams mp;
  mp.wheelbase_m = 0.9;
  mp.travel_variance_per_m = 1e-3;
  mp.steering_stddev_rad = 0.01;
  const MotionModel model(mp);
  ObjectMap map(MapParams{});
  ViewpointHistory history({});
  RangeProfileLocalizer localizer({});
  int rejected = 0;
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);

  MotionState truth(1.0, 1.0, 0.0, 0.0);
  RobotState estimate;
  estimate.mean = truth;
  estimate.covariance.diagonal() << 1e-6, 1e-6, 1e-6, 1e-6;
  TeachResult result;
  const int steps = 150;
  for (int i = 0; i <= steps; ++i) {
    if (i > 0) {
      // The person weaves gently down the hall and into the corridor.
      const double steer = 0.06 * std::sin(0.05 * i);
      const MotionInput true_u(0.05, steer, 0.0);
      truth = model.propagate(truth, true_u);
      // Odometry reads 3 % long and the steering sensor 0.5 deg off, plus noise.
      const MotionInput measured(0.05 * 1.03 + 0.001 * normal(rng),
                                 steer + 0.0087 + 0.005 * normal(rng), 0.0);
      estimate = model.predict(estimate, measured);
    }
    const auto obs = testing::observe(scene, truth.head<3>(), camera, &rng);
    PoseEstimate pose = estimate.pose();
    if (use != Use::kOdometryOnly && map.size() > 0) {
      const auto fix = localizer.localize(map, obs.profile, pose);
      if (use == Use::kEkf) {
        const auto update = apply_fix_ekf(pose, fix);
        if (!update.applied) ++rejected;
        pose = update.pose;
      }
      if (use == Use::kRegionReset) pose = apply_fix_region_reset(pose, fix);
      estimate.set_pose(pose);
    }
    if (use != Use::kOdometryOnly) {
      map.integrate(obs, pose);
      history.add(i, pose, 0.0, map.last_seen());
    }
    const double error = (pose.mean.head<2>() - truth.head<2>()).norm();
    result.loc_error_mean_m += error / (steps + 1);
    result.loc_error_max_m = std::max(result.loc_error_max_m, error);
    result.final_error_m = error;
  }
  double sum = 0.0;
  map.for_each(
      [&](PointId, const MapPoint& m) { sum += testing::distance_to_walls(scene, m.position); });
  result.map_points = map.size();
  result.map_error_mean_m = map.size() > 0 ? sum / static_cast<double>(map.size()) : 0.0;
  result.viewpoints = history.size();
  result.ekf_rejected = rejected;
  return result;
}

void print(const char* name, const TeachResult& r) {
  std::printf(
      "%-14s loc mean %.4f max %.4f final %.4f | map %zu points, mean error %.4f | "
      "ekf gate refused %d\n",
      name, r.loc_error_mean_m, r.loc_error_max_m, r.final_error_m, r.map_points,
      r.map_error_mean_m, r.ekf_rejected);
}

TEST(TeachLoop, LocalizationKeepsThePoseFarBetterThanDeadReckoning) {
  for (unsigned seed : {1u, 2u}) {
    const TeachResult odometry = teach(Use::kOdometryOnly, seed);
    const TeachResult ekf = teach(Use::kEkf, seed);
    const TeachResult reset = teach(Use::kRegionReset, seed);
    std::printf("seed %u\n", seed);
    print("odometry only", odometry);
    print("ekf", ekf);
    print("region reset", reset);
    ASSERT_GT(odometry.final_error_m, 0.2) << "the odometry fault is too mild to test anything";
    // Looser than the simulator bars (mean 0.03, max 0.10): this loop has a
    // deliberately biased odometry and no tuning; it checks the pieces work together.
    EXPECT_LT(reset.loc_error_mean_m, 0.07);
    EXPECT_LT(reset.loc_error_max_m, 0.15);
    EXPECT_LT(3.0 * reset.final_error_m, odometry.final_error_m);
    EXPECT_LT(reset.map_error_mean_m, 0.08);
    // The odometry here is biased (3 % long, steering 0.5 deg off), which the motion model's
    // white noise does not describe: the EKF trusts its prediction too much and lags behind
    // the fixes, so it gains less than the region reset (docs/results.md). Since each fix's
    // information is now bounded by the first search level's cell (the spread model), it
    // lags more than with the curvature fit: about 0.55x odometry, mean and final.
    EXPECT_LT(ekf.loc_error_mean_m, 0.7 * odometry.loc_error_mean_m);
    EXPECT_LT(ekf.final_error_m, 0.7 * odometry.final_error_m);
    EXPECT_LT(ekf.map_error_mean_m, 0.14);
    for (const TeachResult* r : {&ekf, &reset}) EXPECT_EQ(r->viewpoints, 151u);
  }
}

}  // namespace
}  // namespace scooter::estimation
