// The simulated scooter: a front-wheel steered and driven tricycle, pose at the front wheel
// (DESIGN.md section 7, Moon et al. Sec. 2.1), with lagged actuators, odometry with the error
// model of Moon et al. Eq. (3), a pan head and footprint collisions. Seeded, fixed-dt steps.
#pragma once

#include <cstdint>
#include <numbers>

#include "sim/geometry.hpp"
#include "sim/ground_truth.hpp"
#include "sim/random.hpp"

namespace scooter::sim {

constexpr double kDeg = std::numbers::pi / 180.0;

struct PlantOptions {
  // Geometry (the footprint is a rectangle of width x length around the rear axle and
  // the front wheel, reaching front_overhang_m ahead of the front wheel).
  double wheelbase_m = 0.9;
  double width_m = 0.6;
  double length_m = 1.3;
  double front_overhang_m = 0.15;
  // Actuators.
  double max_steer_rad = 35.0 * kDeg;
  double steer_rate_rad_s = 60.0 * kDeg;  // rate limit of the steering actuator
  double steer_lag_s = 0.15;              // first-order lag of the steering actuator
  double max_speed_mps = 1.5;
  double max_reverse_mps = 0.3;
  double accel_mps2 = 0.5;        // acceleration limit (also for coasting down)
  double brake_decel_mps2 = 1.5;  // deceleration with the brake on
  // Odometry error (Moon et al. Sec. 2.1, Eq. (3)); defaults after Sim and Dudek 2003,
  // Sec. V-A: 1 % translation and 2 % rotation standard deviation.
  //  travel: independent increments with variance travel_noise^2 * 1 m * |ds| (so the
  //          error after 1 m has a standard deviation of travel_noise * 1 m);
  //  rotation: the steering reading is lambda * (1 + e) with e a zero-mean Gauss-Markov
  //          process over travelled distance (std steer_scale_noise, correlation length
  //          steer_scale_corr_m): a heading change is measured with that relative error;
  //  steer_noise_rad: white noise of each steering reading.
  double travel_noise = 0.01;
  double steer_scale_noise = 0.02;
  double steer_scale_corr_m = 5.0;
  double steer_noise_rad = 0.1 * kDeg;
  // Pan head.
  double pan_limit_rad = 90.0 * kDeg;  // range +-limit, + = left
  double pan_rate_max_rad_s = 90.0 * kDeg;
  double pan_noise_rad = 0.05 * kDeg;  // white noise of the pan reading
  uint64_t seed = 1;

  // The same options with every noise source off (for closed-form checks).
  PlantOptions noiseless() const;
  // Throws std::runtime_error naming the option and the expected range.
  void validate() const;
};

// What the ECU measures: the front wheel's accumulated travel and the steering angle.
struct OdometryReading {
  double travel_m = 0.0;  // signed, accumulated since start
  double steer_rad = 0.0;
};

struct HeadReading {
  double pan_rad = 0.0;
  double rate_rad_s = 0.0;
  bool moving = false;
  bool at_limit = false;
};

class Plant {
 public:
  // obstacles may be null (no collisions); it must outlive the plant or be replaced.
  Plant(const PlantOptions& options, const Pose2& start, const GroundTruth* obstacles);

  void set_obstacles(const GroundTruth* obstacles) { obstacles_ = obstacles; }

  // Drive actuators: target speed of the front wheel (+ forward) and steering angle
  // (+ left). brake: decelerate at brake_decel_mps2 to standstill and hold.
  void command_drive(double speed_mps, double steer_rad, bool brake);
  // Pan head: target angle (clamped to the range) at no more than max_rate_rad_s.
  void command_head(double target_pan_rad, double max_rate_rad_s);

  // Advances the plant by dt seconds. Allocation-free.
  void step(double dt);

  // Puts the scooter down at `pose`, at rest with the wheel straight (between teach and
  // repeat: it was carried back to the start). The odometry does not count the carrying:
  // travel and the wheel counter keep their values.
  void place(const Pose2& pose);

  // Ground truth.
  const Pose2& pose() const { return pose_; }
  double speed() const { return speed_; }
  double steer() const { return steer_; }
  double pan() const { return pan_; }
  double travel() const { return travel_; }            // true accumulated signed travel
  uint64_t collisions() const { return collisions_; }  // contacts (each counted once)
  bool in_contact() const { return in_contact_; }
  Rectangle footprint() const { return footprint(pose_, options_); }
  static Rectangle footprint(const Pose2& pose, const PlantOptions& options);

  // Measurements.
  const OdometryReading& odometry() const { return odometry_; }
  const HeadReading& head() const { return head_; }

  const PlantOptions& options() const { return options_; }

 private:
  static Pose2 advance(const Pose2& p, double ds, double steer, double wheelbase);
  bool collides(const Pose2& p) const;

  PlantOptions options_;
  const GroundTruth* obstacles_;
  Rng rng_;
  Pose2 pose_;
  double speed_ = 0.0;
  double steer_ = 0.0;
  double pan_ = 0.0;
  double pan_rate_ = 0.0;
  double travel_ = 0.0;
  double cmd_speed_ = 0.0;
  double cmd_steer_ = 0.0;
  bool cmd_brake_ = true;
  double cmd_pan_ = 0.0;
  double cmd_pan_rate_ = 0.0;
  double steer_scale_error_ = 0.0;
  uint64_t collisions_ = 0;
  bool in_contact_ = false;
  OdometryReading odometry_;
  HeadReading head_;
};

}  // namespace scooter::sim
