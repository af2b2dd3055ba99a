// Range profile from object points: each point falls in the angular bin of its bearing
// seen from the head centre; a bin keeps its nearest point.
#include "estimation/range_profile.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace scooter::estimation {

RangeProfileBuilder::RangeProfileBuilder(const StereoParams& params) : params_(params) {
  params_.validate();
  const CameraModel& cam = params_.camera;
  // Field of view between the outer edges of the first and last columns (image x to the
  // right is bearing to the right, i.e. negative).
  first_rad_ = std::atan((cam.cx_px - (cam.width - 0.5)) / cam.focal_px);
  const double last_rad = std::atan((cam.cx_px + 0.5) / cam.focal_px);
  const double fov = last_rad - first_rad_;
  bins_ = params_.range_bins > 0 ? params_.range_bins
                                 : std::max(1, static_cast<int>(std::floor(fov * cam.focal_px)));
  width_rad_ = fov / bins_;
}

void RangeProfileBuilder::prepare(RangeProfile& profile) const {
  const auto n = static_cast<size_t>(bins_);
  profile.bearing_rad.assign(n, 0.0);
  profile.range_m.assign(n, params_.max_range_m);
  profile.valid.assign(n, false);
}

void RangeProfileBuilder::build(const std::vector<ObjectPoint>& points, double pan_rad,
                                RangeProfile& profile) const {
  if (profile.bearing_rad.size() != static_cast<size_t>(bins_) ||
      profile.range_m.size() != static_cast<size_t>(bins_) ||
      profile.valid.size() != static_cast<size_t>(bins_)) {
    prepare(profile);  // only when the caller skipped prepare(): allocates once
  }
  profile.origin = params_.head_offset_m;
  profile.max_range_m = params_.max_range_m;
  for (int i = 0; i < bins_; ++i) {
    const auto k = static_cast<size_t>(i);
    profile.bearing_rad[k] = pan_rad + head_bearing(i);
    profile.range_m[k] = params_.max_range_m;
    profile.valid[k] = false;
  }
  const Eigen::Matrix2d to_head = Eigen::Rotation2Dd(-pan_rad).toRotationMatrix();
  for (const ObjectPoint& p : points) {
    const Eigen::Vector2d head = to_head * (p.position - params_.head_offset_m);
    const double range = head.norm();
    if (!std::isfinite(range) || range > params_.max_range_m || head.x() <= 0.0) continue;
    const double bearing = std::atan2(head.y(), head.x());
    const int bin =
        std::clamp(static_cast<int>(std::floor((bearing - first_rad_) / width_rad_)), 0, bins_ - 1);
    const auto k = static_cast<size_t>(bin);
    if (range < profile.range_m[k] || !profile.valid[k]) {
      profile.range_m[k] = profile.valid[k] ? std::min(range, profile.range_m[k]) : range;
      profile.valid[k] = true;
    }
  }
}

}  // namespace scooter::estimation
