// map save / map load (see map_store.hpp).
#include "app/map_store.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <memory>
#include <system_error>
#include <utility>
#include <vector>

#include "estimation/map_file.hpp"
#include "rt/atomic_file.hpp"

namespace scooter::app {
namespace {

namespace fs = std::filesystem;
using Error = MapStoreError;

// "a/b/.." -> "a"; keeps a leading "/" and never climbs above the root.
fs::path normal(const fs::path& p) {
  fs::path out = p.lexically_normal();
  if (!out.empty() && !out.has_filename()) out = out.parent_path();  // "dir/" -> "dir"
  return out;
}

}  // namespace

MapStoreOptions map_store_options(const DaemonOptions& o) {
  MapStoreOptions m;
  m.state_dir = o.state_dir;
  m.map = o.map;
  m.viewpoints = o.viewpoints;
  m.stereo = o.stereo;
  m.repeat = o.repeat;
  return m;
}

std::string resolve_map_path(std::string_view path, const std::string& state_dir) {
  const fs::path dir = normal(fs::absolute(fs::path(state_dir)));
  const fs::path given(path);
  if (given.empty()) {
    throw Error(Error::Kind::kPath, "map path is empty: expected a file name, e.g. lab.map");
  }
  if (!given.has_filename() || given.filename() == "." || given.filename() == "..") {
    throw Error(
        Error::Kind::kPath,
        fmt::format("map path '{}' names a directory: expected a file, e.g. lab.map", path));
  }
  const fs::path file = normal(given.is_absolute() ? given : dir / given);
  const fs::path relative = file.lexically_relative(dir);
  if (relative.empty() || relative == "." || *relative.begin() == "..") {
    throw Error(Error::Kind::kPath,
                fmt::format("map path '{}' is outside the state directory {} (paths.state_dir): "
                            "expected a file in it, e.g. lab.map or {}",
                            path, dir.string(), (dir / "lab.map").string()));
  }
  return file.string();
}

MapStore::MapStore(MapStoreOptions options) : options_(std::move(options)) {}

MapSaveResult MapStore::save_held(Daemon& daemon, const std::string& file) const {
  estimation::MapContents contents;
  try {
    contents = estimation::snapshot(daemon.map(), daemon.viewpoints(), {});
  } catch (const std::exception& e) {
    daemon.release_map();
    throw Error(Error::Kind::kFailed, fmt::format("map save {}: {}", file, e.what()));
  }
  daemon.release_map();  // the loop may write its map again; the rest works on the copy
  contents.path.reserve(contents.viewpoints.size());
  for (const estimation::StoredViewpoint& v : contents.viewpoints) {
    contents.path.push_back({v.timestamp_ns, v.pose.mean});
  }
  MapSaveResult result;
  result.file = file;
  result.points = contents.points.size();
  result.viewpoints = contents.viewpoints.size();
  try {
    const std::vector<uint8_t> bytes = estimation::encode_map(contents);
    rt::write_file_atomically(file, bytes);
    result.bytes = bytes.size();
  } catch (const std::system_error& e) {
    // Its message names the step and the file already.
    throw Error(Error::Kind::kFailed, fmt::format("map save: {}", e.what()));
  } catch (const std::exception& e) {
    throw Error(Error::Kind::kFailed, fmt::format("map save {}: {}", file, e.what()));
  }
  return result;
}

MapLoadResult MapStore::load(Daemon& daemon, const std::string& file) const {
  estimation::MapContents contents;
  {
    // The file's bytes go as soon as they are decoded (issue 8's memory budget).
    std::vector<uint8_t> bytes;
    try {
      bytes = rt::read_file(file);
    } catch (const std::system_error& e) {
      throw Error(Error::Kind::kFailed, fmt::format("map load: {}", e.what()));
    }
    try {
      contents = estimation::decode_map(bytes, file);  // its messages name the file
    } catch (const estimation::MapFileError& e) {
      throw Error(Error::Kind::kFailed, fmt::format("map load: {}", e.what()));
    }
  }
  MapLoadResult result;
  result.file = file;
  result.points = contents.points.size();
  result.viewpoints = contents.viewpoints.size();
  result.path_poses = contents.path.size();
  std::unique_ptr<RepeatPlan> plan;
  try {
    // The plan takes the contents over and frees them before its search structures.
    plan = std::make_unique<RepeatPlan>(std::move(contents), options_.map, options_.viewpoints,
                                        options_.stereo, options_.repeat);
  } catch (const std::exception& e) {
    throw Error(Error::Kind::kFailed,
                fmt::format("map load {}: cannot repeat on it: {}", file, e.what()));
  }
  if (!daemon.offer_repeat_plan(std::move(plan))) {
    throw Error(Error::Kind::kBusy,
                fmt::format("map load {}: the map loaded before has not been taken by the loop "
                            "yet; try again",
                            file));
  }
  return result;
}

}  // namespace scooter::app
