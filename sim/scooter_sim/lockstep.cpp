// The lockstep simulation (see lockstep.hpp).
#include "sim/scooter_sim/lockstep.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "app/daemon.hpp"
#include "app/event_log.hpp"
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

LockstepResult run_lockstep(const World& world, const config::Config& config,
                            const LockstepOptions& options, const ProgressFunction& progress) {
  if (options.scenario != Scenario::kTeach) {
    throw std::runtime_error(std::string("scenario '") + to_string(options.scenario) +
                             "' is not available yet: only 'teach' runs in this build "
                             "(repeat needs the path planner and follower)");
  }
  const auto wall_start = std::chrono::steady_clock::now();
  LockstepResult result;
  PhaseResult& teach = result.teach;
  teach.ran = true;

  const GroundTruth truth(world, Phase::kTeach);
  const PlantOptions plant_opts = plant_options(config, options.seed);
  Plant plant(plant_opts, world.start, &truth);
  Person person(world.route, world.teach_speed_mps, world.teach_pan, plant_opts.wheelbase_m,
                plant_opts.max_steer_rad, PersonOptions{.seed = options.seed});

  app::DaemonOptions daemon_opts = app::daemon_options(config);
  rt::MonotonicClock wall_clock;
  if (options.real_stage_timing) daemon_opts.executive.stage_timer = &wall_clock;
  drivers::CanLoopbackHub hub(1024);
  drivers::CanLoopbackEndpoint& daemon_bus = hub.add_endpoint();
  drivers::CanLoopbackEndpoint& ecu_bus = hub.add_endpoint();
  MockEcuOptions ecu_opts;
  ecu_opts.ids = daemon_opts.vehicle.ids;
  ecu_opts.seed = options.seed;
  MockEcu ecu(plant, ecu_bus, ecu_opts);
  ecu.set_manual(true);

  // Cameras: rendered from the true pose with the camera model the daemon is configured with.
  std::unique_ptr<StereoRenderer> renderer;
  std::unique_ptr<SimStereoCamera> camera;
  if (config.get_string("camera.uri") == "sim") {
    renderer =
        std::make_unique<StereoRenderer>(world, Phase::kTeach, camera_model(daemon_opts.stereo));
    camera = std::make_unique<SimStereoCamera>(
        *renderer, static_cast<int64_t>(std::llround(1e9 / daemon_opts.camera_fps)));
    std::string error;
    camera->start(&error);
  }

  rt::VirtualClock clock(0);
  app::DaemonBackends backends{&daemon_bus, nullptr, camera.get(), nullptr};
  app::Daemon daemon(daemon_opts, backends, clock);
  // The teach run starts at its origin: the map is built in the frame of the start pose.
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  daemon.set_pose(start);
  daemon.request_booted();
  DeadReckoning odometry(daemon_opts.motion, world.start);

  const int64_t dt_ns = static_cast<int64_t>(std::llround(options.plant_dt_s * 1e9));
  const double route_time_s = person.route_length_m() / std::max(0.05, world.teach_speed_mps);
  const double cap_s =
      options.max_duration_s > 0 ? options.max_duration_s : 3.0 * route_time_s + 30.0;
  const int64_t end_cap_ns = static_cast<int64_t>(cap_s * 1e9);
  int64_t finished_ns = -1;
  double error_sum = 0.0;
  size_t error_count = 0;
  teach.min_clearance_m = std::numeric_limits<double>::infinity();
  int64_t next_progress_ns = 0;
  Pose2 last_pose = plant.pose();

  int64_t t = 0;
  while (t < end_cap_ns) {
    clock.set(t);
    const PersonCommand command = person.update(plant.pose(), options.plant_dt_s);
    ecu.set_person_command(command, true);
    ecu.receive(t);
    plant.step(options.plant_dt_s);
    t += dt_ns;
    clock.set(t);
    ecu.publish(t);
    if (camera) camera->capture(t, plant.pose(), plant.pan());
    odometry.update(plant.odometry());
    teach.distance_m += distance(plant.pose(), last_pose);
    last_pose = plant.pose();

    if (t >= daemon.executive().next_release_ns()) {
      daemon.step();
      app::DaemonEvent event;
      while (daemon.next_event(event)) {
        if (event.kind == app::DaemonEvent::Kind::kModeChanged && event.mode == app::Mode::kFault) {
          teach.faults.push_back(std::string(app::to_string(event.health)));
        }
        app::log_event(event);
      }
      TrajectorySample s;
      s.t_s = static_cast<double>(t) / kNsPerS;
      s.truth = plant.pose();
      s.odometry = odometry.pose();
      s.estimate = to_pose(daemon.robot_state().pose().mean);
      const Eigen::Matrix3d& cov = daemon.robot_state().pose().covariance;
      s.estimate_sigma_xy_m = std::sqrt(std::max(0.0, cov(0, 0) + cov(1, 1)));
      s.clearance_m = truth.clearance(plant.footprint());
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
        s.fix_sigma_xy_m = std::sqrt(
            std::max(0.0, f.measurement_covariance(0, 0) + f.measurement_covariance(1, 1)));
      }
      teach.min_clearance_m = std::min(teach.min_clearance_m, s.clearance_m);
      const double e = distance(s.estimate, s.truth);
      error_sum += e;
      ++error_count;
      teach.loc_error_max_m = std::max(teach.loc_error_max_m, e);
      teach.trajectory.push_back(s);
    }
    if (progress && t >= next_progress_ns) {
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
      progress({"teach", teach.distance_m, static_cast<double>(t) / kNsPerS, wall});
      next_progress_ns = t + 5 * kNsPerS;
    }
    if (person.finished() && std::abs(plant.speed()) < 1e-3) {
      if (finished_ns < 0) finished_ns = t;
      if (t - finished_ns >= kNsPerS) break;  // one more second at rest
    }
  }
  if (!person.finished()) teach.faults.push_back("teach route not completed in time");

  // The person lets go of the handlebar: the ODOMETRY manual bit clears, the daemon leaves
  // TEACH and keeps the verified part of its map.
  ecu.set_manual(false);
  for (int cycles = 0; cycles < 3 && t < end_cap_ns + 10 * kNsPerS;) {
    clock.set(t);
    ecu.receive(t);
    plant.step(options.plant_dt_s);
    t += dt_ns;
    clock.set(t);
    ecu.publish(t);
    if (t >= daemon.executive().next_release_ns()) {
      daemon.step();
      app::DaemonEvent event;
      while (daemon.next_event(event)) app::log_event(event);
      ++cycles;
    }
  }

  teach.duration_s = static_cast<double>(t) / kNsPerS;
  teach.collisions = plant.collisions();
  teach.loc_error_mean_m = error_count > 0 ? error_sum / static_cast<double>(error_count) : 0.0;
  if (!teach.trajectory.empty()) {
    const TrajectorySample& last = teach.trajectory.back();
    teach.odom_error_final_m = distance(last.odometry, last.truth);
    teach.final_error_m = distance(last.estimate, last.truth);
  }
  if (!std::isfinite(teach.min_clearance_m)) teach.min_clearance_m = 0.0;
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
    if (!options.map_file.empty()) {
      std::vector<estimation::TaughtPathPose> path;
      for (const TrajectorySample& sample : teach.trajectory) {
        if (sample.mode != static_cast<int>(app::Mode::kTeach)) continue;
        path.push_back(
            {static_cast<int64_t>(std::llround(sample.t_s * 1e9)),
             Eigen::Vector3d(sample.estimate.x, sample.estimate.y, sample.estimate.theta)});
      }
      const auto bytes =
          estimation::encode_map(estimation::snapshot(daemon.map(), daemon.viewpoints(), path));
      rt::write_file_atomically(options.map_file, bytes);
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
  result.sim_time_s = teach.duration_s;
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

}  // namespace scooter::sim
