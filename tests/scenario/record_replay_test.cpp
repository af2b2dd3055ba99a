// Issue 8 item 6: a simulated teach run recorded in lockstep (scooter-sim --record) and
// replayed through the daemon's core fed only by the replay:DIR backends gives the same
// trajectory and map, bit for bit: every cycle's pose estimate and the final map's points
// and covariances compared with ==.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "config/loader.hpp"
#include "drivers/replay/recording.hpp"
#include "rt/atomic_file.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/scooter_sim/replay.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("scooter-record-replay-" + std::to_string(::getpid()));
  TempDir() { std::filesystem::remove_all(path); }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

TEST(RecordReplay, ATeachRunReplaysToTheSameTrajectoryAndMapBitForBit) {
  const TempDir tmp;
  const std::string dir = (tmp.path / "teach").string();
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeach;
  options.seed = 3;
  options.record_dir = dir;
  options.map_file = (tmp.path / "teach.map").string();
  const LockstepResult recorded = run_lockstep(world, config, options, nullptr);
  const PhaseResult& teach = recorded.teach;
  ASSERT_TRUE(teach.faults.empty()) << teach.faults.front();
  ASSERT_TRUE(recorded.recording.has_value());
  EXPECT_EQ(recorded.recording->can_dropped, 0u);
  EXPECT_EQ(recorded.recording->frames_dropped, 0u);
  EXPECT_EQ(recorded.recording->frames_written, teach.stereo_pairs);
  ASSERT_GT(teach.map_points, 100u);

  // The replay runs with the recording's own config.toml, and nothing from the plant.
  const config::Config replay_cfg = replay_config(dir, {});
  EXPECT_EQ(replay_cfg.hash_hex(), config.hash_hex());
  ReplayOptions replay;
  replay.directory = dir;
  replay.step_s = options.plant_dt_s;
  replay.map_file = (tmp.path / "replay.map").string();
  const ReplayResult replayed = run_replay(world, replay_cfg, replay, nullptr);

  // Both sample every cycle of the run, the three after the person lets go included (the map's
  // end-of-teach pruning happens there, compared below).
  ASSERT_EQ(replayed.trajectory.size(), teach.trajectory.size());
  size_t fixes = 0;
  for (size_t i = 0; i < teach.trajectory.size(); ++i) {
    const TrajectorySample& a = teach.trajectory[i];
    const TrajectorySample& b = replayed.trajectory[i];
    ASSERT_EQ(a.t_s, b.t_s) << "cycle " << i;
    ASSERT_EQ(a.mode, b.mode) << "cycle " << i;
    ASSERT_EQ(a.estimate.x, b.estimate.x) << "cycle " << i;
    ASSERT_EQ(a.estimate.y, b.estimate.y) << "cycle " << i;
    ASSERT_EQ(a.estimate.theta, b.estimate.theta) << "cycle " << i;
    ASSERT_EQ(a.estimate_sigma_xy_m, b.estimate_sigma_xy_m) << "cycle " << i;
    ASSERT_EQ(a.fix, b.fix) << "cycle " << i;
    ASSERT_EQ(a.fix_applied, b.fix_applied) << "cycle " << i;
    ASSERT_EQ(a.fix_pose.x, b.fix_pose.x) << "cycle " << i;
    ASSERT_EQ(a.fix_pose.y, b.fix_pose.y) << "cycle " << i;
    ASSERT_EQ(a.fix_nis, b.fix_nis) << "cycle " << i;
    fixes += a.fix ? 1 : 0;
  }
  EXPECT_GT(fixes, 100u);  // localization ran against the map: the comparison is not idle
  ASSERT_EQ(replayed.map.size(), teach.map.size());
  for (size_t i = 0; i < teach.map.size(); ++i) {
    const MapPointSample& a = teach.map[i];
    const MapPointSample& b = replayed.map[i];
    ASSERT_EQ(a.x, b.x) << "point " << i;
    ASSERT_EQ(a.y, b.y) << "point " << i;
    ASSERT_EQ(a.cxx, b.cxx) << "point " << i;
    ASSERT_EQ(a.cxy, b.cxy) << "point " << i;
    ASSERT_EQ(a.cyy, b.cyy) << "point " << i;
  }
  EXPECT_EQ(replayed.stereo_pairs, teach.stereo_pairs);
  EXPECT_EQ(replayed.fixes, teach.fixes);
  EXPECT_EQ(replayed.fixes_applied, teach.fixes_applied);
  EXPECT_EQ(replayed.map_points_pruned, teach.map_points_pruned);
  EXPECT_EQ(replayed.map_error_mean_m, teach.map_error_mean_m);
  // The saved map files too (points, viewpoint history, taught path): byte for byte.
  EXPECT_EQ(rt::read_file(replay.map_file), rt::read_file(options.map_file));
}

TEST(RecordReplay, RecordingIsRefusedForARepeatRunAndACorruptRecordingIsNotReplayed) {
  const TempDir tmp;
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  options.record_dir = (tmp.path / "repeat").string();
  try {
    run_lockstep(world, config, options, nullptr);
    FAIL() << "a repeat run was recorded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--record records a teach run"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(options.record_dir));
  ReplayOptions replay;
  replay.directory = (tmp.path / "nothing").string();
  std::filesystem::create_directories(replay.directory);
  EXPECT_THROW(run_replay(world, config, replay, nullptr), drivers::replay::RecordingError);
}

}  // namespace
}  // namespace scooter::sim
