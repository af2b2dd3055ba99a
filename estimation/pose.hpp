// The robot pose estimate shared by prediction, map integration and localization:
// the front wheel's contact point and heading in the world frame (DESIGN.md section 7)
// with its 3x3 covariance.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>

namespace scooter::estimation {

struct PoseEstimate {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();        // x m, y m, theta rad
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // m^2, m rad, rad^2
};

// Wraps an angle into (-pi, pi].
inline double wrap_angle(double angle_rad) {
  double wrapped = std::remainder(angle_rad, 2.0 * std::numbers::pi);
  if (wrapped <= -std::numbers::pi) wrapped += 2.0 * std::numbers::pi;
  return wrapped;
}

}  // namespace scooter::estimation
