// Exploration primitives as moves, and their driver (see exploration_moves.hpp).
#include "planning/exploration_moves.hpp"

#include <algorithm>
#include <cmath>

namespace scooter::planning {

bool action_moves(const ExplorationAction& action, double wheelbase_m, double max_steer_rad,
                  double kturn_arc_m, ExplorationMoves& out) {
  out.count = 0;
  if (!(wheelbase_m > 0.0 && max_steer_rad > 0.0 && kturn_arc_m > 0.0)) return false;
  if (action.kind == ExplorationAction::Kind::kTranslate) {
    out.moves[0] = {action.translate_m, 0.0};
    out.count = 1;
    return true;
  }
  // A full-lock arc of travel a turns the body by a sin(max_steer) / L (the front wheel's
  // kinematics); reversing with the opposite lock turns it the same way.
  const double sign = action.rotate_rad >= 0.0 ? 1.0 : -1.0;
  const double turn_per_m = std::sin(max_steer_rad) / wheelbase_m;
  double remaining = std::abs(action.rotate_rad);
  bool forward = true;
  while (remaining > 1e-9) {
    if (out.count == ExplorationMoves::kCapacity) {
      out.count = 0;
      return false;
    }
    const double a = std::min(kturn_arc_m, remaining / turn_per_m);
    out.moves[out.count++] = {forward ? a : -a, (forward ? sign : -sign) * max_steer_rad};
    remaining -= a * turn_per_m;
    forward = !forward;
  }
  return true;
}

estimation::PoseEstimate add_action_noise(const estimation::PoseEstimate& predicted,
                                          const ExplorationAction& action, double translation_noise,
                                          double rotation_noise, double wheelbase_m) {
  estimation::PoseEstimate out = predicted;
  const double th = predicted.mean.z();
  if (action.kind == ExplorationAction::Kind::kRotate) {
    const Eigen::Vector3d j(-wheelbase_m * std::sin(th), wheelbase_m * std::cos(th), 1.0);
    out.covariance += std::pow(rotation_noise * action.rotate_rad, 2) * j * j.transpose();
  } else {
    const Eigen::Vector3d j(std::cos(th), std::sin(th), 0.0);
    out.covariance += std::pow(translation_noise * action.translate_m, 2) * j * j.transpose();
  }
  return out;
}

void MoveDriver::start(const ExplorationMoves& moves, const Pose2& pose) {
  moves_ = moves;
  index_ = 0;
  phase_ = Phase::kSteer;
  progress_m_ = 0.0;
  speed_m_s_ = 0.0;
  steer_wait_s_ = 0.0;
  line_start_ = pose;
  active_ = moves.count > 0;
}

MoveDriverOutput MoveDriver::step(const MoveDriverInput& in) {
  MoveDriverOutput out;
  out.move = index_;
  if (!active_) {
    out.done = true;
    return out;
  }
  const ExplorationMove& m = moves_.moves[index_];
  const double direction = m.travel_m >= 0.0 ? 1.0 : -1.0;
  const double length = std::abs(m.travel_m);
  out.steer_rad = m.steer_rad;
  switch (phase_) {
    case Phase::kSteer:
      // At standstill the steering turns to the move's angle first, so the arc has its radius
      // from the start.
      out.brake = false;
      out.speed_m_s = 0.0;
      steer_wait_s_ += in.dt_s;
      if (std::abs(in.steer_rad - m.steer_rad) <= params_.steer_tolerance_rad) {
        phase_ = Phase::kDrive;
        progress_m_ = 0.0;
      } else if (steer_wait_s_ > params_.steer_timeout_s) {
        out.brake = true;
        out.failed = true;
        active_ = false;
      }
      return out;
    case Phase::kDrive: {
      progress_m_ += direction * in.travel_m;
      const double remaining = length - progress_m_;
      if (remaining <= params_.travel_tolerance_m) {
        phase_ = Phase::kStop;
        speed_m_s_ = 0.0;
        out.brake = true;
        return out;
      }
      // Trapezoidal speed: ramp up, cruise, and slow down to reach the end at creep speed.
      const double v_end = std::sqrt(2.0 * params_.accel_m_s2 * remaining);
      double v = std::min({params_.speed_m_s, v_end, speed_m_s_ + params_.accel_m_s2 * in.dt_s});
      v = std::max(v, params_.min_speed_m_s);
      speed_m_s_ = v;
      out.brake = false;
      out.speed_m_s = direction * v;
      if (m.steer_rad == 0.0 && direction > 0.0) {
        // Stanley (Hoffmann et al. 2007) on the move's line: heading and cross-track error of
        // the front wheel against the line through the start pose.
        const double c = std::cos(line_start_.heading), s = std::sin(line_start_.heading);
        const double dx = in.pose.x - line_start_.x, dy = in.pose.y - line_start_.y;
        const double cross = -s * dx + c * dy;  // + = left of the line
        const double heading_error = estimation::wrap_angle(line_start_.heading - in.pose.heading);
        const double steer =
            heading_error -
            std::atan2(params_.line_gain * cross, std::abs(in.speed_m_s) + params_.softening_m_s);
        out.steer_rad = std::clamp(steer, -params_.max_steer_rad, params_.max_steer_rad);
      }
      return out;
    }
    case Phase::kStop: {
      out.brake = true;
      progress_m_ += direction * in.travel_m;  // what braking still travels
      if (std::abs(in.speed_m_s) > params_.standstill_m_s) return out;
      if (++index_ >= moves_.count) {
        active_ = false;
        out.done = true;
        return out;
      }
      // The travel beyond this move's end turned the body on: the next arc of a K-turn (which
      // turns it the same way) is that much shorter, so the rotation adds up.
      ExplorationMove& next = moves_.moves[index_];
      const double excess = progress_m_ - length;
      const double sin_next = std::abs(std::sin(next.steer_rad));
      if (excess > 0.0 && sin_next > 0.0) {
        const double shorter = excess * std::abs(std::sin(m.steer_rad)) / sin_next;
        const double left = std::max(0.0, std::abs(next.travel_m) - shorter);
        next.travel_m = next.travel_m >= 0.0 ? left : -left;
      }
      phase_ = Phase::kSteer;
      steer_wait_s_ = 0.0;
      line_start_ = in.pose;
      out.move = index_;
      out.steer_rad = moves_.moves[index_].steer_rad;
      return out;
    }
  }
  return out;
}

}  // namespace scooter::planning
