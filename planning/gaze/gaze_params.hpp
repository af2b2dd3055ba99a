// The plain numbers of gaze selection (config block gaze.* and head.*; the app maps the
// configuration onto them) and the policy names of scooter-sim's --gaze option.
#pragma once

#include <cstddef>
#include <numbers>
#include <optional>
#include <string_view>

namespace scooter::planning {

// planned: Kidono et al. 2002 sec. 3.2.2; forward: psi = 0; sweep: the teach-style swing;
// landmarks: keep the attentive boundary edge in view (Moon et al. sec. 5, edge_gaze.hpp),
// planned where no reference plane qualifies (the selector then runs as planned).
enum class GazePolicy { kPlanned, kForward, kSweep, kLandmarks };

const char* to_string(GazePolicy policy);
std::optional<GazePolicy> parse_gaze_policy(std::string_view name);
// Throws std::invalid_argument: "gaze policy 'x': expected planned, forward, sweep or
// landmarks".
GazePolicy gaze_policy_from_string(std::string_view name);

struct GazeParams {
  static constexpr double kDeg = std::numbers::pi / 180.0;

  GazePolicy policy = GazePolicy::kPlanned;
  // The head (head.*): pan limits relative to the body, + = left, and its rate limit.
  double pan_min_rad = -90.0 * kDeg;
  double pan_max_rad = 90.0 * kDeg;
  double max_rate_rad_s = 90.0 * kDeg;
  // Anytime search over psi: a coarse grid over the reachable pans, then halving steps
  // about the best so far down to the finest step; at most max_candidates evaluations.
  double coarse_step_rad = 10.0 * kDeg;
  double fine_step_rad = 1.0 * kDeg;
  int max_candidates = 64;
  // Map points considered per viewpoint (in range and observable), preallocated. With more
  // in range a uniform subsample is used (every 2^k-th point, GazeChoice::decimation) and its
  // information scaled by 2^k, so the cost of a viewpoint stays bounded in a dense map.
  std::size_t max_points = 20'000;
  // Image border kept free for heading uncertainty: this many sigma of the viewpoint's
  // heading, in pixels (f * sigma_theta each).
  double fov_margin_sigma = 1.0;
  // false: |U(psi)| of Eq. (15)-(16), the observation's constraint alone (the paper);
  // true: fused with the predicted position covariance, the uncertainty after observing.
  bool fuse_prior = false;
  // Entering an arc: map points within this distance of the arc are its nearby points.
  double arc_nearby_m = 1.0;
  // Sweep baseline: a triangle between -amplitude and +amplitude, one period per cycle
  // (the teach sweep of the simulated person: 60 deg at 25 deg/s, 9.6 s).
  double sweep_period_s = 9.6;
  double sweep_amplitude_rad = 60.0 * kDeg;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

}  // namespace scooter::planning
