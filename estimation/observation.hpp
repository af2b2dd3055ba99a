// What one stereo pair tells the rest of the system: object points with their
// uncertainty (Kidono, Miura, Shirai 2002, section 2.2-2.3) and the range profile
// (ibid. Fig. 5). Produced by the stereo stage, consumed by map and localization.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace scooter::estimation {

// One object point: the nearest obstacle boundary seen in one image column.
struct ObjectPoint {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();    // robot frame (x forward, y left), m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // robot frame, m^2 (Eq. 3-5)
  float disparity_px = 0.0f;
  int column = 0;  // image column (rectified right image) it came from
};

// Distance to the nearest object per viewing direction across the field of view,
// measured from the stereo head's centre. Bearings are in the robot frame and ascend.
struct RangeProfile {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // camera centre, robot frame, m
  double max_range_m = 6.0;                          // value of a direction where nothing was seen
  std::vector<double> bearing_rad;                   // robot frame, ascending (right to left)
  std::vector<double> range_m;                       // same length as bearing_rad
  std::vector<bool> valid;  // false where range_m is max_range_m for lack of an object
};

// Everything the stereo stage hands on for one pair. Vectors are reserved at start-up
// (capacity = image width) so filling them in the loop does not allocate.
struct StereoObservation {
  int64_t timestamp_ns = 0;
  double pan_rad = 0.0;  // head angle at exposure, + = left
  std::vector<ObjectPoint> points;
  RangeProfile profile;
};

}  // namespace scooter::estimation
