// Motion model of the three-wheeled scooter with a pan head (Moon, Miura, Shirai,
// section 2.1, Eq. 1-3): exact tricycle integration for the front-wheel reference point,
// its Jacobians, the input covariance and the covariance prediction.
#pragma once

#include <Eigen/Core>
#include <numbers>

#include "estimation/pose.hpp"

namespace scooter::estimation {

struct MotionParams {
  double wheelbase_m = 0.9;               // front wheel to rear axle, L
  double travel_variance_per_m = 1.0e-4;  // sigma_s^2 = k * |s|, m^2 per m travelled
  double steering_stddev_rad = 0.5 * std::numbers::pi / 180.0;  // sigma_lambda
  double pan_stddev_rad = 0.2 * std::numbers::pi / 180.0;       // sigma_psi
  // A steering reading off by a slowly varying relative error e (calibration, tyre
  // deformation): std of e and its correlation length in metres travelled. 0 = off (Moon's
  // Eq. 3 as it stands: white steering noise only). See input_covariance().
  double steering_scale_stddev = 0.0;
  double steering_scale_corr_m = 5.0;
};

// Moon Eq. (1): the state x = [x y theta phi] (front-wheel position, heading, pan angle).
using MotionState = Eigen::Vector4d;
// The input u = [s lambda psi]: front-wheel travel, steering angle, commanded/measured pan.
using MotionInput = Eigen::Vector3d;
using StateJacobian = Eigen::Matrix4d;              // dF/dx
using InputJacobian = Eigen::Matrix<double, 4, 3>;  // dF/du

// The robot state with the pan angle and their joint covariance.
struct RobotState {
  MotionState mean = MotionState::Zero();
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();

  PoseEstimate pose() const { return {mean.head<3>(), covariance.topLeftCorner<3, 3>()}; }
  void set_pose(const PoseEstimate& pose) {
    mean.head<3>() = pose.mean;
    covariance.topLeftCorner<3, 3>() = pose.covariance;
    // A pose correction carries no information about the pan head.
    covariance.block<3, 1>(0, 3).setZero();
    covariance.block<1, 3>(3, 0).setZero();
  }
};

class MotionModel {
 public:
  // Throws std::invalid_argument naming the parameter if one is out of range.
  explicit MotionModel(const MotionParams& params);

  // Moon Eq. (1), x_{t+1} = F(x_t, u_t). The front wheel rolls s along its own heading
  // theta + lambda while the body turns by s sin(lambda) / L; with lambda constant over
  // the step the wheel moves on a circle, integrated in closed form (chord form, exact).
  MotionState propagate(const MotionState& x, const MotionInput& u) const;
  StateJacobian state_jacobian(const MotionState& x, const MotionInput& u) const;
  InputJacobian input_jacobian(const MotionState& x, const MotionInput& u) const;

  // Moon Eq. (3): diagonal input covariance, sigma_s^2 proportional to |s|; the steering
  // variance adds the scale error's share (steering_scale_stddev), see the definition.
  Eigen::Matrix3d input_covariance(const MotionInput& u) const;

  // Moon Eq. (2): mean through F, covariance through the linearization.
  RobotState predict(const RobotState& state, const MotionInput& u) const;

  const MotionParams& params() const { return params_; }

 private:
  MotionParams params_;
};

}  // namespace scooter::estimation
