// The view-change gate (estimation/view_change_gate.hpp) and what it does to the EKF: fixes
// from an unchanged view are held back, so standing still neither collapses the covariance
// nor pulls the estimate to one view's bias.
#include "estimation/view_change_gate.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "estimation/range_profile_localizer.hpp"

namespace scooter::estimation {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

ViewChangeParams params(double travel_m, double pan_deg, double heading_deg) {
  ViewChangeParams p;
  p.min_travel_m = travel_m;
  p.min_pan_rad = pan_deg * kDeg;
  p.min_heading_rad = heading_deg * kDeg;
  return p;
}

TEST(ViewChangeGate, TheFirstFixIsDue) {
  const ViewChangeGate gate(params(0.05, 5.0, 5.0));
  EXPECT_TRUE(gate.due(0.0, 0.0));
}

TEST(ViewChangeGate, HoldsBackFixesFromAnUnchangedView) {
  ViewChangeGate gate(params(0.05, 5.0, 5.0));
  gate.fused(0.1, 1.0);
  for (int i = 0; i < 600; ++i) {  // 30 s at 20 Hz, standing
    gate.advance(0.0);
    EXPECT_FALSE(gate.due(0.1 + 0.5 * kDeg, 1.0 - 0.5 * kDeg)) << i;
  }
}

TEST(ViewChangeGate, AFixIsDueAfterEnoughTravelEitherWay) {
  ViewChangeGate gate(params(0.05, 5.0, 5.0));
  gate.fused(0.0, 0.0);
  gate.advance(0.03);
  EXPECT_FALSE(gate.due(0.0, 0.0));
  gate.advance(-0.03);  // reversing changes the view as much as driving on
  EXPECT_TRUE(gate.due(0.0, 0.0));
  EXPECT_NEAR(gate.travel_since_fused_m(), 0.06, 1e-12);
  gate.fused(0.0, 0.0);
  EXPECT_FALSE(gate.due(0.0, 0.0));
  EXPECT_EQ(gate.travel_since_fused_m(), 0.0);
}

TEST(ViewChangeGate, AFixIsDueAfterAPanOrHeadingChange) {
  ViewChangeGate gate(params(0.05, 5.0, 3.0));
  gate.fused(0.0, 3.1);
  EXPECT_FALSE(gate.due(4.9 * kDeg, 3.1));
  EXPECT_TRUE(gate.due(-5.1 * kDeg, 3.1));
  EXPECT_FALSE(gate.due(0.0, 3.1 + 2.9 * kDeg));
  // Across +-pi: the heading change is the short way round.
  EXPECT_TRUE(gate.due(0.0, 3.1 + 3.1 * kDeg));
  EXPECT_FALSE(gate.due(0.0, 3.1 + 2.0 * kDeg - 2.0 * std::numbers::pi));
}

TEST(ViewChangeGate, AResetMakesTheNextFixDue) {
  ViewChangeGate gate(params(0.05, 5.0, 5.0));
  gate.fused(0.0, 0.0);
  EXPECT_FALSE(gate.due(0.0, 0.0));
  gate.reset();
  EXPECT_TRUE(gate.due(0.0, 0.0));
}

TEST(ViewChangeGate, AllZeroThresholdsFuseEveryFix) {
  ViewChangeGate gate(params(0.0, 0.0, 0.0));
  gate.fused(0.0, 0.0);
  EXPECT_TRUE(gate.due(0.0, 0.0));
}

TEST(ViewChangeGate, RefusesNegativeOrNonFiniteThresholds) {
  EXPECT_THROW(ViewChangeGate(params(-0.01, 5.0, 5.0)), std::invalid_argument);
  EXPECT_THROW(ViewChangeGate(params(0.05, std::nan(""), 5.0)), std::invalid_argument);
  EXPECT_THROW(ViewChangeGate(params(0.05, 5.0, INFINITY)), std::invalid_argument);
}

// The EKF at standstill: one view, its fix biased by 4 cm (a single fix's typical error,
// docs/results.md) and a little pixel noise per frame. Fused at every frame, as before the
// gate, the covariance collapses and the estimate walks to the bias; through the gate it
// keeps the first fix's uncertainty and moves once.
struct StandstillRun {
  double drift_m = 0.0;     // of the estimate from where the first fix left it
  double sigma_xy_m = 0.0;  // sqrt(trace) of the position covariance at the end
  double first_sigma_xy_m = 0.0;
  int fused = 0;
};

StandstillRun stand_still(bool gated) {
  PoseEstimate pose;
  pose.mean = Eigen::Vector3d(1.0, 2.0, 0.3);
  pose.covariance = Eigen::Vector3d(0.05 * 0.05, 0.05 * 0.05, 0.02 * 0.02).asDiagonal();
  LocalizationFix fix;
  fix.valid = fix.accepted = true;
  const Eigen::Matrix3d r = Eigen::Vector3d(0.06 * 0.06, 0.06 * 0.06, 0.01 * 0.01).asDiagonal();
  fix.measurement_covariance = r;
  fix.measurement_information = r.inverse();
  ViewChangeGate gate(params(0.05, 5.0, 5.0));
  StandstillRun run;
  Eigen::Vector2d after_first = Eigen::Vector2d::Zero();
  for (int i = 0; i < 600; ++i) {  // 30 s at 20 Hz
    gate.advance(0.0);
    // The view's bias plus a small deterministic per-frame wobble (pixel noise).
    const double wobble = 0.003 * std::sin(0.7 * i);
    fix.pose = Eigen::Vector3d(1.04 + wobble, 2.0 - wobble, 0.3);
    if (gated && !gate.due(0.0, pose.mean(2))) {
      gate.held_back();
      continue;
    }
    const EkfUpdate u = apply_fix_ekf(pose, fix);
    if (!u.applied) continue;
    pose = u.pose;
    gate.fused(0.0, pose.mean(2));
    ++run.fused;
    if (run.fused == 1) {
      after_first = pose.mean.head<2>();
      run.first_sigma_xy_m = std::sqrt(pose.covariance(0, 0) + pose.covariance(1, 1));
    }
  }
  run.drift_m = (pose.mean.head<2>() - after_first).norm();
  run.sigma_xy_m = std::sqrt(pose.covariance(0, 0) + pose.covariance(1, 1));
  return run;
}

TEST(ViewChangeGate, StandingStillTheEkfNeitherCollapsesNorDrifts) {
  const StandstillRun ungated = stand_still(false);
  const StandstillRun gated = stand_still(true);
  // Without the gate (the defect): 600 fusions of one view.
  EXPECT_EQ(ungated.fused, 600);
  EXPECT_LT(ungated.sigma_xy_m, 0.2 * ungated.first_sigma_xy_m);
  EXPECT_GT(ungated.drift_m, 0.01);
  // With it: the first fix only; its uncertainty stays, the estimate stays.
  EXPECT_EQ(gated.fused, 1);
  EXPECT_NEAR(gated.sigma_xy_m, gated.first_sigma_xy_m, 1e-12);
  EXPECT_LT(gated.drift_m, 1e-12);
}

}  // namespace
}  // namespace scooter::estimation
