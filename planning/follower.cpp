// The Stanley controller on the front wheel with arc feed-forward, and its speed policy.
#include "planning/follower.hpp"

#include <algorithm>
#include <cmath>

#include "estimation/pose.hpp"

namespace scooter::planning {

const char* follow_status_name(FollowStatus status) {
  switch (status) {
    case FollowStatus::kNoPath:
      return "no_path";
    case FollowStatus::kTracking:
      return "tracking";
    case FollowStatus::kArrived:
      return "arrived";
    case FollowStatus::kMissedGoal:
      return "missed_goal";
  }
  return "unknown";
}

PathFollower::PathFollower(const FollowerParams& params, std::size_t max_segments)
    : params_(params) {
  path_.reserve(max_segments);
}

bool PathFollower::set_path(const Path& path) {
  if (path.size() > path_.capacity()) return false;
  path_ = path;  // within the capacity: no allocation
  has_path_ = true;
  s_ = 0.0;
  latched_ = path_.empty() ? FollowStatus::kArrived : FollowStatus::kTracking;
  return true;
}

void PathFollower::clear() {
  path_.clear();
  has_path_ = false;
  s_ = 0.0;
  latched_ = FollowStatus::kNoPath;
}

// The highest speed from which every arc ahead can still be entered at its lateral
// acceleration limit, braking at accel_m_s2.
double PathFollower::curvature_speed_limit(double s) const {
  const double a = params_.accel_m_s2;
  const double horizon = params_.max_speed_m_s * params_.max_speed_m_s / (2.0 * a);
  double limit = params_.max_speed_m_s;
  for (std::size_t i = path_.segment_at(s); i < path_.size(); ++i) {
    const double d = std::max(0.0, path_.segment_start_s(i) - s);
    if (d > horizon) break;
    const double kappa = std::abs(path_.segment(i).curvature());
    if (kappa <= 0.0) continue;
    const double v_arc = std::sqrt(params_.lateral_accel_m_s2 / kappa);
    limit = std::min(limit, std::sqrt(v_arc * v_arc + 2.0 * a * d));
  }
  return limit;
}

FollowerOutput PathFollower::step(const FollowerInput& in) {
  FollowerOutput out;
  const double dt = std::max(1e-4, in.dt_s);
  auto stop = [&](FollowStatus status) {
    latched_ = status;
    out.status = status;
    out.arrived = status == FollowStatus::kArrived;
    out.speed_m_s = 0.0;
    out.brake = true;
    out.steer_rad = last_steer_valid_ ? last_steer_ : in.steer_rad;
    last_speed_ = 0.0;
    return out;
  };
  if (!has_path_) return stop(FollowStatus::kNoPath);
  const Pose2 end = path_.end_pose();
  out.goal_distance_m = std::hypot(end.x - in.pose.x, end.y - in.pose.y);
  if (latched_ == FollowStatus::kArrived || latched_ == FollowStatus::kMissedGoal ||
      path_.empty()) {
    out.progress_m = s_;
    out.remaining_m = path_.length() - s_;
    return stop(path_.empty() ? FollowStatus::kArrived : latched_);
  }

  const double v = std::abs(in.speed_m_s);
  const Projection proj = path_.project(in.pose.position(), s_, params_.window_behind_m,
                                        params_.window_ahead_m + v * dt);
  s_ = proj.s;
  out.progress_m = s_;
  out.remaining_m = path_.length() - s_;
  out.cross_track_m = proj.cross_track;

  // Arrival: at the end within the tolerance; past the end outside it is a miss (the
  // scooter does not reverse).
  if (out.goal_distance_m <= params_.goal_tolerance_m) return stop(FollowStatus::kArrived);
  if (out.remaining_m <= 1e-6) return stop(FollowStatus::kMissedGoal);

  // Steering. On an arc of curvature kappa the front wheel steers asin(L kappa) and the body
  // heading lags the tangent by that much: the heading reference is the body's heading on
  // the path, the feed-forward the steering of the arc a little ahead (actuator lag).
  const double lk_here = std::clamp(params_.wheelbase_m * proj.curvature, -1.0, 1.0);
  const double theta_ref = proj.heading - std::asin(lk_here);
  const double s_ff = s_ + std::max(v, params_.min_speed_m_s) * params_.preview_s;
  const double lk_ff = std::clamp(params_.wheelbase_m * path_.curvature_at(s_ff), -1.0, 1.0);
  out.heading_error_rad = estimation::wrap_angle(theta_ref - in.pose.heading);
  // Stanley (Hoffmann et al. 2007, Eq. 2): heading error plus atan(k e / (v + eps)); e > 0
  // is left of the path, so the correction steers right.
  double steer = std::asin(lk_ff) + params_.heading_gain * out.heading_error_rad -
                 std::atan(params_.stanley_gain * proj.cross_track / (v + params_.softening_m_s));
  steer = std::clamp(steer, -params_.max_steer_rad, params_.max_steer_rad);
  const double prev = last_steer_valid_ ? last_steer_ : in.steer_rad;
  const double max_delta = params_.steer_rate_rad_s * dt;
  steer = std::clamp(steer, prev - max_delta, prev + max_delta);
  last_steer_ = steer;
  last_steer_valid_ = true;

  // Speed: the lowest of the limits, then ramped at accel_m_s2.
  double target = curvature_speed_limit(s_);
  const double to_stop = std::max(0.0, out.remaining_m - 0.5 * params_.goal_tolerance_m);
  target = std::min(target, std::sqrt(2.0 * params_.accel_m_s2 * to_stop));
  const double steer_error = std::abs(steer - in.steer_rad);
  const double factor = std::clamp(1.0 - steer_error / params_.steer_error_slowdown_rad, 0.0, 1.0);
  target = std::min(target,
                    params_.min_speed_m_s + std::max(0.0, target - params_.min_speed_m_s) * factor);
  target = std::clamp(target, params_.min_speed_m_s, params_.max_speed_m_s);
  if (in.hold) target = 0.0;
  const double dv = params_.accel_m_s2 * dt;
  const double speed = std::clamp(target, last_speed_ - dv, last_speed_ + dv);
  last_speed_ = speed;
  out.speed_m_s = speed;
  out.steer_rad = steer;
  out.brake = in.hold && speed <= 0.0;
  out.status = FollowStatus::kTracking;
  latched_ = FollowStatus::kTracking;
  return out;
}

}  // namespace scooter::planning
