// map save / map load (see map_store.hpp).
#include "app/map_store.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <memory>
#include <system_error>
#include <utility>
#include <vector>

#include "estimation/map_file.hpp"
#include "estimation/visual_map_file.hpp"
#include "rt/atomic_file.hpp"
#include "rt/crc32.hpp"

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

std::string visual_map_path(const std::string& map_file) {
  return map_file + ".visual";
}

MapStore::MapStore(MapStoreOptions options) : options_(std::move(options)) {}

MapSaveResult MapStore::save_held(Daemon& daemon, const std::string& file) const {
  return write(daemon, snapshot_held(daemon, file), file);
}

estimation::MapContents MapStore::snapshot_held(Daemon& daemon, const std::string& file) const {
  estimation::MapContents contents;
  try {
    contents = estimation::snapshot(daemon.map(), daemon.viewpoints(), {});
  } catch (const std::exception& e) {
    daemon.release_map();
    throw Error(Error::Kind::kFailed, fmt::format("map save {}: {}", file, e.what()));
  }
  daemon.release_map();  // the loop may write its map again; the rest works on the copy
  return contents;
}

MapSaveResult MapStore::write(Daemon& daemon, estimation::MapContents contents,
                              const std::string& file) const {
  try {
    contents.path.reserve(contents.viewpoints.size());
    for (const estimation::StoredViewpoint& v : contents.viewpoints) {
      contents.path.push_back({v.timestamp_ns, v.pose.mean});
    }
  } catch (const std::exception& e) {
    throw Error(Error::Kind::kFailed, fmt::format("map save {}: {}", file, e.what()));
  }
  MapSaveResult result;
  result.file = file;
  result.points = contents.points.size();
  result.viewpoints = contents.viewpoints.size();
  try {
    const std::vector<uint8_t> bytes = estimation::encode_map(contents);
    const std::string visual_file = visual_map_path(file);
    VisualRelocalizer* relocalizer = daemon.relocalizer();
    std::shared_ptr<const estimation::StoredVisualMap> visual =
        relocalizer != nullptr ? relocalizer->trained_map() : nullptr;
    if (visual) {
      estimation::StoredVisualMap bound = *visual;
      bound.map_crc = rt::crc32(bytes);
      rt::write_file_atomically(visual_file, estimation::encode_visual_map(bound));
      result.visual_map = true;
      result.visual_landmarks = static_cast<int>(bound.model.landmarks.size());
      result.visual_map_note = relocalizer->training_message();
    } else {
      std::error_code ignored;
      fs::remove(visual_file, ignored);  // an earlier save's would not fit this map
      result.visual_map_note =
          relocalizer != nullptr ? relocalizer->training_message() : "no camera: no visual map";
    }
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
  std::shared_ptr<estimation::StoredVisualMap> visual;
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
    const std::string visual_file = visual_map_path(file);
    std::error_code missing;
    if (fs::exists(visual_file, missing)) {
      try {
        const std::vector<uint8_t> visual_bytes = rt::read_file(visual_file);
        visual = std::make_shared<estimation::StoredVisualMap>(
            estimation::decode_visual_map(visual_bytes, visual_file));
      } catch (const std::system_error& e) {
        throw Error(Error::Kind::kFailed, fmt::format("map load: {}", e.what()));
      } catch (const estimation::VisualMapFileError& e) {
        throw Error(
            Error::Kind::kFailed,
            fmt::format("map load: {} (remove it to load the map without a visual map)", e.what()));
      }
      if (visual->map_crc != rt::crc32(bytes)) {
        throw Error(Error::Kind::kFailed,
                    fmt::format("map load: {} was saved with another map file than {} (its "
                                "checksum {:08x}, the map's {:08x}): save the map again, or "
                                "remove it to load the map without a visual map",
                                visual_file, file, visual->map_crc, rt::crc32(bytes)));
      }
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
  VisualRelocalizer* relocalizer = daemon.relocalizer();
  const uint64_t tag = visual && relocalizer != nullptr ? relocalizer->reserve_tag() : 0;
  plan->set_visual_map_tag(tag);
  if (!daemon.offer_repeat_plan(std::move(plan))) {
    throw Error(Error::Kind::kBusy,
                fmt::format("map load {}: the map loaded before has not been taken by the loop "
                            "yet; try again",
                            file));
  }
  result.visual_map = visual != nullptr;
  result.visual_landmarks = visual ? static_cast<int>(visual->model.landmarks.size()) : 0;
  // The loop relocalizes at start-up only once the installed tag is its plan's (pose_trust.hpp).
  if (relocalizer != nullptr) relocalizer->install(std::move(visual), tag);
  return result;
}

}  // namespace scooter::app
