// Tricycle plant, odometry error model and pan head (see plant.hpp).
#include "sim/plant.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace scooter::sim {
namespace {

// A contact ends once the footprint is this far from every obstacle again.
constexpr double kContactRelease = 0.02;  // m

double move_toward(double value, double target, double max_step) {
  if (value < target) return std::min(target, value + max_step);
  return std::max(target, value - max_step);
}

void require(bool ok, const char* key, const char* expected) {
  if (!ok) {
    throw std::runtime_error(fmt::format("sim plant: option {} must be {}", key, expected));
  }
}

}  // namespace

PlantOptions PlantOptions::noiseless() const {
  PlantOptions o = *this;
  o.travel_noise = 0.0;
  o.steer_scale_noise = 0.0;
  o.steer_noise_rad = 0.0;
  o.pan_noise_rad = 0.0;
  return o;
}

void PlantOptions::validate() const {
  require(wheelbase_m > 0.0, "wheelbase_m", "> 0");
  require(width_m > 0.0, "width_m", "> 0");
  require(length_m > wheelbase_m, "length_m", "> wheelbase_m");
  require(front_overhang_m >= 0.0 && front_overhang_m < length_m - wheelbase_m, "front_overhang_m",
          ">= 0 and < length_m - wheelbase_m (the rear axle must lie inside the footprint)");
  require(max_steer_rad > 0.0 && max_steer_rad < 0.5 * std::numbers::pi, "max_steer_rad",
          "in (0, pi/2)");
  require(steer_rate_rad_s > 0.0, "steer_rate_rad_s", "> 0");
  require(steer_lag_s >= 0.0, "steer_lag_s", ">= 0");
  require(max_speed_mps > 0.0 && max_reverse_mps >= 0.0, "max_speed_mps/max_reverse_mps",
          "> 0 / >= 0");
  require(accel_mps2 > 0.0 && brake_decel_mps2 > 0.0, "accel_mps2/brake_decel_mps2", "> 0");
  require(travel_noise >= 0.0 && steer_scale_noise >= 0.0 && steer_noise_rad >= 0.0 &&
              pan_noise_rad >= 0.0,
          "travel_noise/steer_scale_noise/steer_noise_rad/pan_noise_rad", ">= 0");
  require(steer_scale_corr_m > 0.0, "steer_scale_corr_m", "> 0");
  require(pan_limit_rad > 0.0 && pan_rate_max_rad_s > 0.0, "pan_limit_rad/pan_rate_max_rad_s",
          "> 0");
}

Plant::Plant(const PlantOptions& options, const Pose2& start, const GroundTruth* obstacles)
    : options_(options), obstacles_(obstacles), rng_(options.seed), pose_(start) {
  options_.validate();
  // The steering calibration error starts from its stationary distribution.
  steer_scale_error_ = options_.steer_scale_noise * rng_.normal();
}

void Plant::command_drive(double speed_mps, double steer_rad, bool brake) {
  cmd_speed_ = std::clamp(speed_mps, -options_.max_reverse_mps, options_.max_speed_mps);
  cmd_steer_ = std::clamp(steer_rad, -options_.max_steer_rad, options_.max_steer_rad);
  cmd_brake_ = brake;
}

void Plant::command_head(double target_pan_rad, double max_rate_rad_s) {
  cmd_pan_ = std::clamp(target_pan_rad, -options_.pan_limit_rad, options_.pan_limit_rad);
  cmd_pan_rate_ = std::clamp(max_rate_rad_s, 0.0, options_.pan_rate_max_rad_s);
}

Rectangle Plant::footprint(const Pose2& pose, const PlantOptions& options) {
  const Eigen::Vector2d heading(std::cos(pose.theta), std::sin(pose.theta));
  const double center_ahead = options.front_overhang_m - 0.5 * options.length_m;
  const Eigen::Vector2d c = Eigen::Vector2d(pose.x, pose.y) + center_ahead * heading;
  return Rectangle::from_center(c, {options.length_m, options.width_m}, pose.theta);
}

// Moon et al. Eq. (1): the front wheel rolls along its own direction theta + lambda and
// the body turns at ds sin(lambda) / L; with lambda constant over the step the front
// wheel follows a circle of radius L / sin(lambda), integrated exactly.
Pose2 Plant::advance(const Pose2& p, double ds, double steer, double wheelbase) {
  const double s = std::sin(steer);
  Pose2 q = p;
  if (std::abs(s) < 1e-9) {
    q.x += ds * std::cos(p.theta + steer);
    q.y += ds * std::sin(p.theta + steer);
    return q;
  }
  const double radius = wheelbase / s;
  const double dtheta = ds * s / wheelbase;
  q.x += radius * (std::sin(p.theta + dtheta + steer) - std::sin(p.theta + steer));
  q.y -= radius * (std::cos(p.theta + dtheta + steer) - std::cos(p.theta + steer));
  q.theta = wrap_angle(p.theta + dtheta);
  return q;
}

bool Plant::collides(const Pose2& p) const {
  return obstacles_ != nullptr && obstacles_->collides(footprint(p, options_));
}

void Plant::step(double dt) {
  if (dt <= 0.0) return;

  // Steering actuator: first-order lag towards the command, rate limited.
  const double old_steer = steer_;
  double delta =
      (cmd_steer_ - steer_) * (1.0 - std::exp(-dt / std::max(options_.steer_lag_s, 1e-6)));
  delta = std::clamp(delta, -options_.steer_rate_rad_s * dt, options_.steer_rate_rad_s * dt);
  steer_ = std::clamp(steer_ + delta, -options_.max_steer_rad, options_.max_steer_rad);

  // Drive: acceleration limited; the brake decelerates harder and holds at zero.
  const double old_speed = speed_;
  const double target = cmd_brake_ ? 0.0 : cmd_speed_;
  const double limit = cmd_brake_ ? options_.brake_decel_mps2 : options_.accel_mps2;
  speed_ = move_toward(speed_, target, limit * dt);

  double ds = 0.5 * (old_speed + speed_) * dt;
  const double steer_mid = 0.5 * (old_steer + steer_);
  if (ds != 0.0) {
    Pose2 next = advance(pose_, ds, steer_mid, options_.wheelbase_m);
    if (collides(next)) {
      // Stop at contact: keep the largest fraction of the step that stays free.
      double lo = 0.0;
      double hi = 1.0;
      for (int i = 0; i < 6; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (collides(advance(pose_, mid * ds, steer_mid, options_.wheelbase_m))) {
          hi = mid;
        } else {
          lo = mid;
        }
      }
      ds *= lo;
      next = advance(pose_, ds, steer_mid, options_.wheelbase_m);
      speed_ = 0.0;
      if (!in_contact_) ++collisions_;
      in_contact_ = true;
    } else if (in_contact_ && (obstacles_ == nullptr || obstacles_->clearance(footprint(
                                                            next, options_)) > kContactRelease)) {
      in_contact_ = false;  // moved clear: the next contact is a new collision
    }
    pose_ = next;
    travel_ += ds;
  }

  // Odometry (Moon et al. Eq. (3)): travel error variance proportional to the distance,
  // and a steering reading with a slowly varying relative error plus white noise.
  const double dist = std::abs(ds);
  double measured_ds = ds;
  if (options_.travel_noise > 0.0 && dist > 0.0) {
    measured_ds += options_.travel_noise * std::sqrt(dist * 1.0) * rng_.normal();
  }
  if (options_.steer_scale_noise > 0.0 && dist > 0.0) {
    const double rho = std::exp(-dist / options_.steer_scale_corr_m);
    steer_scale_error_ = rho * steer_scale_error_ +
                         options_.steer_scale_noise * std::sqrt(1.0 - rho * rho) * rng_.normal();
  }
  odometry_.travel_m += measured_ds;
  odometry_.steer_rad = steer_ * (1.0 + steer_scale_error_);
  if (options_.steer_noise_rad > 0.0)
    odometry_.steer_rad += options_.steer_noise_rad * rng_.normal();

  // Pan head: rate limited towards the command; holds when the command stops changing.
  const double old_pan = pan_;
  pan_ = move_toward(pan_, cmd_pan_, cmd_pan_rate_ * dt);
  pan_ = std::clamp(pan_, -options_.pan_limit_rad, options_.pan_limit_rad);
  pan_rate_ = (pan_ - old_pan) / dt;
  head_.pan_rad = pan_;
  if (options_.pan_noise_rad > 0.0) head_.pan_rad += options_.pan_noise_rad * rng_.normal();
  head_.rate_rad_s = pan_rate_;
  head_.moving = pan_ != old_pan;
  head_.at_limit = std::abs(pan_) >= options_.pan_limit_rad - 1e-9;
}

void Plant::place(const Pose2& pose) {
  pose_ = pose;
  speed_ = 0.0;
  steer_ = 0.0;
  cmd_speed_ = 0.0;
  cmd_steer_ = 0.0;
  cmd_brake_ = true;
  in_contact_ = collides(pose_);
}

}  // namespace scooter::sim
