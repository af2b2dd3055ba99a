// The teach result as bytes: map points, viewpoint history and taught path in the
// documented format of docs/map-format.md (magic, version, CRC-32), and back, refusing
// damaged input with a message saying what is wrong and where. No file I/O here: the
// bytes go to disk through rt/atomic_file.hpp.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/pose.hpp"
#include "estimation/viewpoint_history.hpp"

namespace scooter::estimation {

inline constexpr uint32_t kMapFormatVersion = 1;

struct TaughtPathPose {
  int64_t timestamp_ns = 0;
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();  // x m, y m, theta rad
};

struct StoredViewpoint {
  int64_t timestamp_ns = 0;
  PoseEstimate pose;
  double pan_rad = 0.0;
  std::vector<uint32_t> seen;  // indices into MapContents::points
};

// Everything a map file holds, independent of the in-memory index.
struct MapContents {
  std::vector<MapPoint> points;
  std::vector<StoredViewpoint> viewpoints;
  std::vector<TaughtPathPose> path;
};

class MapFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The live map and history as contents; ids of deleted points are left out.
MapContents snapshot(const ObjectMap& map, const ViewpointHistory& history,
                     std::span<const TaughtPathPose> path);

std::vector<uint8_t> encode_map(const MapContents& contents);

// Throws MapFileError naming `source`, the byte offset and what was wrong: truncated,
// wrong checksum, newer version, bad magic, NaN/inf values, a covariance that is not
// positive definite, an index out of range.
MapContents decode_map(std::span<const uint8_t> bytes, const std::string& source);

// Replaces the map and history with `contents`. Checks the capacities first and throws
// MapFileError without touching either if the contents do not fit.
void restore(const MapContents& contents, ObjectMap& map, ViewpointHistory& history);

// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as zlib's crc32(): rt::crc32.
uint32_t crc32(std::span<const uint8_t> bytes);

}  // namespace scooter::estimation
