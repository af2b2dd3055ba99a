// Behaviour of the map file format (docs/map-format.md): round trip, and refusal of
// damaged input with a message saying which fault and where.
#include "estimation/map_file.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "rt/atomic_file.hpp"

namespace scooter::estimation {
namespace {

constexpr std::size_t kHeader = 32;
constexpr std::size_t kFirstPoint = kHeader + 8;  // after the PNTS tag and count

MapPoint point(double x, double y, double sxx, double sxy, double syy) {
  MapPoint p;
  p.position = {x, y};
  p.covariance << sxx, sxy, sxy, syy;
  return p;
}

// A small teach result: 3 points, 2 viewpoints (one saw a point since deleted), a path.
struct Taught {
  ObjectMap map{[] {
    MapParams p;
    p.capacity = 100;
    return p;
  }()};
  ViewpointHistory history{ViewpointParams{}};
  std::vector<TaughtPathPose> path;
  Taught() {
    const PointId a = *map.insert(point(1.0, 2.0, 1e-4, 2e-5, 3e-4));
    const PointId b = *map.insert(point(-3.5, 0.25, 4e-4, 0.0, 4e-4));
    const PointId c = *map.insert(point(7.0, -1.0, 1e-3, -1e-4, 2e-4));
    PoseEstimate pose;
    pose.mean << 0.5, 0.25, 0.1;
    pose.covariance.diagonal() << 1e-4, 2e-4, 1e-5;
    const std::vector<PointId> first = {a, b}, second = {b, c};
    history.add(1'000, pose, 0.2, first);
    pose.mean.x() += 0.5;
    history.add(2'000, pose, -0.3, second);
    map.erase(c);
    path.push_back({1'000, {0.5, 0.25, 0.1}});
    path.push_back({2'000, {1.0, 0.25, 0.1}});
  }
};

std::string decode_error(const std::vector<uint8_t>& bytes) {
  try {
    decode_map(bytes, "test.map");
  } catch (const MapFileError& e) {
    return e.what();
  }
  return "";
}

// Rewrites the payload CRC after an edit, so the decoder looks past the checksum.
void fix_checksum(std::vector<uint8_t>& bytes) {
  const uint32_t crc = crc32(std::span(bytes).subspan(kHeader));
  for (int i = 0; i < 4; ++i) bytes[24 + i] = static_cast<uint8_t>(crc >> (8 * i));
  const uint32_t header_crc = crc32(std::span(bytes).first(28));
  for (int i = 0; i < 4; ++i) bytes[28 + i] = static_cast<uint8_t>(header_crc >> (8 * i));
}

void put_f64(std::vector<uint8_t>& bytes, std::size_t at, double v) {
  const auto u = std::bit_cast<uint64_t>(v);
  for (int i = 0; i < 8; ++i) bytes[at + i] = static_cast<uint8_t>(u >> (8 * i));
}

TEST(MapFile, Crc32MatchesTheStandardCheckValue) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32(std::span(reinterpret_cast<const uint8_t*>(check.data()), check.size())),
            0xCBF43926u);
}

TEST(MapFile, RoundTripsPointsViewpointsAndPathLeavingOutDeletedPoints) {
  Taught taught;
  const auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  const MapContents back = decode_map(bytes, "test.map");
  ASSERT_EQ(back.points.size(), 2u);
  EXPECT_EQ(back.points[0].position, Eigen::Vector2d(1.0, 2.0));
  EXPECT_EQ(back.points[0].covariance(0, 1), 2e-5);
  EXPECT_EQ(back.points[1].covariance(1, 1), 4e-4);
  ASSERT_EQ(back.viewpoints.size(), 2u);
  EXPECT_EQ(back.viewpoints[0].seen, (std::vector<uint32_t>{0, 1}));
  EXPECT_EQ(back.viewpoints[1].seen, (std::vector<uint32_t>{1}));  // c was deleted
  EXPECT_EQ(back.viewpoints[1].timestamp_ns, 2'000);
  EXPECT_EQ(back.viewpoints[1].pan_rad, -0.3);
  EXPECT_EQ(back.viewpoints[1].pose.mean, Eigen::Vector3d(1.0, 0.25, 0.1));
  EXPECT_EQ(back.viewpoints[0].pose.covariance(1, 1), 2e-4);
  ASSERT_EQ(back.path.size(), 2u);
  EXPECT_EQ(back.path[1].pose, Eigen::Vector3d(1.0, 0.25, 0.1));

  ObjectMap map(MapParams{});
  ViewpointHistory history({});
  restore(back, map, history);
  EXPECT_EQ(map.size(), 2u);
  ASSERT_EQ(history.size(), 2u);
  ASSERT_EQ(history.seen(1).size(), 1u);
  EXPECT_EQ(map.find(history.seen(1)[0])->position, Eigen::Vector2d(-3.5, 0.25));
  // And the same bytes again from the restored state.
  EXPECT_EQ(encode_map(snapshot(map, history, back.path)), bytes);
}

TEST(MapFile, RefusesATruncatedFileSayingHowMuchIsMissing) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  bytes.resize(bytes.size() - 10);
  const std::string error = decode_error(bytes);
  EXPECT_NE(error.find("test.map"), std::string::npos) << error;
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  EXPECT_NE(error.find("only " + std::to_string(bytes.size() - kHeader) + " follow"),
            std::string::npos)
      << error;
  bytes.resize(20);
  EXPECT_NE(decode_error(bytes).find("truncated: the header needs 32 bytes, 20 remain"),
            std::string::npos)
      << decode_error(bytes);
}

TEST(MapFile, RefusesAWrongChecksum) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  bytes[kFirstPoint + 3] ^= 0x10;  // one bit of the first point's x
  const std::string error = decode_error(bytes);
  EXPECT_NE(error.find("wrong payload checksum"), std::string::npos) << error;
  EXPECT_NE(error.find("offset 24"), std::string::npos) << error;
  auto header = encode_map(snapshot(taught.map, taught.history, taught.path));
  header[16] ^= 0x01;  // payload size
  EXPECT_NE(decode_error(header).find("wrong header checksum"), std::string::npos);
}

TEST(MapFile, RefusesANewerFormatVersion) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  bytes[8] = static_cast<uint8_t>(kMapFormatVersion + 1);
  const std::string error = decode_error(bytes);
  EXPECT_NE(
      error.find("format version " + std::to_string(kMapFormatVersion + 1) +
                 " is newer than this build reads (" + std::to_string(kMapFormatVersion) + ")"),
      std::string::npos)
      << error;
  EXPECT_NE(error.find("offset 8"), std::string::npos) << error;
}

TEST(MapFile, RefusesSomethingThatIsNotAMapFile) {
  std::vector<uint8_t> bytes(64, 'x');
  EXPECT_NE(decode_error(bytes).find("not a scooterd map file"), std::string::npos);
}

TEST(MapFile, RefusesANaNCoordinateNamingThePoint) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  const std::size_t second_y = kFirstPoint + 44 + 8;
  put_f64(bytes, second_y, std::numeric_limits<double>::quiet_NaN());
  fix_checksum(bytes);
  const std::string error = decode_error(bytes);
  EXPECT_NE(error.find("point 1 y is NaN"), std::string::npos) << error;
  EXPECT_NE(error.find("offset " + std::to_string(second_y)), std::string::npos) << error;
}

TEST(MapFile, RefusesACovarianceThatIsNotPositiveDefinite) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  put_f64(bytes, kFirstPoint + 24, 1.0);  // cxy larger than sqrt(cxx * cyy)
  fix_checksum(bytes);
  const std::string error = decode_error(bytes);
  EXPECT_NE(error.find("point 0: covariance"), std::string::npos) << error;
  EXPECT_NE(error.find("is not positive definite"), std::string::npos) << error;
  EXPECT_NE(error.find("offset " + std::to_string(kFirstPoint)), std::string::npos) << error;
}

TEST(MapFile, RefusesAViewpointThatRefersToAMissingPoint) {
  Taught taught;
  auto bytes = encode_map(snapshot(taught.map, taught.history, taught.path));
  // The first viewpoint's first index sits after: points, VIEW tag+count, fixed fields.
  const std::size_t at = kFirstPoint + 2 * 44 + 8 + 8 + 4 * 8 + 6 * 8 + 4;
  bytes[at] = 9;
  fix_checksum(bytes);
  const std::string error = decode_error(bytes);
  EXPECT_NE(error.find("viewpoint 0 refers to point 9, there are 2"), std::string::npos) << error;
}

TEST(MapFile, ARefusedFileLeavesTheMapInUseAndTheGoodFileOnDisk) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "scooter_map_file_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "lab.map").string();
  Taught taught;
  const auto good = encode_map(snapshot(taught.map, taught.history, taught.path));
  rt::write_file_atomically(path, good);

  ObjectMap in_use(MapParams{});
  ViewpointHistory history({});
  restore(decode_map(rt::read_file(path), path), in_use, history);
  auto damaged = good;
  damaged[kFirstPoint] ^= 0xFF;
  EXPECT_THROW(restore(decode_map(damaged, "upload"), in_use, history), MapFileError);
  EXPECT_EQ(in_use.size(), 2u);
  EXPECT_EQ(history.size(), 2u);
  EXPECT_EQ(rt::read_file(path), good);
  fs::remove_all(dir);
}

TEST(MapFile, RestoreRefusesContentsOverCapacityWithoutTouchingTheMap) {
  Taught taught;
  const auto contents = snapshot(taught.map, taught.history, taught.path);
  MapParams small;
  small.capacity = 1;
  ObjectMap map(small);
  map.insert(point(0, 0, 1e-4, 0, 1e-4));
  ViewpointHistory history({});
  try {
    restore(contents, map, history);
    FAIL() << "restored 2 points into capacity 1";
  } catch (const MapFileError& e) {
    EXPECT_NE(std::string(e.what()).find("more than the configured capacity 1"), std::string::npos);
  }
  EXPECT_EQ(map.size(), 1u);
}

// Random damage anywhere must be refused cleanly, never crash or read out of bounds.
TEST(MapFile, RandomDamageIsAlwaysRefusedOrHarmless) {
  Taught taught;
  const auto good = encode_map(snapshot(taught.map, taught.history, taught.path));
  std::mt19937 rng(1);
  int refused = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    auto bytes = good;
    const auto at = std::uniform_int_distribution<std::size_t>(0, bytes.size() - 1)(rng);
    bytes[at] ^= static_cast<uint8_t>(1u << (trial % 8));
    if (trial % 3 == 0) fix_checksum(bytes);
    if (trial % 5 == 0) bytes.resize(at);
    if (!decode_error(bytes).empty()) ++refused;
  }
  EXPECT_GT(refused, 1000);
}

}  // namespace
}  // namespace scooter::estimation
