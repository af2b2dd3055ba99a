// scooter-sim --serve (see serve.hpp): a 100 Hz loop on the project's executive steps the
// plant and the mock ECU; a thread of its own renders at the camera rate from the newest pose
// and publishes into the shm ring; the calling thread prints progress and overrun warnings.
#include "sim/scooter_sim/serve.hpp"

#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/core/mat.hpp>
#include <thread>

#include "app/daemon_options.hpp"
#include "config/config_error.hpp"
#include "config/loader.hpp"
#include "drivers/mock/can_broker.hpp"
#include "drivers/mock/can_unix.hpp"
#include "drivers/mock/shm_frame_writer.hpp"
#include "drivers/mock/shm_object.hpp"
#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/overrun_warner.hpp"
#include "rt/signals.hpp"
#include "rt/triple_buffer.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/lockstep.hpp"

namespace scooter::sim {
namespace {

constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;
constexpr int kShmSlots = 4;  // what the shm camera backend expects (ShmCameraOptions)
constexpr int64_t kLoopBudgetNs = 3'000'000;

std::string_view after_scheme(std::string_view uri, std::string_view scheme) {
  if (uri.size() <= scheme.size() || uri.substr(0, scheme.size()) != scheme) return {};
  return uri.substr(scheme.size());
}

// True when something accepts connections at path (a broker is listening).
bool broker_listening(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  std::strncpy(address.sun_path, path.c_str(), sizeof(address.sun_path) - 1);
  const bool ok = ::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) == 0;
  ::close(fd);
  return ok;
}

// Where the camera was when the loop last stepped, for the render thread.
struct PoseSample {
  Pose2 pose;
  double pan_rad = 0.0;
  int64_t stamp_ns = 0;  // CLOCK_MONOTONIC of the sample (the frame's timestamp)
  bool valid = false;
};

// Renders a pair from the newest pose every frame period (absolute deadlines on
// CLOCK_MONOTONIC) and publishes it into the ring. A frame time missed because rendering
// ran late is skipped and counted, never caught up in a burst. Removes the ring at the end.
class FrameStreamer {
 public:
  FrameStreamer(const World& world, const CameraModel& model, std::string name, int64_t period_ns)
      : name_(std::move(name)),
        renderer_(world, Phase::kTeach, model),
        writer_(name_, drivers::mock::ShmRingGeometry{model.width, model.height, kShmSlots}),
        left_(model.height, model.width, CV_8UC1),
        right_(model.height, model.width, CV_8UC1),
        period_ns_(period_ns) {}
  ~FrameStreamer() {
    stop();
    drivers::mock::ShmFrameWriter::remove(name_);
  }
  FrameStreamer(const FrameStreamer&) = delete;
  FrameStreamer& operator=(const FrameStreamer&) = delete;

  rt::TripleBuffer<PoseSample>& poses() { return poses_; }
  const std::string& object() const { return writer_.object(); }

  void start() {
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    stop_.store(true, std::memory_order_release);
    if (thread_.joinable()) thread_.join();
  }
  uint64_t frames() const { return frames_.load(std::memory_order_relaxed); }
  uint64_t late() const { return late_.load(std::memory_order_relaxed); }

 private:
  void run() {
    rt::MonotonicClock clock;
    int64_t next_ns = clock.now_ns();
    while (!stop_.load(std::memory_order_acquire)) {
      clock.sleep_until_ns(next_ns);
      if (stop_.load(std::memory_order_acquire)) break;
      poses_.update();
      const PoseSample& sample = poses_.read();
      if (sample.valid) {
        renderer_.render(sample.pose, sample.pan_rad, left_, right_);
        writer_.publish(left_, right_, sample.stamp_ns);
        frames_.fetch_add(1, std::memory_order_relaxed);
      }
      next_ns += period_ns_;
      const int64_t now_ns = clock.now_ns();
      if (now_ns > next_ns) {
        const int64_t missed = (now_ns - next_ns) / period_ns_ + 1;
        late_.fetch_add(static_cast<uint64_t>(missed), std::memory_order_relaxed);
        next_ns += missed * period_ns_;
      }
    }
  }

  std::string name_;
  StereoRenderer renderer_;
  drivers::mock::ShmFrameWriter writer_;
  cv::Mat left_, right_;
  int64_t period_ns_;
  rt::TripleBuffer<PoseSample> poses_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> frames_{0};
  std::atomic<uint64_t> late_{0};
};

// The URI given on the command line; else the configuration's when a file or --set gave it;
// else config/hil.toml's. A bad one says where it came from.
std::string resolve_uri(const std::string& given, const config::Config& config,
                        std::string_view key, std::string_view fallback,
                        std::string (*check)(std::string_view)) {
  if (!given.empty()) {
    check(given);
    return given;
  }
  const config::Origin& origin = config.origin(key);
  if (origin.kind == config::Origin::Kind::kDefault) return std::string(fallback);
  const std::string& uri = config.get_string(key);
  try {
    check(uri);
  } catch (const ServeUsageError& e) {
    throw ServeUsageError(std::string(e.what()) + " (" + std::string(key) + " from " +
                          origin.describe() + "; give --can/--camera to override it)");
  }
  return uri;
}

}  // namespace

std::string serve_can_path(std::string_view uri) {
  const std::string_view path = after_scheme(uri, "unix:");
  if (path.empty()) {
    throw ServeUsageError("--can '" + std::string(uri) +
                          "': expected unix:PATH, the socket of the mock CAN bus broker "
                          "(serve mode runs on the mock bus only)");
  }
  if (path.size() >= sizeof(sockaddr_un::sun_path)) {
    throw ServeUsageError("--can '" + std::string(uri) + "': the socket path is " +
                          std::to_string(path.size()) + " bytes long, expected at most " +
                          std::to_string(sizeof(sockaddr_un::sun_path) - 1));
  }
  return std::string(path);
}

std::string serve_camera_name(std::string_view uri) {
  const std::string_view name = after_scheme(uri, "shm:");
  if (name.empty()) {
    throw ServeUsageError("--camera '" + std::string(uri) +
                          "': expected shm:NAME, the shared-memory frame ring "
                          "/dev/shm/scooter-frames-NAME");
  }
  try {
    (void)drivers::mock::shm_object_name("frames", name);
  } catch (const std::invalid_argument& e) {
    throw ServeUsageError("--camera '" + std::string(uri) + "': " + e.what());
  }
  return std::string(name);
}

ServeScooter::ServeScooter(const World& world, const config::Config& config, drivers::CanBus& bus,
                           const ServeScooterOptions& options)
    : options_(options),
      truth_(world, Phase::kTeach),
      plant_(plant_options(config, options.seed), world.start, &truth_),
      person_(world.route, world.teach_speed_mps, world.teach_pan, plant_.options().wheelbase_m,
              plant_.options().max_steer_rad, PersonOptions{.seed = options.seed}),
      ecu_(plant_, bus,
           MockEcuOptions{.ids = app::daemon_options(config).vehicle.ids,
                          .command_timeout_ns = 100'000'000,
                          .seed = options.seed}),
      dt_s_(static_cast<double>(options.step_ns) * 1e-9) {
  if (options.step_ns <= 0 || options.max_catch_up_steps < 1) {
    throw std::invalid_argument("ServeScooter: step_ns and max_catch_up_steps must be positive");
  }
  ecu_.set_manual(options.teach);
  status_.manual = options.teach;
  status_.pose = plant_.pose();
}

void ServeScooter::advance_to(int64_t elapsed_ns) {
  const int64_t owed =
      elapsed_ns / options_.step_ns - static_cast<int64_t>(status_.steps + status_.dropped_steps);
  if (owed <= 0) return;
  const int64_t run = std::min<int64_t>(owed, options_.max_catch_up_steps);
  status_.dropped_steps += static_cast<uint64_t>(owed - run);
  status_.catch_up_steps += static_cast<uint64_t>(run - 1);
  for (int64_t i = 0; i < run; ++i) {
    const int64_t t = status_.sim_time_ns;
    if (status_.manual) {
      ecu_.set_person_command(person_.update(plant_.pose(), dt_s_), true);
    }
    ecu_.receive(t);
    plant_.step(dt_s_);
    status_.sim_time_ns = t + options_.step_ns;
    ++status_.steps;
    // Teach: once the route is driven and the scooter has rested a while, the person lets go
    // (the manual bit clears and the ECU obeys drive commands again).
    if (status_.manual && person_.finished() && std::abs(plant_.speed()) < 1e-3) {
      if (rest_since_ns_ < 0) rest_since_ns_ = status_.sim_time_ns;
      if (static_cast<double>(status_.sim_time_ns - rest_since_ns_) * 1e-9 >=
          options_.person_release_after_s) {
        status_.manual = false;
        ecu_.set_manual(false);
      }
    }
  }
  ecu_.publish(status_.sim_time_ns);

  status_.speed_mps = plant_.speed();
  status_.travel_m = plant_.odometry().travel_m;
  status_.pose = plant_.pose();
  status_.pan_rad = plant_.pan();
  status_.person_finished = options_.teach && person_.finished();
  status_.driving_enabled = ecu_.driving_enabled();
  status_.collisions = plant_.collisions();
  status_.ecu = ecu_.counts();
}

std::string format_serve_progress(const ServeSummary& s) {
  const ServeStatus& st = s.status;
  char line[512];
  std::snprintf(line, sizeof(line),
                "serve: sim %.1f s, speed %.2f m/s, travel %.3f m, frames %llu, late cycles %llu "
                "(%llu periods skipped, %llu steps dropped), late frames %llu, ECU %llu drive "
                "commands, %llu rejected, %llu timeouts%s",
                static_cast<double>(st.sim_time_ns) * 1e-9, st.speed_mps, st.travel_m,
                static_cast<unsigned long long>(s.frames_written),
                static_cast<unsigned long long>(s.late_cycles),
                static_cast<unsigned long long>(s.skipped_periods),
                static_cast<unsigned long long>(st.dropped_steps),
                static_cast<unsigned long long>(s.late_frames),
                static_cast<unsigned long long>(st.ecu.drive_commands),
                static_cast<unsigned long long>(st.ecu.rejected),
                static_cast<unsigned long long>(st.ecu.timeouts),
                st.manual ? ", manual (the person drives)" : "");
  return line;
}

ServeSummary run_serve(const World& world, const config::Config& config,
                       const ServeOptions& options, const std::atomic<bool>& stop,
                       const ServeProgressFunction& progress) {
  ServeSummary summary;
  summary.can_path = serve_can_path(options.can_uri);
  summary.camera_name = serve_camera_name(options.camera_uri);
  const app::DaemonOptions daemon = app::daemon_options(config);
  const auto wall_start = std::chrono::steady_clock::now();

  // The bus: a broker that listens already, or one of our own (removed again on return).
  std::unique_ptr<drivers::mock::CanBroker> broker;
  if (!broker_listening(summary.can_path)) {
    broker = std::make_unique<drivers::mock::CanBroker>(summary.can_path);
    broker->start();
    summary.started_broker = true;
    spdlog::info("serve: no broker listened at {}: started one", summary.can_path);
  } else {
    spdlog::info("serve: using the broker at {}", summary.can_path);
  }
  const drivers::CanIds& ids = daemon.vehicle.ids;
  drivers::mock::UnixCanOptions bus_options;
  bus_options.path = summary.can_path;
  bus_options.rx_ids = {ids.drive_command, ids.head_command};
  drivers::mock::UnixCanBus bus(bus_options);
  if (bus.state() != drivers::BusState::kOk) {
    throw std::runtime_error("serve: cannot connect to the CAN broker at " + summary.can_path);
  }

  const int64_t frame_period_ns = static_cast<int64_t>(std::llround(1e9 / daemon.camera_fps));
  FrameStreamer streamer(world, camera_model(daemon.stereo), summary.camera_name, frame_period_ns);
  spdlog::info("serve: {}x{} stereo pairs at {:.1f} fps into /dev/shm{}",
               daemon.stereo.camera.width, daemon.stereo.camera.height, daemon.camera_fps,
               streamer.object());

  ServeScooterOptions scooter_options;
  scooter_options.teach = options.teach;
  scooter_options.seed = options.seed;
  ServeScooter scooter(world, config, bus, scooter_options);

  rt::MonotonicClock clock;
  rt::ExecutiveOptions exec_options;
  exec_options.period_ns = scooter_options.step_ns;
  rt::Executive executive(clock, exec_options);
  rt::TripleBuffer<ServeStatus> status_out(scooter.status());
  std::atomic<bool> loop_stop{false};
  const int64_t duration_ns = static_cast<int64_t>(std::llround(options.duration_s * 1e9));
  int64_t start_ns = 0;
  executive.add_stage({"simulate", kLoopBudgetNs, true}, [&](const rt::Deadline&) {
    const int64_t now_ns = clock.now_ns();
    bus.service(now_ns);
    scooter.advance_to(now_ns - start_ns);
    const ServeStatus& s = scooter.status();
    PoseSample& sample = streamer.poses().write_buffer();
    sample.pose = s.pose;
    sample.pan_rad = s.pan_rad;
    sample.stamp_ns = start_ns + s.sim_time_ns;
    sample.valid = true;
    streamer.poses().publish();
    status_out.write(s);
    if (duration_ns > 0 && s.sim_time_ns >= duration_ns) {
      loop_stop.store(true, std::memory_order_release);
    }
  });

  start_ns = clock.now_ns();
  executive.start();
  streamer.start();
  std::thread loop([&] { executive.run(loop_stop); });

  const auto fill = [&](const ServeStatus& status, const rt::ExecutiveStats& stats) {
    summary.status = status;
    summary.cycles = stats.cycles;
    summary.late_cycles = stats.deadline_misses;
    summary.skipped_periods = stats.skipped_periods;
    summary.frames_written = streamer.frames();
    summary.late_frames = streamer.late();
    summary.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  };
  rt::OverrunWarner warner;
  rt::ExecutiveStats stats;
  ServeStatus status = scooter.status();
  uint64_t warned_dropped = 0;
  uint64_t warned_late_frames = 0;
  int64_t next_warning_ns = 0;
  const int64_t progress_ns =
      static_cast<int64_t>(std::llround(std::max(0.05, options.progress_interval_s) * 1e9));
  int64_t next_progress_ns = start_ns + progress_ns;
  while (!loop_stop.load(std::memory_order_acquire)) {
    if (stop.load(std::memory_order_acquire)) loop_stop.store(true, std::memory_order_release);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const int64_t now_ns = clock.now_ns();
    executive.read_published_stats(stats);
    warner.check(stats, now_ns);
    status_out.try_read(status);
    // Falling behind is never silent: dropped simulation time and skipped frames are warned
    // about at most once a second (the executive's own misses by the OverrunWarner).
    if (now_ns >= next_warning_ns &&
        (status.dropped_steps > warned_dropped || streamer.late() > warned_late_frames)) {
      spdlog::warn(
          "serve: falling behind real time: {} simulation steps dropped, {} frame "
          "times missed (renderer late) since the last warning",
          status.dropped_steps - warned_dropped, streamer.late() - warned_late_frames);
      warned_dropped = status.dropped_steps;
      warned_late_frames = streamer.late();
      next_warning_ns = now_ns + 1'000'000'000;
    }
    if (progress && now_ns >= next_progress_ns) {
      fill(status, stats);
      progress(summary);
      next_progress_ns += progress_ns;
      if (next_progress_ns <= now_ns) next_progress_ns = now_ns + progress_ns;
    }
  }
  loop.join();
  streamer.stop();
  executive.stats(stats);  // the loop has ended: read directly
  fill(scooter.status(), stats);
  return summary;
}

int serve_main(const ServeCommandLine& cl) {
  try {
    if (!cl.lockstep_only.empty()) {
      std::string names;
      for (const std::string& name : cl.lockstep_only) names += (names.empty() ? "" : ", ") + name;
      throw ServeUsageError(names +
                            ": lockstep options; --serve takes --world, --config, --set, "
                            "--can, --camera, --scenario teach, --seed, --duration, --quiet");
    }
    if (!cl.scenario.empty() && cl.scenario != "teach") {
      throw ServeUsageError("--scenario '" + cl.scenario +
                            "' with --serve: expected 'teach' (the simulated person drives) or "
                            "none (the mock ECU obeys DRIVE_COMMAND)");
    }
    config::ConfigSources sources;
    if (!cl.config_file.empty()) sources.file = cl.config_file;
    sources.overrides = cl.overrides;
    const config::Config config = config::load_config(sources);
    ServeOptions options;
    options.can_uri = resolve_uri(cl.can_uri, config, "can.uri", kServeDefaultCanUri,
                                  [](std::string_view u) { return serve_can_path(u); });
    options.camera_uri = resolve_uri(cl.camera_uri, config, "camera.uri", kServeDefaultCameraUri,
                                     [](std::string_view u) { return serve_camera_name(u); });
    options.teach = cl.scenario == "teach";
    options.seed = cl.seed;
    options.duration_s = cl.duration_s;
    WorldOptions world_options;
    world_options.robot_width_m = config.get_double("robot.width_m");
    const World world = load_world(cl.world_file, world_options);

    rt::SignalFlags& signals = rt::install_signal_handlers();
    const auto progress = [&cl](const ServeSummary& s) {
      if (!cl.quiet) std::fprintf(stderr, "%s\n", format_serve_progress(s).c_str());
    };
    if (!cl.quiet) {
      std::fprintf(
          stderr, "scooter-sim --serve: world %s, CAN %s, camera %s, %s; SIGINT/SIGTERM stops\n",
          world.name.c_str(), options.can_uri.c_str(), options.camera_uri.c_str(),
          options.teach ? "the simulated person drives (teach)" : "the ECU obeys DRIVE_COMMAND");
    }
    const ServeSummary s = run_serve(world, config, options, signals.stop, progress);
    const ServeStatus& st = s.status;
    std::printf(
        "scooter-sim --serve %s: %.1f s simulated in %.1f s wall, %llu cycles, %llu late "
        "(%llu periods skipped, %llu steps caught up, %llu dropped), %llu frames written "
        "(%llu late), ECU: %llu drive commands accepted, %llu rejected, %llu timeouts; "
        "travel %.3f m, collisions %llu%s\n",
        world.name.c_str(), static_cast<double>(st.sim_time_ns) * 1e-9, s.wall_time_s,
        static_cast<unsigned long long>(s.cycles), static_cast<unsigned long long>(s.late_cycles),
        static_cast<unsigned long long>(s.skipped_periods),
        static_cast<unsigned long long>(st.catch_up_steps),
        static_cast<unsigned long long>(st.dropped_steps),
        static_cast<unsigned long long>(s.frames_written),
        static_cast<unsigned long long>(s.late_frames),
        static_cast<unsigned long long>(st.ecu.drive_commands),
        static_cast<unsigned long long>(st.ecu.rejected),
        static_cast<unsigned long long>(st.ecu.timeouts), st.travel_m,
        static_cast<unsigned long long>(st.collisions),
        s.started_broker ? "; removed its broker socket" : "");
    std::fflush(stdout);
    return 0;
  } catch (const ServeUsageError& e) {
    std::fprintf(stderr, "scooter-sim: %s\n", e.what());
    return kExitUsage;
  } catch (const config::ConfigError& e) {
    std::fprintf(stderr, "scooter-sim: %s\n", e.what());
    return config::kExitConfig;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scooter-sim: %s\n", e.what());
    return kExitFailure;
  }
}

}  // namespace scooter::sim
