// The relocalize scenario (see relocalize.hpp).
#include "sim/scooter_sim/relocalize.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "app/daemon_options.hpp"
#include "sim/random.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"

namespace scooter::sim {
namespace {

using Json = nlohmann::ordered_json;

std::string format_xy(const Eigen::Vector2d& p) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "(%.2f, %.2f)", p.x(), p.y());
  return buffer;
}

// The front wheel and the camera both keep clearance from every surface of both phases and
// stay out of every box.
void check_position(const World& world, const CameraModel& camera, const Pose2& pose,
                    double clearance_m, const char* what) {
  const Eigen::Vector2d wheel(pose.x, pose.y);
  const Eigen::Vector2d cam =
      wheel + Eigen::Vector2d(std::cos(pose.theta) * camera.head_offset_x_m -
                                  std::sin(pose.theta) * camera.head_offset_y_m,
                              std::sin(pose.theta) * camera.head_offset_x_m +
                                  std::cos(pose.theta) * camera.head_offset_y_m);
  for (const Phase phase : {Phase::kTeach, Phase::kRepeat}) {
    for (size_t b = 0; b < world.boxes.size(); ++b) {
      const Rectangle r = world.box_rectangle(b, phase);
      if (r.contains(wheel) || r.contains(cam)) {
        throw std::invalid_argument(std::string("relocalize: ") + what + " " + format_xy(wheel) +
                                    " is inside box " + std::to_string(b) + " of " + world.source +
                                    "; move the trained square (--area)");
      }
    }
    for (const Surface& s : world.surfaces(phase)) {
      const double d =
          std::min(point_segment_distance(wheel, s.a, s.b), point_segment_distance(cam, s.a, s.b));
      if (d < clearance_m) {
        throw std::invalid_argument(std::string("relocalize: ") + what + " " + format_xy(wheel) +
                                    " is " + std::to_string(d) + " m from a surface of " +
                                    world.source + " (at least " + std::to_string(clearance_m) +
                                    " m expected); move the trained square (--area)");
      }
    }
  }
}

void summarize(RelocalizeSet& set, double success_radius_m) {
  std::vector<double> errors;
  double heading_sum = 0.0, heading_max = 0.0;
  int headings = 0;
  set.estimated = 0;
  set.successes = 0;
  for (const RelocalizeTrial& t : set.trials) {
    if (!t.estimated) continue;
    errors.push_back(t.error_m);
    ++set.estimated;
    if (t.error_m <= success_radius_m) ++set.successes;
    if (t.heading_error_deg) {
      heading_sum += *t.heading_error_deg;
      heading_max = std::max(heading_max, *t.heading_error_deg);
      ++headings;
    }
  }
  if (!errors.empty()) {
    double sum = 0.0;
    for (const double e : errors) sum += e;
    set.pos_error_mean_m = sum / static_cast<double>(errors.size());
    std::sort(errors.begin(), errors.end());
    const size_t n = errors.size();
    set.pos_error_median_m = n % 2 == 1 ? errors[n / 2] : 0.5 * (errors[n / 2 - 1] + errors[n / 2]);
    set.pos_error_max_m = errors.back();
  }
  if (headings > 0) {
    set.heading_error_mean_deg = heading_sum / headings;
    set.heading_error_max_deg = heading_max;
  }
}

RelocalizeSet run_set(const std::string& condition, estimation::VisualMap& map,
                      StereoRenderer& renderer, const std::vector<Pose2>& poses,
                      double success_radius_m) {
  RelocalizeSet set;
  set.condition = condition;
  cv::Mat left, right;
  for (const Pose2& pose : poses) {
    renderer.render(pose, 0.0, left, right);
    const estimation::Localization loc = map.localize(left);
    RelocalizeTrial t;
    t.truth = pose;
    t.candidates = loc.candidates;
    t.matches = static_cast<int>(loc.matches.size());
    t.inliers = loc.inliers;
    if (loc.estimate) {
      t.estimated = true;
      t.estimate = loc.estimate->position;
      t.error_m = (t.estimate - Eigen::Vector2d(pose.x, pose.y)).norm();
      t.sigma_m = std::sqrt(loc.estimate->covariance.trace());
    }
    set.trials.push_back(t);
  }
  summarize(set, success_radius_m);
  return set;
}

Eigen::Vector2d rotate(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

// Sim and Dudek 001 VI-A with the pan head instead of turning on the spot: an image at every
// pan of a coarse sweep, then finer about the best; the pan of least M turns the camera to the
// training heading h less the refined yaw e, so the body heading is h - pan + e. The map's position
// is that of a training robot whose camera stands where ours does; the front wheel follows from the
// head offset.
RelocalizeSet run_heading_set(estimation::VisualMap& map, StereoRenderer& renderer,
                              const std::vector<Pose2>& poses, const RelocalizeResult& r,
                              const RelocalizeOptions& o) {
  RelocalizeSet set;
  set.condition = "unknown heading";
  const CameraModel& cam = renderer.camera();
  const Eigen::Vector2d offset(cam.head_offset_x_m, cam.head_offset_y_m);
  constexpr double kRad = M_PI / 180.0;
  cv::Mat left, right;
  for (const Pose2& pose : poses) {
    struct Look {
      double pan;
      estimation::Localization loc;
    };
    std::vector<Look> looks;
    const estimation::CameraYaw yaw{cam.focal_px, cam.cx_px, cam.cy_px};
    const auto look = [&](double pan) {
      renderer.render(pose, pan, left, right);
      looks.push_back({pan, map.localize(left, yaw)});
    };
    const auto best = [&]() {
      std::vector<double> m;
      for (const Look& l : looks)
        m.push_back(l.loc.estimate ? l.loc.consistency : std::numeric_limits<double>::infinity());
      return estimation::most_consistent(m);
    };
    for (double pan = r.pan_min_rad; pan <= r.pan_max_rad + 1e-9;
         pan += o.sweep_coarse_deg * kRad) {
      look(pan);
    }
    int b = best();
    if (b >= 0) {
      const double centre = looks[static_cast<size_t>(b)].pan;
      const int n = static_cast<int>(std::floor(o.sweep_coarse_deg / o.sweep_fine_deg));
      for (int k = -n + 1; k < n; ++k) {
        const double pan = centre + k * o.sweep_fine_deg * kRad;
        if (k != 0 && pan >= r.pan_min_rad && pan <= r.pan_max_rad) look(pan);
      }
      b = best();
    }
    RelocalizeTrial t;
    t.truth = pose;
    if (b >= 0) {
      const Look& l = looks[static_cast<size_t>(b)];
      t.candidates = l.loc.candidates;
      t.matches = static_cast<int>(l.loc.matches.size());
      t.inliers = l.loc.inliers;
      t.estimated = true;
      t.pan_rad = l.pan;
      // The camera's world heading is theta + pan, turned left of the training heading by
      // the refined yaw (0 when the refinement did not succeed).
      t.heading_estimate_rad = wrap_angle(r.heading_rad - l.pan + l.loc.yaw_rad);
      t.estimate = l.loc.estimate->position + rotate(r.heading_rad, offset) -
                   rotate(t.heading_estimate_rad, offset);
      t.error_m = (t.estimate - Eigen::Vector2d(pose.x, pose.y)).norm();
      t.sigma_m = std::sqrt(l.loc.estimate->covariance.trace());
      t.heading_error_deg = std::abs(wrap_angle(t.heading_estimate_rad - pose.theta)) / kRad;
    }
    set.trials.push_back(t);
  }
  summarize(set, r.success_radius_m);
  return set;
}

Json set_json(const RelocalizeSet* s, double success_radius_m) {
  Json j;
  const bool have = s != nullptr && !s->trials.empty();
  j["trials"] = s != nullptr ? Json(s->trials.size()) : Json(nullptr);
  j["estimated"] = s != nullptr ? Json(s->estimated) : Json(nullptr);
  j["success_rate"] =
      have ? Json(static_cast<double>(s->successes) / static_cast<double>(s->trials.size()))
           : Json(nullptr);
  j["success_radius_m"] = have ? Json(success_radius_m) : Json(nullptr);
  const bool err = have && s->estimated > 0;
  j["pos_error_mean_m"] = err ? Json(s->pos_error_mean_m) : Json(nullptr);
  j["pos_error_median_m"] = err ? Json(s->pos_error_median_m) : Json(nullptr);
  j["pos_error_max_m"] = err ? Json(s->pos_error_max_m) : Json(nullptr);
  j["heading_error_mean_deg"] =
      s != nullptr && s->heading_error_mean_deg ? Json(*s->heading_error_mean_deg) : Json(nullptr);
  j["heading_error_max_deg"] =
      s != nullptr && s->heading_error_max_deg ? Json(*s->heading_error_max_deg) : Json(nullptr);
  return j;
}

}  // namespace

estimation::VisualMapParams visual_map_params(const config::Config& config) {
  return app::visual_map_params(config);
}

RelocalizeResult run_relocalize(const World& world, const config::Config& config,
                                const RelocalizeOptions& options) {
  if (!(options.spacing_m > 0.0) || !(options.extent_m >= options.spacing_m) ||
      options.trials < 1) {
    throw std::invalid_argument(
        "relocalize: the grid needs a positive spacing no larger than its extent and at least "
        "one trial");
  }
  RelocalizeResult result;
  result.centre = options.centre.value_or(Eigen::Vector2d(world.start.x, world.start.y));
  result.heading_rad = options.heading_rad.value_or(world.start.theta);
  result.extent_m = options.extent_m;
  result.spacing_m = options.spacing_m;
  result.success_radius_m = options.spacing_m;

  const app::DaemonOptions daemon_opts = app::daemon_options(config);
  const CameraModel camera = camera_model(daemon_opts.stereo);
  RenderOptions render;
  render.noise_sigma = options.pixel_noise;
  render.noise_seed = mix64(options.seed ^ 0x7e10ca1ULL);
  StereoRenderer renderer(world, Phase::kTeach, camera, render);

  // Sim and Dudek VII: training images on a grid at one heading.
  const int steps = static_cast<int>(std::floor(options.extent_m / options.spacing_m + 1e-9));
  const Eigen::Vector2d corner = result.centre - Eigen::Vector2d::Constant(0.5 * options.extent_m);
  std::vector<estimation::TrainingImage> training;
  cv::Mat left, right;
  for (int iy = 0; iy <= steps; ++iy) {
    for (int ix = 0; ix <= steps; ++ix) {
      const Pose2 pose{corner.x() + ix * options.spacing_m, corner.y() + iy * options.spacing_m,
                       result.heading_rad};
      check_position(world, camera, pose, options.clearance_m, "grid position");
      renderer.render(pose, 0.0, left, right);
      training.push_back({left.clone(), Eigen::Vector2d(pose.x, pose.y)});
    }
  }
  result.training_images = static_cast<int>(training.size());
  estimation::VisualMap map(training, visual_map_params(config));
  result.map = map.stats();

  // Test positions uniformly inside the trained square (the same for both conditions).
  Rng rng(mix64(options.seed));
  std::vector<Pose2> tests;
  for (int i = 0; i < options.trials; ++i) {
    const Pose2 pose{rng.uniform(corner.x(), corner.x() + steps * options.spacing_m),
                     rng.uniform(corner.y(), corner.y() + steps * options.spacing_m),
                     result.heading_rad};
    check_position(world, camera, pose, options.clearance_m, "test position");
    tests.push_back(pose);
  }
  result.taught = run_set("taught", map, renderer, tests, result.success_radius_m);
  if (!world.moves.empty()) {
    // Sim and Dudek VII: the same test with an object moved (the light kept, to see the move
    // alone).
    renderer.set_phase(Phase::kRepeat);
    renderer.set_light(world.light);
    result.moved = run_set("moved", map, renderer, tests, result.success_radius_m);
    renderer.set_phase(Phase::kTeach);
  }
  if (options.recover_heading) {
    result.pan_min_rad = config.get_double("head.pan_min_deg") * M_PI / 180.0;
    result.pan_max_rad = config.get_double("head.pan_max_deg") * M_PI / 180.0;
    const double margin = options.heading_margin_deg * M_PI / 180.0;
    if (result.pan_max_rad - result.pan_min_rad <= 2.0 * margin) {
      throw std::invalid_argument(
          "relocalize: the pan range head.pan_min_deg..head.pan_max_deg "
          "leaves no heading to recover within its margin");
    }
    std::vector<Pose2> turned = tests;
    for (Pose2& p : turned) {
      p.theta = wrap_angle(result.heading_rad -
                           rng.uniform(result.pan_min_rad + margin, result.pan_max_rad - margin));
      check_position(world, camera, p, options.clearance_m, "test position");
    }
    result.heading = run_heading_set(map, renderer, turned, result, options);
  }
  return result;
}

Json relocalize_section(const RelocalizeResult* r) {
  const RelocalizeSet* taught = r != nullptr ? &r->taught : nullptr;
  Json j = set_json(taught, r != nullptr ? r->success_radius_m : 0.0);
  j["grid"] = r != nullptr ? Json({{"centre", {r->centre.x(), r->centre.y()}},
                                   {"heading_deg", r->heading_rad * 180.0 / M_PI},
                                   {"extent_m", r->extent_m},
                                   {"spacing_m", r->spacing_m},
                                   {"images", r->training_images}})
                           : Json(nullptr);
  j["map"] = r != nullptr ? Json({{"bootstrap_image", r->map.bootstrap_image},
                                  {"prototypes", r->map.prototypes_created},
                                  {"landmarks", r->map.landmarks},
                                  {"mean_observations", r->map.mean_observations},
                                  {"mean_cv_sigma_m", r->map.mean_cv_sigma_m}})
                          : Json(nullptr);
  const RelocalizeSet* moved = r != nullptr && r->moved ? &*r->moved : nullptr;
  j["moved"] = set_json(moved, r != nullptr ? r->success_radius_m : 0.0);
  const RelocalizeSet* heading = r != nullptr && r->heading ? &*r->heading : nullptr;
  j["unknown_heading"] = set_json(heading, r != nullptr ? r->success_radius_m : 0.0);
  // The contract's heading error: that of the unknown-heading trials (the taught and moved
  // trials are taken at the training heading, known).
  j["heading_error_mean_deg"] = heading != nullptr && heading->heading_error_mean_deg
                                    ? Json(*heading->heading_error_mean_deg)
                                    : Json(nullptr);
  Json per = Json::array();
  for (const RelocalizeSet* s : {taught, moved, heading}) {
    if (s == nullptr) continue;
    for (const RelocalizeTrial& t : s->trials) {
      per.push_back(
          {{"condition", s->condition},
           {"x", t.truth.x},
           {"y", t.truth.y},
           {"heading_deg", t.truth.theta * 180.0 / M_PI},
           {"heading_error_deg", t.heading_error_deg ? Json(*t.heading_error_deg) : Json(nullptr)},
           {"estimate", t.estimated ? Json({t.estimate.x(), t.estimate.y()}) : Json(nullptr)},
           {"error_m", t.estimated ? Json(t.error_m) : Json(nullptr)},
           {"sigma_m", t.estimated ? Json(t.sigma_m) : Json(nullptr)},
           {"candidates", t.candidates},
           {"matches", t.matches},
           {"inliers", t.inliers}});
    }
  }
  j["per_trial"] = per;
  return j;
}

}  // namespace scooter::sim
