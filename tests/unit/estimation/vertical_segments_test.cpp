// Vertical line segments (estimation/vertical_segments.hpp): extraction on drawn images,
// matching by dynamic programming, the length-similarity filter (Moon et al. Eq. 11), the
// position and covariance (Eq. 4-9) with the Jacobian against numerical differentiation, the
// accuracy at the true edges of ray-cast rooms, and bad or featureless input.
#include "estimation/vertical_segments.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>
#include <string>

#include "config/schema.hpp"
#include "tests/unit/estimation/segment_truth.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

StereoParams small_stereo() {
  StereoParams p;
  p.camera = testing::small_camera();
  p.max_disparity_px = 48;
  return p;
}

// A grey image with dark/bright vertical bars: bar k spans columns [x0, x1) and rows
// [top, bottom], brightness `grey` on a background of `background`.
struct Bar {
  double x0, x1;
  int top, bottom;
  int grey;
};

cv::Mat draw(const CameraModel& cam, const std::vector<Bar>& bars, int background = 60) {
  cv::Mat image(cam.height, cam.width, CV_8UC1, cv::Scalar(background));
  for (const Bar& b : bars) {
    for (int y = b.top; y <= b.bottom; ++y) {
      for (int x = static_cast<int>(std::floor(b.x0)); x < std::ceil(b.x1); ++x) {
        // Area coverage of pixel [x, x + 1) by [x0, x1): sub-pixel edges.
        const double cover =
            std::clamp(std::min(x + 1.0, b.x1) - std::max<double>(x, b.x0), 0.0, 1.0);
        const double v = background + cover * (b.grey - background);
        image.at<uint8_t>(y, x) = static_cast<uint8_t>(std::lround(v));
      }
    }
  }
  return image;
}

TEST(VerticalSegmentParams, NameTheFieldOutOfRange) {
  VerticalSegmentParams p;
  p.validate();
  auto message = [](VerticalSegmentParams bad) {
    try {
      bad.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  VerticalSegmentParams bad = p;
  bad.min_length_px = 2;
  EXPECT_NE(message(bad).find("min_length_px = 2"), std::string::npos) << message(bad);
  bad = p;
  bad.link_gradient = 0;
  EXPECT_NE(message(bad).find("link_gradient"), std::string::npos);
  bad = p;
  bad.min_length_similarity = 1.5;
  EXPECT_NE(message(bad).find("min_length_similarity = 1.5: expected 0..1"), std::string::npos)
      << message(bad);
  bad = p;
  bad.max_lean = std::nan("");
  EXPECT_NE(message(bad).find("max_lean"), std::string::npos);
  bad = p;
  bad.max_count = 0;
  EXPECT_NE(message(bad).find("max_count"), std::string::npos);
  bad = p;
  bad.intensity_tolerance = 0.0;
  EXPECT_NE(message(bad).find("intensity_tolerance"), std::string::npos);
  bad = p;
  bad.pan_sigma_rad = -0.1;
  EXPECT_NE(message(bad).find("pan_sigma_rad"), std::string::npos);
  EXPECT_THROW(VerticalSegmentStereo(small_stereo(), bad), std::invalid_argument);
}

TEST(VerticalSegmentParams, DefaultsAreTheConfigurationDefaults) {
  // The stereo.segment_* keys document these numbers; the app maps the keys onto the struct.
  const VerticalSegmentParams p;
  auto integer = [](const char* key) {
    const config::KeySpec* spec = config::find_key(key);
    EXPECT_NE(spec, nullptr) << key;
    return spec ? spec->int_default : -1;
  };
  auto real = [](const char* key) {
    const config::KeySpec* spec = config::find_key(key);
    EXPECT_NE(spec, nullptr) << key;
    return spec ? spec->double_default : -1.0;
  };
  EXPECT_EQ(integer("stereo.segment_min_length_px"), p.min_length_px);
  EXPECT_EQ(integer("stereo.segment_link_gradient"), p.link_gradient);
  EXPECT_EQ(integer("stereo.segment_min_mean_gradient"), p.min_mean_gradient);
  EXPECT_EQ(real("stereo.segment_max_lean"), p.max_lean);
  EXPECT_EQ(integer("stereo.segment_max_count"), p.max_count);
  EXPECT_EQ(real("stereo.segment_intensity_tolerance"), p.intensity_tolerance);
  EXPECT_EQ(real("stereo.segment_max_match_cost"), p.max_match_cost);
  EXPECT_EQ(real("stereo.segment_min_length_similarity"), p.min_length_similarity);
}

TEST(VerticalSegmentExtractor, FindsAStepEdgeWithSubPixelColumnSignAndSides) {
  const StereoParams sp = small_stereo();
  VerticalSegmentParams p;
  VerticalSegmentExtractor extractor(sp.camera, p);
  std::vector<VerticalSegment> out;
  out.reserve(static_cast<size_t>(p.max_count));
  // Bright bar from x = 100.3 to 180.7, rows 40-199: a rising edge at 100.3, falling at 180.7.
  const cv::Mat image = draw(sp.camera, {{100.3, 180.7, 40, 199, 200}});
  EXPECT_EQ(extractor.extract(image, out), 0);
  ASSERT_EQ(out.size(), 2u);
  const VerticalSegment& rising = out[0];
  const VerticalSegment& falling = out[1];
  EXPECT_EQ(rising.sign, 1);
  EXPECT_EQ(falling.sign, -1);
  // Sobel's peak sits between the pixels the edge divides: pixel centres are at x + 0.5.
  EXPECT_NEAR(rising.column_px, 100.3 - 0.5, 0.2);
  EXPECT_NEAR(falling.column_px, 180.7 - 0.5, 0.2);
  // Sobel's [1 2 1] reaches one row beyond each end; those rows' sides are background.
  EXPECT_NEAR(rising.top_row, 40, 1);
  EXPECT_NEAR(rising.bottom_row, 199, 1);
  EXPECT_NEAR(rising.left_intensity, 60.0f, 1.0f);
  EXPECT_NEAR(rising.right_intensity, 200.0f, 2.5f);
  EXPECT_NEAR(falling.left_intensity, 200.0f, 2.5f);
  EXPECT_NEAR(falling.right_intensity, 60.0f, 1.0f);
  EXPECT_GT(rising.mean_gradient, 400.0f);  // 4 x 140 grey levels, spread over two pixels
}

TEST(VerticalSegmentExtractor, LinksAcrossOneColumnDriftButDropsShortAndLeaningEdges) {
  const StereoParams sp = small_stereo();
  VerticalSegmentParams p;
  p.min_length_px = 20;
  p.max_lean = 0.05;
  VerticalSegmentExtractor extractor(sp.camera, p);
  std::vector<VerticalSegment> out;
  out.reserve(static_cast<size_t>(p.max_count));
  cv::Mat image(sp.camera.height, sp.camera.width, CV_8UC1, cv::Scalar(60));
  // 1: drifts one column right every 40 rows over 160 rows (4 columns: within 1 + 0.05 x 160).
  for (int y = 20; y < 180; ++y) image(cv::Rect(60 + (y - 20) / 40, y, 30, 1)) = 200;
  // 2: 15 rows long, shorter than min_length_px.
  image(cv::Rect(150, 50, 30, 15)) = 200;
  // 3: leans one column every 4 rows (45 columns over 180 rows).
  for (int y = 30; y < 210; ++y) image(cv::Rect(220 + (y - 30) / 4, y, 20, 1)) = 30;
  extractor.extract(image, out);
  int long_drifting = 0;
  for (const VerticalSegment& s : out) {
    EXPECT_FALSE(s.column_px > 145 && s.column_px < 185) << "short bar at " << s.column_px;
    EXPECT_FALSE(s.column_px > 215) << "leaning bar at " << s.column_px;
    if (s.column_px > 58 && s.column_px < 66 && s.length() >= 150) ++long_drifting;
  }
  EXPECT_EQ(long_drifting, 1);
}

TEST(VerticalSegmentExtractor, BridgesASingleMissingRow) {
  const StereoParams sp = small_stereo();
  VerticalSegmentParams p;
  VerticalSegmentExtractor extractor(sp.camera, p);
  std::vector<VerticalSegment> out;
  out.reserve(static_cast<size_t>(p.max_count));
  cv::Mat image = draw(sp.camera, {{100.0, 140.0, 30, 200, 200}});
  // Rows 100-102 smoothed flat: Sobel's [1 2 1] leaves one row under the threshold.
  image.rowRange(100, 103).setTo(60);
  extractor.extract(image, out);
  ASSERT_GE(out.size(), 1u);
  EXPECT_GE(out[0].length(), 160);
}

TEST(VerticalSegmentExtractor, KeepsAtMostMaxCountAndSaysHowManyItDropped) {
  const StereoParams sp = small_stereo();
  VerticalSegmentParams p;
  p.max_count = 5;
  VerticalSegmentExtractor extractor(sp.camera, p);
  std::vector<VerticalSegment> out;
  out.reserve(static_cast<size_t>(p.max_count));
  std::vector<Bar> bars;
  for (int k = 0; k < 10; ++k) bars.push_back({10.0 + 30 * k, 25.0 + 30 * k, 30, 200, 200});
  const int dropped = extractor.extract(draw(sp.camera, bars), out);
  EXPECT_EQ(out.size(), 5u);
  EXPECT_EQ(dropped, 15);
}

TEST(SegmentGeometry, JacobianMatchesNumericalDifferentiation) {
  CameraModel cam = small_stereo().camera;
  for (double pan : {-0.7, 0.0, 0.4}) {
    for (auto [xl, xr] : {std::pair{30.0, 12.0}, {-80.0, -95.5}, {4.0, -2.0}}) {
      const Eigen::Vector2d offset(0.25, -0.05);
      const Eigen::Matrix<double, 2, 3> j = segment_position_jacobian(xl, xr, pan, cam);
      const double h = 1e-6;
      Eigen::Matrix<double, 2, 3> numeric;
      numeric.col(0) = (segment_position(xl + h, xr, pan, cam, offset) -
                        segment_position(xl - h, xr, pan, cam, offset)) /
                       (2 * h);
      numeric.col(1) = (segment_position(xl, xr + h, pan, cam, offset) -
                        segment_position(xl, xr - h, pan, cam, offset)) /
                       (2 * h);
      numeric.col(2) = (segment_position(xl, xr, pan + h, cam, offset) -
                        segment_position(xl, xr, pan - h, cam, offset)) /
                       (2 * h);
      EXPECT_LT((j - numeric).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + j.cwiseAbs().maxCoeff()))
          << "pan " << pan << " xl " << xl << " xr " << xr << "\n"
          << j << "\n"
          << numeric;
    }
  }
}

TEST(SegmentGeometry, PositionAndCovarianceAgreeWithTheObjectPointModel) {
  const CameraModel cam = small_stereo().camera;
  const double xl = 40.0, xr = 25.0, sigma = 0.5;
  // No pan, no offset: the same point and covariance as an object point (Kidono Eq. 2-4).
  EXPECT_TRUE(segment_position(xl, xr, 0.0, cam, Eigen::Vector2d::Zero())
                  .isApprox(stereo_position(xl, xr, cam.focal_px, cam.baseline_m)));
  EXPECT_TRUE(segment_covariance(xl, xr, 0.0, cam, sigma, 0.0)
                  .isApprox(stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m, sigma)));
  // Depth = f B / d: 250 x 0.24 / 15 = 4 m.
  EXPECT_NEAR(segment_position(xl, xr, 0.0, cam, Eigen::Vector2d::Zero()).x(), 4.0, 1e-12);
  // A pan angle rotates the covariance; its own uncertainty adds a positive semi-definite part
  // across the viewing direction.
  const Eigen::Matrix2d c0 = segment_covariance(xl, xr, 0.5, cam, sigma, 0.0);
  const Eigen::Matrix2d c1 = segment_covariance(xl, xr, 0.5, cam, sigma, 0.01);
  EXPECT_NEAR(c0.trace(), stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m, sigma).trace(),
              1e-12);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> extra(c1 - c0);
  EXPECT_GT(extra.eigenvalues().maxCoeff(), 1e-5);
  EXPECT_GT(extra.eigenvalues().minCoeff(), -1e-12);
}

TEST(SegmentGeometry, LengthSimilarityIsEquationEleven) {
  EXPECT_DOUBLE_EQ(length_similarity(50, 100), 0.5);
  EXPECT_DOUBLE_EQ(length_similarity(100, 50), 0.5);
  EXPECT_DOUBLE_EQ(length_similarity(80, 80), 1.0);
  EXPECT_DOUBLE_EQ(length_similarity(0, 80), 0.0);
}

TEST(VerticalSegmentStereo, MatchesRepeatedBarsInOrderAtTheirDisparity) {
  const StereoParams sp = small_stereo();
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  // Six alike bars, 20 px apart: each could pair with its neighbour's partner within the
  // disparity range; only the order and the disparities 12 px apart make the answer unique.
  std::vector<Bar> right, left;
  for (int k = 0; k < 6; ++k) {
    const double x = 40.0 + 40.0 * k + 0.25 * k;
    right.push_back({x, x + 18.0, 40 + 3 * k, 190 - 2 * k, k % 2 ? 210 : 170});
    left.push_back({x + 12.0, x + 30.0, 40 + 3 * k, 190 - 2 * k, k % 2 ? 210 : 170});
  }
  ASSERT_EQ(stereo.process(draw(sp.camera, left), draw(sp.camera, right), 0.0), StereoStatus::kOk);
  EXPECT_EQ(stereo.stats().left_segments, 12);
  EXPECT_EQ(stereo.stats().right_segments, 12);
  ASSERT_EQ(stereo.matches().size(), 12u);
  for (const SegmentMatch& m : stereo.matches()) {
    EXPECT_NEAR(m.disparity_px, 12.0f, 0.1f);
    EXPECT_EQ(stereo.left_segments()[static_cast<size_t>(m.left)].sign,
              stereo.right_segments()[static_cast<size_t>(m.right)].sign);
    EXPECT_NEAR(m.position.x(), sp.camera.focal_px * sp.camera.baseline_m / 12.0, 0.02);
    EXPECT_DOUBLE_EQ(m.disparity_variance_px2, 2.0 * 0.5 * 0.5);
  }
}

TEST(VerticalSegmentStereo, NeverPairsOppositeSignsOrDisparitiesOutOfRange) {
  StereoParams sp = small_stereo();
  sp.max_disparity_px = 20;
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  // A bright bar on the right, a dark bar on the left at disparity 8: signs disagree.
  // A bright bar at disparity 30: beyond the range.
  const cv::Mat right = draw(sp.camera, {{60.0, 80.0, 40, 200, 200}, {200.0, 220.0, 40, 200, 200}});
  const cv::Mat left = draw(sp.camera, {{68.0, 88.0, 40, 200, 10}, {230.0, 250.0, 40, 200, 200}});
  ASSERT_EQ(stereo.process(left, right, 0.0), StereoStatus::kOk);
  EXPECT_EQ(stereo.stats().right_segments, 4);
  EXPECT_TRUE(stereo.matches().empty()) << stereo.matches().size() << " matches";
}

TEST(VerticalSegmentStereo, LengthSimilarityFilterDropsAPartlyHiddenSegment) {
  const StereoParams sp = small_stereo();
  VerticalSegmentParams p;
  p.max_match_cost = 100.0;  // let the pair through matching, to reach Eq. (11)
  p.min_length_similarity = 0.7;
  VerticalSegmentStereo stereo(sp, p);
  // The left view of the bar is cut at row 110 (something in front of its lower half).
  const cv::Mat right = draw(sp.camera, {{100.0, 130.0, 30, 200, 200}});
  const cv::Mat left = draw(sp.camera, {{110.0, 140.0, 30, 110, 200}});
  ASSERT_EQ(stereo.process(left, right, 0.0), StereoStatus::kOk);
  EXPECT_TRUE(stereo.matches().empty());
  EXPECT_EQ(stereo.stats().rejected_similarity, 2);
  p.min_length_similarity = 0.4;  // 81 / 171 rows = 0.47
  VerticalSegmentStereo lenient(sp, p);
  lenient.process(left, right, 0.0);
  EXPECT_EQ(lenient.matches().size(), 2u);
  for (const SegmentMatch& m : lenient.matches()) EXPECT_NEAR(m.length_similarity, 0.47f, 0.03f);
}

TEST(VerticalSegmentStereo, PairsOnlyWithinAMinimumAndMaximumDisparity) {
  StereoParams sp = small_stereo();
  sp.min_disparity_px = 10;
  sp.max_disparity_px = 20;
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  // Three alike bars far apart, seen at disparities 6 (below the range), 15 and 26 (above).
  const cv::Mat right = draw(
      sp.camera,
      {{30.0, 50.0, 40, 200, 200}, {130.0, 150.0, 40, 200, 200}, {230.0, 250.0, 40, 200, 200}});
  const cv::Mat left = draw(
      sp.camera,
      {{36.0, 56.0, 40, 200, 200}, {145.0, 165.0, 40, 200, 200}, {256.0, 276.0, 40, 200, 200}});
  ASSERT_EQ(stereo.process(left, right, 0.0), StereoStatus::kOk);
  EXPECT_EQ(stereo.stats().right_segments, 6);
  ASSERT_EQ(stereo.matches().size(), 2u);  // both edges of the middle bar
  for (const SegmentMatch& m : stereo.matches()) EXPECT_NEAR(m.disparity_px, 15.0f, 0.1f);
}

// The AVX2 passes must find exactly what the portable code finds: same segments, same
// matches, to the last bit, on textured, boxy and noise images, and on an image whose width
// is no multiple of the vector width.
TEST(VerticalSegmentStereo, VectorCodeGivesExactlyThePortableCodesResults) {
  StereoParams ragged = small_stereo();
  ragged.camera.width = 333;
  ragged.camera.height = 251;
  ragged.camera.cx_px = 166.0;
  ragged.camera.cy_px = 125.0;
  for (const StereoParams& sp : {small_stereo(), ragged}) {
    VerticalSegmentStereo vector_code(sp, VerticalSegmentParams{}, SimdLevel::kAvx2);
    VerticalSegmentStereo portable(sp, VerticalSegmentParams{}, SimdLevel::kScalar);
    if (vector_code.simd_level() != SimdLevel::kAvx2) GTEST_SKIP() << "this CPU has no AVX2";
    ASSERT_EQ(portable.simd_level(), SimdLevel::kScalar);
    std::vector<testing::RenderedPair> pairs;
    pairs.push_back(testing::render(testing::random_room(3, sp.camera_height_m), sp.camera));
    pairs.push_back(testing::render(testing::box_room(2, sp.camera_height_m), sp.camera));
    testing::RenderedPair noise;
    noise.left = cv::Mat(sp.camera.height, sp.camera.width, CV_8UC1);
    noise.right = noise.left.clone();
    cv::RNG rng(9);
    rng.fill(noise.left, cv::RNG::UNIFORM, 0, 256);
    rng.fill(noise.right, cv::RNG::UNIFORM, 0, 256);
    pairs.push_back(noise);
    for (size_t k = 0; k < pairs.size(); ++k) {
      SCOPED_TRACE("pair " + std::to_string(k) + ", " + std::to_string(sp.camera.width) + "x" +
                   std::to_string(sp.camera.height));
      ASSERT_EQ(vector_code.process(pairs[k].left, pairs[k].right, 0.1), StereoStatus::kOk);
      ASSERT_EQ(portable.process(pairs[k].left, pairs[k].right, 0.1), StereoStatus::kOk);
      EXPECT_GT(vector_code.stats().right_segments, 3);
      for (int side = 0; side < 2; ++side) {
        const auto& a = side ? vector_code.right_segments() : vector_code.left_segments();
        const auto& b = side ? portable.right_segments() : portable.left_segments();
        ASSERT_EQ(a.size(), b.size()) << (side ? "right" : "left");
        for (size_t i = 0; i < a.size(); ++i) {
          EXPECT_EQ(a[i].top_row, b[i].top_row) << i;
          EXPECT_EQ(a[i].bottom_row, b[i].bottom_row) << i;
          EXPECT_EQ(a[i].sign, b[i].sign) << i;
          EXPECT_EQ(a[i].column_px, b[i].column_px) << i;
          EXPECT_EQ(a[i].mean_gradient, b[i].mean_gradient) << i;
          EXPECT_EQ(a[i].left_intensity, b[i].left_intensity) << i;
          EXPECT_EQ(a[i].right_intensity, b[i].right_intensity) << i;
        }
      }
      ASSERT_EQ(vector_code.matches().size(), portable.matches().size());
      for (size_t i = 0; i < vector_code.matches().size(); ++i) {
        const SegmentMatch& a = vector_code.matches()[i];
        const SegmentMatch& b = portable.matches()[i];
        EXPECT_EQ(a.left, b.left) << i;
        EXPECT_EQ(a.right, b.right) << i;
        EXPECT_EQ(a.cost, b.cost) << i;
        EXPECT_EQ(a.position, b.position) << i;
      }
    }
  }
}

TEST(VerticalSegmentStereo, BoxEdgesAndDoorFramesLieAtTheirTruePositionWithinThreeSigma) {
  StereoParams sp = small_stereo();
  sp.head_offset_m = Eigen::Vector2d(0.25, -0.05);
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  int at_edges = 0, within = 0, non_finite = 0;
  for (uint32_t seed : {1u, 2u, 3u}) {
    const testing::Scene scene = testing::box_room(seed, sp.camera_height_m);
    const testing::RenderedPair pair = testing::render(scene, sp.camera);
    const double pan = 0.3;
    ASSERT_EQ(stereo.process(pair.left, pair.right, pan), StereoStatus::kOk);
    const testing::SegmentAccuracy a = testing::check_segments(stereo, pan, scene);
    EXPECT_GE(a.at_edges, 4) << "room " << seed << ": " << a.matches << " matches";
    at_edges += a.at_edges;
    within += a.within_3_sigma;
    non_finite += a.non_finite;
  }
  EXPECT_EQ(non_finite, 0);
  EXPECT_GE(within, 0.95 * at_edges) << within << " of " << at_edges;
}

TEST(VerticalSegmentStereo, BlankWallGivesNoSegments) {
  const StereoParams sp = small_stereo();
  testing::Scene scene;
  testing::TexturedPlane wall = testing::vertical_wall(-5, 3, 5, 3, sp.camera_height_m, 2.4, 1);
  wall.plain = true;
  scene.planes.push_back(wall);
  const testing::RenderedPair pair = testing::render(scene, sp.camera);
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  ASSERT_EQ(stereo.process(pair.left, pair.right, 0.0), StereoStatus::kOk);
  EXPECT_EQ(stereo.stats().left_segments, 0);
  EXPECT_EQ(stereo.stats().right_segments, 0);
  EXPECT_TRUE(stereo.matches().empty());
}

TEST(VerticalSegmentStereo, PureNoiseGivesOnlyFiniteResults) {
  const StereoParams sp = small_stereo();
  cv::Mat left(sp.camera.height, sp.camera.width, CV_8UC1), right = left.clone();
  cv::RNG rng(5);
  rng.fill(left, cv::RNG::UNIFORM, 0, 256);
  rng.fill(right, cv::RNG::UNIFORM, 0, 256);
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  ASSERT_EQ(stereo.process(left, right, 0.2), StereoStatus::kOk);
  for (const SegmentMatch& m : stereo.matches()) {
    EXPECT_TRUE(m.position.allFinite());
    EXPECT_TRUE(m.covariance.allFinite());
    EXPECT_GT(m.covariance.determinant(), 0.0);
    EXPECT_GT(m.disparity_px, 0.0f);
  }
  for (const auto* list : {&stereo.left_segments(), &stereo.right_segments()}) {
    for (const VerticalSegment& s : *list) {
      EXPECT_TRUE(std::isfinite(s.column_px) && std::isfinite(s.mean_gradient));
      EXPECT_GE(s.length(), VerticalSegmentParams{}.min_length_px);
    }
  }
  // Noise has no long vertical edges: its ~20k edge pixels give a few chance chains at most.
  EXPECT_LE(stereo.stats().right_segments, 40);
}

TEST(VerticalSegmentStereo, RefusesBadInputWithAStatusAndAMessage) {
  const StereoParams sp = small_stereo();
  VerticalSegmentStereo stereo(sp, VerticalSegmentParams{});
  const cv::Mat good(sp.camera.height, sp.camera.width, CV_8UC1, cv::Scalar(100));
  const cv::Mat empty;
  const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(100));
  const cv::Mat deep(sp.camera.height, sp.camera.width, CV_16UC1, cv::Scalar(100));
  const cv::Mat colour(sp.camera.height, sp.camera.width, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_EQ(stereo.process(empty, good, 0.0), StereoStatus::kEmptyImage);
  EXPECT_EQ(stereo.process(good, small, 0.0), StereoStatus::kSizeMismatch);
  EXPECT_EQ(stereo.process(small, small, 0.0), StereoStatus::kWrongSize);
  EXPECT_EQ(stereo.process(deep, good, 0.0), StereoStatus::kUnsupportedDepth);
  EXPECT_EQ(stereo.process(good, colour, 0.0), StereoStatus::kUnsupportedChannels);
  EXPECT_TRUE(stereo.matches().empty());
  EXPECT_TRUE(stereo.right_segments().empty());

  EXPECT_EQ(describe_segment_input_problem(good, good, sp.camera), "");
  EXPECT_EQ(describe_segment_input_problem(empty, good, sp.camera),
            "vertical segments: left empty, expected 320x240 CV_8UC1 images");
  const std::string size = describe_segment_input_problem(good, small, sp.camera);
  EXPECT_NE(size.find("differ in size"), std::string::npos) << size;
  EXPECT_NE(size.find("right 100x100 CV_8UC1"), std::string::npos) << size;
  const std::string depth = describe_segment_input_problem(deep, good, sp.camera);
  EXPECT_NE(depth.find("not 8 bits"), std::string::npos) << depth;
  EXPECT_NE(depth.find("CV_16UC1"), std::string::npos) << depth;
  const std::string channels = describe_segment_input_problem(good, colour, sp.camera);
  EXPECT_NE(channels.find("CV_8UC3"), std::string::npos) << channels;
  EXPECT_NE(channels.find("expected 320x240 CV_8UC1"), std::string::npos) << channels;
}

}  // namespace
}  // namespace scooter::estimation
