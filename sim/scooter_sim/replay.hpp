// scooter-sim --replay DIR: the daemon's own core on a virtual clock fed only by the replay
// backends of a recording (replay:DIR for the CAN bus and the camera; no plant, no person),
// from the world's start pose. A teach run recorded in lockstep replays to the same
// trajectory and map, bit for bit (tests/scenario/record_replay_test.cpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct ReplayOptions {
  std::string directory;
  double step_s = 0.01;  // the virtual clock's step (lockstep's plant step)
  std::string map_file;  // the map the replay built is saved here (docs/map-format.md)
};

struct ReplayResult {
  // One sample per daemon cycle; truth, odometry and clearance are not known (zero).
  std::vector<TrajectorySample> trajectory;
  std::vector<MapPointSample> map;
  uint64_t cycles = 0;
  uint64_t stereo_pairs = 0;
  uint64_t fixes = 0;
  uint64_t fixes_applied = 0;
  uint64_t map_points_pruned = 0;
  double map_error_mean_m = 0.0;  // against the world's teach surfaces
  uint64_t can_frames = 0;        // recorded received frames delivered
  uint64_t camera_pairs = 0;      // recorded pairs delivered
  double duration_s = 0.0;        // replayed time
  double wall_time_s = 0.0;
};

// The configuration to replay with: DIR/config.toml (the recorded run's effective config)
// with the overrides. Throws config::ConfigError or replay::RecordingError.
config::Config replay_config(const std::string& directory,
                             const std::vector<std::string>& overrides);

// Throws replay::RecordingError for a recording that is missing, corrupt or truncated.
ReplayResult run_replay(const World& world, const config::Config& config,
                        const ReplayOptions& options, const ProgressFunction& progress);

// The replay's JSON report (scenario "replay": counts, the trajectory and the map).
std::string replay_report_json(const World& world, const ReplayOptions& options,
                               const ReplayResult& result);

}  // namespace scooter::sim
