// map save / map load for the control socket (DESIGN.md sections 11-12): where a map file
// lives (the state directory), writing the loop's map without the loop doing any of the work,
// and reading a map into a repeat plan that the loop takes over at its next cycle. Everything
// here runs in an ordinary thread (the control server's): it allocates, reads and writes files.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

#include "app/daemon.hpp"
#include "app/daemon_options.hpp"
#include "app/repeat_plan.hpp"

namespace scooter::app {

struct MapStoreOptions {
  std::string state_dir = "/var/lib/scooterd";  // paths.state_dir
  estimation::MapParams map;
  estimation::ViewpointParams viewpoints;
  estimation::StereoParams stereo;
  RepeatOptions repeat;
};

MapStoreOptions map_store_options(const DaemonOptions& options);

// A map request that could not be carried out; what() names the file and the problem.
class MapStoreError : public std::runtime_error {
 public:
  enum class Kind : uint8_t {
    kPath,    // the path is not one a map may have (outside the state directory)
    kFailed,  // the file could not be read, decoded, turned into a plan, or written
    kBusy,    // a map loaded before has not been taken by the loop yet
  };
  MapStoreError(Kind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// The file a request's PATH names: a relative path is taken in the state directory, an
// absolute one must lie in it; "." and ".." are resolved lexically (symbolic links are not
// followed) and a path that leaves the directory, or names the directory itself, is refused.
// Throws MapStoreError (kPath) saying which and what is expected.
std::string resolve_map_path(std::string_view path, const std::string& state_dir);

// The visual map (issue 10 item 7) is saved beside the map as PATH.visual
// (docs/map-format.md, "The visual map file"), bound to the map file by its checksum.
std::string visual_map_path(const std::string& map_file);

struct MapSaveResult {
  std::string file;
  bool visual_map = false;  // PATH.visual written
  int visual_landmarks = 0;
  std::string visual_map_note;  // why there is none, or what it holds
  std::size_t points = 0;
  std::size_t viewpoints = 0;
  std::size_t bytes = 0;
};

struct MapLoadResult {
  std::string file;
  bool visual_map = false;  // PATH.visual loaded: relocalize is possible
  int visual_landmarks = 0;
  std::size_t points = 0;
  std::size_t viewpoints = 0;
  std::size_t path_poses = 0;
};

class MapStore {
 public:
  explicit MapStore(MapStoreOptions options);

  const MapStoreOptions& options() const { return options_; }

  // The loop has accepted a kMapHold (it writes neither map nor viewpoints until released):
  // snapshots both, releases the hold (always, also when the snapshot throws), then encodes
  // and writes `file` atomically (rt/atomic_file.hpp: a failed write leaves an old file as
  // it was). The taught path is the viewpoints' poses (one per stereo pair of the run).
  // The visual map trained from the teach run (waited for while its training runs) goes to
  // PATH.visual first; without one, a PATH.visual left from an earlier save is removed.
  // Throws MapStoreError (kFailed) naming the file.
  MapSaveResult save_held(Daemon& daemon, const std::string& file) const;
  // save_held in two steps, so that the control server's thread never waits for a training:
  // the snapshot (quick, releases the hold) there, the rest (waits for the visual map's
  // training, encodes, writes) in a thread of its own. Both throw as save_held does.
  estimation::MapContents snapshot_held(Daemon& daemon, const std::string& file) const;
  MapSaveResult write(Daemon& daemon, estimation::MapContents contents,
                      const std::string& file) const;

  // Reads and decodes `file`, builds the repeat plan and offers it to the loop, which takes
  // it at its next cycle outside REPEAT/EXPLORE. Throws MapStoreError naming the file and the
  // problem (missing, truncated, corrupt, does not fit, no object points): the daemon's map
  // and plan are then unchanged. PATH.visual, when present, is loaded with it (refused the
  // same way when truncated, corrupt or saved with another map file).
  MapLoadResult load(Daemon& daemon, const std::string& file) const;

 private:
  MapStoreOptions options_;
};

}  // namespace scooter::app
