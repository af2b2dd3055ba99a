// Fuzz target: the map file decoder (docs/map-format.md). Any bytes become map contents or a
// MapFileError naming the source, never another exception or a crash. Contents that decode
// are finite, with positive-definite covariances and point indices in range, and encoding
// them gives back the very bytes that were read (the format has one encoding).
// The first input byte chooses a mode: odd = the rest as is; even = the rest with its
// payload size and both CRC-32s repaired, so that mutations reach the section parser.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "estimation/map_file.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

constexpr size_t kHeaderSize = 32;  // docs/map-format.md, "Header (32 bytes)"

void put_u32(std::vector<uint8_t>& bytes, size_t offset, uint32_t value) {
  for (size_t i = 0; i < 4; ++i) bytes[offset + i] = static_cast<uint8_t>(value >> (8 * i));
}

void put_u64(std::vector<uint8_t>& bytes, size_t offset, uint64_t value) {
  for (size_t i = 0; i < 8; ++i) bytes[offset + i] = static_cast<uint8_t>(value >> (8 * i));
}

// Header offsets 16 (payload size), 24 (payload CRC), 28 (header CRC over bytes 0-27).
void repair_header(std::vector<uint8_t>& bytes) {
  if (bytes.size() < kHeaderSize) return;
  const std::span<const uint8_t> all(bytes);
  put_u64(bytes, 16, bytes.size() - kHeaderSize);
  put_u32(bytes, 24, scooter::estimation::crc32(all.subspan(kHeaderSize)));
  put_u32(bytes, 28, scooter::estimation::crc32(all.first(28)));
}

template <typename Derived>
bool finite(const Eigen::MatrixBase<Derived>& m) {
  return m.allFinite();
}

template <typename Derived>
bool positive_definite(const Eigen::MatrixBase<Derived>& m) {
  Eigen::LLT<typename Derived::PlainObject> llt(m);
  return llt.info() == Eigen::Success;
}

void check_contents(const scooter::estimation::MapContents& c) {
  for (const auto& p : c.points) {
    FUZZ_CHECK(finite(p.position) && finite(p.covariance), "point values are finite");
    FUZZ_CHECK(p.covariance(0, 1) == p.covariance(1, 0), "point covariance is symmetric");
    FUZZ_CHECK(positive_definite(p.covariance), "point covariance is positive definite");
  }
  for (const auto& v : c.viewpoints) {
    FUZZ_CHECK(finite(v.pose.mean) && finite(v.pose.covariance) && std::isfinite(v.pan_rad),
               "viewpoint values are finite");
    FUZZ_CHECK(v.pose.covariance.isZero(0.0) || positive_definite(v.pose.covariance),
               "viewpoint covariance is positive definite or zero");
    for (const uint32_t index : v.seen) {
      FUZZ_CHECK(index < c.points.size(), "viewpoints refer to existing points");
    }
  }
  for (const auto& p : c.path) FUZZ_CHECK(finite(p.pose), "path poses are finite");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::vector<uint8_t> bytes(data + 1, data + size);
  if ((data[0] & 1) == 0) repair_header(bytes);

  scooter::estimation::MapContents contents;
  try {
    contents = scooter::estimation::decode_map(bytes, "fuzz.map");
  } catch (const scooter::estimation::MapFileError& e) {
    FUZZ_CHECK(std::string_view(e.what()).starts_with("map file fuzz.map: "),
               "a refusal names the source");
    scooter::fuzz::note("refused: %s", e.what());
    return 0;
  }
  // Any other exception (std::bad_alloc from a huge count, say) escapes: a crash.
  check_contents(contents);
  const std::vector<uint8_t> encoded = scooter::estimation::encode_map(contents);
  FUZZ_CHECK(encoded == bytes, "encoding the decoded contents gives the same bytes");
  scooter::fuzz::note("decoded: %zu points, %zu viewpoints, %zu path poses", contents.points.size(),
                      contents.viewpoints.size(), contents.path.size());
  return 0;
}
