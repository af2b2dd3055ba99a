// The stereo model run backwards: world point -> head frame -> image positions (inverse of
// Kidono, Miura, Shirai 2002, Eq. 2) -> covariance (Eq. 3-4) -> world frame.
#include "planning/gaze/view_model.hpp"

#include <algorithm>
#include <cmath>

#include "estimation/object_points.hpp"

namespace scooter::planning {

ViewModel::ViewModel(const estimation::StereoParams& stereo) : stereo_(stereo) {
  stereo_.validate();
  const auto& cam = stereo_.camera;
  const double widest_px = std::max(cam.cx_px, (cam.width - 1) - cam.cx_px);
  // A point at the image border of the right camera is seen at atan(x / f) from that
  // camera; from the stereo centre half a baseline away the angle is larger only for near
  // points, by at most atan(a / r_min) with r_min the range at the largest disparity.
  const double nearest_m = cam.focal_px * cam.baseline_m / stereo_.max_disparity_px;
  half_fov_rad_ = std::atan(widest_px / cam.focal_px) +
                  std::atan(0.5 * cam.baseline_m / std::max(nearest_m, 1e-6));
}

Eigen::Vector2d ViewModel::camera_position(const Eigen::Vector3d& pose) const {
  const double c = std::cos(pose.z()), s = std::sin(pose.z());
  const Eigen::Vector2d& o = stereo_.head_offset_m;
  return {pose.x() + c * o.x() - s * o.y(), pose.y() + s * o.x() + c * o.y()};
}

bool ViewModel::predict(const Eigen::Vector2d& point, const Eigen::Vector2d& camera,
                        double axis_rad, double margin_px,
                        Eigen::Matrix2d* covariance_world) const {
  const double c = std::cos(axis_rad), s = std::sin(axis_rad);
  const Eigen::Vector2d rel = point - camera;
  // Head frame: x forward along the optical axis, y to the left.
  const double forward = c * rel.x() + s * rel.y();
  const double left = -s * rel.x() + c * rel.y();
  if (!(forward > 0.0) || forward > stereo_.max_range_m) return false;
  const auto& cam = stereo_.camera;
  // Inverse of Eq. (2) (estimation::stereo_position): forward = f b / d and
  // left = -b (X_r + d / 2) / d, image x to the right, relative to the principal point.
  const double d = cam.focal_px * cam.baseline_m / forward;
  if (d < stereo_.min_disparity_px || d > stereo_.max_disparity_px) return false;
  const double xr = -(left / cam.baseline_m + 0.5) * d;
  const double xl = xr + d;
  const double lo = margin_px, hi = (cam.width - 1) - margin_px;
  const double col_r = xr + cam.cx_px, col_l = xl + cam.cx_px;
  if (col_r < lo || col_r > hi || col_l < lo || col_l > hi) return false;
  if (covariance_world != nullptr) {
    const Eigen::Matrix2d head = estimation::stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m,
                                                               stereo_.sigma_disparity_px);
    Eigen::Matrix2d r;
    r << c, -s, s, c;
    *covariance_world = r * head * r.transpose();
  }
  return true;
}

}  // namespace scooter::planning
