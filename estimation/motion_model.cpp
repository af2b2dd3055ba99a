// Closed-form tricycle motion of the front-wheel reference point and its Jacobians
// (Moon, Miura, Shirai, Eq. 1-3). The chord form is used so that straight driving
// (lambda = 0) needs no special case: displacement = s * sinc(dtheta / 2).
#include "estimation/motion_model.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

// sin(h)/h and its derivative, by series near zero where the quotient loses precision.
double sinc(double h) {
  if (std::abs(h) < 1e-4) return 1.0 - h * h / 6.0;
  return std::sin(h) / h;
}
double sinc_derivative(double h) {
  if (std::abs(h) < 1e-4) return -h / 3.0 + h * h * h / 30.0;
  return (h * std::cos(h) - std::sin(h)) / (h * h);
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("motion model: " + what);
}

}  // namespace

MotionModel::MotionModel(const MotionParams& params) : params_(params) {
  require(std::isfinite(params.wheelbase_m) && params.wheelbase_m > 0.0,
          "wheelbase_m must be > 0, got " + std::to_string(params.wheelbase_m));
  require(
      std::isfinite(params.travel_variance_per_m) && params.travel_variance_per_m >= 0.0,
      "travel_variance_per_m must be >= 0, got " + std::to_string(params.travel_variance_per_m));
  require(std::isfinite(params.steering_stddev_rad) && params.steering_stddev_rad >= 0.0,
          "steering_stddev_rad must be >= 0, got " + std::to_string(params.steering_stddev_rad));
  require(std::isfinite(params.pan_stddev_rad) && params.pan_stddev_rad >= 0.0,
          "pan_stddev_rad must be >= 0, got " + std::to_string(params.pan_stddev_rad));
  require(
      std::isfinite(params.steering_scale_stddev) && params.steering_scale_stddev >= 0.0,
      "steering_scale_stddev must be >= 0, got " + std::to_string(params.steering_scale_stddev));
  require(std::isfinite(params.steering_scale_corr_m) && params.steering_scale_corr_m > 0.0,
          "steering_scale_corr_m must be > 0, got " + std::to_string(params.steering_scale_corr_m));
}

MotionState MotionModel::propagate(const MotionState& x, const MotionInput& u) const {
  const double s = u(0), lambda = u(1), psi = u(2);
  const double half_turn = s * std::sin(lambda) / (2.0 * params_.wheelbase_m);
  const double chord = s * sinc(half_turn);
  const double direction = x(2) + lambda + half_turn;
  MotionState next;
  next << x(0) + chord * std::cos(direction), x(1) + chord * std::sin(direction),
      wrap_angle(x(2) + 2.0 * half_turn), psi;
  return next;
}

StateJacobian MotionModel::state_jacobian(const MotionState& x, const MotionInput& u) const {
  const double s = u(0), lambda = u(1);
  const double half_turn = s * std::sin(lambda) / (2.0 * params_.wheelbase_m);
  const double chord = s * sinc(half_turn);
  const double direction = x(2) + lambda + half_turn;
  StateJacobian jac = StateJacobian::Identity();
  jac(0, 2) = -chord * std::sin(direction);
  jac(1, 2) = chord * std::cos(direction);
  jac(3, 3) = 0.0;  // the new pan angle is the input psi
  return jac;
}

InputJacobian MotionModel::input_jacobian(const MotionState& x, const MotionInput& u) const {
  const double s = u(0), lambda = u(1);
  const double length = params_.wheelbase_m;
  const double half_turn = s * std::sin(lambda) / (2.0 * length);
  const double dh_ds = std::sin(lambda) / (2.0 * length);
  const double dh_dlambda = s * std::cos(lambda) / (2.0 * length);
  const double c = sinc(half_turn);
  const double dc_dh = sinc_derivative(half_turn);
  const double chord = s * c;
  const double dchord_ds = c + s * dc_dh * dh_ds;
  const double dchord_dlambda = s * dc_dh * dh_dlambda;
  const double direction = x(2) + lambda + half_turn;
  const double ddir_ds = dh_ds;
  const double ddir_dlambda = 1.0 + dh_dlambda;
  const double cos_d = std::cos(direction), sin_d = std::sin(direction);

  InputJacobian jac = InputJacobian::Zero();
  jac(0, 0) = dchord_ds * cos_d - chord * sin_d * ddir_ds;
  jac(1, 0) = dchord_ds * sin_d + chord * cos_d * ddir_ds;
  jac(2, 0) = 2.0 * dh_ds;
  jac(0, 1) = dchord_dlambda * cos_d - chord * sin_d * ddir_dlambda;
  jac(1, 1) = dchord_dlambda * sin_d + chord * cos_d * ddir_dlambda;
  jac(2, 1) = 2.0 * dh_dlambda;
  jac(3, 2) = 1.0;
  return jac;
}

Eigen::Matrix3d MotionModel::input_covariance(const MotionInput& u) const {
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  cov(0, 0) = params_.travel_variance_per_m * std::abs(u(0));
  cov(1, 1) = params_.steering_stddev_rad * params_.steering_stddev_rad;
  // A relative steering error e that is correlated over travelled distance (a Gauss-Markov
  // process, std sigma_e, correlation length l) turns each heading change by e times that
  // change. Summed over a run much longer than l, e * dtheta acts as a random walk with
  // variance 2 sigma_e^2 l (dtheta/ds)^2 per metre, which white steering noise of sigma_lambda
  // cannot represent: at 100 Hz its heading share shrinks with the step, so the predicted
  // heading uncertainty barely grew in turns while the real one grew with every degree turned,
  // and the filter trusted odometry over the fixes. Written as the steering variance that gives
  // that heading variance for this step: var(lambda) = 2 sigma_e^2 l lambda^2 / |s| (the input
  // Jacobian's lambda column is proportional to s, so the covariance grows with |s|).
  const double s = std::abs(u(0));
  if (params_.steering_scale_stddev > 0.0 && s > 1e-9) {
    const double e2 = params_.steering_scale_stddev * params_.steering_scale_stddev;
    cov(1, 1) += 2.0 * e2 * params_.steering_scale_corr_m * u(1) * u(1) / s;
  }
  cov(2, 2) = params_.pan_stddev_rad * params_.pan_stddev_rad;
  return cov;
}

RobotState MotionModel::predict(const RobotState& state, const MotionInput& u) const {
  const StateJacobian fx = state_jacobian(state.mean, u);
  const InputJacobian fu = input_jacobian(state.mean, u);
  RobotState next;
  next.mean = propagate(state.mean, u);
  // Moon Eq. (2).
  next.covariance =
      fx * state.covariance * fx.transpose() + fu * input_covariance(u) * fu.transpose();
  next.covariance = 0.5 * (next.covariance + next.covariance.transpose()).eval();
  return next;
}

}  // namespace scooter::estimation
