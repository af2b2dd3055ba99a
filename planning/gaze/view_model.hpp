// What the stereo stage will deliver for a map point seen from a given camera pose: whether
// it falls inside both images within the disparity and range limits, and the world-frame
// covariance Lambda_e of the object point it would produce. The very model of the stereo
// stage (estimation/object_points.hpp, Kidono, Miura, Shirai 2002, Eq. 2-4), run backwards
// from a world point to its image positions, so gaze predicts what stereo really measures.
#pragma once

#include <Eigen/Core>

#include "estimation/stereo_params.hpp"

namespace scooter::planning {

class ViewModel {
 public:
  // Throws std::invalid_argument (from StereoParams::validate) on bad parameters.
  explicit ViewModel(const estimation::StereoParams& stereo);

  // The stereo centre in the world for a front-wheel pose (x, y, theta): it sits on the pan
  // axis (DESIGN.md section 7), so it does not move with the pan angle.
  Eigen::Vector2d camera_position(const Eigen::Vector3d& pose) const;

  // For a world point seen from the stereo centre `camera` with the optical axis at world
  // angle axis_rad (= theta + pan): true when both images see it at a disparity the
  // matcher searches, nearer than max_range_m, with margin_px kept from each image border
  // (room for the heading uncertainty). Then *covariance_world (if given) is Lambda_e: the
  // head-frame covariance of Eq. (3)-(4) rotated into the world. Allocation-free.
  bool predict(const Eigen::Vector2d& point, const Eigen::Vector2d& camera, double axis_rad,
               double margin_px, Eigen::Matrix2d* covariance_world) const;

  // Half the angle, about the stereo centre, that can hold a visible point: a superset
  // bound used to skip points before the exact test of predict().
  double half_field_of_view_rad() const { return half_fov_rad_; }
  const estimation::StereoParams& stereo() const { return stereo_; }

 private:
  estimation::StereoParams stereo_;
  double half_fov_rad_ = 0.0;
};

}  // namespace scooter::planning
