// The visual map file: a trained map survives the round trip, and damaged bytes are refused
// with a message naming the source, the offset and the problem.
#include "estimation/visual_map_file.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <cstring>
#include <random>

#include "rt/crc32.hpp"

namespace scooter::estimation {
namespace {

using ::testing::HasSubstr;

// A small but complete model: 3x3 patches, a 2-D subspace, three landmarks.
StoredVisualMap small_map() {
  StoredVisualMap s;
  VisualMapModel& m = s.model;
  m.params.patch_px = 3;
  m.params.search_px = 1;
  m.params.pca_dims = 2;
  m.params.attention.window_px = 5;
  m.params.attention.suppression_px = 2;
  m.params.attention.border_px = 2;
  m.width = 32;
  m.height = 24;
  m.origin = {1.0, 2.0};
  m.training_spread << 0.5, 0.1, 0.1, 0.01;
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd a(9, 2);
  for (Eigen::Index i = 0; i < a.size(); ++i) a(i) = n(rng);
  m.pca = Eigen::HouseholderQR<Eigen::MatrixXd>(a).householderQ() * Eigen::MatrixXd::Identity(9, 2);
  for (int j = 0; j < 3; ++j) {
    TrackedLandmark t;
    t.prototype = Eigen::Vector2d(n(rng), n(rng));
    t.bias = {0.01 * j, -0.02};
    t.covariance << 0.01 + 0.001 * j, 0.001, 0.001, 0.02;
    t.centroid = {1.0 + j, 2.0};
    for (int k = 0; k < 4; ++k) {
      t.observations.push_back({Eigen::Vector2d(n(rng), n(rng)), Eigen::Vector2d(10.0 + k, 12.0),
                                Eigen::Vector2d(1.0 + 0.2 * k, 2.0 + 0.1 * j)});
    }
    m.landmarks.push_back(t);
  }
  m.stats.landmarks = 3;
  s.heading_rad = 0.25;
  s.map_crc = 0xdeadbeef;
  return s;
}

TEST(VisualMapFile, RoundTripKeepsEveryValue) {
  const StoredVisualMap in = small_map();
  const std::vector<uint8_t> bytes = encode_visual_map(in);
  const StoredVisualMap out = decode_visual_map(bytes, "t.visual");
  EXPECT_EQ(out.heading_rad, in.heading_rad);
  EXPECT_EQ(out.map_crc, in.map_crc);
  EXPECT_EQ(out.model.width, 32);
  EXPECT_EQ(out.model.params.patch_px, 3);
  EXPECT_TRUE(out.model.pca.isApprox(in.model.pca));
  ASSERT_EQ(out.model.landmarks.size(), 3u);
  EXPECT_TRUE(out.model.landmarks[2].covariance.isApprox(in.model.landmarks[2].covariance));
  EXPECT_TRUE(out.model.landmarks[1].observations[3].position.isApprox(
      in.model.landmarks[1].observations[3].position));
  EXPECT_EQ(encode_visual_map(out), bytes) << "re-encoding gives the same bytes";
  EXPECT_NO_THROW(VisualMap map(out.model));
}

std::string refusal(const std::vector<uint8_t>& bytes) {
  try {
    decode_visual_map(bytes, "lab.map.visual");
  } catch (const VisualMapFileError& e) {
    return e.what();
  }
  ADD_FAILURE() << "damaged bytes were accepted";
  return {};
}

TEST(VisualMapFile, DamagedFilesAreRefusedSayingWhatIsWrong) {
  const std::vector<uint8_t> good = encode_visual_map(small_map());
  EXPECT_THAT(refusal({good.begin(), good.begin() + 10}), HasSubstr("truncated"));
  EXPECT_THAT(refusal({good.begin(), good.end() - 5}), HasSubstr("truncated"));
  EXPECT_THAT(refusal({good.begin(), good.end() - 5}), HasSubstr("lab.map.visual"));
  std::vector<uint8_t> b = good;
  b[good.size() - 3] ^= 1;
  EXPECT_THAT(refusal(b), HasSubstr("payload checksum does not match"));
  b = good;
  b[0] = 'X';
  EXPECT_THAT(refusal(b), HasSubstr("bad magic"));
  b = good;
  b[17] ^= 1;  // the size field: the header's own checksum catches it
  EXPECT_THAT(refusal(b), HasSubstr("header checksum"));
  b = good;
  b.push_back(0);
  EXPECT_THAT(refusal(b), HasSubstr("trailing bytes"));
}

TEST(VisualMapFile, ANewerVersionIsRefusedByName) {
  std::vector<uint8_t> b = encode_visual_map(small_map());
  const uint32_t version = kVisualMapFormatVersion + 1;
  std::memcpy(b.data() + 8, &version, 4);
  const uint32_t crc = rt::crc32(std::span<const uint8_t>(b.data(), 28));
  std::memcpy(b.data() + 28, &crc, 4);
  EXPECT_THAT(refusal(b), HasSubstr("version " + std::to_string(version) + ", expected 1.." +
                                    std::to_string(kVisualMapFormatVersion)));
}

}  // namespace
}  // namespace scooter::estimation
