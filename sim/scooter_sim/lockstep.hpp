// scooter-sim's lockstep mode: the daemon's own core (app::Daemon, its stages and its
// executive) on a virtual clock, against the simulated scooter — plant, mock ECU and head on
// the in-process CAN bus, the simulated person — with ground truth recorded for the report.
// Deterministic: the same world, seed and configuration give the same trajectory bit for bit.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/config.hpp"
#include "drivers/recorder.hpp"
#include "sim/fault_schedule.hpp"
#include "sim/plant.hpp"
#include "sim/renderer.hpp"
#include "sim/scooter_sim/explore_run.hpp"
#include "sim/scooter_sim/relocalize.hpp"
#include "sim/world.hpp"

namespace scooter::app {
class Daemon;
}

namespace scooter::sim {

enum class Scenario : uint8_t { kTeach, kRepeat, kTeachRepeat, kExplore, kRelocalize };
const char* to_string(Scenario scenario);

struct LockstepOptions {
  Scenario scenario = Scenario::kTeach;
  uint64_t seed = 1;
  std::string gaze = "planned";
  double max_duration_s = 0.0;     // 0: until the scenario ends (with a generous cap)
  bool real_stage_timing = false;  // time stages with the real clock (not deterministic)
  double plant_dt_s = 0.01;        // the ECU's 100 Hz
  std::string map_file;            // teach: the map is saved here (docs/map-format.md)
  std::vector<FaultEvent> faults;  // injected on this schedule (--fault)
  bool realtime = false;           // pace the virtual clock to the wall clock (--realtime)
  // Teach: the person stands this long on the scooter (manual bit set, TEACH) before driving
  // off and again at the end of the route before letting go (--standstill).
  double teach_standstill_s = 0.0;
  // Tests: every reading of the virtual clock moves it on by this much, so the stages' work
  // takes simulated time and deadlines are reached (deterministically). 0: time moves only
  // between cycles, as in every run of scooter-sim.
  int64_t clock_read_tick_ns = 0;
  // Teach only: record what the daemon sees (CAN both ways, the stereo pairs it takes) into
  // this directory (--record; docs/recording-format.md). Lockstep waits for the writer, so
  // nothing is dropped. Empty: no recording.
  std::string record_dir;
  // Tests: called after every daemon cycle of the repeat phase with the simulated time since
  // the repeat began, e.g. to push the scooter off its path. Empty: nothing.
  std::function<void(double repeat_t_s, Plant& plant, app::Daemon& daemon)> repeat_disturbance;
};

// One sample per daemon cycle.
struct TrajectorySample {
  double t_s = 0.0;
  Pose2 truth;
  Pose2 odometry;  // dead reckoning from the ECU's odometry alone
  Pose2 estimate;  // the daemon's estimate
  double estimate_sigma_xy_m = 0.0;
  double clearance_m = 0.0;
  int mode = 0;
  double pan_rad = 0.0;  // true pan
  // The range-profile fix of this cycle, if one was computed.
  bool fix = false, fix_accepted = false, fix_applied = false;
  Pose2 fix_pose;
  double fix_alpha = 0.0, fix_similarity = 0.0, fix_nis = 0.0;
  double fix_sigma_xy_m = 0.0;  // of its measurement covariance
};

struct MapPointSample {
  double x = 0.0, y = 0.0;
  double cxx = 0.0, cxy = 0.0, cyy = 0.0;  // covariance, m^2
};

struct PhaseResult {
  bool ran = false;
  double distance_m = 0.0;
  double duration_s = 0.0;
  double loc_error_mean_m = 0.0;
  double loc_error_max_m = 0.0;
  double odom_error_final_m = 0.0;
  double final_error_m = 0.0;
  double min_clearance_m = 0.0;
  uint64_t collisions = 0;
  std::vector<std::string> faults;
  std::vector<TrajectorySample> trajectory;
  bool map_built = false;  // the daemon had cameras and built a map
  uint64_t map_points = 0;
  double map_error_mean_m = 0.0;  // mean distance of a map point to the nearest true surface
  uint64_t stereo_pairs = 0;
  uint64_t map_points_pruned = 0;  // tentative points dropped when the teach run ended
  std::string localization;        // ekf | reset | off
  uint64_t fixes = 0;              // range-profile fixes computed
  uint64_t fixes_applied = 0;      // fixes that corrected the pose
  uint64_t fixes_held_back = 0;    // not searched for: the view had not changed (EKF)
  std::vector<MapPointSample> map;
  // Repeat.
  bool reached_goal = false;       // the daemon arrived (REPEAT -> IDLE at the path's end)
  double cross_track_rms_m = 0.0;  // true front-wheel position against the planned path
  double cross_track_max_m = 0.0;
  double planned_path_length_m = 0.0;  // of the first plan (before any replan)
  std::string plan_status;             // the planner's answer
  uint64_t replans = 0;                // plans posted again after a deviation
  uint64_t replans_failed = 0;         // of those, how many found no path
};

// One gaze decision of the repeat run (Kidono et al. Tables 1-2).
struct GazeSample {
  double t_s = 0.0;
  Pose2 viewpoint;
  double pan_rad = 0.0;
  double log_det_u = 0.0;          // at the chosen pan
  double log_det_u_forward = 0.0;  // of a forward-looking camera there
  int points_in_view = 0;
  std::string rule;
  // The fix at the viewpoint (Kidono et al. Table 2), when one was computed.
  bool fix = false;
  double similarity = 0.0, mean_similarity = 0.0, alpha = 0.0;
};

struct StageTiming {
  std::string name;
  double budget_ms = 0.0;
  std::optional<double> p50_ms, p99_ms, max_ms;
  uint64_t overruns = 0;
};

// The landmarks of the repeat run (issue 9; app::Daemon::fuse_landmarks), when enabled.
struct LandmarkRunResult {
  uint64_t pairs = 0;       // pairs with a reference plane in view that were processed
  uint64_t planes = 0;      // of those, with the plane detected
  uint64_t extracted = 0;   // stable landmarks extracted
  uint64_t reobserved = 0;  // matched to a landmark stored from an earlier pair
  uint64_t used = 0;        // measurements that corrected the pose
  uint64_t gated = 0;       // beyond the NIS gate
  uint64_t fixes = 0;       // pairs with at least one landmark measurement used
  uint64_t deferred = 0;    // cycles whose landmark work stopped at the deadline (or did not start)
  uint64_t stale = 0;       // re-observed landmarks not fused: their pair finished cycles later
  uint64_t stored = 0;      // landmarks in the store at the end
  double nis_mean = 0.0;    // of the used measurements
  // Sec. 5 (issue 9 item 7): pairs whose new landmarks were stored (the others only
  // re-observed), how often each rule asked for a new set, and stop-and-go's stops.
  uint64_t extractions = 0;
  uint64_t trigger_no_landmarks = 0, trigger_edge_near = 0, trigger_gaze_angle = 0;
  bool stop_and_go = false;  // landmarks.stop_and_go
  uint64_t stops = 0;
  uint64_t stop_timeouts = 0;  // stops that ended without an extraction pair
};

struct LockstepResult {
  PhaseResult teach;
  PhaseResult repeat;
  std::vector<GazeSample> gaze;
  std::vector<Pose2> planned_path;  // sampled every 5 cm, for the plot
  uint64_t cycles = 0;
  uint64_t deadline_misses = 0;
  std::vector<StageTiming> stages;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  std::optional<drivers::RecordingCounts> recording;  // --record: what was written
  std::optional<RelocalizeResult> relocalize;         // --scenario relocalize
  std::optional<ExploreResult> explore;               // --scenario explore
  std::optional<LandmarkRunResult> landmarks;         // repeat with landmarks.enabled
};

// Progress for the console: phase, travelled distance, simulation time, speed-up.
struct Progress {
  const char* phase = "";
  double distance_m = 0.0;
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
};
using ProgressFunction = std::function<void(const Progress&)>;

// Throws std::runtime_error naming what is not available (e.g. a scenario not implemented).
LockstepResult run_lockstep(const World& world, const config::Config& config,
                            const LockstepOptions& options, const ProgressFunction& progress);

// The plant's options from the configuration (robot geometry and limits) and the seed.
PlantOptions plant_options(const config::Config& config, uint64_t seed);

// The renderer's camera: the rectified camera model the daemon's stereo stage is set up with.
CameraModel camera_model(const estimation::StereoParams& stereo);

}  // namespace scooter::sim
