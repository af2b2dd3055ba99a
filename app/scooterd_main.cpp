// scooterd: the navigation daemon (DESIGN.md section 12). Loads and checks the
// configuration, opens the drivers, sets up real time, and runs the fixed-rate loop until
// SIGTERM/SIGINT, as a systemd Type=notify service with a watchdog.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/control_server.hpp"
#include "app/daemon.hpp"
#include "app/daemon_options.hpp"
#include "app/event_log.hpp"
#include "app/map_store.hpp"
#include "app/recording.hpp"
#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "drivers/can_bus.hpp"
#include "drivers/gpio_backend.hpp"
#include "drivers/recorder.hpp"
#include "drivers/stereo_camera_factory.hpp"
#include "rt/clock.hpp"
#include "rt/log.hpp"
#include "rt/rt_setup.hpp"
#include "rt/sd_notify.hpp"
#include "rt/signals.hpp"
#include "scooter_version.hpp"

namespace {

using scooter::config::ConfigError;
using scooter::config::kExitConfig;

constexpr int kExitSoftware = 70;  // EX_SOFTWARE: a device or set-up step failed

struct Arguments {
  std::string config_file = std::string(scooter::config::kDefaultConfigFile);
  std::vector<std::string> overrides;
  std::optional<std::string> check_config;
  bool print_config = false;
  double duration_s = 0.0;
  std::string record_dir;
};

scooter::config::Config load(const std::string& file, const std::vector<std::string>& overrides) {
  scooter::config::ConfigSources sources;
  sources.file = file;
  sources.overrides = overrides;
  return scooter::config::load_config(sources);
}

// The non-real-time side of the daemon: writes the loop's events to the log, keeps the
// systemd status line current (from the control server's snapshot: the server is the one
// reader of the loop's status) and applies SIGHUP reloads.
class Supervisor {
 public:
  Supervisor(scooter::app::Daemon& daemon, const scooter::app::ControlServer& control,
             scooter::rt::SystemdNotifier& notifier, const Arguments& args,
             scooter::config::Config config)
      : daemon_(daemon),
        control_(control),
        notifier_(notifier),
        args_(args),
        config_(std::move(config)),
        options_(scooter::app::daemon_options(config_)) {}

  void run(const std::atomic<bool>& stop) {
    auto next_status = std::chrono::steady_clock::now();
    while (!stop.load(std::memory_order_acquire)) {
      drain();
      if (scooter::rt::take_reload_request()) reload();
      if (std::chrono::steady_clock::now() >= next_status) {
        update_status();
        next_status += std::chrono::seconds(1);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    drain();
  }

  void drain() {
    scooter::app::DaemonEvent event;
    while (daemon_.next_event(event)) scooter::app::log_event(event);
    write_black_box();
  }

 private:
  // A FAULT or ESTOP entry froze the black box: write it to the state directory.
  void write_black_box() {
    const scooter::app::BlackBoxDump* dump = daemon_.black_box().pending();
    if (dump == nullptr) return;
    const scooter::app::DaemonOptions& o = options_;
    try {
      const std::string file = scooter::app::write_black_box(*dump, daemon_.stage_names(),
                                                             o.state_dir, o.black_box_keep);
      spdlog::warn("black box: {} cycles before {} ({}) written to {}", dump->count,
                   scooter::app::to_string(dump->mode), scooter::app::to_string(dump->cause), file);
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
    }
    daemon_.black_box().done();
  }

  void update_status() { notifier_.status(scooter::app::status_line(control_.status())); }

  void reload() {
    notifier_.reloading();
    try {
      scooter::config::Config next = load(args_.config_file, args_.overrides);
      const scooter::config::ConfigDiff diff = scooter::config::diff(config_, next);
      if (diff.empty()) {
        spdlog::info("SIGHUP: configuration unchanged");
      } else if (!diff.reloadable()) {
        spdlog::error("SIGHUP: refused, keeping the running configuration: {}", diff.describe());
      } else {
        const auto options = scooter::app::daemon_options(next);
        if (auto level = scooter::rt::parse_log_level(options.log_level)) spdlog::set_level(*level);
        daemon_.offer_reload(options.reloadable);
        spdlog::info("SIGHUP: applied {} (config {})", diff.describe(), next.hash_hex());
        config_ = std::move(next);
      }
    } catch (const ConfigError& e) {
      spdlog::error("SIGHUP: refused, keeping the running configuration: {}", e.what());
    }
    notifier_.ready();
  }

  scooter::app::Daemon& daemon_;
  const scooter::app::ControlServer& control_;
  scooter::rt::SystemdNotifier& notifier_;
  const Arguments& args_;
  scooter::config::Config config_;
  scooter::app::DaemonOptions options_;  // of start-up: where the black box goes
};

int run_daemon(const Arguments& args) {
  scooter::config::Config config = load(args.config_file, args.overrides);
  const scooter::app::DaemonOptions options = scooter::app::daemon_options(config);
  scooter::rt::setup_logging(
      scooter::rt::parse_log_level(options.log_level).value_or(spdlog::level::info));
  spdlog::info("scooterd {} starting, config {} (hash {})", scooter::kVersion, args.config_file,
               config.hash_hex());

  if (options.can_uri == "sim") {
    spdlog::error(
        "can.uri 'sim' is the in-process simulator's bus: run scooter-sim, or use "
        "unix:PATH (mock bus) or socketcan:IF");
    return kExitConfig;
  }
  std::unique_ptr<scooter::drivers::CanBus> can;
  try {
    scooter::drivers::CanBusOptions can_options;
    const auto& ids = options.vehicle.ids;
    can_options.rx_ids = {ids.odometry, ids.head_state};
    can = scooter::drivers::open_can_bus(options.can_uri, can_options);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitSoftware;
  }

  std::unique_ptr<scooter::drivers::GpioLines> gpio;
  try {
    gpio = scooter::drivers::open_gpio_lines(options.gpio);
  } catch (const std::exception& e) {
    spdlog::error("GPIO ({}): {}", options.gpio.backend, e.what());
    return kExitSoftware;
  }

  // The stereo camera (DESIGN.md section 6); camera.uri = "none" runs without one (no
  // stereo, map or localization). A camera that is absent at start-up is an error; one that
  // is lost later is reopened with a backoff by the backend (service() every cycle).
  std::unique_ptr<scooter::drivers::StereoCamera> camera;
  if (!scooter::app::camera_disabled(options.camera_uri)) {
    if (options.camera_uri == "sim") {
      spdlog::error(
          "camera.uri 'sim' is the in-process simulator's renderer: run scooter-sim, or use "
          "shm:NAME (scooter-sim --serve), v4l2 or none");
      return kExitConfig;
    }
    try {
      camera = scooter::drivers::open_stereo_camera(
          options.camera_uri, scooter::app::camera_options(config), gpio.get());
      std::string error;
      if (!camera->start(&error)) {
        spdlog::error("camera '{}' (camera.uri): {}", options.camera_uri, error);
        return kExitSoftware;
      }
    } catch (const std::exception& e) {
      spdlog::error("camera '{}' (camera.uri): {}", options.camera_uri, e.what());
      return kExitSoftware;
    }
    spdlog::info("camera {}: {}x{} stereo pairs", options.camera_uri, camera->width(),
                 camera->height());
  }

  // Recording (docs/recording-format.md): the switch sits between the loop and the bus and
  // camera for the whole run; --record DIR starts a recording now, `record start DIR` over the
  // control socket later; `record stop` or the exit finishes it.
  scooter::app::RecordingSwitch recording(*can, camera.get(),
                                          scooter::app::recorder_options(config, ""));
  if (!args.record_dir.empty()) {
    try {
      recording.start(args.record_dir);
    } catch (const std::exception& e) {
      spdlog::error("--record: {}", e.what());
      return kExitSoftware;
    }
    spdlog::info("recording to {}", args.record_dir);
  }

  auto& signals = scooter::rt::install_signal_handlers();
  scooter::rt::SystemdNotifier notifier;
  scooter::rt::WatchdogPinger watchdog(notifier);
  scooter::rt::MonotonicClock clock;
  scooter::app::DaemonBackends backends;
  backends.can = &recording.bus();
  backends.gpio = gpio.get();
  backends.camera = recording.camera();
  backends.watchdog = &watchdog;
  scooter::app::Daemon daemon(options, backends, clock);

  // paths.start_map: the map of the last teach run, loaded as `map load` does. The pose is
  // unknown (a pose from before the shutdown is no evidence: the scooter may have been moved),
  // so with its visual map the loop relocalizes by itself once IDLE (app/pose_trust.hpp). A
  // map that cannot be loaded leaves the daemon without one (the operator can load another).
  if (const std::string start_map = config.get_string("paths.start_map"); !start_map.empty()) {
    try {
      const scooter::app::MapStore store(scooter::app::map_store_options(options));
      const scooter::app::MapLoadResult r =
          store.load(daemon, scooter::app::resolve_map_path(start_map, store.options().state_dir));
      spdlog::info("paths.start_map: loaded {} ({} points{})", r.file, r.points,
                   r.visual_map ? ", with its visual map: relocalizing once idle" : "");
    } catch (const std::exception& e) {
      spdlog::error("paths.start_map: {} (running without a map: map load PATH)", e.what());
    }
  }

  // The control server's and the supervisor's threads start before the real-time set-up, so
  // they keep normal scheduling.
  std::unique_ptr<scooter::app::ControlServer> control;
  try {
    scooter::app::ControlServerOptions control_options =
        scooter::app::control_server_options(config);
    control_options.recording = &recording;
    control = std::make_unique<scooter::app::ControlServer>(daemon, std::move(control_options));
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitSoftware;
  }
  control->start();
  std::atomic<bool> supervisor_stop{false};
  Supervisor supervisor(daemon, *control, notifier, args, config);
  std::thread supervisor_thread([&] { supervisor.run(supervisor_stop); });

  const scooter::rt::RtSetupResult rt = scooter::rt::apply_rt_setup(options.rt);
  if (!rt.ok()) {
    spdlog::error("real-time set-up failed (rt.require = true): {}", rt.error);
    supervisor_stop = true;
    supervisor_thread.join();
    return kExitSoftware;
  }

  daemon.send_safe_outputs();
  daemon.request_booted();
  notifier.ready();
  spdlog::info("ready: {:.0f} Hz loop, CAN {}, camera {}, control socket {}",
               1e9 / static_cast<double>(options.executive.period_ns), options.can_uri,
               camera ? options.camera_uri : std::string("none"), control->socket_path());

  std::atomic<bool> stop_after{false};
  std::thread timer;
  if (args.duration_s > 0) {
    timer = std::thread([&] {
      const auto end =
          std::chrono::steady_clock::now() + std::chrono::duration<double>(args.duration_s);
      while (!signals.stop.load() && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      signals.stop.store(true);
    });
  }
  daemon.run(signals.stop);
  notifier.stopping();
  daemon.send_safe_outputs();
  if (timer.joinable()) timer.join();
  supervisor_stop = true;
  supervisor_thread.join();
  control.reset();  // stops serving and removes the socket
  if (camera) camera->stop();
  if (recording.recording()) {
    try {
      const scooter::app::RecordingState r = recording.stop();
      const scooter::drivers::RecordingCounts& c = r.counts;
      spdlog::info(
          "recorded {}: {} CAN frames received, {} sent, {} pairs; dropped {} frames, {} "
          "pairs",
          r.directory, c.can_rx, c.can_tx, c.frames_written, c.can_dropped, c.frames_dropped);
    } catch (const std::exception& e) {
      spdlog::error("recording: {}", e.what());
    }
  }

  scooter::rt::ExecutiveStats stats;
  daemon.executive().stats(stats);
  scooter::app::log_stats(stats);
  spdlog::info("stopped after {} cycles", stats.cycles);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Arguments args;
  CLI::App app{"scooterd: stereo teach-and-repeat navigation daemon"};
  app.set_version_flag("--version", std::string("scooterd ") + scooter::kVersion);
  app.add_option("-c,--config", args.config_file, "Configuration file (drop-ins from FILE.d/)")
      ->capture_default_str();
  app.add_option("--set", args.overrides, "Override a key: --set rt.period_ms=20 (repeatable)")
      ->type_name("KEY=VALUE");
  auto* check =
      app.add_option("--check-config", args.check_config,
                     "Validate FILE (with its drop-ins and --set) and exit: 0 valid, 78 not")
          ->type_name("FILE");
  app.add_flag("--print-config", args.print_config,
               "Print the effective configuration (with where each value came from) and exit");
  app.add_option("--duration", args.duration_s,
                 "Stop after this many seconds (0: run until signalled)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--record", args.record_dir,
                 "Record the CAN traffic (candump -L), the frames and the effective config into "
                 "this new directory; replay it with can.uri = replay:DIR")
      ->type_name("DIR");
  (void)check;
  CLI11_PARSE(app, argc, argv);

  try {
    if (args.check_config) {
      const auto config = load(*args.check_config, args.overrides);
      std::printf("%s: valid (hash %s)\n", args.check_config->c_str(), config.hash_hex().c_str());
      return 0;
    }
    if (args.print_config) {
      std::fputs(load(args.config_file, args.overrides).to_toml().c_str(), stdout);
      return 0;
    }
    return run_daemon(args);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "scooterd: %s\n", e.what());
    return kExitConfig;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooterd: %s\n", e.what());
    return kExitSoftware;
  }
}
