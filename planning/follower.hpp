// Path following for the front-wheel steered tricycle: the Stanley controller (Hoffmann,
// Tomlin, Montemerlo, Thrun 2007) on the front wheel's contact point, which is our state's
// reference point (DESIGN.md section 7), with the steady-state steering of the arcs as
// feed-forward; speed limited by curvature (lateral acceleration), by the steering error and
// near the goal; steering clamped and rate-limited. Allocation-free per cycle.
#pragma once

#include <cstddef>
#include <cstdint>
#include <numbers>

#include "planning/path.hpp"

namespace scooter::planning {

struct FollowerParams {
  double wheelbase_m = 1.0;                                // L
  double max_steer_rad = 40.0 * std::numbers::pi / 180.0;  // |steering| limit
  double steer_rate_rad_s = 60.0 * std::numbers::pi / 180.0;
  double max_speed_m_s = 1.0;
  double accel_m_s2 = 0.5;          // acceleration and deceleration of the commanded speed
  double lateral_accel_m_s2 = 0.5;  // v^2 kappa on arcs
  double stanley_gain = 2.0;        // k of atan(k e / (v + eps)), 1/s
  double softening_m_s = 0.3;       // eps
  double heading_gain = 1.0;        // 1 = Stanley's heading term
  double preview_s = 0.25;          // feed-forward curvature taken v * preview ahead
  double steer_error_slowdown_rad = 20.0 * std::numbers::pi / 180.0;  // speed at min here
  double min_speed_m_s = 0.1;      // creep speed short of the goal
  double goal_tolerance_m = 0.05;  // arrived within this distance of the path's end
  double window_behind_m = 0.5;    // projection search around the last progress
  double window_ahead_m = 2.0;
};

enum class FollowStatus : uint8_t { kNoPath, kTracking, kArrived, kMissedGoal };
const char* follow_status_name(FollowStatus status);

// The robot as measured this cycle: front-wheel pose (body heading), speed, steering.
struct FollowerInput {
  Pose2 pose;
  double speed_m_s = 0.0;
  double steer_rad = 0.0;
  double dt_s = 0.05;
  // Stand still on the path (the landmarks' stop-and-go, Moon et al. sec. 5): the speed ramps
  // down to zero at accel_m_s2 and brakes there; steering and progress go on as usual.
  bool hold = false;
};

struct FollowerOutput {
  double speed_m_s = 0.0;  // commanded
  double steer_rad = 0.0;  // commanded
  bool brake = true;
  double cross_track_m = 0.0;  // + = left of the path, exact against lines and arcs
  double heading_error_rad = 0.0;
  double progress_m = 0.0;   // s along the path
  double remaining_m = 0.0;  // path length - s
  double goal_distance_m = 0.0;
  bool arrived = false;
  FollowStatus status = FollowStatus::kNoPath;
};

class PathFollower {
 public:
  // Room for paths of up to max_segments is allocated here.
  explicit PathFollower(const FollowerParams& params, std::size_t max_segments = 256);

  // Copies the path and starts from its beginning; false (path unchanged) when it has more
  // segments than the capacity. Allocation-free within the capacity.
  bool set_path(const Path& path);
  void clear();  // no path: stop
  const Path& path() const { return path_; }

  // One control cycle. Allocation-free.
  FollowerOutput step(const FollowerInput& in);

  const FollowerParams& params() const { return params_; }

 private:
  double curvature_speed_limit(double s) const;

  FollowerParams params_;
  Path path_;
  bool has_path_ = false;
  double s_ = 0.0;
  double last_speed_ = 0.0;
  double last_steer_ = 0.0;
  bool last_steer_valid_ = false;
  FollowStatus latched_ = FollowStatus::kNoPath;
};

}  // namespace scooter::planning
