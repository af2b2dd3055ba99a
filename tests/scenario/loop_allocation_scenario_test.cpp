// "After warm-up the loop does no heap allocation", for the whole daemon core with cameras:
// sense, predict, stereo, map, control and actuate, against the simulated scooter (the
// simulator's own stepping runs outside the guarded scope only where it must).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "app/daemon.hpp"
#include "config/loader.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "estimation/map_file.hpp"
#include "rt/clock.hpp"
#include "sim/ground_truth.hpp"
#include "sim/mock_ecu.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/sim_camera.hpp"
#include "sim/world.hpp"
#include "tests/support/alloc_guard.hpp"

namespace scooter::sim {
namespace {

TEST(LoopAllocation, TeachCyclesWithStereoAndMapAllocateNothingAfterWarmUp) {
  const std::string src =
      std::getenv("SCOOTER_SOURCE_DIR") ? std::getenv("SCOOTER_SOURCE_DIR") : ".";
  const config::Config config = config::load_config(src + "/config/sim.toml");
  const World world = load_world(src + "/sim/worlds/lab.toml");
  const GroundTruth truth(world, Phase::kTeach);
  const PlantOptions plant_opts = plant_options(config, 1);
  Plant plant(plant_opts, world.start, &truth);
  Person person(world.route, world.teach_speed_mps, world.teach_pan, plant_opts.wheelbase_m,
                plant_opts.max_steer_rad);
  app::DaemonOptions options = app::daemon_options(config);
  drivers::CanLoopbackHub hub(1024);
  auto& daemon_bus = hub.add_endpoint();
  auto& ecu_bus = hub.add_endpoint();
  MockEcu ecu(plant, ecu_bus, MockEcuOptions{});
  ecu.set_manual(true);
  StereoRenderer renderer(world, Phase::kTeach, camera_model(options.stereo));
  SimStereoCamera camera(renderer, 50'000'000);
  std::string error;
  ASSERT_TRUE(camera.start(&error));
  rt::VirtualClock clock(0);
  app::Daemon daemon(options, app::DaemonBackends{&daemon_bus, nullptr, &camera, nullptr}, clock);
  daemon.request_booted();

  int64_t t = 0;
  const auto cycles = [&](int n) {
    for (int i = 0; i < n * 5; ++i) {
      clock.set(t);
      ecu.set_person_command(person.update(plant.pose(), 0.01), true);
      ecu.receive(t);
      plant.step(0.01);
      t += 10'000'000;
      clock.set(t);
      ecu.publish(t);
      camera.capture(t, plant.pose(), plant.pan());
      if (t >= daemon.executive().next_release_ns()) daemon.step();
    }
  };
  cycles(60);  // warm-up: TEACH starts, the map fills
  ASSERT_EQ(daemon.mode(), app::Mode::kTeach);
  const uint64_t pairs = daemon.stereo_pairs();
  {
    scooter::test::ExpectNoAllocations guard("teach cycles with stereo and map");
    cycles(40);
  }
  EXPECT_GT(daemon.stereo_pairs(), pairs + 30);
  EXPECT_GT(daemon.map().size(), 50u);
}

// The same for the repeat loop: localize on the taught map, follow the planned path, gaze
// selection each viewpoint. Only the daemon's cycles are guarded (the simulator renders).
struct RepeatWindow {
  uint64_t guarded_cycles = 0;
  double progress_m = 0.0;  // along the path during the guarded cycles
  size_t gaze_decisions = 0;
  uint64_t fixes = 0;
  uint64_t landmark_pairs = 0;  // landmark runs during the guarded cycles
};

// Teach the partition, then guard 40 repeat cycles after a warm-up of 20.
void guarded_repeat(const std::vector<std::string>& overrides, RepeatWindow& out) {
  const std::string src =
      std::getenv("SCOOTER_SOURCE_DIR") ? std::getenv("SCOOTER_SOURCE_DIR") : ".";
  config::ConfigSources sources;
  sources.file = src + "/config/sim.toml";
  sources.overrides = overrides;
  const config::Config config = config::load_config(sources);
  const World world = load_world(src + "/sim/worlds/partition.toml");
  const GroundTruth truth(world, Phase::kTeach);
  const PlantOptions plant_opts = plant_options(config, 1);
  Plant plant(plant_opts, world.start, &truth);
  Person person(world.route, world.teach_speed_mps, world.teach_pan, plant_opts.wheelbase_m,
                plant_opts.max_steer_rad);
  app::DaemonOptions options = app::daemon_options(config);
  drivers::CanLoopbackHub hub(1024);
  auto& daemon_bus = hub.add_endpoint();
  auto& ecu_bus = hub.add_endpoint();
  MockEcu ecu(plant, ecu_bus, MockEcuOptions{});
  ecu.set_manual(true);
  StereoRenderer renderer(world, Phase::kTeach, camera_model(options.stereo));
  SimStereoCamera camera(renderer, 50'000'000);
  std::string error;
  ASSERT_TRUE(camera.start(&error));
  rt::VirtualClock clock(0);
  app::Daemon daemon(options, app::DaemonBackends{&daemon_bus, nullptr, &camera, nullptr}, clock);
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  daemon.set_pose(start);
  daemon.request_booted();

  int64_t t = 0;
  bool guarded = false;
  uint64_t guarded_cycles = 0;
  const auto cycles = [&](int n, bool person_drives) {
    for (int i = 0; i < n * 5; ++i) {
      clock.set(t);
      if (person_drives) ecu.set_person_command(person.update(plant.pose(), 0.01), true);
      ecu.receive(t);
      plant.step(0.01);
      t += 10'000'000;
      clock.set(t);
      ecu.publish(t);
      camera.capture(t, plant.pose(), plant.pan());
      if (t < daemon.executive().next_release_ns()) continue;
      while (daemon.planner_busy()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (guarded) {
        scooter::test::ExpectNoAllocations guard("a repeat cycle");
        daemon.step();
        ++guarded_cycles;
      } else {
        daemon.step();
      }
    }
  };
  for (int i = 0; i < 60 && !(person.finished() && std::abs(plant.speed()) < 1e-3); ++i)
    cycles(10, true);
  ecu.set_manual(false);
  cycles(5, false);
  ASSERT_EQ(daemon.mode(), app::Mode::kIdle);
  ASSERT_GT(daemon.map().size(), 50u);
  // The repeat plan is made off the loop, as scooterd's control thread would.
  std::vector<estimation::TaughtPathPose> path;
  for (size_t i = 0; i < daemon.viewpoints().size(); ++i)
    path.push_back({daemon.viewpoints()[i].timestamp_ns, daemon.viewpoints()[i].pose.mean});
  const estimation::MapContents taught =
      estimation::snapshot(daemon.map(), daemon.viewpoints(), path);
  ASSERT_TRUE(daemon.offer_repeat_plan(std::make_unique<app::RepeatPlan>(
      taught, options.map, options.viewpoints, options.stereo, options.repeat)));
  const GroundTruth repeat_truth(world, Phase::kRepeat);
  plant.set_obstacles(&repeat_truth);
  plant.place(world.start);
  renderer.set_phase(Phase::kRepeat);
  daemon.set_pose(start);
  cycles(1, false);
  app::DaemonCommand go;
  go.kind = app::DaemonCommand::Kind::kGoto;
  go.x_m = world.goal.x();
  go.y_m = world.goal.y();
  ASSERT_TRUE(daemon.submit(go));
  cycles(20, false);  // warm-up: the plan arrives, the follower and gaze start
  app::CommandResult answer;
  ASSERT_TRUE(daemon.next_result(answer));
  ASSERT_TRUE(answer.accepted) << answer.reason;
  ASSERT_EQ(daemon.mode(), app::Mode::kRepeat);
  ASSERT_NE(daemon.repeat_path(), nullptr);
  const double progress = daemon.follower_output().progress_m;
  const size_t decisions = daemon.gaze_records().size();
  const uint64_t pairs = daemon.landmarks() != nullptr ? daemon.landmarks()->stats().pairs : 0;
  guarded = true;
  cycles(40, false);
  out.guarded_cycles = guarded_cycles;
  out.progress_m = daemon.follower_output().progress_m - progress;
  out.gaze_decisions = daemon.gaze_records().size() - decisions;
  out.fixes = daemon.fixes();
  out.landmark_pairs =
      daemon.landmarks() != nullptr ? daemon.landmarks()->stats().pairs - pairs : 0;
}

TEST(LoopAllocation, RepeatCyclesWithLocalizationFollowerAndGazeAllocateNothing) {
  RepeatWindow w;
  guarded_repeat({}, w);
  EXPECT_EQ(w.guarded_cycles, 40u);
  EXPECT_GT(w.progress_m, 0.5);
  EXPECT_GT(w.gaze_decisions, 2u);
  EXPECT_GT(w.fixes, 10u);
}

// The same with landmarks (issue 9 items 6-7): the landmark chain, the sec. 5 rules, the gaze
// on the attentive boundary edge and stop-and-go, all in the loop without allocating.
TEST(LoopAllocation, RepeatCyclesWithLandmarksEdgeGazeAndStopAndGoAllocateNothing) {
  RepeatWindow w;
  guarded_repeat({"landmarks.enabled=true", "landmarks.stop_and_go=true", "gaze.policy=landmarks"},
                 w);
  EXPECT_EQ(w.guarded_cycles, 40u);
  EXPECT_GT(w.landmark_pairs, 3u);
  EXPECT_GT(w.gaze_decisions, 2u);
  EXPECT_GT(w.fixes, 10u);
}

// EXPLORE (issue 10 item 6): the loop's half of Plan-Act-Observe-Update (the head turned for
// the pictures, the moves driven, the jobs handed to the worker and its answers taken)
// allocates nothing once the first action is under way; the worker allocates on its own
// thread, which the guard does not count.
TEST(LoopAllocation, ExploreCyclesDrivingObservingAndHandingOverAllocateNothing) {
  const std::string src =
      std::getenv("SCOOTER_SOURCE_DIR") ? std::getenv("SCOOTER_SOURCE_DIR") : ".";
  const config::Config config = config::load_config(src + "/config/sim.toml");
  const World world = load_world(src + "/sim/worlds/exploration_room.toml");
  const GroundTruth truth(world, Phase::kTeach);
  Plant plant(plant_options(config, 1), world.start, &truth);
  app::DaemonOptions options = app::daemon_options(config);
  drivers::CanLoopbackHub hub(1024);
  auto& daemon_bus = hub.add_endpoint();
  auto& ecu_bus = hub.add_endpoint();
  MockEcu ecu(plant, ecu_bus, MockEcuOptions{});
  StereoRenderer renderer(world, Phase::kTeach, camera_model(options.stereo));
  SimStereoCamera camera(renderer, 50'000'000);
  std::string error;
  ASSERT_TRUE(camera.start(&error));
  rt::VirtualClock clock(0);
  app::Daemon daemon(options, app::DaemonBackends{&daemon_bus, nullptr, &camera, nullptr}, clock);
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  start.covariance = Eigen::Vector3d(1e-6, 1e-6, 1e-6).asDiagonal();
  daemon.set_pose(start);
  daemon.request_booted();
  int64_t t = 0;
  uint64_t guarded_cycles = 0;
  const auto run_until = [&](const auto& done, bool guarded) {
    for (int i = 0; i < 200'000 && !done(); ++i) {
      clock.set(t);
      ecu.receive(t);
      plant.step(0.01);
      t += 10'000'000;
      clock.set(t);
      ecu.publish(t);
      camera.capture(t, plant.pose(), plant.pan());
      if (t < daemon.executive().next_release_ns()) continue;
      while (daemon.explorer_busy()) std::this_thread::sleep_for(std::chrono::microseconds(200));
      if (guarded) {
        scooter::test::ExpectNoAllocations guard("an explore cycle");
        daemon.step();
        ++guarded_cycles;
      } else {
        daemon.step();
      }
    }
  };
  run_until([&] { return daemon.mode() == app::Mode::kIdle; }, false);
  app::DaemonCommand c;
  c.kind = app::DaemonCommand::Kind::kExplore;
  c.policy = planning::ExplorationPolicy::kConcentric;
  c.max_images = 50;
  c.id = 1;
  ASSERT_TRUE(daemon.submit(c));
  run_until([&] { return daemon.explore_status().steps >= 1; }, false);  // warm-up
  ASSERT_EQ(daemon.mode(), app::Mode::kExplore);
  const int images = daemon.explore_status().images;
  run_until([&] { return daemon.explore_status().steps >= 5; }, true);
  EXPECT_GE(daemon.explore_status().steps, 5);
  EXPECT_GT(daemon.explore_status().images, images);  // observations were handed over
  EXPECT_GT(guarded_cycles, 50u);
}

}  // namespace
}  // namespace scooter::sim
