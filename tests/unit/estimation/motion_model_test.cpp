// Behaviour of the motion model (Moon et al. Eq. 1-3) and the odometry counter decoder.
#include "estimation/motion_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "estimation/odometry_decoder.hpp"

namespace scooter::estimation {
namespace {

constexpr double kPi = std::numbers::pi;

MotionParams test_params() {
  MotionParams p;
  p.wheelbase_m = 0.9;
  p.travel_variance_per_m = 4e-4;
  p.steering_stddev_rad = 0.01;
  p.pan_stddev_rad = 0.004;
  return p;
}

TEST(MotionModel, DrivesStraightAlongTheHeadingWithZeroSteering) {
  const MotionModel model(test_params());
  const MotionState next = model.propagate(MotionState(1.0, 2.0, kPi / 4, 0.0), {0.5, 0.0, 0.3});
  EXPECT_NEAR(next(0), 1.0 + 0.5 * std::cos(kPi / 4), 1e-12);
  EXPECT_NEAR(next(1), 2.0 + 0.5 * std::sin(kPi / 4), 1e-12);
  EXPECT_NEAR(next(2), kPi / 4, 1e-12);
  EXPECT_NEAR(next(3), 0.3, 1e-12);
}

// Many small steps of the same arc must land where one large step does: the closed
// form is exact, an Euler step would drift.
TEST(MotionModel, OneLargeStepEqualsManySmallStepsOnAnArc) {
  const MotionModel model(test_params());
  const double lambda = 0.4;
  MotionState fine(0.0, 0.0, 0.2, 0.0);
  for (int i = 0; i < 1000; ++i) fine = model.propagate(fine, {0.002, lambda, 0.0});
  const MotionState coarse = model.propagate(MotionState(0.0, 0.0, 0.2, 0.0), {2.0, lambda, 0.0});
  EXPECT_NEAR((fine.head<2>() - coarse.head<2>()).norm(), 0.0, 1e-9);
  EXPECT_NEAR(wrap_angle(fine(2) - coarse(2)), 0.0, 1e-9);
  EXPECT_NEAR(coarse(2), 0.2 + 2.0 * std::sin(lambda) / 0.9, 1e-12);
}

// The front wheel turns about the instantaneous centre on the rear axle line: radius
// L / sin(lambda). After a full half-turn of the body it is 2R from where it started.
TEST(MotionModel, FrontWheelFollowsACircleOfRadiusLOverSinLambda) {
  const MotionModel model(test_params());
  const double lambda = 0.6;
  const double radius = 0.9 / std::sin(lambda);
  const MotionState next = model.propagate(MotionState::Zero(), {kPi * radius, lambda, 0.0});
  EXPECT_NEAR(next.head<2>().norm(), 2.0 * radius, 1e-9);
  EXPECT_NEAR(std::abs(next(2)), kPi, 1e-9);
}

void expect_jacobians_match_numerical(const MotionModel& model, const MotionState& x,
                                      const MotionInput& u) {
  const double h = 1e-6;
  const StateJacobian fx = model.state_jacobian(x, u);
  const InputJacobian fu = model.input_jacobian(x, u);
  for (int j = 0; j < 4; ++j) {
    MotionState diff = model.propagate(x + MotionState::Unit(j) * h, u) -
                       model.propagate(x - MotionState::Unit(j) * h, u);
    diff(2) = wrap_angle(diff(2));
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(fx(i, j), diff(i) / (2 * h), 1e-6) << i << "," << j;
  }
  for (int j = 0; j < 3; ++j) {
    MotionState diff = model.propagate(x, u + MotionInput::Unit(j) * h) -
                       model.propagate(x, u - MotionInput::Unit(j) * h);
    diff(2) = wrap_angle(diff(2));
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(fu(i, j), diff(i) / (2 * h), 1e-6) << i << "," << j;
  }
}

TEST(MotionModel, JacobiansMatchNumericalDifferentiation) {
  const MotionModel model(test_params());
  expect_jacobians_match_numerical(model, {1.0, -2.0, 0.7, 0.1}, {0.3, 0.25, -0.2});
  expect_jacobians_match_numerical(model, {0.0, 0.0, -2.9, 0.0}, {-0.2, -0.5, 0.4});
  expect_jacobians_match_numerical(model, {3.0, 1.0, 0.0, 0.0}, {0.4, 0.0, 0.0});   // straight
  expect_jacobians_match_numerical(model, {3.0, 1.0, 1.0, 0.0}, {1e-7, 0.3, 0.0});  // tiny step
  expect_jacobians_match_numerical(model, {3.0, 1.0, 1.0, 0.0}, {2.5, 1.2, 0.0});   // sharp
}

TEST(MotionModel, TravelVarianceGrowsInProportionToDistance) {
  const MotionModel model(test_params());
  EXPECT_NEAR(model.input_covariance({0.5, 0.0, 0.0})(0, 0), 2e-4, 1e-15);
  EXPECT_NEAR(model.input_covariance({-1.0, 0.0, 0.0})(0, 0), 4e-4, 1e-15);
  EXPECT_NEAR(model.input_covariance({0.0, 0.0, 0.0})(1, 1), 1e-4, 1e-15);
  EXPECT_NEAR(model.input_covariance({0.0, 0.0, 0.0})(2, 2), 1.6e-5, 1e-15);
}

TEST(MotionModel, StandingStillAddsNoPoseUncertainty) {
  const MotionModel model(test_params());
  RobotState state;
  state.covariance.diagonal() << 1e-4, 2e-4, 1e-5, 0.0;
  const RobotState next = model.predict(state, {0.0, 0.3, 0.1});
  EXPECT_NEAR(
      (next.covariance.topLeftCorner<3, 3>() - state.covariance.topLeftCorner<3, 3>()).norm(), 0.0,
      1e-15);
  EXPECT_NEAR(next.covariance(3, 3), 1.6e-5, 1e-15);  // the pan angle is as good as psi
}

TEST(MotionModel, UncertaintyAccumulatesAcrossTrackWhenHeadingIsUncertain) {
  const MotionModel model(test_params());
  RobotState state;
  state.covariance(2, 2) = 1e-4;  // heading sigma 0.01 rad
  for (int i = 0; i < 20; ++i) state = model.predict(state, {0.1, 0.0, 0.0});
  // Heading error times distance: at least 2 m * 0.01 rad = 0.02 m across track (y); the
  // steering noise adds to it. Along track (x) only the travel noise counts.
  EXPECT_GT(std::sqrt(state.covariance(1, 1)), 0.02);
  EXPECT_LT(std::sqrt(state.covariance(1, 1)), 0.03);
  EXPECT_NEAR(state.covariance(0, 0), 20 * 0.1 * 4e-4, 1e-9);
  EXPECT_TRUE((state.covariance - state.covariance.transpose()).norm() < 1e-15);
}

// The predicted heading variance of driving an arc of curvature kappa for d metres with the
// steering scale error on, in steps of `step` metres (white steering noise off).
double heading_variance_on_arc(const MotionModel& model, double lambda, double d, double step) {
  RobotState state;
  const int steps = static_cast<int>(std::lround(d / step));
  for (int i = 0; i < steps; ++i) state = model.predict(state, {step, lambda, 0.0});
  return state.covariance(2, 2);
}

TEST(MotionModel, SteeringScaleErrorGrowsHeadingVarianceWithTheTurnNotTheStepRate) {
  MotionParams p = test_params();
  p.travel_variance_per_m = 0.0;
  p.steering_stddev_rad = 0.0;
  p.steering_scale_stddev = 0.02;
  p.steering_scale_corr_m = 5.0;
  const MotionModel model(p);
  const double lambda = 0.3, d = 10.0;
  const double kappa = std::sin(lambda) / p.wheelbase_m;
  // A random walk with 2 sigma_e^2 l kappa^2 per metre (up to the linearization through
  // lambda: d theta / d lambda = s cos(lambda) / L, the variance was set for lambda^2).
  const double expected = 2.0 * 0.02 * 0.02 * 5.0 * kappa * kappa * d *
                          std::pow(lambda * std::cos(lambda) / std::sin(lambda), 2);
  const double at_100hz = heading_variance_on_arc(model, lambda, d, 0.005);
  const double at_10hz = heading_variance_on_arc(model, lambda, d, 0.05);
  EXPECT_NEAR(at_100hz, expected, 0.02 * expected);
  EXPECT_NEAR(at_10hz, at_100hz, 0.02 * at_100hz);
  // Straight driving is not affected by a scale error.
  EXPECT_NEAR(heading_variance_on_arc(model, 0.0, d, 0.005), 0.0, 1e-15);
  // White steering noise alone: the heading variance shrinks as the odometry rate rises,
  // which is why it cannot stand for a calibration error.
  MotionParams white = test_params();
  white.travel_variance_per_m = 0.0;
  const MotionModel white_model(white);
  EXPECT_LT(heading_variance_on_arc(white_model, lambda, d, 0.005),
            0.2 * heading_variance_on_arc(white_model, lambda, d, 0.05));
}

// Monte Carlo against the simulator's error model (sim/plant.cpp): the steering reading is
// lambda (1 + e), e a Gauss-Markov process over distance. Over a run several correlation
// lengths long the predicted heading variance matches the spread of the true heading error.
TEST(MotionModel, SteeringScaleVarianceMatchesAGaussMarkovScaleError) {
  MotionParams p = test_params();
  p.steering_stddev_rad = 0.0;
  p.steering_scale_stddev = 0.03;
  p.steering_scale_corr_m = 1.0;
  const MotionModel model(p);
  const double lambda = 0.2, d = 20.0, step = 0.02;
  const int steps = static_cast<int>(d / step);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  const double rho = std::exp(-step / p.steering_scale_corr_m);
  const int trials = 600;
  double sum2 = 0.0;
  for (int t = 0; t < trials; ++t) {
    double e = p.steering_scale_stddev * normal(rng);
    MotionState truth = MotionState::Zero(), measured = MotionState::Zero();
    for (int i = 0; i < steps; ++i) {
      e = rho * e + p.steering_scale_stddev * std::sqrt(1.0 - rho * rho) * normal(rng);
      truth = model.propagate(truth, {step, lambda, 0.0});
      measured = model.propagate(measured, {step, lambda * (1.0 + e), 0.0});
    }
    const double error = wrap_angle(measured(2) - truth(2));
    sum2 += error * error;
  }
  const double observed = sum2 / trials;
  const double predicted = heading_variance_on_arc(model, lambda, d, step);
  EXPECT_GT(observed, 0.75 * predicted);
  EXPECT_LT(observed, 1.25 * predicted);
}

TEST(MotionModel, RejectsABadSteeringScaleErrorNamingIt) {
  MotionParams p = test_params();
  p.steering_scale_stddev = -0.01;
  try {
    MotionModel model(p);
    FAIL() << "accepted steering_scale_stddev -0.01";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("steering_scale_stddev must be >= 0"), std::string::npos);
  }
  p = test_params();
  p.steering_scale_corr_m = 0.0;
  try {
    MotionModel model(p);
    FAIL() << "accepted steering_scale_corr_m 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("steering_scale_corr_m must be > 0"), std::string::npos);
  }
}

TEST(MotionModel, RejectsANonPositiveWheelbaseNamingIt) {
  MotionParams p = test_params();
  p.wheelbase_m = 0.0;
  try {
    MotionModel model(p);
    FAIL() << "accepted wheelbase 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("wheelbase_m must be > 0"), std::string::npos);
  }
  p = test_params();
  p.steering_stddev_rad = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(MotionModel{p}, std::invalid_argument);
}

TEST(OdometryDecoder, FirstCounterIsTheReferenceThenTravelIsTheDifference) {
  OdometryDecoder decoder({});
  EXPECT_EQ(decoder.decode(1000).status, OdometryDecoder::Status::kFirst);
  const auto step = decoder.decode(3500);
  EXPECT_EQ(step.status, OdometryDecoder::Status::kOk);
  EXPECT_NEAR(step.travel_m, 0.25, 1e-12);
  EXPECT_NEAR(decoder.decode(3000).travel_m, -0.05, 1e-12);  // reversing
}

TEST(OdometryDecoder, HandlesTheInt32WrapInBothDirections) {
  OdometryDecoder decoder({});
  decoder.decode(std::numeric_limits<int32_t>::max() - 99);
  auto step = decoder.decode(std::numeric_limits<int32_t>::min() + 100);
  EXPECT_EQ(step.status, OdometryDecoder::Status::kOk);
  EXPECT_NEAR(step.travel_m, 200 * 1e-4, 1e-12);
  step = decoder.decode(std::numeric_limits<int32_t>::max() - 49);
  EXPECT_EQ(step.status, OdometryDecoder::Status::kOk);
  EXPECT_NEAR(step.travel_m, -150 * 1e-4, 1e-12);
}

TEST(OdometryDecoder, RejectsAnImpossibleJumpAndKeepsTheReference) {
  OdometryParams params;
  params.max_step_m = 0.1;  // 1000 ticks
  OdometryDecoder decoder(params);
  decoder.decode(0);
  const auto jump = decoder.decode(50'000);  // 5 m in one cycle
  EXPECT_EQ(jump.status, OdometryDecoder::Status::kRejectedJump);
  EXPECT_EQ(jump.travel_m, 0.0);
  EXPECT_EQ(decoder.rejected_jumps(), 1u);
  // A glitch: the next good value is measured against the last good reference.
  const auto next = decoder.decode(800);
  EXPECT_EQ(next.status, OdometryDecoder::Status::kOk);
  EXPECT_NEAR(next.travel_m, 0.08, 1e-12);
  EXPECT_EQ(decoder.decode(-5000).status, OdometryDecoder::Status::kRejectedJump);
  decoder.reset();
  EXPECT_EQ(decoder.decode(-5000).status, OdometryDecoder::Status::kFirst);
  EXPECT_EQ(decoder.rejected_jumps(), 2u);
}

TEST(OdometryDecoder, RejectsANonPositiveMaximumStepNamingIt) {
  OdometryParams params;
  params.max_step_m = -1.0;
  try {
    OdometryDecoder decoder(params);
    FAIL() << "accepted max_step_m -1";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_step_m"), std::string::npos);
  }
}

}  // namespace
}  // namespace scooter::estimation
