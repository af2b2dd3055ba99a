// The EXPLORE mode of the daemon (issue 10 item 6): the daemon's core in lockstep against the
// simulated scooter in exploration_room. `explore` with a policy and a small max_images: the
// daemon looks around, takes the first image, then drives the planned actions (straight moves
// and K-turns) with the real vehicle's limits, observes at standstill and updates the visual
// map in its worker, and ends in IDLE with the reason. The true body never comes near a
// surface. Requests that cannot be done are refused with their message and the state kept.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/daemon.hpp"
#include "app/daemon_options.hpp"
#include "config/loader.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "planning/exploration.hpp"
#include "rt/clock.hpp"
#include "sim/geometry.hpp"
#include "sim/ground_truth.hpp"
#include "sim/mock_ecu.hpp"
#include "sim/plant.hpp"
#include "sim/random.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/sim_camera.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

using Kind = app::DaemonCommand::Kind;

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

config::Config sim_config() {
  return config::load_config(source_dir() + "/config/sim.toml");
}

World room() {
  return load_world(source_dir() + "/sim/worlds/exploration_room.toml");
}

// The daemon's core against the simulated scooter on the in-process bus, stepped in lockstep
// (as sim/scooter_sim/lockstep.cpp), waiting for the daemon's workers between cycles.
struct Rig {
  Rig(const World& w, const config::Config& config, uint64_t seed, bool with_camera = true,
      std::optional<Pose2> start_pose = std::nullopt)
      : world(with_start(w, start_pose)),
        opts(app::daemon_options(config)),
        truth(world, Phase::kTeach),
        plant(plant_options(config, seed), world.start, &truth),
        ecu_bus(hub.add_endpoint()),
        daemon_bus(hub.add_endpoint()),
        ecu(plant, ecu_bus, ecu_options(seed)),
        renderer(world, Phase::kTeach, camera_model(opts.stereo), render_options(config, seed)),
        camera(renderer, static_cast<int64_t>(std::llround(1e9 / opts.camera_fps))),
        clock(0),
        surfaces(world.surfaces(Phase::kTeach)),
        wheelbase(config.get_double("robot.wheelbase_m")) {
    std::string error;
    camera.start(&error);
    app::DaemonBackends backends{&daemon_bus, nullptr, with_camera ? &camera : nullptr, nullptr};
    daemon = std::make_unique<app::Daemon>(opts, backends, clock);
    estimation::PoseEstimate start;
    start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
    start.covariance = Eigen::Vector3d(1e-6, 1e-6, 1e-6).asDiagonal();
    daemon->set_pose(start);
    daemon->request_booted();
  }
  static World with_start(World w, const std::optional<Pose2>& start) {
    if (start) w.start = *start;
    return w;
  }
  MockEcuOptions ecu_options(uint64_t seed) {
    MockEcuOptions o;
    o.ids = opts.vehicle.ids;
    o.seed = seed;
    return o;
  }
  static RenderOptions render_options(const config::Config& config, uint64_t seed) {
    RenderOptions r;
    r.noise_sigma = config.get_double("explore.pixel_noise");
    r.noise_seed = mix64(seed ^ 0xe7910e5ULL);
    return r;
  }
  // Least distance of the true body line (front wheel to rear axle) to the world's surfaces.
  double clearance() const {
    const Pose2 p = plant.pose();
    const Eigen::Vector2d front(p.x, p.y);
    const Eigen::Vector2d rear =
        front - wheelbase * Eigen::Vector2d(std::cos(p.theta), std::sin(p.theta));
    double d = std::numeric_limits<double>::infinity();
    for (const Surface& s : surfaces)
      d = std::min(d, segment_segment_distance(front, rear, s.a, s.b));
    return d;
  }
  // One 10 ms step of the scooter; the daemon's cycle when it is due.
  void advance() {
    clock.set(t);
    ecu.receive(t);
    plant.step(0.01);
    t += 10'000'000;
    clock.set(t);
    if (!ecu_silent) ecu.publish(t);
    camera.capture(t, plant.pose(), plant.pan());
    min_clearance = std::min(min_clearance, clearance());
    if (t < daemon->executive().next_release_ns()) return;
    while (daemon->explorer_busy() || daemon->relocalizer_busy()) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    daemon->step();
    app::DaemonEvent event;
    while (daemon->next_event(event)) events.push_back(event);
  }
  void seconds(double s) {
    const int64_t end = t + static_cast<int64_t>(s * 1e9);
    while (t < end) advance();
  }
  app::CommandResult command(app::DaemonCommand c) {
    c.id = ++next_id;
    EXPECT_TRUE(daemon->submit(c));
    app::CommandResult r;
    for (int i = 0; i < 1000; ++i) {
      advance();
      while (daemon->next_result(r)) {
        if (r.id == c.id) return r;
      }
    }
    ADD_FAILURE() << "no answer to " << app::to_string(c.kind);
    return r;
  }
  app::CommandResult explore(planning::ExplorationPolicy policy, int max_images) {
    app::DaemonCommand c;
    c.kind = Kind::kExplore;
    c.policy = policy;
    c.max_images = max_images;
    return command(c);
  }
  app::CommandResult simple(Kind kind) {
    app::DaemonCommand c;
    c.kind = kind;
    return command(c);
  }
  // Runs until the daemon is back in IDLE (or the cap); false at the cap.
  bool until_idle(double cap_s) {
    const int64_t end = t + static_cast<int64_t>(cap_s * 1e9);
    while (t < end) {
      advance();
      if (daemon->mode() == app::Mode::kIdle && !daemon->explore_status().active) return true;
    }
    return false;
  }

  World world;
  app::DaemonOptions opts;
  GroundTruth truth;
  Plant plant;
  drivers::CanLoopbackHub hub{1024};
  drivers::CanLoopbackEndpoint& ecu_bus;
  drivers::CanLoopbackEndpoint& daemon_bus;
  MockEcu ecu;
  StereoRenderer renderer;
  SimStereoCamera camera;
  rt::VirtualClock clock;
  std::vector<Surface> surfaces;
  double wheelbase;
  std::unique_ptr<app::Daemon> daemon;
  std::vector<app::DaemonEvent> events;
  double min_clearance = std::numeric_limits<double>::infinity();
  bool ecu_silent = false;  // the ECU stops publishing (odometry stale)
  int64_t t = 0;
  uint64_t next_id = 0;
};

TEST(ExploreDaemon, ConcentricAddsImagesNeverTouchesASurfaceAndEndsInIdleWithTheReason) {
  const config::Config config = sim_config();
  Rig rig(room(), config, 1);
  rig.seconds(1.5);
  ASSERT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  const app::CommandResult r = rig.explore(planning::ExplorationPolicy::kConcentric, 8);
  ASSERT_TRUE(r.accepted) << r.reason;
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kExplore);
  ASSERT_TRUE(rig.until_idle(900.0)) << "still exploring after 900 s";
  const app::ExploreStatus& x = rig.daemon->explore_status();
  std::printf(
      "explore concentric: %d images, %d steps, stop %s, min clearance %.2f m, "
      "%.0f s\n",
      x.images, x.steps, app::to_string(x.stop), rig.min_clearance, rig.t * 1e-9);
  EXPECT_EQ(x.stop, app::ExploreStop::kImages);
  EXPECT_GE(x.images, 8);
  EXPECT_GT(x.steps, 0);
  EXPECT_EQ(x.count, 1u);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  // The true body never came near a surface (the robot is 0.6 m wide).
  EXPECT_GT(rig.min_clearance, 0.3);
  // The scooter moved: the images are from different places.
  const Pose2 end = rig.plant.pose();
  EXPECT_GT(std::hypot(end.x - rig.world.start.x, end.y - rig.world.start.y), 0.1);
  // The visual-map EKF's estimate (the daemon's pose) is near the truth.
  const Eigen::Vector3d est = rig.daemon->robot_state().mean.head<3>();
  EXPECT_LT(std::hypot(est.x() - end.x, est.y() - end.y), 0.25);
  // The event log says why, after the mode went back to IDLE.
  bool ended = false, idle = false;
  for (const app::DaemonEvent& e : rig.events) {
    if (e.kind == app::DaemonEvent::Kind::kModeChanged && e.mode == app::Mode::kIdle) idle = true;
    if (e.kind == app::DaemonEvent::Kind::kExploreEnded) {
      ended = true;
      EXPECT_EQ(e.explore.stop, app::ExploreStop::kImages);
      EXPECT_EQ(e.explore.images, x.images);
    }
  }
  EXPECT_TRUE(ended);
  EXPECT_TRUE(idle);
  // No fault along the way.
  EXPECT_EQ(rig.daemon->health().bits(), 0u);
}

// SeedSpreader from the south-west corner of its square (as explore_run starts it) runs its
// lanes into the room's wall: the bumper must stop it on an unsafe action, with the true body
// still clear of every surface.
TEST(ExploreDaemon, SeedSpreaderStopsOnAnUnsafeActionBeforeTheBodyReachesAWall) {
  const config::Config config = sim_config();
  const World w = room();
  const double h = 0.5 * config.get_double("explore.seed_width_m");
  Rig rig(w, config, 1, true, Pose2{w.start.x - h, w.start.y - h, w.start.theta});
  rig.seconds(1.5);
  ASSERT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  const app::CommandResult r = rig.explore(planning::ExplorationPolicy::kSeedSpreader, 200);
  ASSERT_TRUE(r.accepted) << r.reason;
  ASSERT_TRUE(rig.until_idle(1800.0)) << "still exploring after 1800 s";
  const app::ExploreStatus& x = rig.daemon->explore_status();
  std::printf(
      "explore seedspreader: %d images, %d steps, stop %s (bumper clearance %.2f m), "
      "min true clearance %.2f m, %.0f s\n",
      x.images, x.steps, app::to_string(x.stop), x.stop_clearance_m, rig.min_clearance,
      rig.t * 1e-9);
  EXPECT_EQ(x.stop, app::ExploreStop::kUnsafe);
  EXPECT_LT(x.stop_clearance_m, config.get_double("explore.safety_margin_m"));
  EXPECT_GT(x.images, 3);
  EXPECT_GT(rig.min_clearance, 0.3);  // half the robot's width: the body never touched
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  EXPECT_LT(std::abs(rig.plant.speed()), 1e-3);
}

TEST(ExploreDaemon, StopEndsItWithReasonStoppedAndASecondRequestIsRefusedWhileExploring) {
  const config::Config config = sim_config();
  Rig rig(room(), config, 2);
  rig.seconds(1.5);
  ASSERT_TRUE(rig.explore(planning::ExplorationPolicy::kStar, 50).accepted);
  rig.seconds(5.0);
  ASSERT_EQ(rig.daemon->mode(), app::Mode::kExplore);
  const app::CommandResult again = rig.explore(planning::ExplorationPolicy::kRandom, 5);
  EXPECT_FALSE(again.accepted);
  EXPECT_EQ(again.reason, "explore starts only from IDLE (stop first, or reset a fault)");
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kExplore);
  EXPECT_EQ(rig.daemon->explore_status().policy, planning::ExplorationPolicy::kStar);
  EXPECT_TRUE(rig.simple(Kind::kStop).accepted);
  rig.seconds(0.5);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  EXPECT_FALSE(rig.daemon->explore_status().active);
  EXPECT_EQ(rig.daemon->explore_status().stop, app::ExploreStop::kStopped);
  // Braked: the scooter stands.
  rig.seconds(1.0);
  EXPECT_LT(std::abs(rig.plant.speed()), 1e-3);
}

// max_steps from the request overrides explore.max_steps: the run ends after that many actions.
TEST(ExploreDaemon, MaxStepsEndsItWithReasonSteps) {
  const config::Config config = sim_config();
  Rig rig(room(), config, 4);
  rig.seconds(1.5);
  app::DaemonCommand c;
  c.kind = Kind::kExplore;
  c.policy = planning::ExplorationPolicy::kTriangle;
  c.max_images = 100;
  c.max_steps = 3;
  ASSERT_TRUE(rig.command(c).accepted);
  ASSERT_TRUE(rig.until_idle(300.0));
  const app::ExploreStatus& x = rig.daemon->explore_status();
  EXPECT_EQ(x.stop, app::ExploreStop::kSteps);
  EXPECT_EQ(x.steps, 3);
  EXPECT_EQ(x.max_steps, 3);
  EXPECT_EQ(x.max_images, 100);
  EXPECT_GE(x.images, 1);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
}

// A fault ends the exploration as it ends REPEAT: FAULT latched, brake, and the reason.
TEST(ExploreDaemon, AFaultLatchesFaultBrakesAndEndsItWithReasonFault) {
  const config::Config config = sim_config();
  Rig rig(room(), config, 3);
  rig.seconds(1.5);
  ASSERT_TRUE(rig.explore(planning::ExplorationPolicy::kConcentric, 50).accepted);
  rig.seconds(20.0);
  ASSERT_EQ(rig.daemon->mode(), app::Mode::kExplore);
  rig.ecu_silent = true;
  rig.seconds(1.0);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kFault);
  EXPECT_FALSE(rig.daemon->explore_status().active);
  EXPECT_EQ(rig.daemon->explore_status().stop, app::ExploreStop::kFault);
  rig.ecu_silent = false;
  rig.seconds(2.0);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kFault);  // latched until a reset
  EXPECT_LT(std::abs(rig.plant.speed()), 1e-3);
  bool ended = false;
  for (const app::DaemonEvent& e : rig.events) {
    if (e.kind == app::DaemonEvent::Kind::kExploreEnded) {
      ended = true;
      EXPECT_EQ(e.explore.stop, app::ExploreStop::kFault);
      EXPECT_EQ(e.mode, app::Mode::kFault);
    }
  }
  EXPECT_TRUE(ended);
}

TEST(ExploreDaemon, RefusedWithoutACamera) {
  const config::Config config = sim_config();
  Rig rig(room(), config, 1, /*with_camera=*/false);
  rig.seconds(1.5);
  ASSERT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  const app::CommandResult r = rig.explore(planning::ExplorationPolicy::kConcentric, 8);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, "no camera: exploration needs the stereo camera");
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  EXPECT_FALSE(rig.daemon->explore_status().active);
}

}  // namespace
}  // namespace scooter::sim
