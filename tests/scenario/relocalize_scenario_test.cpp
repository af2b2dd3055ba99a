// scooter-sim --scenario relocalize as the program runs it: a visual map trained on the 20 cm
// grid over 2 m x 2 m of the lab world, 30 random test positions with no prior pose, in the
// taught world and with the world's moved box (Sim and Dudek 2001 section VII); both of the
// paper's mean errors are bars.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/relocalize.hpp"
#include "sim/scooter_sim/report.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

TEST(RelocalizeScenario, LabPositionsWithoutAPriorBeatThePapersMeanError) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  RelocalizeOptions options;
  options.seed = 1;
  options.centre = Eigen::Vector2d(1.8, 2.4);  // the desks keep clear of the square
  const RelocalizeResult r = run_relocalize(world, config, options);
  EXPECT_EQ(r.training_images, 121);
  EXPECT_GT(r.map.landmarks, 50);
  ASSERT_EQ(r.taught.trials.size(), 30u);
  // Measured on seed 1 with the integrating renderer and the refinement: 30/30 within 0.2 m,
  // mean 0.018 m; with the desk island moved 30/30, mean 0.021 m (docs/results.md; the merge
  // alone 0.044 m and 0.067 m). The bars: the paper's 6.3 cm (31 % of the spacing) in the taught
  // world and its 9.4 cm with an object moved.
  EXPECT_EQ(r.taught.estimated, 30);
  EXPECT_GE(r.taught.successes, 27);
  EXPECT_LT(r.taught.pos_error_mean_m, 0.063);
  ASSERT_TRUE(r.moved.has_value());
  EXPECT_GE(r.moved->estimated, 28);
  EXPECT_GE(r.moved->successes, 26);
  EXPECT_LT(r.moved->pos_error_mean_m, 0.094);
  // Unknown heading (within the pan range less 10 deg), recovered by sweeping the pan head for
  // the least consistency measure M (001 VI-A), the yaw left refined. Measured with the
  // integrating renderer: heading error mean 3.5 deg, max 83.7 deg (one view of least M is of
  // another part of the room; the merge alone: 4.8 and 83.7 deg), position mean 0.093 m. The
  // max bar fails: open (docs/results.md).
  ASSERT_TRUE(r.heading.has_value());
  EXPECT_GE(r.heading->estimated, 28);
  ASSERT_TRUE(r.heading->heading_error_mean_deg.has_value());
  EXPECT_LT(*r.heading->heading_error_mean_deg, 4.0);
  EXPECT_LT(*r.heading->heading_error_max_deg, 15.0);
  EXPECT_LT(r.heading->pos_error_mean_m, 0.35);

  // The report: the relocalize section with the contract's keys; the same seed gives the same
  // report bit for bit.
  LockstepOptions lo;
  lo.scenario = Scenario::kRelocalize;
  lo.seed = 1;
  LockstepResult lr;
  lr.relocalize = r;
  const auto report = make_report(world, lo, lr);
  const auto& s = report.at("relocalize");
  EXPECT_EQ(s.at("trials"), 30);
  EXPECT_DOUBLE_EQ(s.at("pos_error_mean_m").get<double>(), r.taught.pos_error_mean_m);
  EXPECT_DOUBLE_EQ(s.at("heading_error_mean_deg").get<double>(),
                   *r.heading->heading_error_mean_deg);
  EXPECT_TRUE(report.at("teach").at("distance_m").is_null());
  LockstepResult again;
  again.relocalize = run_relocalize(world, config, options);
  EXPECT_EQ(make_report(world, lo, again).dump(), report.dump());
}

TEST(RelocalizeScenario, OtherScenariosCarryTheSectionWithNullKeys) {
  const auto s = relocalize_section(nullptr);
  for (const char* key :
       {"trials", "success_rate", "pos_error_mean_m", "heading_error_mean_deg", "grid"}) {
    ASSERT_TRUE(s.contains(key)) << key;
    EXPECT_TRUE(s.at(key).is_null()) << key;
  }
}

TEST(RelocalizeScenario, RefusesASquareThatReachesIntoABox) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  RelocalizeOptions options;
  options.centre = Eigen::Vector2d(3.0, 1.0);  // on the south desks
  try {
    run_relocalize(world, config, options);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("grid position"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("lab.toml"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::sim
