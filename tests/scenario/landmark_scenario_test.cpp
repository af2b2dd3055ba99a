// Landmarks in the loop (issue 9 items 6-7): teach on the paper's changed scene
// (sim/worlds/partition_changed.toml: repeat light 0.5, the white board moved), then repeat with
// landmarks.enabled; stop-and-go with the gaze on the attentive boundary edge on the partition
// (sec. 5); and the report's landmarks section, null where a run used none.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "app/daemon.hpp"
#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/report.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

TEST(LandmarkScenario, TheChangedSceneIsRepeatedWithLandmarksWithinTheBar) {
  config::ConfigSources sources;
  sources.file = source_dir() + "/config/sim.toml";
  sources.overrides = {"landmarks.enabled=true"};
  const config::Config config = config::load_config(sources);
  const World world = load_world(source_dir() + "/sim/worlds/partition_changed.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  options.seed = 1;
  const LockstepResult r = run_lockstep(world, config, options, nullptr);
  const PhaseResult& rp = r.repeat;
  ASSERT_TRUE(rp.ran);
  EXPECT_TRUE(rp.faults.empty()) << rp.faults.front();
  ASSERT_TRUE(r.landmarks.has_value());
  const LandmarkRunResult& lm = *r.landmarks;
  // Landmarks were extracted on the reference planes in the dimmer light and re-observed ones
  // corrected the pose; the gate kept most of them.
  EXPECT_GT(lm.extracted, 20u);
  EXPECT_GT(lm.used, 10u);
  EXPECT_GT(lm.fixes, 3u);
  EXPECT_GE(lm.reobserved, lm.used + lm.gated);
  EXPECT_EQ(lm.deferred, 0u);  // the virtual clock leaves the localize stage its budget
  // Issue 9's bar for the changed scene.
  EXPECT_TRUE(rp.reached_goal);
  EXPECT_LE(rp.loc_error_mean_m, 0.05);

  const nlohmann::ordered_json report = make_report(world, options, r);
  const auto& section = report.at("landmarks");
  EXPECT_EQ(section.at("enabled"), true);
  EXPECT_EQ(section.at("extracted").get<uint64_t>(), lm.extracted);
  EXPECT_NEAR(section.at("used_per_fix_mean").get<double>(),
              static_cast<double>(lm.used) / static_cast<double>(lm.fixes), 1e-12);
  EXPECT_EQ(section.at("stops").get<uint64_t>(), 0u);  // landmarks.stop_and_go is false
  EXPECT_EQ(section.at("stop_and_go"), false);
}

// Sec. 5 as the paper's robot does it: the head keeps the attentive boundary edge in view
// (gaze policy landmarks), and when a rule asks for new landmarks the scooter stops until a
// pair taken at standstill has been through the extraction, then drives on.
TEST(LandmarkScenario, StopAndGoOnThePartitionStopsToExtractAndReachesTheGoal) {
  config::ConfigSources sources;
  sources.file = source_dir() + "/config/sim.toml";
  sources.overrides = {"landmarks.enabled=true", "landmarks.stop_and_go=true"};
  const config::Config config = config::load_config(sources);
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  options.seed = 1;
  options.gaze = "landmarks";
  const LockstepResult r = run_lockstep(world, config, options, nullptr);
  const PhaseResult& rp = r.repeat;
  ASSERT_TRUE(rp.ran);
  EXPECT_TRUE(rp.faults.empty()) << rp.faults.front();
  EXPECT_TRUE(rp.reached_goal);
  ASSERT_TRUE(r.landmarks.has_value());
  const LandmarkRunResult& lm = *r.landmarks;
  EXPECT_TRUE(lm.stop_and_go);
  EXPECT_GT(lm.stops, 0u);
  EXPECT_EQ(lm.stop_timeouts, 0u);  // every stop ended with its extraction pair
  // A stop ends with an extraction; the rules fired for each new set.
  EXPECT_GE(lm.extractions, 1u);
  EXPECT_GE(lm.trigger_no_landmarks + lm.trigger_edge_near + lm.trigger_gaze_angle, lm.stops);
  // Between extractions the landmarks in use were re-observed and corrected the pose.
  EXPECT_GT(lm.used, 5u);
  EXPECT_GT(lm.pairs, lm.extractions);
  // Issue 9's changed-scene bar, met on the paper's scene with its stop-and-go behaviour.
  EXPECT_LE(rp.loc_error_mean_m, 0.05);

  const nlohmann::ordered_json report = make_report(world, options, r);
  const auto& section = report.at("landmarks");
  EXPECT_EQ(section.at("stops").get<uint64_t>(), lm.stops);
  EXPECT_EQ(section.at("stop_and_go"), true);
  EXPECT_EQ(section.at("extractions").get<uint64_t>(), lm.extractions);
  EXPECT_EQ(report.at("gaze_policy"), "landmarks");
}

// Landmark work starts only when the localize stage's deadline leaves landmarks.min_remaining_ms:
// asked for more than the stage's whole budget, it is deferred on every pair, and the run goes
// on without it (the other stages keep their time).
TEST(LandmarkScenario, LandmarkWorkIsDeferredWhenTheStageHasNoTimeLeft) {
  config::ConfigSources sources;
  sources.file = source_dir() + "/config/sim.toml";
  sources.overrides = {"landmarks.enabled=true", "stages.localize_ms=5",
                       "landmarks.min_remaining_ms=6"};
  const config::Config config = config::load_config(sources);
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  const LockstepResult r = run_lockstep(world, config, options, nullptr);
  ASSERT_TRUE(r.repeat.ran);
  EXPECT_TRUE(r.repeat.reached_goal);
  ASSERT_TRUE(r.landmarks.has_value());
  EXPECT_GT(r.landmarks->deferred, 20u);
  EXPECT_EQ(r.landmarks->pairs, 0u);
  EXPECT_EQ(r.landmarks->used, 0u);
  EXPECT_GT(r.repeat.fixes, 50u);  // the range-profile fixes went on
}

// The landmark work with the localize stage's deadline in the daemon: on a clock that moves with
// every look at it, the work reaches the deadline, stops there and goes on in later cycles; the
// stage keeps its budget and the critical actuate stage runs in every cycle.
TEST(LandmarkScenario, LandmarkWorkStopsAtTheDeadlineAndTheActuateStageRunsEveryCycle) {
  config::ConfigSources sources;
  sources.file = source_dir() + "/config/sim.toml";
  sources.overrides = {"landmarks.enabled=true"};
  const config::Config config = config::load_config(sources);
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  options.clock_read_tick_ns = 100'000;  // 100 us a reading: 50 readings fill the 5 ms budget
  rt::ExecutiveStats stats;
  uint64_t deferred_cycles = 0, previous = 0;
  options.repeat_disturbance = [&](double, Plant&, app::Daemon& daemon) {
    stats = daemon.executive().stats();
    if (daemon.landmark_deferrals() > previous) ++deferred_cycles;
    previous = daemon.landmark_deferrals();
  };
  const LockstepResult r = run_lockstep(world, config, options, nullptr);
  ASSERT_TRUE(r.repeat.ran);
  ASSERT_TRUE(r.landmarks.has_value());
  EXPECT_GT(r.landmarks->deferred, 0u);
  EXPECT_GT(deferred_cycles, 0u);
  EXPECT_GT(r.landmarks->extracted, 0u);  // pairs still finish, over several cycles
  const rt::StageStats* actuate = stats.find("actuate");
  const rt::StageStats* localize = stats.find("localize");
  ASSERT_NE(actuate, nullptr);
  ASSERT_NE(localize, nullptr);
  EXPECT_EQ(actuate->runs, stats.cycles);
  EXPECT_EQ(actuate->skips, 0u);
  EXPECT_EQ(stats.deadline_misses, 0u);
  EXPECT_GT(localize->runs, 0u);
  // The stage ends at its deadline: past it by a few readings at most, never by a piece's work.
  EXPECT_LE(localize->duration.max_ns, localize->budget_ns + 10 * options.clock_read_tick_ns);
  std::printf(
      "repeat: %llu cycles, landmark deferrals %llu in %llu cycles, extracted %llu, "
      "localize max %.2f ms (budget %.1f), overruns %llu; actuate runs %llu\n",
      static_cast<unsigned long long>(stats.cycles),
      static_cast<unsigned long long>(r.landmarks->deferred),
      static_cast<unsigned long long>(deferred_cycles),
      static_cast<unsigned long long>(r.landmarks->extracted),
      rt::ns_to_ms(localize->duration.max_ns), rt::ns_to_ms(localize->budget_ns),
      static_cast<unsigned long long>(localize->overruns),
      static_cast<unsigned long long>(actuate->runs));
}

TEST(LandmarkScenario, ARunWithoutLandmarksReportsTheirKeysAsNull) {
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  const nlohmann::ordered_json report = make_report(world, LockstepOptions{}, LockstepResult{});
  const auto& section = report.at("landmarks");
  EXPECT_EQ(section.at("enabled"), false);
  for (const char* key : {"extracted", "used_per_fix_mean", "stops", "used", "fixes", "stop_and_go",
                          "stop_timeouts", "extractions", "deferred", "stale"}) {
    ASSERT_TRUE(section.contains(key)) << key;
    EXPECT_TRUE(section.at(key).is_null()) << key;
  }
  // Enabled, but no pair had a re-observed landmark: the mean per fix does not apply.
  LockstepResult r;
  r.landmarks = LandmarkRunResult{};
  r.landmarks->extracted = 7;
  const nlohmann::ordered_json some = make_report(world, LockstepOptions{}, r);
  EXPECT_EQ(some.at("landmarks").at("extracted").get<uint64_t>(), 7u);
  EXPECT_TRUE(some.at("landmarks").at("used_per_fix_mean").is_null());
}

}  // namespace
}  // namespace scooter::sim
