// The visual-map EKF driven through a trained area (issue 10 item 5; Sim and Dudek 2003 IV,
// VI-A): an interpolated visual map trained on a grid of known poses at one heading (as the
// relocalize scenario does), then a lawn-mower path of forward and reverse S-bends through it,
// the filter predicted from odometry with the paper's noise (1 % of each action's travel,
// 2 % of its rotation, one draw per action) and updated from the left camera turned by the pan
// head to the map heading; filter and odometry errors against the ground truth. Lockstep and
// deterministic for a seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "config/config.hpp"
#include "estimation/visual_map_filter.hpp"
#include "sim/renderer.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct FilterPathOptions {
  uint64_t seed = 1;
  Eigen::Vector2d centre = Eigen::Vector2d(1.8, 2.4);  // of the trained square (lab's)
  double heading_rad = 0.0;                            // of the training images and the map
  double extent_m = 2.0;
  double spacing_m = 0.2;
  double pixel_noise = 2.0;         // grey levels in every image
  double translation_noise = 0.01;  // standard deviation, fraction of an action's travel
  double rotation_noise = 0.02;     // standard deviation, fraction of an action's rotation
  double action_m = 0.8;            // one action: an arc of constant steering this long
  double steering_deg = 25.0;       // of the S-bends
  int lanes = 8;                    // S-bends out (then as many back)
  double step_m = 0.1;              // odometry step and image interval along an action
  bool update_map = true;           // 2003 IV-B: images where none is near join the map
};

struct FilterPathStep {
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();
  Eigen::Vector3d filter = Eigen::Vector3d::Zero();
  Eigen::Vector3d odometry = Eigen::Vector3d::Zero();
  double filter_error_m = 0.0, odometry_error_m = 0.0;
  double filter_sigma_m = 0.0;  // sqrt of the position covariance's trace
  estimation::FilterUpdateStats update;
};

struct FilterPathResult {
  int training_images = 0;
  int landmarks = 0, usable_landmarks = 0;  // after training
  int images_added = 0;                     // by the map update along the path
  double path_length_m = 0.0;
  std::vector<FilterPathStep> steps;
  double filter_error_mean_m = 0.0, filter_error_max_m = 0.0, filter_error_final_m = 0.0;
  double odom_error_mean_m = 0.0, odom_error_max_m = 0.0, odom_error_final_m = 0.0;
  double filter_heading_error_mean_deg = 0.0, odom_heading_error_mean_deg = 0.0;
  double accepted_mean = 0.0;  // observations fused per update
  int updates_without_fusion = 0;
  // Error in 3 sigma of the filter's position covariance (consistency), fraction of steps.
  double within_3_sigma = 0.0;
};

// Throws std::invalid_argument when the path or the grid leaves the free space of the world.
FilterPathResult run_filter_path(const World& world, const config::Config& config,
                                 const FilterPathOptions& options);

}  // namespace scooter::sim
