// The simulated person's driving and head behaviour (see person.hpp).
#include "sim/person.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace scooter::sim {

Person::Person(std::vector<Eigen::Vector2d> route, double speed_mps, PanMode pan,
               double wheelbase_m, double max_steer_rad, const PersonOptions& options)
    : route_(std::move(route)),
      speed_mps_(speed_mps),
      pan_mode_(pan),
      wheelbase_m_(wheelbase_m),
      max_steer_rad_(max_steer_rad),
      options_(options),
      rng_(options.seed) {
  if (route_.empty()) throw std::runtime_error("sim person: the teach route is empty");
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::runtime_error(std::string("sim person: ") + what);
  };
  require(speed_mps > 0.0, "speed_mps must be > 0");
  require(wheelbase_m > 0.0 && max_steer_rad > 0.0, "wheelbase_m and max_steer_rad must be > 0");
  require(options_.lookahead_m > 0.0, "option lookahead_m must be > 0");
  require(options_.reaction_s > 0.0, "option reaction_s must be > 0");
  require(options_.wander_corr_s > 0.0 && options_.wander_rad >= 0.0,
          "options wander_corr_s must be > 0 and wander_rad >= 0");
  require(options_.lateral_accel_mps2 > 0.0 && options_.decel_mps2 > 0.0,
          "options lateral_accel_mps2 and decel_mps2 must be > 0");
  require(options_.corner_speed_fraction > 0.0 && options_.corner_speed_fraction <= 1.0,
          "option corner_speed_fraction must be in (0, 1]");
  require(options_.sweep_limit_rad > 0.0 && options_.sweep_rate_rad_s > 0.0,
          "options sweep_limit_rad and sweep_rate_rad_s must be > 0");
  if (route_.size() == 1) route_.push_back(route_.front());
  cumulative_.push_back(0.0);
  for (size_t i = 1; i < route_.size(); ++i) {
    cumulative_.push_back(cumulative_.back() + (route_[i] - route_[i - 1]).norm());
  }
}

Eigen::Vector2d Person::point_at(double s) const {
  if (s >= cumulative_.back()) return route_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  const size_t i = static_cast<size_t>(std::max<std::ptrdiff_t>(1, it - cumulative_.begin())) - 1;
  const double len = cumulative_[i + 1] - cumulative_[i];
  const double t = len > 0.0 ? (s - cumulative_[i]) / len : 0.0;
  return route_[i] + t * (route_[i + 1] - route_[i]);
}

PersonCommand Person::update(const Pose2& pose, double dt) {
  PersonCommand cmd;
  const Eigen::Vector2d front(pose.x, pose.y);
  const size_t last = route_.size() - 2;  // index of the last segment

  // Progress: project the front wheel on the current segment; move on past its end.
  double t = 0.0;
  for (;;) {
    const Eigen::Vector2d a = route_[segment_];
    const Eigen::Vector2d e = route_[segment_ + 1] - a;
    const double len2 = e.squaredNorm();
    t = len2 > 0.0 ? (front - a).dot(e) / len2 : 1.0;
    if (t < 1.0 || segment_ == last) break;
    ++segment_;
  }
  const double seg_len = cumulative_[segment_ + 1] - cumulative_[segment_];
  progress_m_ = cumulative_[segment_] + std::clamp(t, 0.0, 1.0) * seg_len;
  const double remaining = std::max(0.0, cumulative_.back() - progress_m_);
  const double to_goal = (route_.back() - front).norm();

  if (finished_ || (segment_ == last && (t >= 1.0 || to_goal < options_.arrive_tolerance_m))) {
    finished_ = true;
    cmd.speed_mps = 0.0;
    cmd.brake = true;
    cmd.steer_rad = steer_;
  } else {
    // Pure pursuit of the front wheel: point it at the route a lookahead ahead.
    const Eigen::Vector2d goal = point_at(progress_m_ + options_.lookahead_m);
    const Eigen::Vector2d to = goal - front;
    double desired = to.norm() > 1e-6 ? wrap_angle(std::atan2(to.y(), to.x()) - pose.theta) : 0.0;
    const double rho = std::exp(-dt / options_.wander_corr_s);
    wander_ = rho * wander_ + options_.wander_rad * std::sqrt(1.0 - rho * rho) * rng_.normal();
    desired = std::clamp(desired + wander_, -max_steer_rad_, max_steer_rad_);
    steer_ += (desired - steer_) * (1.0 - std::exp(-dt / options_.reaction_s));
    cmd.steer_rad = steer_;

    // Speed: the cruise speed, lower on curves (lateral acceleration), lower before a
    // corner so that the deceleration stays gentle, and coming to rest at the end.
    double v = speed_mps_;
    const double curvature = std::abs(std::sin(steer_)) / wheelbase_m_;
    if (curvature > 1e-6) v = std::min(v, std::sqrt(options_.lateral_accel_mps2 / curvature));
    for (size_t k = segment_ + 1; k + 1 < route_.size(); ++k) {
      const double d = cumulative_[k] - progress_m_;
      if (d > 6.0) break;
      const Eigen::Vector2d in = route_[k] - route_[k - 1];
      const Eigen::Vector2d out = route_[k + 1] - route_[k];
      if (in.norm() < 1e-9 || out.norm() < 1e-9) continue;
      const double turn =
          std::abs(wrap_angle(std::atan2(out.y(), out.x()) - std::atan2(in.y(), in.x())));
      const double frac = 1.0 - (1.0 - options_.corner_speed_fraction) *
                                    std::min(1.0, turn / (0.5 * std::numbers::pi));
      const double v_corner = frac * speed_mps_;
      v = std::min(v, std::sqrt(v_corner * v_corner + 2.0 * options_.decel_mps2 *
                                                          std::max(0.0, d - options_.lookahead_m)));
    }
    v = std::min(
        v, std::max(options_.min_speed_mps, std::sqrt(2.0 * options_.decel_mps2 * remaining)));
    cmd.speed_mps = v;
    cmd.brake = false;
  }

  // Head: a triangle sweep between the limits, or straight ahead.
  if (pan_mode_ == PanMode::kSweep && !finished_) {
    const double limit = options_.sweep_limit_rad;
    sweep_phase_ = std::fmod(sweep_phase_ + dt * options_.sweep_rate_rad_s / limit, 4.0);
    const double p = sweep_phase_;
    const double tri = p < 1.0 ? p : (p < 3.0 ? 2.0 - p : p - 4.0);
    cmd.pan_target_rad = limit * tri;
    cmd.pan_rate_rad_s = 1.5 * options_.sweep_rate_rad_s;
  } else {
    cmd.pan_target_rad = 0.0;
    cmd.pan_rate_rad_s = options_.sweep_rate_rad_s;
  }
  return cmd;
}

}  // namespace scooter::sim
