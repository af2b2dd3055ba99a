// Replaying a recording through the daemon's core (see replay.hpp).
#include "sim/scooter_sim/replay.hpp"

#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <thread>

#include "app/daemon.hpp"
#include "app/event_log.hpp"
#include "config/loader.hpp"
#include "drivers/replay/recording.hpp"
#include "drivers/replay/replay_can_bus.hpp"
#include "drivers/replay/replay_stereo_camera.hpp"
#include "estimation/map_file.hpp"
#include "rt/atomic_file.hpp"
#include "rt/clock.hpp"
#include "sim/ground_truth.hpp"

namespace scooter::sim {
namespace {

constexpr int64_t kNsPerS = 1'000'000'000;

}  // namespace

config::Config replay_config(const std::string& directory,
                             const std::vector<std::string>& overrides) {
  const drivers::replay::Recording recording(directory);
  (void)recording.read_checked("config.toml");  // as recorded
  config::ConfigSources sources;
  sources.file = directory + "/config.toml";
  sources.drop_ins = false;
  sources.overrides = overrides;
  return config::load_config(sources);
}

ReplayResult run_replay(const World& world, const config::Config& config,
                        const ReplayOptions& options, const ProgressFunction& progress) {
  const auto wall_start = std::chrono::steady_clock::now();
  ReplayResult result;
  drivers::replay::ReplayCanBus bus(options.directory);
  std::unique_ptr<drivers::replay::ReplayStereoCamera> camera;
  {
    const drivers::replay::Recording recording(options.directory);
    if (recording.frames_written() > 0) {
      camera = std::make_unique<drivers::replay::ReplayStereoCamera>(options.directory);
      std::string error;
      camera->start(&error);
    }
  }

  const app::DaemonOptions daemon_opts = app::daemon_options(config);
  rt::VirtualClock clock(0);
  app::DaemonBackends backends{&bus, nullptr, camera.get(), nullptr};
  app::Daemon daemon(daemon_opts, backends, clock);
  estimation::PoseEstimate start;
  start.mean = Eigen::Vector3d(world.start.x, world.start.y, world.start.theta);
  daemon.set_pose(start);
  daemon.request_booted();

  // The same steps of the virtual clock as the recorded lockstep run, so the daemon's cycles
  // fall at the same times.
  const int64_t dt_ns = static_cast<int64_t>(std::llround(options.step_s * 1e9));
  int64_t t = 0;
  int64_t first_ns = -1;
  int64_t next_progress_ns = 0;
  while (true) {
    t += dt_ns;
    clock.set(t);
    if (t < daemon.executive().next_release_ns()) continue;
    if (bus.started() && t > bus.end_ns()) break;
    if (first_ns < 0) first_ns = t;
    if (camera) {
      // The pair due now is decoded before the cycle takes it (as lockstep waits for the
      // planner): the result does not depend on the machine's speed.
      while (!camera->ready(t)) std::this_thread::sleep_for(std::chrono::microseconds(200));
      camera->service(t);
    }
    daemon.step();
    app::DaemonEvent event;
    while (daemon.next_event(event)) app::log_event(event);
    TrajectorySample s;
    s.t_s = static_cast<double>(t) / kNsPerS;
    const estimation::PoseEstimate& pose = daemon.robot_state().pose();
    s.estimate = {pose.mean.x(), pose.mean.y(), pose.mean.z()};
    s.estimate_sigma_xy_m = std::sqrt(std::max(0.0, pose.covariance(0, 0) + pose.covariance(1, 1)));
    s.mode = static_cast<int>(daemon.mode());
    if (daemon.fix_fresh()) {
      const estimation::LocalizationFix& f = daemon.last_fix();
      s.fix = true;
      s.fix_accepted = f.accepted;
      s.fix_applied = daemon.fix_applied();
      s.fix_pose = {f.pose.x(), f.pose.y(), f.pose.z()};
      s.fix_alpha = f.alpha;
      s.fix_similarity = f.similarity;
      s.fix_nis = daemon.fix_nis();
      s.fix_sigma_xy_m =
          std::sqrt(std::max(0.0, f.measurement_covariance(0, 0) + f.measurement_covariance(1, 1)));
    }
    result.trajectory.push_back(s);
    if (progress && t >= next_progress_ns) {
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
      progress({"replay", 0.0, static_cast<double>(t) / kNsPerS, wall});
      next_progress_ns = t + 5 * kNsPerS;
    }
  }
  if (camera) camera->stop();

  const GroundTruth truth(world, Phase::kTeach);
  double sum = 0.0;
  daemon.map().for_each([&](estimation::PointId, const estimation::MapPoint& p) {
    sum += truth.distance_to_surface(Eigen::Vector2d(p.position));
    result.map.push_back({p.position.x(), p.position.y(), p.covariance(0, 0), p.covariance(0, 1),
                          p.covariance(1, 1)});
  });
  result.map_error_mean_m = result.map.empty() ? 0.0 : sum / static_cast<double>(result.map.size());
  result.cycles = result.trajectory.size();
  result.stereo_pairs = daemon.stereo_pairs();
  result.fixes = daemon.fixes();
  result.fixes_applied = daemon.fixes_applied();
  result.map_points_pruned = daemon.pruned_at_teach_end();
  result.can_frames = bus.stats().rx_frames;
  result.camera_pairs = camera ? camera->stats().frames : 0;
  result.duration_s = first_ns < 0 ? 0.0 : static_cast<double>(t - dt_ns - first_ns) / kNsPerS;
  if (!options.map_file.empty()) {
    std::vector<estimation::TaughtPathPose> path;
    for (const TrajectorySample& s : result.trajectory) {
      if (s.mode != static_cast<int>(app::Mode::kTeach)) continue;
      path.push_back({static_cast<int64_t>(std::llround(s.t_s * 1e9)),
                      Eigen::Vector3d(s.estimate.x, s.estimate.y, s.estimate.theta)});
    }
    rt::write_file_atomically(options.map_file, estimation::encode_map(estimation::snapshot(
                                                    daemon.map(), daemon.viewpoints(), path)));
  }
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

std::string replay_report_json(const World& world, const ReplayOptions& options,
                               const ReplayResult& r) {
  nlohmann::ordered_json j;
  j["world"] = world.name;
  j["scenario"] = "replay";
  j["recording"] = options.directory;
  j["cycles"] = r.cycles;
  j["duration_s"] = r.duration_s;
  j["can_frames"] = r.can_frames;
  j["camera_pairs"] = r.camera_pairs;
  j["stereo_pairs"] = r.stereo_pairs;
  j["fixes"] = r.fixes;
  j["fixes_applied"] = r.fixes_applied;
  j["map_points"] = r.map.size();
  j["map_points_pruned"] = r.map_points_pruned;
  j["map_error_mean_m"] = r.map_error_mean_m;
  nlohmann::ordered_json trajectory = nlohmann::ordered_json::array();
  for (const TrajectorySample& s : r.trajectory) {
    trajectory.push_back(
        {s.t_s, s.estimate.x, s.estimate.y, s.estimate.theta, s.estimate_sigma_xy_m, s.mode});
  }
  j["trajectory_columns"] = {"t_s", "x_m", "y_m", "theta_rad", "sigma_xy_m", "mode"};
  j["trajectory"] = std::move(trajectory);
  nlohmann::ordered_json map = nlohmann::ordered_json::array();
  for (const MapPointSample& p : r.map) map.push_back({p.x, p.y, p.cxx, p.cxy, p.cyy});
  j["map_columns"] = {"x_m", "y_m", "cxx_m2", "cxy_m2", "cyy_m2"};
  j["map"] = std::move(map);
  return j.dump(1) + "\n";
}

}  // namespace scooter::sim
