// The moves of an exploration primitive (a straight move, a K-turn) and the driver that
// drives them from odometry, against a kinematic front-wheel steered tricycle with a
// rate-limited steering actuator and a speed lag.
#include "planning/exploration_moves.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace scooter::planning {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kL = 1.0;
constexpr double kMaxSteer = 40.0 * kDeg;

ExplorationAction rotation(double rad) {
  ExplorationAction a;
  a.kind = ExplorationAction::Kind::kRotate;
  a.rotate_rad = rad;
  return a;
}

ExplorationAction translation(double m) {
  ExplorationAction a;
  a.kind = ExplorationAction::Kind::kTranslate;
  a.translate_m = m;
  return a;
}

TEST(ActionMoves, TranslationIsOneStraightMove) {
  ExplorationMoves m;
  ASSERT_TRUE(action_moves(translation(-0.2), kL, kMaxSteer, 0.3, m));
  ASSERT_EQ(m.count, 1);
  EXPECT_DOUBLE_EQ(m.moves[0].travel_m, -0.2);
  EXPECT_DOUBLE_EQ(m.moves[0].steer_rad, 0.0);
}

TEST(ActionMoves, KTurnAlternatesDirectionAndLockAndSumsToTheRotation) {
  for (const double rot : {90.0 * kDeg, -135.0 * kDeg, 3.0 * kDeg}) {
    ExplorationMoves m;
    ASSERT_TRUE(action_moves(rotation(rot), kL, kMaxSteer, 0.3, m));
    double turned = 0.0;
    for (int i = 0; i < m.count; ++i) {
      const ExplorationMove& mv = m.moves[i];
      EXPECT_EQ(mv.travel_m > 0.0, i % 2 == 0) << "move " << i;  // forward first, alternating
      EXPECT_LE(std::abs(mv.travel_m), 0.3 + 1e-12);
      EXPECT_DOUBLE_EQ(std::abs(mv.steer_rad), kMaxSteer);
      turned += mv.travel_m * std::sin(mv.steer_rad) / kL;  // each turns the body the same way
    }
    EXPECT_NEAR(turned, rot, 1e-9);
  }
}

TEST(ActionMoves, RefusesARotationThatNeedsTooManyArcs) {
  ExplorationMoves m;
  EXPECT_FALSE(action_moves(rotation(M_PI), kL, kMaxSteer, 0.01, m));
  EXPECT_EQ(m.count, 0);
  EXPECT_FALSE(action_moves(rotation(1.0), kL, kMaxSteer, 0.0, m));
}

TEST(ActionNoise, AddsTheActionsVarianceAlongItsMotion) {
  estimation::PoseEstimate p;
  p.mean = Eigen::Vector3d(0.0, 0.0, 0.0);
  p.covariance.setZero();
  const estimation::PoseEstimate t = add_action_noise(p, translation(0.5), 0.01, 0.02, kL);
  EXPECT_NEAR(t.covariance(0, 0), std::pow(0.005, 2), 1e-15);
  EXPECT_NEAR(t.covariance(1, 1), 0.0, 1e-15);
  const estimation::PoseEstimate r = add_action_noise(p, rotation(1.0), 0.01, 0.02, kL);
  EXPECT_NEAR(r.covariance(2, 2), std::pow(0.02, 2), 1e-15);
  EXPECT_NEAR(r.covariance(1, 1), std::pow(0.02 * kL, 2), 1e-15);  // the wheel swings about
  EXPECT_NEAR(r.covariance(0, 0), 0.0, 1e-15);                     // the rear axle
}

// A front-wheel steered tricycle (pose at the front wheel), steering rate-limited, speed with
// a first-order lag.
struct Tricycle {
  Pose2 pose;
  double steer = 0.0, speed = 0.0;
  double travel = 0.0;  // since the last step
  void step(const MoveDriverOutput& cmd, double dt) {
    const double rate = 60.0 * kDeg * dt;
    steer += std::clamp(cmd.steer_rad - steer, -rate, rate);
    const double target = cmd.brake ? 0.0 : cmd.speed_m_s;
    speed += (target - speed) * std::min(1.0, dt / 0.2);
    if (cmd.brake && std::abs(speed) < 0.02) speed = 0.0;
    const double ds = speed * dt;
    const double th = pose.heading;
    pose.x += ds * std::cos(th + steer);
    pose.y += ds * std::sin(th + steer);
    pose.heading += ds * std::sin(steer) / kL;
    travel = ds;
  }
};

// Drives the moves to their end; returns the number of steps (-1: never done).
int drive(MoveDriver& driver, Tricycle& bike, const ExplorationMoves& moves, double dt,
          double* max_steer_while_moving = nullptr) {
  driver.start(moves, bike.pose);
  MoveDriverOutput out;
  for (int i = 0; i < 20000; ++i) {
    MoveDriverInput in;
    in.travel_m = bike.travel;
    in.speed_m_s = bike.travel / dt;
    in.steer_rad = bike.steer;
    in.pose = bike.pose;
    in.dt_s = dt;
    out = driver.step(in);
    if (out.done) return i;
    EXPECT_FALSE(out.failed);
    if (out.failed) return -1;
    if (max_steer_while_moving != nullptr && std::abs(bike.speed) > 0.02 && moves.count > 0) {
      const double want = moves.moves[out.move].steer_rad;
      *max_steer_while_moving = std::max(*max_steer_while_moving, std::abs(bike.steer - want));
    }
    bike.step(out, dt);
  }
  return -1;
}

TEST(MoveDriver, DrivesAStraightMoveToItsLengthAndHoldsTheLine) {
  MoveDriver driver{MoveDriverParams{}};
  Tricycle bike;
  bike.steer = 5.0 * kDeg;  // the wheel was left turned: straightened before driving
  ExplorationMoves m;
  ASSERT_TRUE(action_moves(translation(0.6), kL, kMaxSteer, 0.3, m));
  ASSERT_GE(drive(driver, bike, m, 0.05), 0);
  EXPECT_NEAR(bike.pose.x, 0.6, 0.03);
  EXPECT_NEAR(bike.pose.y, 0.0, 0.02);
  EXPECT_NEAR(bike.pose.heading, 0.0, 2.0 * kDeg);
  EXPECT_EQ(bike.speed, 0.0);
}

TEST(MoveDriver, ReversesAStraightMove) {
  MoveDriver driver{MoveDriverParams{}};
  Tricycle bike;
  ExplorationMoves m;
  ASSERT_TRUE(action_moves(translation(-0.3), kL, kMaxSteer, 0.3, m));
  ASSERT_GE(drive(driver, bike, m, 0.05), 0);
  EXPECT_NEAR(bike.pose.x, -0.3, 0.03);
}

// The moves driven exactly (steering at its angle, the travel to the millimetre).
Pose2 ideal(const ExplorationMoves& moves) {
  Pose2 p;
  for (int i = 0; i < moves.count; ++i) {
    const ExplorationMove& m = moves.moves[i];
    const int n = static_cast<int>(std::ceil(std::abs(m.travel_m) / 1e-3));
    const double ds = m.travel_m / n;
    for (int k = 0; k < n; ++k) {
      p.x += ds * std::cos(p.heading + m.steer_rad);
      p.y += ds * std::sin(p.heading + m.steer_rad);
      p.heading += ds * std::sin(m.steer_rad) / kL;
    }
  }
  return p;
}

TEST(MoveDriver, KTurnRotatesAsPlannedWithTheLockSetAtStandstill) {
  MoveDriver driver{MoveDriverParams{}};
  Tricycle bike;
  ExplorationMoves m;
  const double rot = 90.0 * kDeg;
  ASSERT_TRUE(action_moves(rotation(rot), kL, kMaxSteer, 0.3, m));
  double steer_error = 0.0;
  ASSERT_GE(drive(driver, bike, m, 0.05, &steer_error), 0);
  EXPECT_LT(steer_error, 3.0 * kDeg);  // the wheel turns only once the lock is set
  // The braking overshoot of each arc is taken off the next: the rotation adds up.
  EXPECT_NEAR(bike.pose.heading, rot, 3.0 * kDeg);
  // And the rear axle ends about where the exact K-turn leaves it (near where it started).
  const Pose2 want = ideal(m);
  const Eigen::Vector2d pivot0 = pivot_of(Eigen::Vector3d::Zero(), kL);
  const Eigen::Vector2d pivot_want = pivot_of(Eigen::Vector3d(want.x, want.y, want.heading), kL);
  const Eigen::Vector2d pivot =
      pivot_of(Eigen::Vector3d(bike.pose.x, bike.pose.y, bike.pose.heading), kL);
  EXPECT_LT((pivot - pivot_want).norm(), 0.08);
  EXPECT_LT((pivot_want - pivot0).norm(), 0.3);
}

TEST(MoveDriver, FailsWhenTheSteeringDoesNotFollow) {
  MoveDriverParams p;
  p.steer_timeout_s = 0.5;
  MoveDriver driver(p);
  ExplorationMoves m;
  ASSERT_TRUE(action_moves(rotation(0.5), kL, kMaxSteer, 0.3, m));
  driver.start(m, Pose2{});
  MoveDriverOutput out;
  MoveDriverInput in;  // the steering stays at 0
  for (int i = 0; i < 20 && !out.failed; ++i) out = driver.step(in);
  EXPECT_TRUE(out.failed);
  EXPECT_TRUE(out.brake);
  EXPECT_FALSE(driver.active());
}

}  // namespace
}  // namespace scooter::planning
