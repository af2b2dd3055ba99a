// Viewpoints along a planned path (Kidono, Miura, Shirai 2002, sec. 3.2: the robot moves at
// a constant speed and observes at an almost constant interval, so the viewpoints follow
// from the speed, the interval and the path), each with the pose covariance the motion
// model predicts for it (Moon, Miura, Shirai Eq. 1-3), which gaze selection needs.
// The path is a sampler pose_at(s), so any path type plugs in. Runs off the loop.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "estimation/motion_model.hpp"
#include "estimation/pose.hpp"

namespace scooter::planning {

struct ViewpointPlanParams {
  double speed_m_s = 0.5;               // travel speed along the path
  double observation_interval_s = 0.5;  // one viewpoint per interval: speed * interval metres
  double covariance_step_m = 0.05;      // the covariance is propagated in steps of this
  // false: every viewpoint gets the start covariance grown over one interval (the robot
  // localizes at each viewpoint and is back to that uncertainty there); true: the growth
  // accumulates from the start along the whole path (no localization, a bound).
  bool accumulate_covariance = false;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

struct PlannedViewpoint {
  double s_m = 0.0;               // arc length from the start of the path
  double time_s = 0.0;            // s_m / speed
  estimation::PoseEstimate pose;  // mean from the path, covariance from the motion model
};

// pose_at(s) gives the front-wheel pose (x, y, body heading theta) at arc length s along
// the path, for s in [0, length_m]. Viewpoints at s = k * speed * interval, k = 1, 2, ...
// up to length_m, and one at length_m when the last spacing left a remainder. The motion
// inputs between samples are recovered from the poses: travel ds and the steering angle
// that turns the body by dtheta over ds, lambda = asin(L dtheta / ds) (the tricycle of
// MotionModel::propagate). Throws std::invalid_argument on bad parameters, a non-finite or
// negative length, or a pose_at that returns a non-finite pose (naming s).
std::vector<PlannedViewpoint> plan_viewpoints(const std::function<Eigen::Vector3d(double)>& pose_at,
                                              double length_m,
                                              const Eigen::Matrix3d& start_covariance,
                                              const estimation::MotionModel& model,
                                              const ViewpointPlanParams& params);

}  // namespace scooter::planning
