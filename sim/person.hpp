// The simulated person who drives the teach route: pure pursuit of the front wheel with a
// reaction lag and a little wander, within the steering limit; slows for corners, stops at
// the end; moves the camera head as the world says (sweep left-right, or forward).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sim/geometry.hpp"
#include "sim/plant.hpp"
#include "sim/random.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct PersonOptions {
  double lookahead_m = 1.2;
  double reaction_s = 0.35;        // first-order lag of the person's steering
  double wander_rad = 0.6 * kDeg;  // std of a slow steering wander (not perfect tracking)
  double wander_corr_s = 2.0;
  double lateral_accel_mps2 = 0.25;    // slows down on curves to keep below this
  double corner_speed_fraction = 0.5;  // speed at a right-angle corner, fraction of speed
  double decel_mps2 = 0.35;            // for corners and the stop at the end
  double min_speed_mps = 0.08;         // creeping speed when about to stop
  double arrive_tolerance_m = 0.08;
  double sweep_limit_rad = 60.0 * kDeg;  // pan = sweep: head swings within +-limit
  double sweep_rate_rad_s = 25.0 * kDeg;
  uint64_t seed = 1;
};

struct PersonCommand {
  double speed_mps = 0.0;
  double steer_rad = 0.0;
  bool brake = true;
  double pan_target_rad = 0.0;
  double pan_rate_rad_s = 0.0;
};

class Person {
 public:
  // route: the points to drive through (the first is where the scooter starts);
  // wheelbase and max_steer are the scooter's.
  Person(std::vector<Eigen::Vector2d> route, double speed_mps, PanMode pan, double wheelbase_m,
         double max_steer_rad, const PersonOptions& options = {});

  // One decision from the true pose, every dt seconds. Allocation-free.
  PersonCommand update(const Pose2& pose, double dt);

  bool finished() const { return finished_; }
  // Arc length along the route of the front wheel's projection, m.
  double progress_m() const { return progress_m_; }
  double route_length_m() const { return cumulative_.back(); }

 private:
  Eigen::Vector2d point_at(double s) const;

  std::vector<Eigen::Vector2d> route_;
  std::vector<double> cumulative_;  // arc length at each route point
  double speed_mps_;
  PanMode pan_mode_;
  double wheelbase_m_;
  double max_steer_rad_;
  PersonOptions options_;
  Rng rng_;
  size_t segment_ = 0;
  double progress_m_ = 0.0;
  double steer_ = 0.0;
  double wander_ = 0.0;
  double sweep_phase_ = 0.0;  // 0..4 around one sweep cycle
  bool finished_ = false;
};

}  // namespace scooter::sim
