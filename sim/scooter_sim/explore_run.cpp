// The explore scenario (see explore_run.hpp).
#include "sim/scooter_sim/explore_run.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "app/daemon_options.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "estimation/visual_map_filter.hpp"
#include "planning/exploration_moves.hpp"
#include "rt/clock.hpp"
#include "sim/geometry.hpp"
#include "sim/random.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/visual_map_filter_run.hpp"

namespace scooter::sim {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;
constexpr double kPredictStepM = 0.1;  // the filter's prediction is split into steps this long

using planning::ExplorationAction;

// Least distance of the body line (front wheel to rear axle) to the world's true surfaces.
double true_clearance(const std::vector<Surface>& surfaces, const Eigen::Vector3d& pose,
                      double wheelbase_m) {
  const Eigen::Vector2d front = pose.head<2>(), pivot = planning::pivot_of(pose, wheelbase_m);
  double d = std::numeric_limits<double>::infinity();
  for (const Surface& s : surfaces)
    d = std::min(d, segment_segment_distance(front, pivot, s.a, s.b));
  return d;
}

std::string format_pose(const Eigen::Vector3d& p) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "(%.2f, %.2f, %.1f deg)", p.x(), p.y(), p.z() / kRadPerDeg);
  return buffer;
}

}  // namespace

ExploreResult run_explore(const World& world, const config::Config& config,
                          const ExploreOptions& o) {
  const app::DaemonOptions daemon_opts = app::daemon_options(config);
  const CameraModel camera = camera_model(daemon_opts.stereo);
  const estimation::VisualMapFilterParams params =
      app::visual_map_filter_params(config, daemon_opts.stereo);
  const double pan_min = config.get_double("head.pan_min_deg") * kRadPerDeg;
  const double pan_max = config.get_double("head.pan_max_deg") * kRadPerDeg;
  const double wheelbase = config.get_double("robot.wheelbase_m");
  const double max_steer = config.get_double("robot.max_steer_deg") * kRadPerDeg;
  const double kturn_arc = config.get_double("explore.kturn_arc_m");
  const double sigma_t = config.get_double("explore.translation_noise");
  const double sigma_r = config.get_double("explore.rotation_noise");
  const int max_images = static_cast<int>(config.get_int("explore.max_images"));
  const int max_steps = static_cast<int>(config.get_int("explore.max_steps"));
  if (!(pan_min < 0.0 && pan_max > 0.0)) {
    throw std::invalid_argument(
        "explore: head.pan_min_deg .. head.pan_max_deg must contain 0 (the camera is turned to "
        "the map heading from either side)");
  }

  // The EXPLORE mode's options (app/daemon_options.cpp): the same policy parameters.
  const planning::ExplorationParams ep = daemon_opts.explore.exploration;

  ExploreResult result;
  result.policy = o.policy;
  Eigen::Vector3d start(world.start.x, world.start.y, world.start.theta);
  if (o.start) {
    start = *o.start;
  } else if (o.policy == planning::ExplorationPolicy::kSeedSpreader) {
    const double a = params.map_heading_rad, h = 0.5 * ep.seed_width_m;
    start.x() += std::cos(a) * -h - std::sin(a) * -h;
    start.y() += std::sin(a) * -h + std::cos(a) * -h;
  }
  result.start = start;
  const std::vector<Surface> surfaces = world.surfaces(Phase::kTeach);
  const double margin = config.get_double("explore.safety_margin_m");
  const double start_clearance = true_clearance(surfaces, start, wheelbase);
  if (start_clearance < margin) {
    throw std::invalid_argument(
        "explore: the start " + format_pose(start) + " of " + to_string(o.policy) + " is " +
        std::to_string(start_clearance) + " m from a surface of " + world.source + " (at least " +
        "explore.safety_margin_m = " + std::to_string(margin) + " m expected)");
  }
  if (std::abs(estimation::wrap_angle(start.z() - params.map_heading_rad)) >
      ep.max_heading_offset_rad) {
    throw std::invalid_argument("explore: the start heading " + format_pose(start) +
                                " is out of the pan head's reach of the map heading "
                                "visual_map.filter_map_heading_deg");
  }
  // The planner's origin is the start pivot, so the patterns are about where the robot stands.
  planning::ExplorationPlanner planner(o.policy, ep, planning::pivot_of(start, wheelbase),
                                       mix64(o.seed ^ 0xe8b1a7e5ULL));
  planning::SafetyBumper bumper(static_cast<int>(config.get_int("explore.bumper_points")), margin,
                                wheelbase, config.get_double("explore.bumper_support_m"),
                                config.get_double("explore.bumper_baseline_m"));

  const Eigen::Vector2d sensor(camera.head_offset_x_m, camera.head_offset_y_m);
  const double min_range = config.get_double("explore.bumper_min_range_m");
  RenderOptions render;
  render.noise_sigma = config.get_double("explore.pixel_noise");
  render.noise_seed = mix64(o.seed ^ 0xe7910e5ULL);
  StereoRenderer renderer(world, Phase::kTeach, camera, render);
  estimation::StereoPipeline stereo(daemon_opts.stereo);
  estimation::StereoObservation seen;
  stereo.prepare(seen);

  // The filter predicts with a nearly noiseless model; each action's own covariance (2003
  // VI-A: 1 % of the translation, 2 % of the rotation) is added once per action below.
  estimation::MotionParams motion;
  motion.wheelbase_m = wheelbase;
  motion.travel_variance_per_m = 1e-10;
  motion.steering_stddev_rad = 1e-6;
  motion.pan_stddev_rad = config.get_double("motion.pan_stddev_deg") * kRadPerDeg;
  const estimation::MotionModel plant(motion);
  estimation::PoseEstimate initial;
  initial.mean = start;
  initial.covariance = Eigen::Vector3d(1e-6, 1e-6, 1e-6).asDiagonal();
  estimation::VisualMapFilter filter(params, motion, camera.width, camera.height, initial);

  cv::Mat left, right;
  const auto look = [&](const Eigen::Vector3d& truth, double pan, const Eigen::Vector3d& at) {
    renderer.render(Pose2{truth.x(), truth.y(), truth.z()}, pan, left, right);
    if (stereo.process(left, right, pan, 0, seen) == estimation::StereoStatus::kOk) {
      bumper.add(seen.points, at, sensor, min_range);
    }
  };
  // The start: a look around with the head (the paper's sonar ring reads all round), then the
  // first map image at the known start pose.
  for (double pan : {pan_min, 0.5 * pan_min, 0.5 * pan_max, pan_max}) look(start, pan, start);
  const double pan0 = std::clamp(filter.pan_to_map_heading(), pan_min, pan_max);
  look(start, pan0, start);
  filter.insert(left, start, pan0);

  Rng rng(mix64(o.seed * 0x9e3779b97f4a7c15ULL + 10));
  rt::VirtualClock clock;
  const rt::Deadline never(clock, INT64_MAX);
  estimation::MotionState truth, odom;
  truth << start, 0.0;
  odom = truth;
  result.min_true_clearance_m = start_clearance;
  double f_sum = 0.0, o_sum = 0.0, accepted_sum = 0.0;
  result.stop = "steps";
  while (result.steps < max_steps) {
    if (filter.images() >= max_images) {
      result.stop = "images";
      break;
    }
    // Plan.
    const Eigen::Vector3d estimate = filter.pose().mean;
    const ExplorationAction action = planner.next_action(estimate);
    const bool rotation = action.kind == ExplorationAction::Kind::kRotate;
    // Safety: a forward translation is looked at first (head straight ahead); a reverse one
    // and a rotation rely on the points remembered (the head cannot look behind).
    if (!rotation && action.translate_m > 0.0) look(truth.head<3>(), 0.0, estimate);
    const planning::SafetyCheck check = bumper.check(action, estimate);
    if (!check.safe) {
      result.stop = "unsafe";
      result.stop_clearance_m = check.clearance_m;
      result.stop_point = check.nearest;
      result.stop_point_true_clearance_m = std::numeric_limits<double>::infinity();
      for (const Surface& sf : surfaces) {
        result.stop_point_true_clearance_m = std::min(
            result.stop_point_true_clearance_m, point_segment_distance(check.nearest, sf.a, sf.b));
      }
      break;
    }
    // Act: one draw of the odometry error per action.
    const double e_t = sigma_t * rng.normal();
    const double e_r = sigma_r * rng.normal();
    const auto drive = [&](double s, double steer) {
      truth = plant.propagate(truth, estimation::MotionInput(s, steer, truth(3)));
      const double s_meas = s * (1.0 + e_t);
      const double sin_meas = std::clamp(std::sin(steer) * (1.0 + e_r) / (1.0 + e_t), -1.0, 1.0);
      const estimation::MotionInput u(s_meas, std::asin(sin_meas), truth(3));
      odom = plant.propagate(odom, u);
      const int parts = std::max(1, static_cast<int>(std::ceil(std::abs(s_meas) / kPredictStepM)));
      for (int k = 0; k < parts; ++k) {
        filter.predict(estimation::MotionInput(s_meas / parts, u(1), truth(3)));
      }
      result.min_true_clearance_m = std::min(result.min_true_clearance_m,
                                             true_clearance(surfaces, truth.head<3>(), wheelbase));
    };
    // A rotation is a K-turn (planning/exploration_moves.hpp): full-lock arcs, forward then
    // reverse with the opposite lock, each turning the body the same way.
    planning::ExplorationMoves moves;
    if (!planning::action_moves(action, wheelbase, max_steer, kturn_arc, moves)) {
      throw std::invalid_argument("explore: a rotation of " +
                                  std::to_string(action.rotate_rad / kRadPerDeg) +
                                  " deg needs more K-turn arcs than a move list holds (raise "
                                  "explore.kturn_arc_m)");
    }
    for (int k = 0; k < moves.count; ++k) drive(moves.moves[k].travel_m, moves.moves[k].steer_rad);
    const estimation::PoseEstimate predicted =
        planning::add_action_noise(filter.pose(), action, sigma_t, sigma_r, wheelbase);
    if (rotation) {
      ++result.rotations;
    } else {
      ++result.translations;
    }
    filter.set_pose(predicted);
    ++result.steps;

    // Observe and update (images only after a translation, 2003 V).
    ExploreStep rec;
    rec.rotation = rotation;
    if (!rotation) {
      const double pan = std::clamp(filter.pan_to_map_heading(), pan_min, pan_max);
      renderer.render(Pose2{truth(0), truth(1), truth(2)}, pan, left, right);
      const estimation::FilterUpdateStats stats = filter.update(left, pan, never);
      rec.accepted = stats.accepted;
      accepted_sum += stats.accepted;
      filter.update_map();
      if (stereo.process(left, right, pan, 0, seen) == estimation::StereoStatus::kOk) {
        bumper.add(seen.points, filter.pose().mean, sensor, min_range);
      }
    }
    rec.truth = truth.head<3>();
    rec.filter = filter.pose().mean;
    rec.odometry = odom.head<3>();
    rec.filter_error_m = (rec.filter.head<2>() - rec.truth.head<2>()).norm();
    rec.odom_error_m = (rec.odometry.head<2>() - rec.truth.head<2>()).norm();
    rec.images = filter.images();
    f_sum += rec.filter_error_m;
    o_sum += rec.odom_error_m;
    result.max_distance_m =
        std::max(result.max_distance_m, (rec.truth.head<2>() - start.head<2>()).norm());
    result.trajectory.push_back(rec);
  }
  if (result.stop == "steps" && filter.images() >= max_images) result.stop = "images";
  result.images = filter.images();
  result.landmarks = static_cast<int>(filter.landmarks().size());
  result.usable_landmarks = filter.usable_landmarks();
  if (result.steps > 0) {
    const double n = static_cast<double>(result.steps);
    result.filter_error_mean_m = f_sum / n;
    result.odom_error_mean_m = o_sum / n;
    result.efficiency = result.images / n;
    result.filter_error_final_m = result.trajectory.back().filter_error_m;
    result.odom_error_final_m = result.trajectory.back().odom_error_m;
  }
  if (result.translations > 0) result.accepted_mean = accepted_sum / result.translations;
  return result;
}

nlohmann::ordered_json explore_section(const ExploreResult* r) {
  using Json = nlohmann::ordered_json;
  const auto num = [&](double v) {
    return r != nullptr && r->steps > 0 && std::isfinite(v) ? Json(v) : Json(nullptr);
  };
  Json j;
  j["policy"] = r != nullptr ? Json(to_string(r->policy)) : Json(nullptr);
  j["images"] = r != nullptr ? Json(r->images) : Json(nullptr);
  j["steps"] = r != nullptr ? Json(r->steps) : Json(nullptr);
  j["filter_error_mean_m"] = num(r ? r->filter_error_mean_m : 0.0);
  j["odom_error_mean_m"] = num(r ? r->odom_error_mean_m : 0.0);
  j["efficiency"] = num(r ? r->efficiency : 0.0);
  j["max_distance_m"] = num(r ? r->max_distance_m : 0.0);
  j["stop"] = r != nullptr ? Json(r->stop) : Json(nullptr);
  j["stop_clearance_m"] =
      r != nullptr && r->stop == "unsafe" ? Json(r->stop_clearance_m) : Json(nullptr);
  j["stop_point"] = r != nullptr && r->stop == "unsafe"
                        ? Json({r->stop_point.x(), r->stop_point.y()})
                        : Json(nullptr);
  // Whether the point that stopped the run lies on a true surface (a real obstacle) or not (a
  // stereo error the bumper took for one).
  j["stop_point_surface_distance_m"] =
      r != nullptr && r->stop == "unsafe" ? Json(r->stop_point_true_clearance_m) : Json(nullptr);
  j["min_true_clearance_m"] = r != nullptr ? Json(r->min_true_clearance_m) : Json(nullptr);
  j["rotations"] = r != nullptr ? Json(r->rotations) : Json(nullptr);
  j["translations"] = r != nullptr ? Json(r->translations) : Json(nullptr);
  j["filter_error_final_m"] = num(r ? r->filter_error_final_m : 0.0);
  j["odom_error_final_m"] = num(r ? r->odom_error_final_m : 0.0);
  j["accepted_mean"] = r != nullptr && r->translations > 0 ? Json(r->accepted_mean) : Json(nullptr);
  j["landmarks"] = r != nullptr ? Json(r->landmarks) : Json(nullptr);
  j["usable_landmarks"] = r != nullptr ? Json(r->usable_landmarks) : Json(nullptr);
  j["start"] = r != nullptr ? Json({r->start.x(), r->start.y(), r->start.z() * 180.0 / M_PI})
                            : Json(nullptr);
  return j;
}

}  // namespace scooter::sim
