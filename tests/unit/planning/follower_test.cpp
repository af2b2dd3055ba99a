// The Stanley follower in closed loop with an exact tricycle (front wheel reference,
// steering rate limit and lag), on a line-arc-line path.
#include "planning/follower.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "estimation/motion_model.hpp"
#include "planning/planner.hpp"

namespace scooter::planning {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// The scooter as the simulator has it: steering and speed actuators with rate limits and a
// first-order steering lag; motion by estimation::MotionModel::propagate (exact tricycle).
struct Tricycle {
  estimation::MotionModel model{estimation::MotionParams{}};
  estimation::MotionState x = estimation::MotionState::Zero();
  double speed = 0.0, steer = 0.0, steer_lagged = 0.0;
  double steer_rate = 60.0 * kDeg, max_steer = 40.0 * kDeg, accel = 0.5, lag_s = 0.1;

  explicit Tricycle(const Pose2& p, double wheelbase) {
    estimation::MotionParams mp;
    mp.wheelbase_m = wheelbase;
    model = estimation::MotionModel(mp);
    x << p.x, p.y, p.heading, 0.0;
  }
  void step(double cmd_speed, double cmd_steer, double dt) {
    const int n = 10;
    const double h = dt / n;
    for (int i = 0; i < n; ++i) {
      speed += std::clamp(cmd_speed - speed, -accel * h, accel * h);
      const double target = std::clamp(cmd_steer, -max_steer, max_steer);
      steer_lagged += (target - steer_lagged) * (h / (lag_s + h));
      steer += std::clamp(steer_lagged - steer, -steer_rate * h, steer_rate * h);
      x = model.propagate(x, estimation::MotionInput(speed * h, steer, 0.0));
    }
  }
  Pose2 pose() const { return {x(0), x(1), x(2)}; }
};

Path line_arc_line(double radius) {
  Path p;
  p.append(Segment::line({0, 0}, 0.0, 4.0));
  p.append(Segment::arc_from({4, 0, 0}, radius, kPi / 2));
  const Pose2 e = p.end_pose();
  p.append(Segment::line(e.position(), e.heading, 4.0));
  return p;
}

struct DriveRun {
  double rms = 0.0, max_abs = 0.0, final_error = 0.0;
  bool arrived = false;
  int cycles = 0;
};

DriveRun drive(const Path& path, FollowerParams fp, Pose2 start, double max_speed) {
  fp.max_speed_m_s = max_speed;
  PathFollower follower(fp);
  EXPECT_TRUE(follower.set_path(path));
  Tricycle car(start, fp.wheelbase_m);
  const double dt = 0.05;
  DriveRun run;
  double sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 4000; ++k) {
    const FollowerOutput out = follower.step({car.pose(), car.speed, car.steer, dt});
    if (out.status != FollowStatus::kTracking) {
      run.arrived = out.arrived;
      break;
    }
    EXPECT_LE(std::abs(out.steer_rad), fp.max_steer_rad + 1e-12);
    EXPECT_LE(out.speed_m_s, max_speed + 1e-12);
    car.step(out.speed_m_s, out.steer_rad, dt);
    // The error against the path, measured exactly (not by the follower).
    const Projection pr = path.project(car.pose().position());
    sum2 += pr.distance * pr.distance;
    run.max_abs = std::max(run.max_abs, pr.distance);
    ++n;
    run.cycles = k;
  }
  // Let the car come to rest on the brake, then measure where it stopped.
  for (int k = 0; k < 40; ++k) car.step(0.0, car.steer, dt);
  run.rms = std::sqrt(sum2 / std::max(1, n));
  const Pose2 end = path.end_pose();
  run.final_error = std::hypot(car.pose().x - end.x, car.pose().y - end.y);
  return run;
}

FollowerParams params() {
  FollowerParams fp;
  fp.wheelbase_m = 1.0;
  return fp;
}

TEST(PathFollower, TracksLineArcLineWithinFiveCentimetresRmsAndStopsAtTheGoal) {
  const double radius = 1.1 * min_turning_radius(1.0, 40.0 * kDeg);
  const DriveRun run = drive(line_arc_line(radius), params(), {0, 0, 0}, 0.5);
  std::printf("line-arc-line at 0.5 m/s: rms %.4f m, max %.4f m, final %.4f m, %d cycles\n",
              run.rms, run.max_abs, run.final_error, run.cycles);
  EXPECT_TRUE(run.arrived);
  EXPECT_GT(run.cycles, 200);  // 11 m at 0.5 m/s: over 22 s of 50 ms cycles
  EXPECT_LT(run.rms, 0.05) << "max " << run.max_abs;
  EXPECT_LT(run.max_abs, 0.15);
  EXPECT_LT(run.final_error, 0.10);
}

TEST(PathFollower, ConvergesFromAnOffsetStart) {
  const double radius = 2.5;
  const DriveRun run = drive(line_arc_line(radius), params(), {0.0, 0.4, -0.2}, 0.5);
  EXPECT_TRUE(run.arrived);
  EXPECT_LT(run.final_error, 0.10);
}

TEST(PathFollower, SlowsForArcsAndNearTheGoal) {
  FollowerParams fp = params();
  fp.max_speed_m_s = 1.5;
  fp.lateral_accel_m_s2 = 0.3;
  PathFollower follower(fp);
  const double radius = 2.0;
  ASSERT_TRUE(follower.set_path(line_arc_line(radius)));
  // On the arc at speed: the target is sqrt(a_lat * R) = 0.77 m/s.
  const Path& path = follower.path();
  const Pose2 on_arc = path.pose_at(5.0);
  double cmd = 1.5;
  for (int i = 0; i < 100; ++i) {
    const Pose2 body{on_arc.x, on_arc.y, on_arc.heading - std::asin(1.0 / radius)};
    cmd = follower.step({body, cmd, std::asin(1.0 / radius), 0.05}).speed_m_s;
  }
  EXPECT_NEAR(cmd, std::sqrt(0.3 * radius), 0.02);
  // 0.3 m before the end: at most sqrt(2 a d).
  PathFollower near(fp);
  ASSERT_TRUE(near.set_path(path));
  const Pose2 p = path.pose_at(path.length() - 0.3);
  double v = 1.0;
  for (int i = 0; i < 3; ++i) v = near.step({p, v, 0.0, 0.05}).speed_m_s;
  EXPECT_LE(v, std::sqrt(2.0 * fp.accel_m_s2 * 0.3) + 1e-9);
  // No path: stopped with the brake.
  PathFollower idle(fp);
  const FollowerOutput o = idle.step({p, 0.0, 0.0, 0.05});
  EXPECT_EQ(o.status, FollowStatus::kNoPath);
  EXPECT_TRUE(o.brake);
  EXPECT_EQ(o.speed_m_s, 0.0);
}

TEST(PathFollower, SteeringIsClampedAndRateLimited) {
  FollowerParams fp = params();
  PathFollower follower(fp);
  Path p;
  p.append(Segment::line({0, 0}, 0.0, 10.0));
  ASSERT_TRUE(follower.set_path(p));
  // Far to the right of the path, heading away: the demand saturates to the left.
  double prev = 0.0;
  for (int i = 0; i < 40; ++i) {
    const FollowerOutput o = follower.step({{1.0, -1.0, -0.5}, 0.5, prev, 0.05});
    EXPECT_LE(std::abs(o.steer_rad - prev), fp.steer_rate_rad_s * 0.05 + 1e-12);
    EXPECT_LE(o.steer_rad, fp.max_steer_rad + 1e-12);
    prev = o.steer_rad;
  }
  EXPECT_NEAR(prev, fp.max_steer_rad, 1e-9);
}

// Stop-and-go (Moon et al. sec. 5): held, the speed ramps down at accel_m_s2 to zero and the
// brake comes on there, still tracking the path; released, it ramps up again from zero.
TEST(PathFollower, AHoldRampsDownToABrakedStandstillAndReleasesFromZero) {
  FollowerParams fp = params();
  fp.max_speed_m_s = 0.5;
  PathFollower follower(fp);
  Path p;
  p.append(Segment::line({0, 0}, 0.0, 20.0));
  ASSERT_TRUE(follower.set_path(p));
  FollowerInput in{{1.0, 0.0, 0.0}, 0.0, 0.0, 0.05};
  double v = 0.0;
  for (int i = 0; i < 40; ++i) v = follower.step(in).speed_m_s;
  EXPECT_NEAR(v, 0.5, 1e-9);
  in.hold = true;
  FollowerOutput o;
  int cycles = 0;
  for (; cycles < 100; ++cycles) {
    o = follower.step(in);
    EXPECT_LE(v - o.speed_m_s, fp.accel_m_s2 * 0.05 + 1e-12);
    v = o.speed_m_s;
    EXPECT_EQ(o.status, FollowStatus::kTracking);
    if (o.brake) break;
    EXPECT_GT(o.speed_m_s, 0.0);
  }
  EXPECT_EQ(cycles, 19);  // 0.5 m/s at 0.5 m/s^2 in 50 ms steps: zero on the 20th
  EXPECT_TRUE(o.brake);
  EXPECT_EQ(o.speed_m_s, 0.0);
  EXPECT_TRUE(follower.step(in).brake);  // and stays there
  in.hold = false;
  o = follower.step(in);
  EXPECT_FALSE(o.brake);
  EXPECT_NEAR(o.speed_m_s, fp.accel_m_s2 * 0.05, 1e-12);
}

TEST(PathFollower, RefusesAPathBeyondItsCapacity) {
  PathFollower follower(params(), 2);
  Path p = line_arc_line(2.0);
  EXPECT_FALSE(follower.set_path(p));
  EXPECT_EQ(follower.step({{0, 0, 0}, 0.0, 0.0, 0.05}).status, FollowStatus::kNoPath);
}

}  // namespace
}  // namespace scooter::planning
