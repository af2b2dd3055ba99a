// The relocalize scenario (see relocalize.hpp).
#include "sim/scooter_sim/relocalize.hpp"

#include <algorithm>
#include <cmath>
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

RelocalizeSet run_set(const std::string& condition, estimation::VisualMap& map,
                      StereoRenderer& renderer, const std::vector<Pose2>& poses,
                      double success_radius_m) {
  RelocalizeSet set;
  set.condition = condition;
  cv::Mat left, right;
  std::vector<double> errors;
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
      errors.push_back(t.error_m);
      ++set.estimated;
      if (t.error_m <= success_radius_m) ++set.successes;
    }
    set.trials.push_back(t);
  }
  if (!errors.empty()) {
    double sum = 0.0;
    for (const double e : errors) sum += e;
    set.pos_error_mean_m = sum / static_cast<double>(errors.size());
    std::vector<double> sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    const size_t n = sorted.size();
    set.pos_error_median_m = n % 2 == 1 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    set.pos_error_max_m = sorted.back();
  }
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
  // The heading is that of the training grid and taken as known: no heading is recovered.
  j["heading_error_mean_deg"] = nullptr;
  return j;
}

}  // namespace

estimation::VisualMapParams visual_map_params(const config::Config& config) {
  estimation::VisualMapParams p;
  p.attention.window_px = static_cast<int>(config.get_int("visual_map.window_px"));
  p.attention.suppression_px = static_cast<int>(config.get_int("visual_map.suppression_px"));
  p.attention.max_candidates = static_cast<int>(config.get_int("visual_map.max_candidates"));
  p.attention.min_density_fraction = config.get_double("visual_map.min_density_fraction");
  p.patch_px = static_cast<int>(config.get_int("visual_map.patch_px"));
  p.subtract_mean = config.get_bool("visual_map.subtract_mean");
  p.pca_dims = static_cast<int>(config.get_int("visual_map.pca_dims"));
  p.search_px = static_cast<int>(config.get_int("visual_map.search_px"));
  p.attention.border_px = p.patch_px / 2 + p.search_px;
  p.match_threshold = config.get_double("visual_map.match_threshold");
  p.min_observations = static_cast<int>(config.get_int("visual_map.min_observations"));
  p.landmark_rank = static_cast<int>(config.get_int("visual_map.landmark_rank"));
  p.image_weight_per_px = config.get_double("visual_map.image_weight_per_px");
  p.pose_weight_per_m = config.get_double("visual_map.pose_weight_per_m");
  p.max_iterations = static_cast<int>(config.get_int("visual_map.max_iterations"));
  p.convergence_m = config.get_double("visual_map.convergence_m");
  p.outlier_scale = config.get_double("visual_map.outlier_scale");
  p.min_sigma_m = config.get_double("visual_map.min_sigma_m");
  return p;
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
  Json per = Json::array();
  for (const RelocalizeSet* s : {taught, moved}) {
    if (s == nullptr) continue;
    for (const RelocalizeTrial& t : s->trials) {
      per.push_back(
          {{"condition", s->condition},
           {"x", t.truth.x},
           {"y", t.truth.y},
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
