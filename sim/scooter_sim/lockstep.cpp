// The lockstep simulation (see lockstep.hpp).
#include "sim/scooter_sim/lockstep.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <thread>

#include "app/daemon.hpp"
#include "app/event_log.hpp"
#include "app/recording.hpp"
#include "app/repeat_plan.hpp"
#include "drivers/mock/can_loopback.hpp"
#include "estimation/map_file.hpp"
#include "estimation/motion_model.hpp"
#include "rt/atomic_file.hpp"
#include "rt/clock.hpp"
#include "sim/ground_truth.hpp"
#include "sim/mock_ecu.hpp"
#include "sim/person.hpp"
#include "sim/renderer.hpp"
#include "sim/sim_camera.hpp"

namespace scooter::sim {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;
constexpr int64_t kNsPerS = 1'000'000'000;

Pose2 to_pose(const Eigen::Vector3d& v) {
  return {v.x(), v.y(), v.z()};
}

double distance(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x - b.x, a.y - b.y);
}

// Dead reckoning from the ECU's odometry alone: the baseline the estimate is compared with.
// The daemon's view of the virtual clock; with a read tick (LockstepOptions::clock_read_tick_ns)
// every reading moves the time on first, so work that looks at the clock takes simulated time.
class TickingClock final : public rt::Clock {
 public:
  TickingClock(rt::VirtualClock& clock, int64_t tick_ns) : clock_(clock), tick_ns_(tick_ns) {}
  int64_t now_ns() const override {
    if (tick_ns_ > 0) clock_.advance(tick_ns_);
    return clock_.now_ns();
  }
  void sleep_until_ns(int64_t deadline_ns) override { clock_.sleep_until_ns(deadline_ns); }

 private:
  rt::VirtualClock& clock_;
  int64_t tick_ns_;
};

class DeadReckoning {
 public:
  DeadReckoning(const estimation::MotionParams& params, const Pose2& start)
      : model_(params), x_(start.x, start.y, start.theta, 0.0) {}
  void update(const OdometryReading& odometry) {
    if (have_last_) {
      const double ds = odometry.travel_m - last_travel_m_;
      x_ = model_.propagate(x_, estimation::MotionInput(ds, odometry.steer_rad, 0.0));
    }
    last_travel_m_ = odometry.travel_m;
    have_last_ = true;
  }
  Pose2 pose() const { return {x_(0), x_(1), x_(2)}; }

 private:
  estimation::MotionModel model_;
  estimation::MotionState x_;
  double last_travel_m_ = 0.0;
  bool have_last_ = false;
};

}  // namespace

const char* to_string(Scenario scenario) {
  switch (scenario) {
    case Scenario::kTeach:
      return "teach";
    case Scenario::kRepeat:
      return "repeat";
    case Scenario::kTeachRepeat:
      return "teach-repeat";
    case Scenario::kExplore:
      return "explore";
    case Scenario::kRelocalize:
      return "relocalize";
  }
  return "unknown";
}

PlantOptions plant_options(const config::Config& config, uint64_t seed) {
  PlantOptions o;
  o.wheelbase_m = config.get_double("robot.wheelbase_m");
  o.width_m = config.get_double("robot.width_m");
  o.max_steer_rad = config.get_double("robot.max_steer_deg") * kRad;
  o.steer_rate_rad_s = config.get_double("robot.steer_rate_deg_s") * kRad;
  o.max_speed_mps = std::max(o.max_speed_mps, config.get_double("robot.max_speed_m_s"));
  o.pan_limit_rad = std::max(std::abs(config.get_double("head.pan_min_deg")),
                             std::abs(config.get_double("head.pan_max_deg"))) *
                    kRad;
  o.pan_rate_max_rad_s = config.get_double("head.max_rate_deg_s") * kRad;
  o.seed = seed;
  return o;
}

CameraModel camera_model(const estimation::StereoParams& st) {
  CameraModel model;
  model.focal_px = st.camera.focal_px;
  model.cx_px = st.camera.cx_px;
  model.cy_px = st.camera.cy_px;
  model.width = st.camera.width;
  model.height = st.camera.height;
  model.baseline_m = st.camera.baseline_m;
  model.head_offset_x_m = st.head_offset_m.x();
  model.head_offset_y_m = st.head_offset_m.y();
  model.camera_height_m = st.camera_height_m;
  return model;
}

namespace {

void finish_phase(PhaseResult& phase, double error_sum, size_t error_count) {
  phase.loc_error_mean_m = error_count > 0 ? error_sum / static_cast<double>(error_count) : 0.0;
  if (!phase.trajectory.empty()) {
    const TrajectorySample& last = phase.trajectory.back();
    phase.odom_error_final_m = distance(last.odometry, last.truth);
    phase.final_error_m = distance(last.estimate, last.truth);
  }
  if (!std::isfinite(phase.min_clearance_m)) phase.min_clearance_m = 0.0;
}

}  // namespace

LockstepResult run_lockstep(const World& world, const config::Config& config,
                            const LockstepOptions& options, const ProgressFunction& progress) {
  if (options.scenario == Scenario::kRelocalize) {
    throw std::runtime_error("scenario 'relocalize' runs through run_relocalize, not lockstep");
  }
  if (options.scenario == Scenario::kExplore) {
    throw std::runtime_error("scenario 'explore' runs through run_explore, not lockstep");
  }
  const bool do_teach =
      options.scenario == Scenario::kTeach || options.scenario == Scenario::kTeachRepeat;
  const bool do_repeat =
      options.scenario == Scenario::kRepeat || options.scenario == Scenario::kTeachRepeat;
  if (!options.record_dir.empty() && options.scenario != Scenario::kTeach) {
    throw std::runtime_error(
        "--record records a teach run (--scenario teach): a repeat run is driven by control "
        "commands and a planner that a recording does not hold");
  }
  if (options.scenario == Scenario::kRepeat && options.map_file.empty()) {
    throw std::runtime_error("scenario 'repeat' needs --map FILE (a map saved by a teach run)");
  }
  const auto wall_start = std::chrono::steady_clock::now();
  LockstepResult result;
  PhaseResult& teach = result.teach;

  const GroundTruth truth(world, Phase::kTeach);
  const GroundTruth repeat_truth(world, Phase::kRepeat);
  const PlantOptions plant_opts = plant_options(config, options.seed);
  Plant plant(plant_opts, world.start, do_teach ? &truth : &repeat_truth);
  Person person(world.route, world.teach_speed_mps, world.teach_pan, plant_opts.wheelbase_m,
                plant_opts.max_steer_rad, PersonOptions{.seed = options.seed});

  app::DaemonOptions daemon_opts = app::daemon_options(config);
  daemon_opts.repeat.gaze.policy = planning::gaze_policy_from_string(options.gaze);
  rt::MonotonicClock wall_clock;
  if (options.real_stage_timing) daemon_opts.executive.stage_timer = &wall_clock;
  drivers::CanLoopbackHub hub(1024);
  drivers::CanLoopbackEndpoint& daemon_bus = hub.add_endpoint();
  drivers::CanLoopbackEndpoint& ecu_bus = hub.add_endpoint();
  MockEcuOptions ecu_opts;
  ecu_opts.ids = daemon_opts.vehicle.ids;
  ecu_opts.seed = options.seed;
  MockEcu ecu(plant, ecu_bus, ecu_opts);
  ecu.set_manual(do_teach);

  // Cameras: rendered from the true pose with the camera model the daemon is configured with.
  std::unique_ptr<StereoRenderer> renderer;
  std::unique_ptr<SimStereoCamera> camera;
  if (config.get_string("camera.uri") == "sim") {
    renderer = std::make_unique<StereoRenderer>(world, do_teach ? Phase::kTeach : Phase::kRepeat,
                                                camera_model(daemon_opts.stereo));
    camera = std::make_unique<SimStereoCamera>(
        *renderer, static_cast<int64_t>(std::llround(1e9 / daemon_opts.camera_fps)));
    std::string error;
    camera->start(&error);
  }
  if (do_repeat && !camera) {
    throw std::runtime_error("repeat needs the simulated cameras (camera.uri = \"sim\")");
  }

  // --record: the daemon's bus endpoint and camera behind the recorder's decorators.
  std::unique_ptr<drivers::Recorder> recorder;
  drivers::CanBus* bus = &daemon_bus;
  drivers::StereoCamera* daemon_camera = camera.get();
  if (!options.record_dir.empty()) {
    drivers::RecorderOptions record = app::recorder_options(config, options.record_dir);
    // The virtual clock starts at 0: can.log's time stamps count from the wall clock now.
    const auto wall_us = std::chrono::duration_cast<std::chrono::microseconds>(
        std::chrono::system_clock::now().time_since_epoch());
    record.log_time_offset_ns = static_cast<int64_t>(wall_us.count()) * 1000;
    recorder = std::make_unique<drivers::Recorder>(std::move(record));
    bus = &recorder->record(daemon_bus);
    if (camera) daemon_camera = &recorder->record(*camera);
    recorder->start();
  }

  rt::VirtualClock clock(0);
  TickingClock daemon_clock(clock, options.clock_read_tick_ns);
  app::DaemonBackends backends{bus, nullptr, daemon_camera, nullptr};
  app::Daemon daemon(daemon_opts, backends, daemon_clock);
  // The run starts at its origin: the map is built (and repeated) in the frame of the start.
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  daemon.set_pose(start);
  daemon.request_booted();

  const int64_t dt_ns = static_cast<int64_t>(std::llround(options.plant_dt_s * 1e9));
  const FaultSchedule schedule(options.faults);
  int64_t t = 0;
  int64_t next_progress_ns = 0;

  // One 10 ms step of the simulated scooter; the daemon's cycle when it is due.
  auto advance = [&](bool person_drives, DeadReckoning& odometry, PhaseResult& phase,
                     Pose2& last_pose) -> bool {
    clock.set(t);
    schedule.apply(static_cast<double>(t) / kNsPerS, ecu, hub);
    if (options.realtime) {
      // As slow as the real scooter: the simulated time never runs ahead of the wall clock.
      std::this_thread::sleep_until(wall_start + std::chrono::nanoseconds(t));
    }
    if (person_drives) {
      const PersonCommand command = person.update(plant.pose(), options.plant_dt_s);
      ecu.set_person_command(command, true);
    }
    ecu.receive(t);
    plant.step(options.plant_dt_s);
    t += dt_ns;
    clock.set(t);
    ecu.publish(t);
    if (camera) camera->capture(t, plant.pose(), plant.pan());
    odometry.update(plant.odometry());
    phase.distance_m += distance(plant.pose(), last_pose);
    last_pose = plant.pose();
    if (t < daemon.executive().next_release_ns()) return false;
    // The planner's worker runs in real time; lockstep waits for it so a seed gives the
    // same run whatever the machine's speed.
    while (daemon.planner_busy() || daemon.explorer_busy())
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    // Likewise the recorder's writer, so that a run faster than real time drops nothing.
    while (recorder && !recorder->has_room(daemon_opts.vehicle.max_frames_per_cycle + 8)) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    daemon.step();
    app::DaemonEvent event;
    while (daemon.next_event(event)) {
      if (event.kind == app::DaemonEvent::Kind::kModeChanged && event.mode == app::Mode::kFault) {
        phase.faults.push_back(std::string(app::to_string(event.health)));
      }
      app::log_event(event);
    }
    return true;
  };
  auto sample = [&](const GroundTruth& phase_truth, const DeadReckoning& odometry) {
    TrajectorySample s;
    s.t_s = static_cast<double>(t) / kNsPerS;
    s.truth = plant.pose();
    s.odometry = odometry.pose();
    s.estimate = to_pose(daemon.robot_state().pose().mean);
    const Eigen::Matrix3d& cov = daemon.robot_state().pose().covariance;
    s.estimate_sigma_xy_m = std::sqrt(std::max(0.0, cov(0, 0) + cov(1, 1)));
    s.clearance_m = phase_truth.clearance(plant.footprint());
    s.mode = static_cast<int>(daemon.mode());
    s.pan_rad = plant.pan();
    if (daemon.fix_fresh()) {
      const estimation::LocalizationFix& f = daemon.last_fix();
      s.fix = true;
      s.fix_accepted = f.accepted;
      s.fix_applied = daemon.fix_applied();
      s.fix_pose = to_pose(f.pose);
      s.fix_alpha = f.alpha;
      s.fix_similarity = f.similarity;
      s.fix_nis = daemon.fix_nis();
      s.fix_sigma_xy_m =
          std::sqrt(std::max(0.0, f.measurement_covariance(0, 0) + f.measurement_covariance(1, 1)));
    }
    return s;
  };
  auto report_progress = [&](const char* phase, double distance_m) {
    if (!progress || t < next_progress_ns) return;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    progress({phase, distance_m, static_cast<double>(t) / kNsPerS, wall});
    next_progress_ns = t + 5 * kNsPerS;
  };

  estimation::MapContents taught;
  if (do_teach) {
    teach.ran = true;
    DeadReckoning odometry(daemon_opts.motion, world.start);
    const double route_time_s = person.route_length_m() / std::max(0.05, world.teach_speed_mps);
    const double cap_s = options.max_duration_s > 0
                             ? options.max_duration_s
                             : 3.0 * route_time_s + 30.0 + 2.0 * options.teach_standstill_s;
    const int64_t standstill_ns =
        static_cast<int64_t>(std::llround(options.teach_standstill_s * 1e9));
    const int64_t end_cap_ns = static_cast<int64_t>(cap_s * 1e9);
    int64_t finished_ns = -1;
    double error_sum = 0.0;
    size_t error_count = 0;
    teach.min_clearance_m = std::numeric_limits<double>::infinity();
    Pose2 last_pose = plant.pose();
    while (t < end_cap_ns) {
      if (t < standstill_ns) {
        // --standstill: the person is on the scooter (manual bit set, TEACH) but waits.
        ecu.set_person_command(PersonCommand{}, true);
      }
      if (advance(t >= standstill_ns, odometry, teach, last_pose)) {
        const TrajectorySample s = sample(truth, odometry);
        teach.min_clearance_m = std::min(teach.min_clearance_m, s.clearance_m);
        const double e = distance(s.estimate, s.truth);
        error_sum += e;
        ++error_count;
        teach.loc_error_max_m = std::max(teach.loc_error_max_m, e);
        teach.trajectory.push_back(s);
      }
      report_progress("teach", teach.distance_m);
      if (person.finished() && std::abs(plant.speed()) < 1e-3) {
        if (finished_ns < 0) finished_ns = t;
        if (t - finished_ns >= kNsPerS + standstill_ns) break;  // one more second at rest
      }
    }
    if (!person.finished()) teach.faults.push_back("teach route not completed in time");

    // The person lets go of the handlebar: the ODOMETRY manual bit clears, the daemon leaves
    // TEACH and keeps the verified part of its map. These cycles are the teach phase's too
    // (traced, and the replay of a recording has them).
    ecu.set_manual(false);
    for (int cycles = 0; cycles < 3;) {
      if (!advance(false, odometry, teach, last_pose)) continue;
      teach.trajectory.push_back(sample(truth, odometry));
      ++cycles;
    }
    if (recorder) result.recording = recorder->finish();
    teach.duration_s = static_cast<double>(t) / kNsPerS;
    teach.collisions = plant.collisions();
    finish_phase(teach, error_sum, error_count);
    if (camera) {
      teach.map_built = true;
      teach.map_points = daemon.map().size();
      double sum = 0.0;
      daemon.map().for_each([&](estimation::PointId, const estimation::MapPoint& p) {
        sum += truth.distance_to_surface(Eigen::Vector2d(p.position));
        teach.map.push_back({p.position.x(), p.position.y(), p.covariance(0, 0), p.covariance(0, 1),
                             p.covariance(1, 1)});
      });
      teach.map_error_mean_m =
          teach.map_points > 0 ? sum / static_cast<double>(teach.map_points) : 0.0;
      teach.stereo_pairs = daemon.stereo_pairs();
      teach.map_points_pruned = daemon.pruned_at_teach_end();
      teach.localization = app::to_string(daemon_opts.localization);
      teach.fixes = daemon.fixes();
      teach.fixes_applied = daemon.fixes_applied();
      teach.fixes_held_back = daemon.fixes_held_back();
      std::vector<estimation::TaughtPathPose> path;
      for (const TrajectorySample& s : teach.trajectory) {
        if (s.mode != static_cast<int>(app::Mode::kTeach)) continue;
        path.push_back({static_cast<int64_t>(std::llround(s.t_s * 1e9)),
                        Eigen::Vector3d(s.estimate.x, s.estimate.y, s.estimate.theta)});
      }
      taught = estimation::snapshot(daemon.map(), daemon.viewpoints(), path);
      if (!options.map_file.empty()) {
        rt::write_file_atomically(options.map_file, estimation::encode_map(taught));
      }
    }
  }

  if (do_repeat) {
    PhaseResult& repeat = result.repeat;
    repeat.ran = true;
    if (!do_teach) {
      const std::vector<uint8_t> bytes = rt::read_file(options.map_file);
      taught = estimation::decode_map(bytes, options.map_file);
    }
    // The repeat plan is built off the loop (it allocates) and handed over.
    daemon.offer_repeat_plan(std::make_unique<app::RepeatPlan>(
        taught, daemon_opts.map, daemon_opts.viewpoints, daemon_opts.stereo, daemon_opts.repeat));
    // The scooter is carried back to the start; the boxes may have moved, the light changed.
    plant.set_obstacles(&repeat_truth);
    plant.place(world.start);
    if (renderer) renderer->set_phase(Phase::kRepeat);
    daemon.set_pose(start);
    DeadReckoning odometry(daemon_opts.motion, world.start);
    const int64_t repeat_start_ns = t;
    Pose2 last_pose = plant.pose();
    double error_sum = 0.0;
    size_t error_count = 0;
    double cross_sum2 = 0.0;
    size_t cross_count = 0;
    double hint_s = 0.0;
    uint64_t path_generation = daemon.path_generation();
    repeat.min_clearance_m = std::numeric_limits<double>::infinity();
    const uint64_t collisions_before = plant.collisions();
    bool submitted = false;
    bool left_repeat = false;
    const double straight =
        std::hypot(world.goal.x() - world.start.x, world.goal.y() - world.start.y);
    const double cap_s = options.max_duration_s > 0
                             ? options.max_duration_s
                             : 60.0 + 6.0 * std::max(straight, 1.0) /
                                          std::max(0.1, daemon_opts.repeat.follower.max_speed_m_s);
    const int64_t end_ns = t + static_cast<int64_t>(cap_s * 1e9);
    while (t < end_ns) {
      if (!advance(false, odometry, repeat, last_pose)) continue;
      if (!submitted && daemon.mode() == app::Mode::kIdle && daemon.repeat_plan() != nullptr) {
        app::DaemonCommand go;
        go.kind = app::DaemonCommand::Kind::kGoto;
        go.id = 1;
        go.x_m = world.goal.x();
        go.y_m = world.goal.y();
        daemon.submit(go);
        submitted = true;
      }
      app::CommandResult answer;
      bool refused = false;
      while (daemon.next_result(answer)) {
        if (answer.accepted) continue;
        repeat.faults.push_back("repeat refused: " + std::string(answer.reason));
        refused = true;
      }
      const TrajectorySample s = sample(repeat_truth, odometry);
      if (refused) {
        repeat.trajectory.push_back(s);
        left_repeat = true;
        break;
      }
      if (daemon.mode() == app::Mode::kRepeat) {
        const double e = distance(s.estimate, s.truth);
        error_sum += e;
        ++error_count;
        repeat.loc_error_max_m = std::max(repeat.loc_error_max_m, e);
        repeat.min_clearance_m = std::min(repeat.min_clearance_m, s.clearance_m);
        if (daemon.path_generation() != path_generation) {
          path_generation = daemon.path_generation();
          hint_s = 0.0;  // a new path (a replan) starts again from its beginning
        }
        if (const planning::Path* path = daemon.repeat_path()) {
          const planning::Projection pr =
              path->project(Eigen::Vector2d(s.truth.x, s.truth.y), hint_s, 1.0, 3.0);
          hint_s = pr.s;
          cross_sum2 += pr.cross_track * pr.cross_track;
          ++cross_count;
          repeat.cross_track_max_m = std::max(repeat.cross_track_max_m, std::abs(pr.cross_track));
        }
      }
      repeat.trajectory.push_back(s);
      if (options.repeat_disturbance && daemon.mode() == app::Mode::kRepeat) {
        options.repeat_disturbance(static_cast<double>(t - repeat_start_ns) / kNsPerS, plant,
                                   daemon);
      }
      report_progress("repeat", repeat.distance_m);
      if (submitted && daemon.mode() != app::Mode::kRepeat && error_count > 0) {
        left_repeat = true;
        break;
      }
      if (daemon.mode() == app::Mode::kFault) break;
    }
    if (!left_repeat) repeat.faults.push_back("repeat did not finish in time");
    if (daemon.missed_goal()) {
      repeat.faults.push_back(app::missed_goal_message(
          daemon.goal_miss_m(), daemon_opts.repeat.follower.goal_tolerance_m));
    }
    const planning::PlanResult& plan = daemon.last_plan();
    repeat.plan_status = planning::plan_status_name(plan.status);
    if (!plan.ok()) repeat.faults.push_back(std::string("no path: ") + repeat.plan_status);
    repeat.planned_path_length_m = daemon.first_path_length_m();
    repeat.replans = daemon.replans();
    repeat.replans_failed = daemon.replans_failed();
    for (double u = 0.0; plan.ok() && u <= plan.path.length(); u += 0.05) {
      const planning::Pose2 p = plan.path.pose_at(u);
      result.planned_path.push_back({p.x, p.y, p.heading});
    }
    repeat.reached_goal = daemon.arrived();
    repeat.duration_s = static_cast<double>(t - repeat_start_ns) / kNsPerS;
    repeat.collisions = plant.collisions() - collisions_before;
    finish_phase(repeat, error_sum, error_count);
    repeat.final_error_m =
        std::hypot(plant.pose().x - world.goal.x(), plant.pose().y - world.goal.y());
    repeat.cross_track_rms_m = cross_count > 0 ? std::sqrt(cross_sum2 / cross_count) : 0.0;
    repeat.localization = app::to_string(daemon_opts.localization);
    repeat.fixes = daemon.fixes();
    repeat.fixes_applied = daemon.fixes_applied();
    repeat.fixes_held_back = daemon.fixes_held_back();
    if (const estimation::LandmarkTracker* lt = daemon.landmarks()) {
      const estimation::LandmarkTrackerStats& st = lt->stats();
      LandmarkRunResult lm;
      lm.pairs = st.pairs;
      lm.planes = st.planes;
      lm.extracted = st.extracted;
      lm.reobserved = st.reobserved;
      lm.used = st.used;
      lm.gated = st.gated;
      lm.fixes = st.fixes;
      lm.deferred = daemon.landmark_deferrals();
      lm.stale = st.stale;
      lm.stored = static_cast<uint64_t>(lt->store().size());
      lm.nis_mean = st.used > 0 ? st.nis_sum / static_cast<double>(st.used) : 0.0;
      lm.extractions = st.extractions;
      const auto& triggers = daemon.landmark_trigger_counts();
      lm.trigger_no_landmarks =
          triggers[static_cast<size_t>(planning::ExtractionTrigger::kNoLandmarks)];
      lm.trigger_edge_near = triggers[static_cast<size_t>(planning::ExtractionTrigger::kEdgeNear)];
      lm.trigger_gaze_angle =
          triggers[static_cast<size_t>(planning::ExtractionTrigger::kGazeAngle)];
      lm.stop_and_go = daemon_opts.landmarks.rules.stop_and_go;
      lm.stops = daemon.stop_and_go().stops();
      lm.stop_timeouts = daemon.stop_and_go().timeouts();
      result.landmarks = lm;
    }
    for (const app::GazeRecord& g : daemon.gaze_records()) {
      result.gaze.push_back({static_cast<double>(g.time_ns) / kNsPerS, to_pose(g.viewpoint.mean),
                             g.pan_rad, g.log_det_u, g.log_det_u_forward, g.points_in_view,
                             planning::to_string(g.rule), g.fix, g.similarity, g.mean_similarity,
                             g.alpha});
    }
  }

  rt::ExecutiveStats stats;
  daemon.executive().stats(stats);
  result.cycles = stats.cycles;
  result.deadline_misses = stats.deadline_misses;
  for (size_t i = 0; i < stats.stage_count; ++i) {
    const rt::StageStats& st = stats.stages[i];
    StageTiming timing;
    timing.name = std::string(st.name());
    timing.budget_ms = rt::ns_to_ms(st.budget_ns);
    timing.overruns = st.overruns;
    if (options.real_stage_timing) {
      timing.p50_ms = rt::ns_to_ms(st.duration.p50_ns);
      timing.p99_ms = rt::ns_to_ms(st.duration.p99_ns);
      timing.max_ms = rt::ns_to_ms(st.duration.max_ns);
    }
    result.stages.push_back(timing);
  }
  result.sim_time_s = static_cast<double>(t) / kNsPerS;
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

}  // namespace scooter::sim
