// scooter-sim --scenario explore (issue 10 item 6; Sim and Dudek 2003 V, VI-A): the scooter
// builds the interpolated visual map on its own with one of the six exploration policies, in
// the paper's Plan-Act-Observe-Update loop: plan the next primitive from the filter's pose,
// check it with the stereo safety bumper, act with the paper's odometry noise (1 % of a
// translation, 2 % of a rotation, one draw per action), observe (the left image, the pan head
// turned to the map heading; images only after a translation), update the EKF and the map.
// Until the map holds explore.max_images images, the next action is unsafe, or
// explore.max_steps actions. Lockstep and deterministic for a seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "planning/exploration.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct ExploreOptions {
  uint64_t seed = 1;
  planning::ExplorationPolicy policy = planning::ExplorationPolicy::kSeedSpreader;
  // Default: the world's start; for SeedSpreader the south-west corner (in the map heading's
  // frame) of the explore.seed_width_m square about it (2003 VI-A: it starts in a corner).
  std::optional<Eigen::Vector3d> start;
};

struct ExploreStep {
  bool rotation = false;
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();
  Eigen::Vector3d filter = Eigen::Vector3d::Zero();
  Eigen::Vector3d odometry = Eigen::Vector3d::Zero();
  double filter_error_m = 0.0, odom_error_m = 0.0;
  int images = 0;    // in the map after the step
  int accepted = 0;  // observations fused by the step's update (0 after a rotation)
};

struct ExploreResult {
  planning::ExplorationPolicy policy = planning::ExplorationPolicy::kSeedSpreader;
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  int images = 0;  // in the visual map at the end, the start image included
  int steps = 0;   // actions executed (rotations and translations)
  int rotations = 0, translations = 0;
  double filter_error_mean_m = 0.0, odom_error_mean_m = 0.0;  // over the steps
  double filter_error_final_m = 0.0, odom_error_final_m = 0.0;
  double efficiency = 0.0;        // images per step (2003 Table I)
  double max_distance_m = 0.0;    // of the true pose from the start
  std::string stop;               // "images", "unsafe" or "steps"
  double stop_clearance_m = 0.0;  // bumper clearance of the unsafe action (stop "unsafe")
  Eigen::Vector2d stop_point = Eigen::Vector2d::Zero();  // the bumper point that stopped it
  double stop_point_true_clearance_m = 0.0;              // its distance to the nearest true surface
  double min_true_clearance_m = 0.0;  // of the body line to the world's surfaces, ground truth
  int landmarks = 0, usable_landmarks = 0;
  double accepted_mean = 0.0;  // observations fused per translation
  std::vector<ExploreStep> trajectory;
};

// Throws std::invalid_argument when the start is not free, the pan range cannot reach the map
// heading, or a parameter is out of range (naming it).
ExploreResult run_explore(const World& world, const config::Config& config,
                          const ExploreOptions& options);

// The report's "explore" section: policy, images, steps, filter_error_mean_m,
// odom_error_mean_m, efficiency, max_distance_m (and more); every key null for nullptr.
nlohmann::ordered_json explore_section(const ExploreResult* result);

}  // namespace scooter::sim
