// scooter-sim: runs the daemon's own stack against the simulated scooter (DESIGN.md section 9):
// in-process and lockstep on a virtual clock, deterministic for a seed, faster than real time;
// or --serve, the simulated scooter in real time for a separate scooterd (serve.hpp).
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "planning/exploration.hpp"
#include "rt/atomic_file.hpp"
#include "rt/log.hpp"
#include "scooter_version.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/replay.hpp"
#include "sim/scooter_sim/report.hpp"
#include "sim/scooter_sim/serve.hpp"
#include "sim/world.hpp"

namespace {

constexpr int kExitUsage = 2;
constexpr int kExitFailure = 1;

scooter::sim::Scenario parse_scenario(const std::string& name) {
  using scooter::sim::Scenario;
  if (name == "teach") return Scenario::kTeach;
  if (name == "repeat") return Scenario::kRepeat;
  if (name == "teach-repeat") return Scenario::kTeachRepeat;
  if (name == "relocalize") return Scenario::kRelocalize;
  return Scenario::kExplore;
}

struct TrajectoryEnd {
  double x = 0.0, y = 0.0, theta = 0.0;
};

}  // namespace

int main(int argc, char** argv) {
  std::string world_file;
  std::string config_file;
  std::vector<std::string> overrides;
  std::string scenario = "teach";
  uint64_t seed = 1;
  std::string gaze = "planned";
  std::string map_file;
  std::string report_file;
  std::string plot_file;
  std::string trace_file;
  std::vector<std::string> fault_specs;
  bool realtime = false;
  std::string timing = "virtual";
  double duration_s = 0.0;
  double standstill_s = 0.0;
  bool quiet = false;
  bool serve = false;
  std::string can_uri;
  std::string camera_uri;
  std::string record_dir;
  std::string replay_dir;
  std::vector<double> area;
  std::vector<std::string> move_specs;
  std::string policy = "seedspreader";

  CLI::App app{
      "scooter-sim: the daemon's stack against a simulated scooter, in lockstep; or, with "
      "--serve, the simulated scooter (plant, mock ECU and head, renderer) in real time on the "
      "mock CAN bus and the shm frame ring, for a separately started scooterd"};
  app.set_version_flag("--version", std::string("scooter-sim ") + scooter::kVersion);
  app.add_option("-w,--world", world_file, "World file (sim/worlds/*.toml)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-c,--config", config_file, "Daemon configuration (default: schema defaults)")
      ->check(CLI::ExistingFile);
  app.add_option("--set", overrides, "Override a configuration key (repeatable)")
      ->type_name("KEY=VALUE");
  auto* scenario_option =
      app.add_option("--scenario", scenario,
                     "What to run (--serve: 'teach' lets the simulated person drive; "
                     "without it the ECU obeys DRIVE_COMMAND)")
          ->check(CLI::IsMember({"teach", "repeat", "teach-repeat", "explore", "relocalize"}))
          ->capture_default_str();
  app.add_option("--seed", seed, "Random seed of noise and the person")->capture_default_str();
  app.add_option("--gaze", gaze, "Gaze policy in repeat")
      ->check(CLI::IsMember({"planned", "forward", "sweep", "landmarks"}))
      ->capture_default_str();
  app.add_option("--map", map_file, "Map file: teach saves it, repeat loads it");
  app.add_option("--report", report_file, "Write the JSON report here");
  app.add_option("--plot", plot_file, "Write a PNG picture of the run here");
  app.add_option("--fault", fault_specs,
                 "Inject a fault: T:TARGET:MODE[:DURATION] in simulated seconds; TARGET odometry|"
                 "head (MODE off|stuck|noisy), ecu (fault) or bus (off); repeatable. E.g. "
                 "--fault 12:odometry:off:0.5");
  app.add_flag("--realtime", realtime,
               "Lockstep at the speed of the real scooter (the virtual clock follows the wall "
               "clock)");
  app.add_option("--trace", trace_file,
                 "Write one CSV line per daemon cycle of every phase here: phase, truth, "
                 "odometry, estimate, localization fix");
  app.add_option("--timing", timing,
                 "Stage times: 'virtual' (deterministic report, no durations) or 'real'")
      ->check(CLI::IsMember({"virtual", "real"}))
      ->capture_default_str();
  app.add_option("--duration", duration_s,
                 "Stop after this much simulated time, s (0: scenario end)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--standstill", standstill_s,
                 "Teach: the person stands on the scooter this long (s, TEACH) before driving off "
                 "and again at the end of the route before letting go")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", quiet, "Print only warnings and the summary");
  app.add_flag("--serve", serve,
               "Real-time HIL mode: plant + mock ECU + renderer on the mock CAN bus (starting "
               "a broker when none listens) and the shm frame ring, until SIGINT/SIGTERM or "
               "--duration");
  app.add_option("--can", can_uri,
                 "--serve: the mock CAN bus, unix:PATH (default: can.uri of --config/--set, "
                 "else unix:/run/scooter/can.sock as in config/hil.toml)");
  app.add_option("--camera", camera_uri,
                 "--serve: the frame ring, shm:NAME (default: camera.uri of --config/--set, "
                 "else shm:scooter as in config/hil.toml)");
  app.footer(
      "--serve (hardware-in-the-loop, real time): runs until SIGINT/SIGTERM (exit 0) or "
      "--duration of simulated time, printing progress lines (sim time, speed, odometry travel, "
      "frames written, late cycles) unless --quiet; it removes the frame ring, and the broker "
      "socket if it started the broker. Takes --world, --config, --set, --can, --camera, "
      "--scenario teach, --seed, --duration, --quiet. Example (docs/simulation.md):\n"
      "  scooter-canbus /tmp/can.sock &\n"
      "  scooter-sim --serve --world sim/worlds/lab.toml --can unix:/tmp/can.sock "
      "--camera shm:scooter &\n"
      "  scooterd --config config/hil.toml --set can.uri=unix:/tmp/can.sock "
      "--set control.socket=/tmp/control.sock");
  app.add_option("--record", record_dir,
                 "Record the teach run into this new directory: can.log (candump -L), the "
                 "frames, their index, the config (docs/recording-format.md)");
  app.add_option("--replay", replay_dir,
                 "Replay a recording through the daemon's core (no plant): starts at the "
                 "--world's start pose, uses the recording's config.toml (--set applies on "
                 "top), --report and --map as for teach");
  app.add_option("--area", area,
                 "--scenario relocalize: centre X,Y (m) of the trained 2 m x 2 m square "
                 "(default: the robot start)")
      ->expected(2)
      ->delimiter(',');
  app.add_option("--move", move_specs,
                 "--scenario relocalize: move box INDEX by DX,DY m for the moved-object test "
                 "images, in addition to the world's [[repeat.move]] (repeatable)")
      ->type_name("INDEX:DX,DY");
  app.add_option("--policy", policy,
                 "--scenario explore: the exploration policy of Sim and Dudek 2003 sec. V, "
                 "lower-case: " +
                     scooter::planning::exploration_policy_choices() +
                     " (the run stops at explore.max_images images in the map, an unsafe "
                     "action, or explore.max_steps actions)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  if (serve) {
    scooter::rt::setup_logging(quiet ? spdlog::level::warn : spdlog::level::info,
                               scooter::rt::LogTarget::kStderr);
    scooter::sim::ServeCommandLine cl{world_file, config_file,
                                      overrides,  can_uri,
                                      camera_uri, scenario_option->count() > 0 ? scenario : "",
                                      seed,       duration_s,
                                      quiet,      {}};
    for (const char* name :
         {"--gaze", "--map", "--report", "--plot", "--trace", "--timing", "--fault", "--realtime",
          "--record", "--replay", "--policy", "--standstill"}) {
      if (app.count(name) > 0) cl.lockstep_only.emplace_back(name);
    }
    return scooter::sim::serve_main(cl);
  }
  if (!can_uri.empty() || !camera_uri.empty()) {
    std::fprintf(stderr, "scooter-sim: --can and --camera apply only with --serve\n");
    return kExitUsage;
  }

  scooter::rt::setup_logging(quiet ? spdlog::level::warn : spdlog::level::info,
                             scooter::rt::LogTarget::kStderr);
  if (!replay_dir.empty()) {
    for (const char* name : {"--record", "--config", "--scenario", "--seed", "--gaze", "--plot",
                             "--trace", "--fault", "--realtime", "--duration", "--standstill"}) {
      if (app.count(name) > 0) {
        std::fprintf(stderr, "scooter-sim: %s does not apply to --replay\n", name);
        return kExitUsage;
      }
    }
    try {
      const scooter::config::Config config = scooter::sim::replay_config(replay_dir, overrides);
      scooter::sim::WorldOptions world_options;
      world_options.robot_width_m = config.get_double("robot.width_m");
      const scooter::sim::World world = scooter::sim::load_world(world_file, world_options);
      scooter::sim::ReplayOptions options;
      options.directory = replay_dir;
      options.map_file = map_file;
      const auto progress = [quiet](const scooter::sim::Progress& p) {
        if (!quiet) std::fprintf(stderr, "%s: sim %.1f s\n", p.phase, p.sim_time_s);
      };
      const scooter::sim::ReplayResult r =
          scooter::sim::run_replay(world, config, options, progress);
      if (!report_file.empty()) {
        const std::string text = scooter::sim::replay_report_json(world, options, r);
        scooter::rt::write_file_atomically(
            report_file, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
      }
      const TrajectoryEnd end =
          r.trajectory.empty()
              ? TrajectoryEnd{}
              : TrajectoryEnd{r.trajectory.back().estimate.x, r.trajectory.back().estimate.y,
                              r.trajectory.back().estimate.theta};
      std::printf(
          "replay %s: %llu cycles, %.1f s, %llu CAN frames, %llu stereo pairs, %llu fixes, "
          "map %zu points error mean %.3f m, final pose %.3f %.3f %.3f (%.2f s wall)\n",
          replay_dir.c_str(), static_cast<unsigned long long>(r.cycles), r.duration_s,
          static_cast<unsigned long long>(r.can_frames),
          static_cast<unsigned long long>(r.stereo_pairs), static_cast<unsigned long long>(r.fixes),
          r.map.size(), r.map_error_mean_m, end.x, end.y, end.theta, r.wall_time_s);
      return 0;
    } catch (const scooter::config::ConfigError& e) {
      std::fprintf(stderr, "scooter-sim: %s\n", e.what());
      return scooter::config::kExitConfig;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "scooter-sim: %s\n", e.what());
      return kExitFailure;
    }
  }
  try {
    scooter::config::ConfigSources sources;
    if (!config_file.empty()) sources.file = config_file;
    sources.overrides = overrides;
    const scooter::config::Config config = scooter::config::load_config(sources);
    scooter::sim::WorldOptions world_options;
    world_options.robot_width_m = config.get_double("robot.width_m");
    scooter::sim::World world = scooter::sim::load_world(world_file, world_options);
    if (!move_specs.empty() && scenario != "relocalize") {
      std::fprintf(stderr, "scooter-sim: --move applies only to --scenario relocalize\n");
      return kExitUsage;
    }
    for (const std::string& spec : move_specs) {
      scooter::sim::BoxMove move;
      double dx = 0.0, dy = 0.0;
      int used = 0;
      if (std::sscanf(spec.c_str(), "%d:%lf,%lf%n", &move.box, &dx, &dy, &used) != 3 ||
          used != static_cast<int>(spec.size()) || !std::isfinite(dx) || !std::isfinite(dy)) {
        std::fprintf(stderr, "scooter-sim: --move '%s': expected INDEX:DX,DY, e.g. 0:0.5,0\n",
                     spec.c_str());
        return kExitUsage;
      }
      if (move.box < 0 || static_cast<size_t>(move.box) >= world.boxes.size()) {
        std::fprintf(stderr, "scooter-sim: --move '%s': no box %d in %s (it has %zu)\n",
                     spec.c_str(), move.box, world_file.c_str(), world.boxes.size());
        return kExitUsage;
      }
      move.offset = {dx, dy};
      world.moves.push_back(move);
    }

    scooter::sim::LockstepOptions options;
    options.scenario = parse_scenario(scenario);
    options.seed = seed;
    if (!area.empty() && options.scenario != scooter::sim::Scenario::kRelocalize) {
      std::fprintf(stderr, "scooter-sim: --area applies only to --scenario relocalize\n");
      return kExitUsage;
    }
    if (app.count("--policy") > 0 && options.scenario != scooter::sim::Scenario::kExplore) {
      std::fprintf(stderr, "scooter-sim: --policy applies only to --scenario explore\n");
      return kExitUsage;
    }
    if (options.scenario == scooter::sim::Scenario::kExplore) {
      const auto parsed = scooter::planning::parse_exploration_policy(policy);
      if (!parsed) {
        std::fprintf(stderr, "scooter-sim: --policy '%s': expected one of %s\n", policy.c_str(),
                     scooter::planning::exploration_policy_choices().c_str());
        return kExitUsage;
      }
      for (const char* name : {"--map", "--plot", "--trace", "--fault", "--realtime", "--record",
                               "--duration", "--gaze", "--standstill"}) {
        if (app.count(name) > 0) {
          std::fprintf(stderr, "scooter-sim: %s does not apply to --scenario explore\n", name);
          return kExitUsage;
        }
      }
      scooter::sim::ExploreOptions eo;
      eo.seed = seed;
      eo.policy = *parsed;
      scooter::sim::LockstepResult result;
      result.explore = scooter::sim::run_explore(world, config, eo);
      const auto report = scooter::sim::make_report(world, options, result);
      const std::string text = report.dump(2) + "\n";
      if (!report_file.empty()) {
        scooter::rt::write_file_atomically(
            report_file, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
      }
      const auto& e = *result.explore;
      std::printf(
          "%s seed %llu explore %s: %d images in %d steps (%d rotations), stop %s; filter error "
          "mean %.3f m, odometry %.3f m; efficiency %.3f images/step; max distance %.2f m; "
          "least true clearance %.2f m\n",
          world.name.c_str(), static_cast<unsigned long long>(seed), policy.c_str(), e.images,
          e.steps, e.rotations, e.stop.c_str(), e.filter_error_mean_m, e.odom_error_mean_m,
          e.efficiency, e.max_distance_m, e.min_true_clearance_m);
      return 0;
    }
    if (options.scenario == scooter::sim::Scenario::kRelocalize) {
      for (const char* name : {"--map", "--plot", "--trace", "--fault", "--realtime", "--record",
                               "--duration", "--standstill"}) {
        if (app.count(name) > 0) {
          std::fprintf(stderr, "scooter-sim: %s does not apply to --scenario relocalize\n", name);
          return kExitUsage;
        }
      }
      scooter::sim::RelocalizeOptions ro;
      ro.seed = seed;
      if (area.size() == 2) ro.centre = Eigen::Vector2d(area[0], area[1]);
      scooter::sim::LockstepResult result;
      result.relocalize = scooter::sim::run_relocalize(world, config, ro);
      const auto report = scooter::sim::make_report(world, options, result);
      const std::string text = report.dump(2) + "\n";
      if (!report_file.empty()) {
        scooter::rt::write_file_atomically(
            report_file, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
      }
      const auto& rl = *result.relocalize;
      std::printf(
          "%s seed %llu relocalize: %d training images, %d landmarks; taught: %d/%zu estimated, "
          "success %.2f, error mean %.3f m median %.3f m",
          world.name.c_str(), static_cast<unsigned long long>(seed), rl.training_images,
          rl.map.landmarks, rl.taught.estimated, rl.taught.trials.size(),
          static_cast<double>(rl.taught.successes) / static_cast<double>(rl.taught.trials.size()),
          rl.taught.pos_error_mean_m, rl.taught.pos_error_median_m);
      if (rl.moved) {
        std::printf(
            "; moved: %d/%zu estimated, success %.2f, error mean %.3f m median %.3f m",
            rl.moved->estimated, rl.moved->trials.size(),
            static_cast<double>(rl.moved->successes) / static_cast<double>(rl.moved->trials.size()),
            rl.moved->pos_error_mean_m, rl.moved->pos_error_median_m);
      }
      if (rl.heading) {
        std::printf(
            "; unknown heading: %d/%zu estimated, success %.2f, error mean %.3f m, heading error "
            "mean %.1f deg",
            rl.heading->estimated, rl.heading->trials.size(),
            static_cast<double>(rl.heading->successes) /
                static_cast<double>(rl.heading->trials.size()),
            rl.heading->pos_error_mean_m, rl.heading->heading_error_mean_deg.value_or(NAN));
      }
      std::printf("\n");
      return 0;
    }
    options.gaze = gaze;
    options.map_file = map_file;
    options.realtime = realtime;
    options.record_dir = record_dir;
    for (const std::string& spec : fault_specs) {
      try {
        options.faults.push_back(scooter::sim::parse_fault(spec));
      } catch (const std::invalid_argument& e) {
        std::fprintf(stderr, "scooter-sim: %s\n", e.what());
        return kExitUsage;
      }
    }
    options.max_duration_s = duration_s;
    if (app.count("--standstill") > 0 && options.scenario == scooter::sim::Scenario::kRepeat) {
      std::fprintf(stderr, "scooter-sim: --standstill applies only to a teach run\n");
      return kExitUsage;
    }
    options.teach_standstill_s = standstill_s;
    options.real_stage_timing = timing == "real";
    const auto progress = [quiet](const scooter::sim::Progress& p) {
      if (quiet) return;
      const double speedup = p.wall_time_s > 0 ? p.sim_time_s / p.wall_time_s : 0.0;
      std::fprintf(stderr, "%s: %.1f m, sim %.1f s, %.0fx real time\n", p.phase, p.distance_m,
                   p.sim_time_s, speedup);
    };
    const scooter::sim::LockstepResult result =
        scooter::sim::run_lockstep(world, config, options, progress);

    const auto report = scooter::sim::make_report(world, options, result);
    const std::string text = report.dump(2) + "\n";
    if (!report_file.empty()) {
      scooter::rt::write_file_atomically(
          report_file, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
    }
    if (!trace_file.empty()) {
      const std::string csv = scooter::sim::trace_csv(result);
      scooter::rt::write_file_atomically(
          trace_file, {reinterpret_cast<const uint8_t*>(csv.data()), csv.size()});
    }
    if (!plot_file.empty()) {
      const std::vector<uint8_t> png = scooter::sim::render_plot(world, result);
      scooter::rt::write_file_atomically(plot_file, png);
    }
    if (result.recording) {
      const auto& c = *result.recording;
      std::printf(
          "recorded %s: %llu CAN frames received, %llu sent, %llu pairs (dropped: %llu "
          "frames, %llu pairs)\n",
          record_dir.c_str(), static_cast<unsigned long long>(c.can_rx),
          static_cast<unsigned long long>(c.can_tx),
          static_cast<unsigned long long>(c.frames_written),
          static_cast<unsigned long long>(c.can_dropped),
          static_cast<unsigned long long>(c.frames_dropped));
    }
    const auto& t = result.teach;
    std::printf(
        "%s seed %llu %s: %.1f m in %.1f s sim (%.2f s wall, %.0fx), localization error mean "
        "%.3f m max %.3f m, odometry final %.3f m, map %llu points error mean %.3f m, collisions "
        "%llu, faults %zu\n",
        world.name.c_str(), static_cast<unsigned long long>(seed), scenario.c_str(), t.distance_m,
        result.sim_time_s, result.wall_time_s,
        result.wall_time_s > 0 ? result.sim_time_s / result.wall_time_s : 0.0, t.loc_error_mean_m,
        t.loc_error_max_m, t.odom_error_final_m, static_cast<unsigned long long>(t.map_points),
        t.map_error_mean_m, static_cast<unsigned long long>(t.collisions), t.faults.size());
    return t.faults.empty() ? 0 : kExitFailure;
  } catch (const scooter::config::ConfigError& e) {
    std::fprintf(stderr, "scooter-sim: %s\n", e.what());
    return scooter::config::kExitConfig;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooter-sim: %s\n", e.what());
    return kExitFailure;
  }
}
