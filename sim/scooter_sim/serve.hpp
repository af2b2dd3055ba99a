// scooter-sim --serve: the simulated scooter in real time for hardware-in-the-loop runs
// (DESIGN.md sections 4, 6, 9): plant, mock ECU and head on the mock CAN bus (unix:PATH, with
// a broker of its own when none listens there), rendered stereo pairs into the shm:NAME frame
// ring, for a separately started `scooterd --config config/hil.toml`.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "config/config.hpp"
#include "drivers/can_bus.hpp"
#include "sim/ground_truth.hpp"
#include "sim/mock_ecu.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

// The mock bus and the frame ring of config/hil.toml.
inline constexpr std::string_view kServeDefaultCanUri = "unix:/run/scooter/can.sock";
inline constexpr std::string_view kServeDefaultCameraUri = "shm:scooter";

// A --can or --camera value serve mode cannot use (scooter-sim exits 2).
class ServeUsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// "unix:PATH" -> PATH; "shm:NAME" -> NAME. Throw ServeUsageError saying what was given and
// what is expected for any other scheme or an empty path/name.
std::string serve_can_path(std::string_view uri);
std::string serve_camera_name(std::string_view uri);

struct ServeScooterOptions {
  bool teach = false;  // the simulated person drives the route and sets the manual bit
  uint64_t seed = 1;
  int64_t step_ns = 10'000'000;  // the ECU's 100 Hz
  // Steps one call may run to catch up after a late wake-up; time owed beyond that is
  // dropped (the simulation slips behind real time) and counted.
  int max_catch_up_steps = 20;
  double person_release_after_s = 1.0;  // teach: at rest this long after the route ends
};

// What the simulated scooter is doing, for progress lines and the summary.
struct ServeStatus {
  int64_t sim_time_ns = 0;
  uint64_t steps = 0;
  uint64_t catch_up_steps = 0;  // steps run beyond one per call (late wake-ups made good)
  uint64_t dropped_steps = 0;   // steps owed that were never run (sim time slipped)
  double speed_mps = 0.0;
  double travel_m = 0.0;  // the odometry reading (what ODOMETRY carries)
  Pose2 pose;             // true pose
  double pan_rad = 0.0;
  bool manual = false;
  bool person_finished = false;
  bool driving_enabled = false;
  uint64_t collisions = 0;
  MockEcuCounts ecu;
};

// The part of serve mode that runs in the 100 Hz loop: steps the plant, the mock ECU and
// (teach) the person in fixed steps up to the time it is given, on any CanBus, so tests can
// run it on the in-process bus with a virtual time.
class ServeScooter {
 public:
  ServeScooter(const World& world, const config::Config& config, drivers::CanBus& bus,
               const ServeScooterOptions& options);

  // Runs the steps due at `elapsed_ns` since the start (step k covers [k, k+1) * step_ns):
  // reads the bus, steps, publishes ODOMETRY and HEAD_STATE when due. At most
  // max_catch_up_steps per call; the rest is dropped and counted. Allocation-free and
  // non-blocking.
  void advance_to(int64_t elapsed_ns);

  const ServeStatus& status() const { return status_; }
  const Plant& plant() const { return plant_; }

 private:
  ServeScooterOptions options_;
  GroundTruth truth_;
  Plant plant_;
  Person person_;
  MockEcu ecu_;
  double dt_s_;
  int64_t rest_since_ns_ = -1;
  ServeStatus status_;
};

struct ServeOptions {
  std::string can_uri = std::string(kServeDefaultCanUri);
  std::string camera_uri = std::string(kServeDefaultCameraUri);
  bool teach = false;
  uint64_t seed = 1;
  double duration_s = 0.0;           // of simulated time; 0: until stopped
  double progress_interval_s = 1.0;  // progress lines (none without a progress function)
};

struct ServeSummary {
  ServeStatus status;
  uint64_t cycles = 0;
  uint64_t late_cycles = 0;  // cycles that ended after the next release (deadline misses)
  uint64_t skipped_periods = 0;
  uint64_t frames_written = 0;
  uint64_t late_frames = 0;  // frame times missed because rendering ran late
  double wall_time_s = 0.0;
  bool started_broker = false;
  std::string can_path;
  std::string camera_name;
};

// What a progress line shows; the summary so far.
using ServeProgressFunction = std::function<void(const ServeSummary&)>;

// Connects to (or starts) the broker, creates the frame ring and runs the simulated scooter
// in real time until `stop` is set or duration_s of simulated time have passed. On return the
// ring is removed, and the broker's socket too when this call started the broker. Throws
// ServeUsageError for bad URIs, std::runtime_error naming the socket or shm object when
// set-up fails.
ServeSummary run_serve(const World& world, const config::Config& config,
                       const ServeOptions& options, const std::atomic<bool>& stop,
                       const ServeProgressFunction& progress);

// One line: sim time, speed, odometry travel, frames written, late cycles, ECU counts.
std::string format_serve_progress(const ServeSummary& summary);

// scooter-sim's command line as serve mode takes it.
struct ServeCommandLine {
  std::string world_file;
  std::string config_file;  // empty: the schema's defaults
  std::vector<std::string> overrides;
  std::string can_uri;     // empty: the configuration's can.uri when set, else config/hil.toml's
  std::string camera_uri;  // likewise camera.uri
  std::string scenario;    // empty: no person (the ECU obeys DRIVE_COMMAND); "teach"
  uint64_t seed = 1;
  double duration_s = 0.0;
  bool quiet = false;
  std::vector<std::string> lockstep_only;  // lockstep options that were given (refused)
};

// Runs serve mode until SIGINT/SIGTERM or the duration; prints progress lines (stderr, unless
// quiet) and a summary (stdout). Returns the exit status: 0 stopped cleanly, 1 set-up failed,
// 2 usage error (a bad --can/--camera/--scenario, a lockstep-only option), 78 bad config.
int serve_main(const ServeCommandLine& command_line);

}  // namespace scooter::sim
