// The visual-map EKF along a path through a trained area (see visual_map_filter_run.hpp).
#include "sim/scooter_sim/visual_map_filter_run.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "app/daemon_options.hpp"
#include "estimation/motion_model.hpp"
#include "rt/clock.hpp"
#include "sim/geometry.hpp"
#include "sim/random.hpp"
#include "sim/scooter_sim/lockstep.hpp"

namespace scooter::sim {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;

std::string format_xy(const Eigen::Vector2d& p) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "(%.2f, %.2f)", p.x(), p.y());
  return buffer;
}

Eigen::Vector2d rotate(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

// The wheel and the camera's pan axis stay out of boxes and clear of every surface.
void check_free(const World& world, const Eigen::Vector2d& wheel, const Eigen::Vector2d& cam,
                const char* what) {
  constexpr double kClearance = 0.15;
  for (size_t b = 0; b < world.boxes.size(); ++b) {
    const Rectangle r = world.box_rectangle(b, Phase::kTeach);
    if (r.contains(wheel) || r.contains(cam)) {
      throw std::invalid_argument(std::string("visual map filter run: ") + what + " " +
                                  format_xy(wheel) + " is inside box " + std::to_string(b) +
                                  " of " + world.source + "; move the trained square");
    }
  }
  for (const Surface& s : world.surfaces(Phase::kTeach)) {
    const double d =
        std::min(point_segment_distance(wheel, s.a, s.b), point_segment_distance(cam, s.a, s.b));
    if (d < kClearance) {
      throw std::invalid_argument(std::string("visual map filter run: ") + what + " " +
                                  format_xy(wheel) + " is " + std::to_string(d) +
                                  " m from a surface of " + world.source + " (at least " +
                                  std::to_string(kClearance) + " m expected)");
    }
  }
}

struct Action {
  double length_m;  // signed: negative in reverse
  double steering_rad;
};

// A lawn mower of S-bends: each lane is two arcs of opposite steering, forward and reverse in
// turn (the scooter cannot turn on the spot, and its heading stays near the map heading so the
// pan head can align the camera), shifting sideways lane by lane, then back.
std::vector<Action> lawn_mower(const FilterPathOptions& o) {
  std::vector<Action> actions;
  const double st = o.steering_deg * kRadPerDeg;
  for (int back = 0; back < 2; ++back) {
    for (int k = 0; k < o.lanes; ++k) {
      const int lane = k + back * o.lanes;
      const double dir = lane % 2 == 0 ? 1.0 : -1.0;
      const double sign = back == 0 ? 1.0 : -1.0;
      actions.push_back({dir * o.action_m, sign * st});
      actions.push_back({dir * o.action_m, -sign * st});
    }
  }
  return actions;
}

}  // namespace

FilterPathResult run_filter_path(const World& world, const config::Config& config,
                                 const FilterPathOptions& o) {
  if (!(o.spacing_m > 0.0) || !(o.extent_m >= o.spacing_m) || !(o.step_m > 0.0) ||
      !(o.action_m >= o.step_m) || o.lanes < 1) {
    throw std::invalid_argument(
        "visual map filter run: expected a positive grid spacing within the extent, a positive "
        "step no longer than an action, and at least one lane");
  }
  const app::DaemonOptions daemon_opts = app::daemon_options(config);
  const CameraModel camera = camera_model(daemon_opts.stereo);
  estimation::VisualMapFilterParams params =
      app::visual_map_filter_params(config, daemon_opts.stereo);
  params.map_heading_rad = o.heading_rad;
  const double pan_min = config.get_double("head.pan_min_deg") * kRadPerDeg;
  const double pan_max = config.get_double("head.pan_max_deg") * kRadPerDeg;

  RenderOptions render;
  render.noise_sigma = o.pixel_noise;
  render.noise_seed = mix64(o.seed ^ 0xf117e5ULL);
  StereoRenderer renderer(world, Phase::kTeach, camera, render);

  // The filter's plant noise: the paper's per-action error spread over the action's steps.
  const double steps_per_action = std::round(o.action_m / o.step_m);
  const double step = o.action_m / steps_per_action;
  estimation::MotionParams motion;
  motion.wheelbase_m = config.get_double("robot.wheelbase_m");
  motion.travel_variance_per_m = o.translation_noise * o.translation_noise * o.action_m;
  const double st = o.steering_deg * kRadPerDeg;
  const double action_turn = o.action_m * std::sin(st) / motion.wheelbase_m;
  motion.steering_stddev_rad =
      std::max(1e-4, o.rotation_noise * action_turn /
                         (std::sqrt(steps_per_action) * step * std::cos(st) / motion.wheelbase_m));
  motion.pan_stddev_rad = config.get_double("motion.pan_stddev_deg") * kRadPerDeg;
  const estimation::MotionModel plant(motion);

  // Training: the grid of known poses at the map heading, the centre first (001 V).
  FilterPathResult result;
  const int n = static_cast<int>(std::floor(o.extent_m / o.spacing_m + 1e-9));
  std::vector<Eigen::Vector2d> grid;
  for (int iy = 0; iy <= n; ++iy)
    for (int ix = 0; ix <= n; ++ix)
      grid.push_back(o.centre +
                     rotate(o.heading_rad, Eigen::Vector2d(-0.5 * o.extent_m + ix * o.spacing_m,
                                                           -0.5 * o.extent_m + iy * o.spacing_m)));
  std::stable_sort(grid.begin(), grid.end(), [&](const auto& a, const auto& b) {
    return (a - o.centre).norm() < (b - o.centre).norm();
  });
  // Start of the path: the south-west of the square in its own frame, heading along it.
  const Eigen::Vector3d start(o.centre.x() + rotate(o.heading_rad, {-0.72, -0.9}).x(),
                              o.centre.y() + rotate(o.heading_rad, {-0.72, -0.9}).y(),
                              o.heading_rad);
  estimation::PoseEstimate initial;
  initial.mean = start;
  initial.covariance = Eigen::Vector3d(1e-4, 1e-4, std::pow(0.5 * kRadPerDeg, 2)).asDiagonal();
  estimation::VisualMapFilter filter(params, motion, camera.width, camera.height, initial);
  cv::Mat left, right;
  for (const Eigen::Vector2d& g : grid) {
    const Eigen::Vector3d pose(g.x(), g.y(), o.heading_rad);
    check_free(world, g, filter.camera_position(pose), "grid position");
    renderer.render(Pose2{pose.x(), pose.y(), pose.z()}, 0.0, left, right);
    filter.insert(left, pose, 0.0);
  }
  result.training_images = static_cast<int>(grid.size());
  result.landmarks = static_cast<int>(filter.landmarks().size());
  result.usable_landmarks = filter.usable_landmarks();

  // The trained square of camera positions (each grid pose's pan axis), for the path check.
  const Eigen::Vector2d cam_centre =
      o.centre +
      rotate(o.heading_rad, Eigen::Vector2d(camera.head_offset_x_m, camera.head_offset_y_m));
  Rng rng(mix64(o.seed * 0x9e3779b97f4a7c15ULL + 5));
  rt::VirtualClock clock;
  const rt::Deadline never(clock, INT64_MAX);
  estimation::MotionState truth, odom;
  truth << start, 0.0;
  odom = truth;
  double f_sum = 0.0, o_sum = 0.0, fh_sum = 0.0, oh_sum = 0.0, accepted_sum = 0.0;
  int within = 0;
  for (const Action& a : lawn_mower(o)) {
    // One noise draw per action (2003 VI-A: 1 % of translation, 2 % of rotation).
    const double e_t = o.translation_noise * rng.normal();
    const double e_r = o.rotation_noise * rng.normal();
    for (int k = 0; k < static_cast<int>(steps_per_action); ++k) {
      const double s = std::copysign(step, a.length_m);
      const double pan = std::clamp(filter.pan_to_map_heading(), pan_min, pan_max);
      const estimation::MotionInput u_true(s, a.steering_rad, pan);
      truth = plant.propagate(truth, u_true);
      const double s_meas = s * (1.0 + e_t);
      const double sin_meas =
          std::clamp(std::sin(a.steering_rad) * (1.0 + e_r) / (1.0 + e_t), -1.0, 1.0);
      const estimation::MotionInput u_meas(s_meas, std::asin(sin_meas), pan);
      odom = plant.propagate(odom, u_meas);
      filter.predict(u_meas);
      result.path_length_m += step;

      const Eigen::Vector3d t = truth.head<3>();
      const Eigen::Vector2d cam = filter.camera_position(t);
      check_free(world, t.head<2>(), cam, "path position");
      const Eigen::Vector2d local = rotate(-o.heading_rad, cam - cam_centre);
      if (local.cwiseAbs().maxCoeff() > 0.5 * o.extent_m + 0.1) {
        throw std::invalid_argument("visual map filter run: the path's camera position " +
                                    format_xy(cam) + " leaves the trained square about " +
                                    format_xy(cam_centre));
      }
      renderer.render(Pose2{t.x(), t.y(), t.z()}, pan, left, right);
      FilterPathStep rec;
      rec.update = filter.update(left, pan, never);
      if (o.update_map && filter.update_map()) ++result.images_added;
      rec.truth = t;
      rec.filter = filter.pose().mean;
      rec.odometry = odom.head<3>();
      rec.filter_error_m = (rec.filter.head<2>() - t.head<2>()).norm();
      rec.odometry_error_m = (rec.odometry.head<2>() - t.head<2>()).norm();
      rec.filter_sigma_m = std::sqrt(filter.pose().covariance.topLeftCorner<2, 2>().trace());
      const Eigen::Vector2d d = rec.filter.head<2>() - t.head<2>();
      const Eigen::Matrix2d pc = filter.pose().covariance.topLeftCorner<2, 2>();
      within += d.dot(pc.inverse() * d) <= 9.0 ? 1 : 0;
      f_sum += rec.filter_error_m;
      o_sum += rec.odometry_error_m;
      fh_sum += std::abs(estimation::wrap_angle(rec.filter.z() - t.z())) / kRadPerDeg;
      oh_sum += std::abs(estimation::wrap_angle(rec.odometry.z() - t.z())) / kRadPerDeg;
      accepted_sum += rec.update.accepted;
      if (rec.update.status != estimation::FilterStatus::kUpdated) ++result.updates_without_fusion;
      result.filter_error_max_m = std::max(result.filter_error_max_m, rec.filter_error_m);
      result.odom_error_max_m = std::max(result.odom_error_max_m, rec.odometry_error_m);
      result.steps.push_back(rec);
    }
  }
  const double count = static_cast<double>(result.steps.size());
  result.filter_error_mean_m = f_sum / count;
  result.odom_error_mean_m = o_sum / count;
  result.filter_heading_error_mean_deg = fh_sum / count;
  result.odom_heading_error_mean_deg = oh_sum / count;
  result.accepted_mean = accepted_sum / count;
  result.within_3_sigma = within / count;
  result.filter_error_final_m = result.steps.back().filter_error_m;
  result.odom_error_final_m = result.steps.back().odometry_error_m;
  return result;
}

}  // namespace scooter::sim
