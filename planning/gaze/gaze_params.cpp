// Range checks of the gaze parameters; each failure names the field, its value and what was
// expected, so a start-up error points straight at the setting.
#include "planning/gaze/gaze_params.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace scooter::planning {
namespace {

template <typename T>
void require(bool ok, const char* field, T value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "gaze parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

bool finite_positive(double v) {
  return std::isfinite(v) && v > 0.0;
}

}  // namespace

const char* to_string(GazePolicy policy) {
  switch (policy) {
    case GazePolicy::kPlanned:
      return "planned";
    case GazePolicy::kForward:
      return "forward";
    case GazePolicy::kSweep:
      return "sweep";
    case GazePolicy::kLandmarks:
      return "landmarks";
  }
  return "?";
}

std::optional<GazePolicy> parse_gaze_policy(std::string_view name) {
  if (name == "planned") return GazePolicy::kPlanned;
  if (name == "forward") return GazePolicy::kForward;
  if (name == "sweep") return GazePolicy::kSweep;
  if (name == "landmarks") return GazePolicy::kLandmarks;
  return std::nullopt;
}

GazePolicy gaze_policy_from_string(std::string_view name) {
  if (const auto policy = parse_gaze_policy(name)) return *policy;
  throw std::invalid_argument("gaze policy '" + std::string(name) +
                              "': expected planned, forward, sweep or landmarks");
}

void GazeParams::validate() const {
  constexpr double kPi = std::numbers::pi;
  require(std::isfinite(pan_min_rad) && pan_min_rad >= -kPi, "pan_min_rad", pan_min_rad,
          "a finite angle in [-pi, pan_max_rad) rad");
  require(std::isfinite(pan_max_rad) && pan_max_rad <= kPi && pan_max_rad > pan_min_rad,
          "pan_max_rad", pan_max_rad, "a finite angle in (pan_min_rad, pi] rad");
  require(finite_positive(max_rate_rad_s), "max_rate_rad_s", max_rate_rad_s,
          "a finite rate > 0 rad/s");
  require(finite_positive(fine_step_rad), "fine_step_rad", fine_step_rad, "a finite angle > 0 rad");
  require(
      std::isfinite(coarse_step_rad) && coarse_step_rad >= fine_step_rad && coarse_step_rad <= kPi,
      "coarse_step_rad", coarse_step_rad, "a finite angle in [fine_step_rad, pi] rad");
  require(max_candidates >= 1 && max_candidates <= 100'000, "max_candidates", max_candidates,
          "1..100000");
  require(max_points >= 1 && max_points <= 10'000'000, "max_points", max_points, "1..10000000");
  require(std::isfinite(fov_margin_sigma) && fov_margin_sigma >= 0.0 && fov_margin_sigma <= 10.0,
          "fov_margin_sigma", fov_margin_sigma, "0..10");
  require(finite_positive(arc_nearby_m), "arc_nearby_m", arc_nearby_m, "a finite distance > 0 m");
  require(finite_positive(sweep_period_s), "sweep_period_s", sweep_period_s,
          "a finite period > 0 s");
  require(std::isfinite(sweep_amplitude_rad) && sweep_amplitude_rad >= 0.0 &&
              sweep_amplitude_rad <= kPi,
          "sweep_amplitude_rad", sweep_amplitude_rad, "0..pi rad");
}

}  // namespace scooter::planning
