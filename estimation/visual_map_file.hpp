// A trained visual map (001; estimation/visual_map.hpp) as bytes in the documented format of
// docs/map-format.md ("The visual map file"): magic, version, payload size and CRC-32 of the
// header and of the payload, then the map's parameters, subspace and tracked landmarks, and
// back, refusing damaged input with a message naming the source, the offset and the problem.
// No file I/O here: the bytes go to disk through rt/atomic_file.hpp.
#pragma once

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimation/visual_map.hpp"

namespace scooter::estimation {

inline constexpr uint32_t kVisualMapFormatVersion = 2;
inline constexpr std::size_t kVisualMapHeaderBytes = 32;

// A trained map and the world heading of the camera in all its training images (the heading
// its positions are valid for; 001 VI-A recovers the robot's from it).
struct StoredVisualMap {
  VisualMapModel model;
  double heading_rad = 0.0;
  // CRC-32 of the map file this visual map was saved with (a sidecar of another map file is
  // refused on load).
  uint32_t map_crc = 0;
};

class VisualMapFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::vector<uint8_t> encode_visual_map(const StoredVisualMap& map);

// Throws VisualMapFileError naming `source`, the byte offset and what was wrong: too short or
// truncated, bad magic, a newer version, a checksum that does not match, sizes that do not
// fit, non-finite values, parameters out of range.
StoredVisualMap decode_visual_map(std::span<const uint8_t> bytes, const std::string& source);

}  // namespace scooter::estimation
