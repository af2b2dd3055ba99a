// The visual-map EKF (issue 10 item 5) along the lawn-mower path through lab's trained square,
// as visual_map_filter_bench --seeds runs it: the filter beats odometry with the paper's noise
// (Sim and Dudek 2003 VI-A), and the run refuses a square that leaves the free space and bad
// filter keys.
#include <gtest/gtest.h>

#include <cstdlib>
#include <stdexcept>
#include <string>

#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "sim/scooter_sim/visual_map_filter_run.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

TEST(VisualMapFilterScenario, LabPathFilterErrorBeatsOdometry) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  FilterPathOptions options;
  options.seed = 1;
  const FilterPathResult r = run_filter_path(world, config, options);
  EXPECT_EQ(r.training_images, 121);
  EXPECT_GT(r.usable_landmarks, 50);
  ASSERT_EQ(r.steps.size(), 256u);
  // Measured on seed 1 (docs/results.md): filter mean 0.010 m, max 0.024 m; odometry mean
  // 0.041 m, max 0.101 m; 21.7 observations fused per update, 100 % of the errors within the
  // 3-sigma ellipse. The run is deterministic; the bars leave room for small changes of the map.
  EXPECT_LT(r.filter_error_mean_m, 0.03);
  EXPECT_LT(r.filter_error_max_m, 0.08);
  EXPECT_LT(r.filter_error_mean_m, 0.5 * r.odom_error_mean_m);
  EXPECT_LT(r.filter_heading_error_mean_deg, r.odom_heading_error_mean_deg);
  EXPECT_GT(r.accepted_mean, 10.0);
  EXPECT_LT(r.updates_without_fusion, 5);
  EXPECT_GT(r.within_3_sigma, 0.9);
}

TEST(VisualMapFilterScenario, RefusesASquareInTheDesksAPathOutOfItAndBadKeys) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  FilterPathOptions options;
  options.centre = Eigen::Vector2d(1.5, 1.8);  // the robot start: its square meets the desks
  try {
    run_filter_path(world, config, options);
    ADD_FAILURE() << "a square into the desks was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("grid position"), std::string::npos) << e.what();
  }
  options = FilterPathOptions{};
  options.lanes = 12;  // the S-bends climb out of the trained square
  try {
    run_filter_path(world, config, options);
    ADD_FAILURE() << "a path out of the trained square was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("leaves the trained square"), std::string::npos)
        << e.what();
  }
  try {
    config::load_config(source_dir() + "/config/sim.toml", {"visual_map.filter_gate_base=0"});
    ADD_FAILURE() << "a gate base of 0 was accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("visual_map.filter_gate_base"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace scooter::sim
