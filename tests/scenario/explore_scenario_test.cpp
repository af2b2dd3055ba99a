// The explore scenario (issue 10 item 6; Sim and Dudek 2003 V, VI-A) on exploration_room: the
// Plan-Act-Observe-Update loop with the paper's odometry noise keeps the filter nearer the
// truth than odometry and stops at the image cap; the stereo bumper stops a run before a wall;
// the step cap; the report section, null for other scenarios; a start too near a wall refused.
// The image cap is lowered (explore.max_images = 60, not the paper's 200) to keep the test
// within about a minute on a busy machine; scripts/explore-results runs the full 200.
#include <gtest/gtest.h>

#include <cstdlib>
#include <stdexcept>
#include <string>

#include "config/loader.hpp"
#include "sim/scooter_sim/explore_run.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/report.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

config::Config explore_config(std::vector<std::string> overrides) {
  return config::load_config(source_dir() + "/config/sim.toml", overrides);
}

TEST(ExploreScenario, ConcentricSeed1FilterBeatsOdometryAndStopsAtTheImageCap) {
  const config::Config config = explore_config({"explore.max_images=60"});
  const World world = load_world(source_dir() + "/sim/worlds/exploration_room.toml");
  ExploreOptions options;
  options.seed = 1;
  options.policy = planning::ExplorationPolicy::kConcentric;
  const ExploreResult r = run_explore(world, config, options);
  EXPECT_EQ(r.stop, "images");
  EXPECT_EQ(r.images, 60);
  EXPECT_EQ(r.steps, static_cast<int>(r.trajectory.size()));
  EXPECT_EQ(r.steps, r.rotations + r.translations);
  EXPECT_LT(r.steps, 3000);
  EXPECT_EQ(r.trajectory.back().images, 60);
  // Images only after translations, one at most per translation.
  EXPECT_LE(r.images - 1, r.translations);
  EXPECT_GT(r.efficiency, 0.1);
  EXPECT_LE(r.efficiency, 1.0);
  EXPECT_GT(r.max_distance_m, 0.5);
  EXPECT_LT(r.max_distance_m, 3.0);
  EXPECT_GT(r.min_true_clearance_m, 0.0) << "never touched a wall";
  EXPECT_GT(r.usable_landmarks, 10);
  EXPECT_GT(r.accepted_mean, 3.0);
  EXPECT_GT(r.odom_error_mean_m, 0.0);
  EXPECT_LT(r.filter_error_mean_m, r.odom_error_mean_m);

  // The report's section carries the contract's keys with the run's figures.
  LockstepOptions lo;
  lo.scenario = Scenario::kExplore;
  lo.seed = 1;
  LockstepResult lr;
  lr.explore = r;
  const auto report = make_report(world, lo, lr);
  const auto& s = report.at("explore");
  EXPECT_EQ(s.at("policy"), "concentric");
  EXPECT_EQ(s.at("images"), 60);
  EXPECT_EQ(s.at("steps"), r.steps);
  EXPECT_DOUBLE_EQ(s.at("filter_error_mean_m").get<double>(), r.filter_error_mean_m);
  EXPECT_DOUBLE_EQ(s.at("odom_error_mean_m").get<double>(), r.odom_error_mean_m);
  EXPECT_DOUBLE_EQ(s.at("efficiency").get<double>(), r.efficiency);
  EXPECT_DOUBLE_EQ(s.at("max_distance_m").get<double>(), r.max_distance_m);
  EXPECT_TRUE(report.at("teach").at("distance_m").is_null());
  EXPECT_TRUE(report.at("relocalize").at("trials").is_null());
}

TEST(ExploreScenario, TheBumperStopsARunHeadingForAWallAndTheStepCapStopsAnother) {
  const World world = load_world(source_dir() + "/sim/worlds/exploration_room.toml");
  // SeedSpreader's first lane runs +x: started 1.5 m from the east wall of the first room
  // (x = 6) it must stop before the wall on the stereo points, without touching it.
  const config::Config config = explore_config({});
  ExploreOptions options;
  options.seed = 2;
  options.policy = planning::ExplorationPolicy::kSeedSpreader;
  options.start = Eigen::Vector3d(4.5, 1.0, 0.0);
  const ExploreResult r = run_explore(world, config, options);
  EXPECT_EQ(r.stop, "unsafe");
  EXPECT_LT(r.stop_clearance_m, config.get_double("explore.safety_margin_m"));
  EXPECT_GT(r.min_true_clearance_m, 0.1);
  EXPECT_GT(r.steps, 0);
  EXPECT_LT(r.trajectory.back().truth.x(), 6.0 - 0.2);

  const config::Config capped = explore_config({"explore.max_steps=7"});
  ExploreOptions star;
  star.policy = planning::ExplorationPolicy::kStar;
  const ExploreResult s = run_explore(world, capped, star);
  EXPECT_EQ(s.stop, "steps");
  EXPECT_EQ(s.steps, 7);
  // Deterministic: the same world, seed and configuration give the same run.
  const ExploreResult again = run_explore(world, capped, star);
  ASSERT_EQ(again.trajectory.size(), s.trajectory.size());
  for (size_t i = 0; i < s.trajectory.size(); ++i) {
    EXPECT_EQ(again.trajectory[i].filter, s.trajectory[i].filter);
    EXPECT_EQ(again.trajectory[i].truth, s.trajectory[i].truth);
  }
}

TEST(ExploreScenario, OtherScenariosCarryTheSectionWithNullKeys) {
  const auto s = explore_section(nullptr);
  for (const char* key : {"policy", "images", "steps", "filter_error_mean_m", "odom_error_mean_m",
                          "efficiency", "max_distance_m"}) {
    ASSERT_TRUE(s.contains(key)) << key;
    EXPECT_TRUE(s.at(key).is_null()) << key;
  }
  const World world = load_world(source_dir() + "/sim/worlds/exploration_room.toml");
  LockstepOptions lo;
  lo.scenario = Scenario::kTeach;
  const auto report = make_report(world, lo, LockstepResult{});
  ASSERT_TRUE(report.contains("explore"));
  EXPECT_TRUE(report.at("explore").at("images").is_null());
}

TEST(ExploreScenario, RefusesAStartTooNearAWall) {
  const World world = load_world(source_dir() + "/sim/worlds/exploration_room.toml");
  ExploreOptions options;
  options.start = Eigen::Vector3d(5.8, 1.0, 0.0);  // the front wheel 0.2 m from x = 6
  try {
    run_explore(world, explore_config({}), options);
    ADD_FAILURE() << "a start at the wall was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("explore.safety_margin_m"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::sim
