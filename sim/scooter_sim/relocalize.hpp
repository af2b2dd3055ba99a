// scooter-sim --scenario relocalize: localization without a starting pose from the visual map
// (issue 10; Sim and Dudek 2001 section VII). Training images on a grid of positions at a fixed
// heading (20 cm over 2 m x 2 m) from the simulator's renderer (the left camera), then random
// test positions inside the trained square, once in the taught world and once with the
// world's [[repeat.move]] boxes moved. Deterministic for a seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "config/config.hpp"
#include "estimation/visual_map.hpp"
#include "sim/geometry.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct RelocalizeOptions {
  uint64_t seed = 1;
  std::optional<Eigen::Vector2d> centre;  // of the trained square; default: the robot start
  std::optional<double> heading_rad;      // training and test heading; default: the start's
  double extent_m = 2.0;                  // edge of the trained square
  double spacing_m = 0.2;                 // grid spacing
  int trials = 30;                        // test positions per set
  double pixel_noise = 2.0;               // grey levels of sensor noise in every image
  double clearance_m = 0.15;  // grid and test positions (front wheel and camera) from surfaces
  // Unknown heading: the test positions again, each at a random heading within the pan range
  // less this margin, recovered by sweeping the pan head (001 VI-A): coarse steps over the
  // whole range, then fine steps about the best.
  bool recover_heading = true;
  double heading_margin_deg = 10.0;
  double sweep_coarse_deg = 10.0;
  double sweep_fine_deg = 2.0;
};

struct RelocalizeTrial {
  Pose2 truth;
  bool estimated = false;
  Eigen::Vector2d estimate = Eigen::Vector2d::Zero();
  double error_m = 0.0;
  double sigma_m = 0.0;  // sqrt(trace) of the merged covariance
  int candidates = 0, matches = 0, inliers = 0;
  // Unknown-heading trials: the heading recovered and its error, and the pan it was seen at.
  std::optional<double> heading_error_deg;
  double heading_estimate_rad = 0.0;
  double pan_rad = 0.0;
};

struct RelocalizeSet {
  std::string condition;  // "taught" or "moved"
  std::vector<RelocalizeTrial> trials;
  int estimated = 0;
  int successes = 0;              // estimated within success_radius_m
  double pos_error_mean_m = 0.0;  // over the estimated trials
  double pos_error_median_m = 0.0;
  double pos_error_max_m = 0.0;
  std::optional<double> heading_error_mean_deg;  // the unknown-heading set only
  std::optional<double> heading_error_max_deg;
};

struct RelocalizeResult {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double heading_rad = 0.0;
  double extent_m = 0.0, spacing_m = 0.0;
  double success_radius_m = 0.0;  // one grid spacing
  int training_images = 0;
  estimation::VisualMapStats map;
  RelocalizeSet taught;
  std::optional<RelocalizeSet> moved;    // nullopt when the world moves no box
  std::optional<RelocalizeSet> heading;  // unknown heading (RelocalizeOptions::recover_heading)
  double pan_min_rad = 0.0, pan_max_rad = 0.0;
};

// The visual map's parameters from the visual_map.* keys.
estimation::VisualMapParams visual_map_params(const config::Config& config);

// Throws std::invalid_argument (a grid or test position too near a surface, bad options).
RelocalizeResult run_relocalize(const World& world, const config::Config& config,
                                const RelocalizeOptions& options);

// The report's "relocalize" section (DESIGN.md section 9); every key null without a result.
nlohmann::ordered_json relocalize_section(const RelocalizeResult* result);

}  // namespace scooter::sim
