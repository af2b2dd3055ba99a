// Standing still in TEACH on the lab world (the person on the scooter before driving off and at
// the end of the route before letting go; the head sweeps while driving, then looks ahead): the
// range-profile fixes all come from one view, so fusing them every cycle collapsed the covariance
// onto that view's bias. With the view-change gate (localization.fuse_min_*,
// estimation/view_change_gate.hpp) the estimate must hold still and keep its uncertainty for 30 s;
// with the gate open (the old behaviour) it does not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

constexpr int kTeachMode = 2;
constexpr double kStandstillS = 30.0;

// Over the last standstill (the end of the route, the map built): from its first second to
// its end, how far the estimate moved and what became of its position sigma.
struct Standstill {
  double drift_m = 0.0;
  double sigma_start_m = 0.0;
  double sigma_end_m = 0.0;
  double truth_moved_m = 0.0;
  uint64_t held_back = 0;
  uint64_t fixes_applied = 0;
};

Standstill stand_still_at_the_end(const std::vector<std::string>& overrides) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml", overrides);
  const World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeach;
  options.seed = 1;
  options.teach_standstill_s = kStandstillS;
  const LockstepResult result = run_lockstep(world, config, options, nullptr);
  const std::vector<TrajectorySample>& tr = result.teach.trajectory;
  size_t last = tr.size();
  while (last > 0 && tr[last - 1].mode != kTeachMode) --last;
  EXPECT_GT(last, 0u);
  if (last == 0) return {};
  const TrajectorySample& end = tr[last - 1];
  size_t first = last - 1;
  // The person stands kStandstillS + 1 s at the end (lockstep.cpp); skip the first second.
  while (first > 0 && tr[first - 1].t_s >= end.t_s - (kStandstillS - 1.0)) --first;
  const TrajectorySample& start = tr[first];
  Standstill s;
  s.drift_m = std::hypot(end.estimate.x - start.estimate.x, end.estimate.y - start.estimate.y);
  s.truth_moved_m = std::hypot(end.truth.x - start.truth.x, end.truth.y - start.truth.y);
  s.sigma_start_m = start.estimate_sigma_xy_m;
  s.sigma_end_m = end.estimate_sigma_xy_m;
  s.held_back = result.teach.fixes_held_back;
  s.fixes_applied = result.teach.fixes_applied;
  return s;
}

TEST(StandstillScenario, ThirtySecondsStillInTeachNeitherDriftNorCollapse) {
  const Standstill gated = stand_still_at_the_end({});
  EXPECT_LT(gated.truth_moved_m, 1e-3);  // the scooter really stood
  EXPECT_LT(gated.drift_m, 0.002);
  EXPECT_GT(gated.sigma_end_m, 0.9 * gated.sigma_start_m);
  // The end's standstill at 20 Hz (at the start the map has no verified points yet, so there
  // are no fixes to hold back), and driving the fixes are fused as before.
  EXPECT_GT(gated.held_back, 500u);
  EXPECT_GT(gated.fixes_applied, 400u);
}

TEST(StandstillScenario, WithTheGateOpenTheSameViewCollapsesTheCovariance) {
  // The old behaviour, so that the test above could fail: every fix fused.
  const Standstill open =
      stand_still_at_the_end({"localization.fuse_min_travel_m=0", "localization.fuse_min_pan_deg=0",
                              "localization.fuse_min_heading_deg=0"});
  EXPECT_EQ(open.held_back, 0u);
  EXPECT_LT(open.sigma_end_m, 0.7 * open.sigma_start_m);
}

}  // namespace
}  // namespace scooter::sim
