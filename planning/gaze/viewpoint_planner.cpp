// Viewpoints every speed * interval metres along a sampled path, with the covariance grown
// step by step through the motion model's linearization (Moon, Miura, Shirai Eq. 2).
#include "planning/gaze/viewpoint_planner.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace scooter::planning {
namespace {

template <typename T>
void require(bool ok, const char* field, T value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "viewpoint planning parameter " << field << " = " << value << ": expected "
          << expected;
  throw std::invalid_argument(message.str());
}

}  // namespace

void ViewpointPlanParams::validate() const {
  require(std::isfinite(speed_m_s) && speed_m_s > 0.0, "speed_m_s", speed_m_s,
          "a finite speed > 0 m/s");
  require(std::isfinite(observation_interval_s) && observation_interval_s > 0.0,
          "observation_interval_s", observation_interval_s, "a finite interval > 0 s");
  require(std::isfinite(covariance_step_m) && covariance_step_m > 0.0, "covariance_step_m",
          covariance_step_m, "a finite step > 0 m");
}

std::vector<PlannedViewpoint> plan_viewpoints(const std::function<Eigen::Vector3d(double)>& pose_at,
                                              double length_m,
                                              const Eigen::Matrix3d& start_covariance,
                                              const estimation::MotionModel& model,
                                              const ViewpointPlanParams& params) {
  params.validate();
  if (!std::isfinite(length_m) || length_m < 0.0) {
    std::ostringstream m;
    m << "viewpoint planning: path length " << length_m << " m: expected a finite length >= 0";
    throw std::invalid_argument(m.str());
  }
  if (!start_covariance.allFinite()) {
    throw std::invalid_argument("viewpoint planning: start covariance is not finite");
  }
  auto sample = [&](double s) {
    const Eigen::Vector3d p = pose_at(s);
    if (!p.allFinite()) {
      std::ostringstream m;
      m << "viewpoint planning: pose_at(" << s << ") is not finite";
      throw std::invalid_argument(m.str());
    }
    return p;
  };

  const double spacing = params.speed_m_s * params.observation_interval_s;
  const double wheelbase = model.params().wheelbase_m;
  std::vector<PlannedViewpoint> out;
  estimation::RobotState state;
  state.mean.head<3>() = sample(0.0);
  state.covariance.topLeftCorner<3, 3>() = start_covariance;
  double s = 0.0;
  double last_viewpoint_s = 0.0;
  constexpr double kEps = 1e-9;
  while (s < length_m - kEps) {
    const double next_viewpoint = std::min(length_m, last_viewpoint_s + spacing);
    while (s < next_viewpoint - kEps) {
      const double s1 = std::min(next_viewpoint, s + params.covariance_step_m);
      const Eigen::Vector3d p1 = sample(s1);
      const double ds = s1 - s;
      const double dtheta = estimation::wrap_angle(p1.z() - state.mean.z());
      const double lambda = std::asin(std::clamp(wheelbase * dtheta / ds, -1.0, 1.0));
      estimation::MotionInput u(ds, lambda, state.mean(3));
      state = model.predict(state, u);
      // The robot follows the path: the mean is the path's pose, the covariance is what
      // odometry alone adds on the way.
      state.mean.head<3>() = p1;
      s = s1;
    }
    PlannedViewpoint v;
    v.s_m = s;
    v.time_s = s / params.speed_m_s;
    v.pose = state.pose();
    out.push_back(v);
    last_viewpoint_s = s;
    if (!params.accumulate_covariance) {
      state.covariance.setZero();
      state.covariance.topLeftCorner<3, 3>() = start_covariance;
    }
  }
  return out;
}

}  // namespace scooter::planning
