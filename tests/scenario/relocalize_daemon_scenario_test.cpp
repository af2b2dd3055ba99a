// Global relocalization in the daemon (issue 10 item 7): teach on lab in lockstep, the daemon
// keeps images and trains its visual map at the run's end; `map save` writes it as PATH.visual;
// a fresh daemon loads the map with no pose (a wrong one), the simulated scooter stands on the
// taught path, and `relocalize` sweeps the pan head and sets the pose from the visual map.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "app/daemon.hpp"
#include "app/daemon_options.hpp"
#include "app/map_store.hpp"
#include "config/loader.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "estimation/visual_map_file.hpp"
#include "rt/atomic_file.hpp"
#include "rt/clock.hpp"
#include "sim/ground_truth.hpp"
#include "sim/mock_ecu.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/random.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/sim_camera.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

namespace fs = std::filesystem;
using State = app::Relocalization::State;
constexpr double kDeg = M_PI / 180.0;

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

config::Config sim_config() {
  return config::load_config(source_dir() + "/config/sim.toml");
}

World lab_forward() {
  World world = load_world(source_dir() + "/sim/worlds/lab.toml");
  // The person looks ahead: the camera keeps the training heading along the straight parts
  // (a sweeping head passes through it only for moments).
  world.teach_pan = PanMode::kForward;
  return world;
}

// The daemon's core against the simulated scooter on the in-process bus, stepped in lockstep
// (as sim/scooter_sim/lockstep.cpp), waiting for the daemon's workers between cycles.
struct Rig {
  Rig(const World& w, const config::Config& config, const Pose2& start, uint64_t seed)
      : world(w),
        opts(app::daemon_options(config)),
        truth(world, Phase::kTeach),
        plant(plant_options(config, seed), start, &truth),
        ecu_bus(hub.add_endpoint()),
        daemon_bus(hub.add_endpoint()),
        ecu(plant, ecu_bus, ecu_options(seed)),
        renderer(world, Phase::kTeach, camera_model(opts.stereo), render_options(seed)),
        camera(renderer, static_cast<int64_t>(std::llround(1e9 / opts.camera_fps))),
        clock(0) {
    std::string error;
    camera.start(&error);
    app::DaemonBackends backends{&daemon_bus, nullptr, &camera, nullptr};
    daemon = std::make_unique<app::Daemon>(opts, backends, clock);
    daemon->request_booted();
  }
  MockEcuOptions ecu_options(uint64_t seed) {
    MockEcuOptions o;
    o.ids = opts.vehicle.ids;
    o.seed = seed;
    return o;
  }
  static RenderOptions render_options(uint64_t seed) {
    RenderOptions r;
    r.noise_sigma = 2.0;
    r.noise_seed = mix64(seed ^ 0x5e10ca1ULL);
    return r;
  }
  // One 10 ms step of the scooter; the daemon's cycle when it is due.
  void advance(Person* person) {
    clock.set(t);
    if (person != nullptr) ecu.set_person_command(person->update(plant.pose(), 0.01), true);
    ecu.receive(t);
    plant.step(0.01);
    t += 10'000'000;
    clock.set(t);
    ecu.publish(t);
    camera.capture(t, plant.pose(), plant.pan());
    if (t < daemon->executive().next_release_ns()) return;
    while (daemon->relocalizer_busy() || daemon->planner_busy()) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    daemon->step();
    app::DaemonEvent event;
    while (daemon->next_event(event)) {
      if (event.kind == app::DaemonEvent::Kind::kRelocalized) events.push_back(event);
    }
  }
  void seconds(double s) {
    const int64_t end = t + static_cast<int64_t>(s * 1e9);
    while (t < end) advance(nullptr);
  }
  app::CommandResult command(app::DaemonCommand::Kind kind) {
    app::DaemonCommand c;
    c.kind = kind;
    return command(c);
  }
  app::CommandResult command(app::DaemonCommand c) {
    const app::DaemonCommand::Kind kind = c.kind;
    c.id = ++next_id;
    EXPECT_TRUE(daemon->submit(c));
    app::CommandResult r;
    for (int i = 0; i < 1000; ++i) {
      advance(nullptr);
      while (daemon->next_result(r)) {
        if (r.id == c.id) return r;
      }
    }
    ADD_FAILURE() << "no answer to " << app::to_string(kind);
    return r;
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
  std::unique_ptr<app::Daemon> daemon;
  std::vector<app::DaemonEvent> events;
  int64_t t = 0;
  uint64_t next_id = 0;
};

app::MapStoreOptions store_options(const app::DaemonOptions& opts, const std::string& dir) {
  app::MapStoreOptions o = app::map_store_options(opts);
  o.state_dir = dir;
  return o;
}

// Teaches lab, saves the map (and its visual map) into dir; returns the save's result.
app::MapSaveResult teach_and_save(const config::Config& config, uint64_t seed,
                                  const std::string& dir, const std::string& name) {
  const World world = lab_forward();
  Rig rig(world, config, world.start, seed);
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  rig.daemon->set_pose(start);
  const PlantOptions plant_opts = plant_options(config, seed);
  Person person(world.route, world.teach_speed_mps, world.teach_pan, plant_opts.wheelbase_m,
                plant_opts.max_steer_rad, PersonOptions{.seed = seed});
  rig.ecu.set_manual(true);
  const int64_t cap = static_cast<int64_t>((3.0 * person.route_length_m() / 0.5 + 30.0) * 1e9);
  while (rig.t < cap && !(person.finished() && std::abs(rig.plant.speed()) < 1e-3)) {
    rig.advance(&person);
  }
  EXPECT_TRUE(person.finished());
  rig.ecu.set_manual(false);
  rig.seconds(0.5);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  std::printf("teach seed %llu: %d images kept for the visual map\n",
              static_cast<unsigned long long>(seed), rig.daemon->relocalizer()->teach_kept());
  const app::CommandResult hold = rig.command(app::DaemonCommand::Kind::kMapHold);
  EXPECT_TRUE(hold.accepted) << hold.reason;
  const app::MapStore store(store_options(rig.opts, dir));
  return store.save_held(*rig.daemon, app::resolve_map_path(name, dir));
}

struct Trial {
  State state = State::kNone;
  app::Relocalization result;
  double error_m = 0.0, heading_error_deg = 0.0;
  double mahalanobis2 = 0.0;  // of the position error under the reported covariance
  estimation::PoseEstimate pose_after;
};

// A fresh daemon with the map loaded and a wrong pose; the scooter at `truth`; relocalize.
Trial relocalize_at(const config::Config& config, const std::string& file, const Pose2& truth,
                    uint64_t seed) {
  Rig rig(lab_forward(), config, truth, seed);
  estimation::PoseEstimate wrong;
  wrong.mean = Eigen::Vector3d(0.5, 0.5, 1.0);
  wrong.covariance = Eigen::Vector3d(1.0, 1.0, 1.0).asDiagonal();
  rig.daemon->set_pose(wrong);
  rig.seconds(0.3);
  const app::MapStore store(store_options(rig.opts, fs::path(file).parent_path().string()));
  const app::MapLoadResult loaded = store.load(*rig.daemon, file);
  EXPECT_TRUE(loaded.visual_map);
  rig.seconds(0.2);
  EXPECT_NE(rig.daemon->repeat_plan(), nullptr);
  const app::CommandResult r = rig.command(app::DaemonCommand::Kind::kRelocalize);
  EXPECT_TRUE(r.accepted) << r.reason;
  Trial trial;
  for (int i = 0; i < 60 * 100; ++i) {  // at most 60 s of simulated time
    rig.advance(nullptr);
    const State s = rig.daemon->relocalization().state;
    if (s != State::kSweeping && s != State::kEstimating) break;
  }
  trial.result = rig.daemon->relocalization();
  trial.state = trial.result.state;
  trial.pose_after = rig.daemon->robot_state().pose();
  const Eigen::Vector2d err = trial.result.pose.mean.head<2>() - Eigen::Vector2d(truth.x, truth.y);
  trial.error_m = err.norm();
  trial.heading_error_deg =
      std::abs(estimation::wrap_angle(trial.result.pose.mean(2) - truth.theta)) / kDeg;
  const Eigen::Matrix2d cov = trial.result.pose.covariance.topLeftCorner<2, 2>();
  trial.mahalanobis2 = err.dot(cov.inverse() * err);
  EXPECT_FALSE(rig.events.empty()) << "no relocalization event";
  std::printf(
      "seed %llu truth (%.2f, %.2f, %.0f deg): %s, estimate (%.3f, %.3f, %.1f deg), error %.3f m, "
      "heading error %.1f deg, sigma %.3f m, d2 %.2f, %d images, %d landmarks\n",
      static_cast<unsigned long long>(seed), truth.x, truth.y, truth.theta / kDeg,
      std::string(app::to_string(trial.state)).c_str(), trial.result.pose.mean(0),
      trial.result.pose.mean(1), trial.result.pose.mean(2) / kDeg, trial.error_m,
      trial.heading_error_deg, trial.result.sigma_m, trial.mahalanobis2, trial.result.images,
      trial.result.inliers);
  return trial;
}

class RelocalizeDaemon : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(
        (fs::temp_directory_path() / ("scooter-reloc-" + std::to_string(::getpid()))).string());
    fs::create_directories(*dir_);
    save_ = new app::MapSaveResult(teach_and_save(sim_config(), 1, *dir_, "lab.map"));
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    fs::remove_all(*dir_, ignored);
    delete dir_;
    delete save_;
  }
  static std::string* dir_;
  static app::MapSaveResult* save_;
};
std::string* RelocalizeDaemon::dir_ = nullptr;
app::MapSaveResult* RelocalizeDaemon::save_ = nullptr;

TEST_F(RelocalizeDaemon, TheTeachRunTrainsAVisualMapThatMapSaveWritesBesideTheMap) {
  EXPECT_TRUE(save_->visual_map) << save_->visual_map_note;
  EXPECT_GT(save_->visual_landmarks, 10) << save_->visual_map_note;
  EXPECT_TRUE(fs::exists(app::visual_map_path(save_->file)));
}

// The teach run kept images on the first straight only (the estimate's heading on the last one
// differs from the first kept image's by more than the tolerance): the map's training positions
// lie on one line, so across it the answer is uncertain (about 1 m) and, with the default trust
// (0.3 m), the operator is asked. With a trust wider than that the pose is set.
config::Config wide_trust() {
  return config::load_config(source_dir() + "/config/sim.toml",
                             {"visual_map.relocalize_trust_sigma_m=1.5"});
}

TEST_F(RelocalizeDaemon, OnTheTaughtPathTheSweepFindsThePoseAndHeadingAndSetsIt) {
  ASSERT_TRUE(save_->visual_map) << save_->visual_map_note;
  const config::Config config = wide_trust();
  // On the trained straight, at the training heading and turned away from it. (Near the
  // straight's far end, 6.4 m, the estimate is pulled towards the middle: see the figures.)
  const Pose2 truths[] = {{3.0, 1.8, 0.0}, {5.4, 1.85, 20.0 * kDeg}};
  for (const Pose2& truth : truths) {
    const Trial t = relocalize_at(config, save_->file, truth, 2);
    EXPECT_EQ(t.state, State::kTrusted) << app::relocalization_message(t.state);
    EXPECT_LT(t.error_m, 0.3);
    EXPECT_LT(t.heading_error_deg, 6.0);
    EXPECT_LT(t.mahalanobis2, 13.8) << "the error is outside the reported 3-sigma ellipse";
    EXPECT_TRUE(t.result.pose.covariance.allFinite());
    // Across the one trained line the map knows nothing: its covariance says so.
    EXPECT_GT(t.result.sigma_m, 0.5);
    // Trusted: the daemon's pose is the relocalization's (the EKF carries on from it).
    EXPECT_LT((t.pose_after.mean.head<2>() - t.result.pose.mean.head<2>()).norm(), 0.05);
  }
}

TEST_F(RelocalizeDaemon, WithTheDefaultTrustAMapTaughtAlongOneLineAsksTheOperator) {
  ASSERT_TRUE(save_->visual_map) << save_->visual_map_note;
  const Trial t = relocalize_at(sim_config(), save_->file, {3.0, 1.8, 0.0}, 2);
  EXPECT_EQ(t.state, State::kUncertain);
  EXPECT_LT(t.error_m, 0.3);
  EXPECT_NEAR(t.pose_after.mean(0), 0.5, 0.05) << "the pose must stay where it was";
}

// Figures: seeds 1-3, five positions each on the trained straight with random headings.
TEST(RelocalizeDaemonFigures, OverSeedsAndPositionsNoAnswerOverridesThePoseAtTheDefaultTrust) {
  const std::string dir =
      (fs::temp_directory_path() / ("scooter-reloc-fig-" + std::to_string(::getpid()))).string();
  fs::create_directories(dir);
  const config::Config config = wide_trust();
  double sum = 0.0, heading_sum = 0.0, sigma_sum = 0.0, worst = 0.0, min_sigma = 1e9;
  int n = 0, inside = 0, trusted = 0;
  std::vector<double> errors;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const app::MapSaveResult saved = teach_and_save(sim_config(), seed, dir, "fig.map");
    ASSERT_TRUE(saved.visual_map) << saved.visual_map_note;
    Rng rng(mix64(seed * 977));
    for (int i = 0; i < 5; ++i) {
      const Pose2 truth{rng.uniform(2.5, 6.5), rng.uniform(1.75, 1.85),
                        rng.uniform(-60.0, 60.0) * kDeg};
      const Trial t = relocalize_at(config, saved.file, truth, seed * 10 + i);
      ++n;
      sum += t.error_m;
      worst = std::max(worst, t.error_m);
      heading_sum += t.heading_error_deg;
      sigma_sum += t.result.sigma_m;
      min_sigma = std::min(min_sigma, t.result.sigma_m);
      errors.push_back(t.error_m);
      inside += t.mahalanobis2 < 13.8 ? 1 : 0;
      trusted += t.state == State::kTrusted ? 1 : 0;
    }
  }
  std::sort(errors.begin(), errors.end());
  const double median = errors[errors.size() / 2];
  std::printf(
      "relocalize in the daemon, lab, seeds 1-3 x 5 positions: position error mean %.3f m, "
      "median %.3f m, max %.3f m; heading error mean %.2f deg; sigma mean %.3f m (min %.3f); %d "
      "of %d within 3 sigma (99.9 %%)\n",
      sum / n, median, worst, heading_sum / n, sigma_sum / n, min_sigma, inside, n);
  // Measured, not the bar (that is the grid scenario's): the median within 0.6 m, and
  // the map taught along one line never claims to know the position across it, so with the
  // default trust (0.3 m) no answer of it overrides the pose.
  EXPECT_LT(median, 0.6);
  EXPECT_GT(min_sigma, config::load_config(source_dir() + "/config/sim.toml")
                           .get_double("visual_map.relocalize_trust_sigma_m"));
  EXPECT_EQ(trusted, n) << "at the wide trust every answer is taken";
  std::error_code ignored;
  fs::remove_all(dir, ignored);
}

// Start-up (issue 10 item 7): a fresh daemon that loads a map with its visual map and has no
// pose (no teach run, no pose given) relocalizes by itself; goto and repeat wait for it.
struct StartUp {
  std::unique_ptr<Rig> rig;
  app::CommandResult during;  // a repeat asked for while the sweep runs
  bool swept_by_itself = false;
  app::DaemonStatus status;  // once the relocalization is over
};

StartUp fresh_daemon_loads(const config::Config& config, const std::string& file,
                           const Pose2& truth) {
  StartUp out;
  out.rig = std::make_unique<Rig>(lab_forward(), config, truth, 2);
  Rig& rig = *out.rig;
  rig.seconds(0.3);
  EXPECT_EQ(rig.daemon->pose_source(), app::PoseSource::kUnknown);
  const app::MapStore store(store_options(rig.opts, fs::path(file).parent_path().string()));
  EXPECT_TRUE(store.load(*rig.daemon, file).visual_map);
  const int64_t loaded_ns = rig.t;
  for (int i = 0; i < 100 && rig.daemon->relocalization().state == State::kNone; ++i) {
    rig.advance(nullptr);
  }
  out.swept_by_itself = rig.daemon->relocalization().state == State::kSweeping;
  out.during = rig.command(app::DaemonCommand::Kind::kRepeat);
  for (int i = 0; i < 60 * 100; ++i) {
    rig.advance(nullptr);
    const State s = rig.daemon->relocalization().state;
    if (s != State::kSweeping && s != State::kEstimating) break;
  }
  const double took_s = static_cast<double>(rig.t - loaded_ns) * 1e-9;
  rig.seconds(0.2);
  while (rig.daemon->read_status(out.status)) {
  }
  std::printf(
      "start-up at (%.2f, %.2f, %.0f deg): %s after %.1f s from the load, pose source %s, sigma "
      "%.3f m\n",
      truth.x, truth.y, truth.theta / kDeg,
      std::string(app::to_string(rig.daemon->relocalization().state)).c_str(), took_s,
      std::string(app::to_string(rig.daemon->pose_source())).c_str(),
      rig.daemon->relocalization().sigma_m);
  return out;
}

TEST_F(RelocalizeDaemon, AFreshDaemonWithAVisualMapAndNoPoseRelocalizesByItselfBeforeItDrives) {
  ASSERT_TRUE(save_->visual_map) << save_->visual_map_note;
  const Pose2 truth{3.0, 1.8, 15.0 * kDeg};
  StartUp s = fresh_daemon_loads(wide_trust(), save_->file, truth);
  Rig& rig = *s.rig;
  EXPECT_TRUE(s.swept_by_itself) << "no relocalization started without a request";
  EXPECT_FALSE(s.during.accepted) << "repeat drove before the pose was known";
  EXPECT_NE(std::string(s.during.reason).find("relocalizing"), std::string::npos)
      << s.during.reason;
  ASSERT_EQ(rig.daemon->relocalization().state, State::kTrusted);
  EXPECT_EQ(rig.daemon->pose_source(), app::PoseSource::kRelocalized);
  EXPECT_EQ(s.status.pose_source, app::PoseSource::kRelocalized);
  EXPECT_TRUE(s.status.pose_refusal.empty()) << s.status.pose_refusal;
  const estimation::PoseEstimate pose = rig.daemon->robot_state().pose();
  EXPECT_LT((pose.mean.head<2>() - Eigen::Vector2d(truth.x, truth.y)).norm(), 0.3);
  EXPECT_LT(std::abs(estimation::wrap_angle(pose.mean(2) - truth.theta)), 6.0 * kDeg);
  // Trusted: driving is armed (repeat is accepted and leaves IDLE). Driving on it is another
  // matter: with 1.06 m across the path the range-profile fixes pull the estimate across and
  // the cross-track check stops the scooter within 3 s (docs/results.md), which is why the
  // default trust (0.3 m) asks the operator instead.
  const app::CommandResult go = rig.command(app::DaemonCommand::Kind::kRepeat);
  EXPECT_TRUE(go.accepted) << go.reason;
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kRepeat);
  // Once per map: no second sweep by itself.
  EXPECT_EQ(rig.daemon->relocalization().count, 1u);
}

TEST_F(RelocalizeDaemon,
       AnUncertainStartUpRelocalizationKeepsTheDaemonIdleUntilTheOperatorGivesAPose) {
  ASSERT_TRUE(save_->visual_map) << save_->visual_map_note;
  const Pose2 truth{3.0, 1.8, 0.0};
  StartUp s = fresh_daemon_loads(sim_config(), save_->file, truth);  // default trust: 0.3 m
  Rig& rig = *s.rig;
  EXPECT_TRUE(s.swept_by_itself);
  ASSERT_EQ(rig.daemon->relocalization().state, State::kUncertain);
  EXPECT_EQ(rig.daemon->pose_source(), app::PoseSource::kUnknown);
  EXPECT_NE(std::string(s.status.pose_refusal).find("relocalization uncertain: ask the operator"),
            std::string::npos)
      << s.status.pose_refusal;
  // Not again by itself; repeat and goto are refused and the scooter stands.
  rig.seconds(2.0);
  EXPECT_EQ(rig.daemon->relocalization().count, 1u);
  const app::CommandResult go = rig.command(app::DaemonCommand::Kind::kRepeat);
  EXPECT_FALSE(go.accepted);
  EXPECT_NE(std::string(go.reason).find("ask the operator"), std::string::npos) << go.reason;
  app::DaemonCommand to;
  to.kind = app::DaemonCommand::Kind::kGoto;
  to.x_m = 5.0;
  to.y_m = 1.8;
  EXPECT_FALSE(rig.command(to).accepted);
  rig.seconds(1.0);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
  EXPECT_LT(std::abs(rig.plant.speed()), 1e-3);
  // A pose outside the map is refused; the operator's pose arms driving.
  app::DaemonCommand given;
  given.kind = app::DaemonCommand::Kind::kSetPose;
  given.x_m = 500.0;
  given.y_m = 1.8;
  given.has_heading = true;
  const app::CommandResult outside = rig.command(given);
  EXPECT_FALSE(outside.accepted);
  EXPECT_EQ(std::string(outside.reason), "pose is outside the loaded map");
  given.x_m = 3.0;
  given.y_m = -5.0;  // beyond the lab's wall
  EXPECT_FALSE(rig.command(given).accepted);
  EXPECT_EQ(rig.daemon->pose_source(), app::PoseSource::kUnknown);
  given.y_m = truth.y;
  given.x_m = truth.x;
  given.heading_rad = truth.theta;
  const app::CommandResult set = rig.command(given);
  EXPECT_TRUE(set.accepted) << set.reason;
  EXPECT_EQ(rig.daemon->pose_source(), app::PoseSource::kGiven);
  EXPECT_NEAR(rig.daemon->robot_state().pose().mean(0), truth.x, 0.05);
  const app::CommandResult armed = rig.command(app::DaemonCommand::Kind::kRepeat);
  EXPECT_TRUE(armed.accepted) << armed.reason;
  rig.seconds(2.0);
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kRepeat);
}

TEST_F(RelocalizeDaemon, AResultLessCertainThanTheTrustSigmaLeavesThePoseAndAsksTheOperator) {
  ASSERT_TRUE(save_->visual_map) << save_->visual_map_note;
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml",
                                                    {"visual_map.relocalize_trust_sigma_m=0.001"});
  const Trial t = relocalize_at(config, save_->file, {3.0, 1.8, 0.0}, 2);
  EXPECT_EQ(t.state, State::kUncertain);
  EXPECT_NE(std::string(app::relocalization_message(t.state)).find("ask the operator"),
            std::string::npos);
  EXPECT_NEAR(t.pose_after.mean(0), 0.5, 0.05) << "the pose must stay where it was";
  EXPECT_NEAR(t.pose_after.mean(1), 0.5, 0.05);
}

TEST_F(RelocalizeDaemon, IsRefusedWithoutAMapOrWithoutItsVisualMapAndOutsideIdle) {
  const World world = lab_forward();
  const config::Config config = sim_config();
  Rig rig(world, config, world.start, 1);
  rig.seconds(0.3);
  app::CommandResult r = rig.command(app::DaemonCommand::Kind::kRelocalize);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("no map loaded"), std::string::npos) << r.reason;
  // The map without its visual map.
  const std::string bare = (fs::path(*dir_) / "bare.map").string();
  fs::copy_file(save_->file, bare, fs::copy_options::overwrite_existing);
  const app::MapStore store(store_options(rig.opts, *dir_));
  EXPECT_FALSE(store.load(*rig.daemon, bare).visual_map);
  rig.seconds(0.2);
  r = rig.command(app::DaemonCommand::Kind::kRelocalize);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("has no visual map"), std::string::npos) << r.reason;
  EXPECT_EQ(rig.daemon->relocalization().state, State::kNone) << "a refusal changes no state";
  EXPECT_EQ(rig.daemon->mode(), app::Mode::kIdle);
}

TEST_F(RelocalizeDaemon, ATruncatedCorruptOrForeignVisualMapRefusesTheLoad) {
  const World world = lab_forward();
  const config::Config config = sim_config();
  Rig rig(world, config, world.start, 1);
  const app::MapStore store(store_options(rig.opts, *dir_));
  const std::vector<uint8_t> good = rt::read_file(app::visual_map_path(save_->file));
  const std::string file = (fs::path(*dir_) / "damaged.map").string();
  fs::copy_file(save_->file, file, fs::copy_options::overwrite_existing);
  const auto expect_refused = [&](const std::vector<uint8_t>& visual, const char* what) {
    rt::write_file_atomically(app::visual_map_path(file), visual);
    try {
      store.load(*rig.daemon, file);
      ADD_FAILURE() << "a " << what << " visual map was loaded";
    } catch (const app::MapStoreError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("damaged.map.visual"), std::string::npos) << e.what();
    }
  };
  expect_refused(std::vector<uint8_t>(good.begin(), good.begin() + good.size() / 2), "truncated");
  std::vector<uint8_t> flipped = good;
  flipped[good.size() - 9] ^= 0x40;
  expect_refused(flipped, "checksum");
  // A visual map saved with another map file.
  estimation::StoredVisualMap foreign = estimation::decode_visual_map(good, "good");
  foreign.map_crc ^= 1u;
  expect_refused(estimation::encode_visual_map(foreign), "saved with another map file");
  rig.seconds(0.2);
  EXPECT_EQ(rig.daemon->repeat_plan(), nullptr) << "a refused load leaves the daemon's map";
}

// The teach run's poses lie along a path: across it the pose-from-landmark model has nothing
// to learn. A map trained on one straight alone says so in its covariance (no NaN, no crash).
TEST(RelocalizeAlongAPath, AMapTrainedOnOneLineIsUncertainAcrossIt) {
  const config::Config config = sim_config();
  const World world = lab_forward();
  const app::DaemonOptions opts = app::daemon_options(config);
  RenderOptions render;
  render.noise_sigma = 2.0;
  StereoRenderer renderer(world, Phase::kTeach, camera_model(opts.stereo), render);
  std::vector<estimation::TrainingImage> images;
  cv::Mat left, right;
  for (double x = 2.0; x <= 7.0 + 1e-9; x += 0.15) {
    renderer.render({x, 1.8, 0.0}, 0.0, left, right);
    images.push_back({left.clone(), Eigen::Vector2d(x, 1.8)});
  }
  estimation::VisualMap map(images, opts.visual_map.params);
  renderer.render({4.3, 1.8, 0.0}, 0.0, left, right);
  const estimation::Localization loc = map.localize(left);
  ASSERT_TRUE(loc.estimate.has_value());
  const Eigen::Matrix2d& c = loc.estimate->covariance;
  ASSERT_TRUE(c.allFinite() && loc.estimate->position.allFinite());
  std::printf("along a line: error (%.3f, %.3f) m, sigma along %.3f m, across %.3f m\n",
              loc.estimate->position.x() - 4.3, loc.estimate->position.y() - 1.8,
              std::sqrt(c(0, 0)), std::sqrt(c(1, 1)));
  EXPECT_GT(std::sqrt(c(1, 1)), 0.9) << "across the path the map knows nothing";
  EXPECT_LT(std::sqrt(c(0, 0)), 0.3);
  EXPECT_LT(std::abs(loc.estimate->position.x() - 4.3), 0.3);
}

}  // namespace
}  // namespace scooter::sim
