// Stereo renderer: geometric disparity, surfaces that look the same from other poses,
// ground-truth depth, light, calibration error, noise and determinism.
#include "sim/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <string>

namespace scooter::sim {
namespace {

// One textured wall across the view at x = wall_x, the camera looking along +x.
World wall_world(double wall_x, Texture texture = Texture::kNoise) {
  const std::string toml = "[[wall]]\nfrom = [" + std::to_string(wall_x) + ", 10.0]\nto = [" +
                           std::to_string(wall_x) + ", -10.0]\ntexture = \"" +
                           std::string(texture_name(texture)) +
                           "\"\nseed = 3\ncontrast = 0.6\n[robot]\nstart = [0.0, 0.0, 0.0]\n";
  return parse_world(toml, "wall.toml");
}

CameraModel test_camera() {
  CameraModel c;
  c.head_offset_x_m = 0.0;  // optical centres above the front wheel: depth = wall_x
  return c;
}

// Sum of absolute differences of a (2r+1)^2 window, left at (x, y), right at (x - d, y).
double sad(const cv::Mat& l, const cv::Mat& r, int x, int y, int d, int radius) {
  double s = 0.0;
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      s += std::abs(l.at<uint8_t>(y + dy, x + dx) - r.at<uint8_t>(y + dy, x + dx - d));
    }
  }
  return s;
}

// Block matching with a parabola through the SAD minimum: sub-pixel disparity at (x, y).
double match_disparity(const cv::Mat& l, const cv::Mat& r, int x, int y, int max_d) {
  constexpr int kRadius = 5;
  int best = 0;
  double best_cost = 1e18;
  std::vector<double> cost(static_cast<size_t>(max_d) + 1);
  for (int d = 0; d <= max_d; ++d) {
    cost[static_cast<size_t>(d)] = sad(l, r, x, y, d, kRadius);
    if (cost[static_cast<size_t>(d)] < best_cost) {
      best_cost = cost[static_cast<size_t>(d)];
      best = d;
    }
  }
  if (best == 0 || best == max_d) return best;
  const double cm = cost[static_cast<size_t>(best - 1)];
  const double c0 = cost[static_cast<size_t>(best)];
  const double cp = cost[static_cast<size_t>(best + 1)];
  const double denom = cm - 2.0 * c0 + cp;
  return denom > 0.0 ? best + 0.5 * (cm - cp) / denom : best;
}

double ncc(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_64F);
  b.convertTo(fb, CV_64F);
  fa -= cv::mean(fa)[0];
  fb -= cv::mean(fb)[0];
  return fa.dot(fb) / std::sqrt(fa.dot(fa) * fb.dot(fb));
}

TEST(StereoRenderer, DisparityOfAWallEqualsFocalTimesBaselineOverDepth) {
  for (const double depth : {2.0, 3.5, 6.0}) {
    SCOPED_TRACE(depth);
    const CameraModel cam = test_camera();
    StereoRenderer renderer(wall_world(depth), Phase::kTeach, cam);
    cv::Mat left, right;
    StereoTruth truth;
    renderer.render(Pose2{}, 0.0, left, right, &truth);

    // Ground truth depth per column is the wall distance along the axis.
    for (int u = 0; u < cam.width; u += 37) {
      EXPECT_NEAR(truth.left[static_cast<size_t>(u)].depth_m, depth, 1e-9);
      EXPECT_EQ(truth.left[static_cast<size_t>(u)].surface, 0);
    }

    // An independent SAD check on the images themselves.
    const double expected = cam.focal_px * cam.baseline_m / depth;
    int checked = 0;
    // Rows that see the wall (2.4 m high, camera at 1.1 m), away from its edges.
    const int top =
        static_cast<int>(cam.cy_px - 0.8 * (2.4 - cam.camera_height_m) * cam.focal_px / depth);
    const int bottom =
        static_cast<int>(cam.cy_px + 0.8 * cam.camera_height_m * cam.focal_px / depth);
    for (int y = std::max(top, 10); y <= std::min(bottom, 470); y += (bottom - top) / 4) {
      for (int x = 120; x <= 560; x += 55) {
        const double d = match_disparity(left, right, x, y, 60);
        EXPECT_NEAR(d, expected, 0.5) << "at (" << x << ", " << y << ")";
        ++checked;
      }
    }
    EXPECT_GT(checked, 30);
  }
}

TEST(StereoRenderer, ATexturedPatchLooksTheSameFromAnotherPose) {
  const CameraModel cam = test_camera();
  StereoRenderer renderer(wall_world(3.0, Texture::kBricks), Phase::kTeach, cam);
  cv::Mat a_left, a_right, b_left, b_right;
  // Pose B: moved 0.4 m along the wall (parallel), so the patch keeps its scale.
  renderer.render(Pose2{0.0, 0.0, 0.0}, 0.0, a_left, a_right);
  renderer.render(Pose2{0.0, 0.4, 0.0}, 0.0, b_left, b_right);

  // A wall point seen at column 300 from A is at 300 + f * 0.4 / Z from B (the camera
  // moved left, so the scene moves right in the image).
  const int shift = static_cast<int>(std::lround(cam.focal_px * 0.4 / 3.0));
  ASSERT_NEAR(cam.focal_px * 0.4 / 3.0, shift, 1e-9);  // 56 px exactly
  const cv::Rect patch_a(300 - 15, 200, 31, 31);
  const cv::Rect patch_b(300 + shift - 15, 200, 31, 31);
  EXPECT_GT(ncc(a_left(patch_a), b_left(patch_b)), 0.97);
  // The same comparison a few pixels off must fail: the test can tell.
  EXPECT_LT(ncc(a_left(patch_a), b_left(patch_b + cv::Point(6, 0))), 0.8);

  // From a turned head the same wall point lands where the pinhole model says.
  const double pan = 0.2;
  cv::Mat c_left, c_right;
  renderer.render(Pose2{}, pan, c_left, c_right);
  const CameraPose pose = renderer.camera_pose(Pose2{}, pan, Eye::kLeft);
  // Wall point seen at column 300 from A (left camera at y = +B/2).
  const double y_wall = cam.baseline_m / 2 - (300 - cam.cx_px) / cam.focal_px * 3.0;
  const Eigen::Vector2d p(3.0 - pose.position.x(), y_wall - pose.position.y());
  const double zc = std::cos(pose.yaw) * p.x() + std::sin(pose.yaw) * p.y();
  const double xc = std::sin(pose.yaw) * p.x() - std::cos(pose.yaw) * p.y();
  const double u = cam.cx_px + cam.focal_px * xc / zc;
  const double z = cam.camera_height_m + (cam.cy_px - 257) * 3.0 / cam.focal_px;
  const double v = cam.cy_px - (z - cam.camera_height_m) * cam.focal_px / zc;
  const cv::Rect patch_c(static_cast<int>(std::lround(u)) - 7, static_cast<int>(std::lround(v)) - 7,
                         15, 15);
  EXPECT_GT(ncc(a_left(cv::Rect(300 - 7, 250, 15, 15)), c_left(patch_c)), 0.8);
}

TEST(StereoRenderer, VerticalStructureGivesVerticalEdges) {
  StereoRenderer renderer(wall_world(3.0, Texture::kStripes), Phase::kTeach, test_camera());
  cv::Mat left, right;
  renderer.render(Pose2{}, 0.0, left, right);
  // Stripes: along a column of the wall the grey level barely changes, across it jumps.
  double along = 0.0;
  double across = 0.0;
  for (int y = 100; y < 300; ++y) {
    for (int x = 100; x < 540; ++x) {
      along += std::pow(left.at<uint8_t>(y + 1, x) - left.at<uint8_t>(y, x), 2);
      across += std::pow(left.at<uint8_t>(y, x + 1) - left.at<uint8_t>(y, x), 2);
    }
  }
  EXPECT_GT(across, 3.0 * along);
}

TEST(StereoRenderer, FloorAndCeilingAndLight) {
  World w = wall_world(4.0, Texture::kPlain);
  StereoRenderer renderer(w, Phase::kTeach, test_camera());
  cv::Mat l1, r1, l2, r2;
  renderer.render(Pose2{}, 0.0, l1, r1);
  renderer.set_light(0.5);
  renderer.render(Pose2{}, 0.0, l2, r2);
  EXPECT_NEAR(cv::mean(l2)[0] / cv::mean(l1)[0], 0.5, 0.02);
  // Floor (bottom rows) darker than the ceiling (top rows), as configured (0.35 vs 0.8).
  EXPECT_LT(cv::mean(l1.rowRange(460, 480))[0], cv::mean(l1.rowRange(0, 20))[0]);
}

TEST(StereoRenderer, LowBoxHidesTheFloorButNotTheWallAboveIt) {
  const World w = parse_world(
      "[[wall]]\nfrom = [5.0, 10.0]\nto = [5.0, -10.0]\ntexture = \"plain\"\nbrightness = 0.9\n"
      "contrast = 0.0\n[[box]]\ncenter = [2.0, 0.0]\nsize = [0.2, 4.0]\nheight = 0.5\n"
      "texture = \"plain\"\nbrightness = 0.1\ncontrast = 0.0\n[robot]\nstart = [0.0, 0.0, 0.0]\n",
      "box.toml");
  const CameraModel cam = test_camera();
  StereoRenderer renderer(w, Phase::kTeach, cam);
  cv::Mat left, right;
  StereoTruth truth;
  renderer.render(Pose2{}, 0.0, left, right, &truth);
  const int u = 320;
  EXPECT_NEAR(truth.left[u].depth_m, 1.9, 1e-9);  // the box's near face
  // The box (top at 0.5 m, camera at 1.1 m) covers rows from cy + 0.6 f / 1.9 downwards.
  const double box_top = cam.cy_px + (cam.camera_height_m - 0.5) * cam.focal_px / 1.9;
  EXPECT_LT(left.at<uint8_t>(static_cast<int>(box_top) + 5, u), 40);
  // Past the box (its near face, then its plain top) the floor reappears, then
  // the wall at 5 m, whose floor line is at cy + h f / 5.
  const double wall_bottom = cam.cy_px + cam.camera_height_m * cam.focal_px / 5.0;
  const int floor_row = static_cast<int>(wall_bottom) + 10;
  ASSERT_LT(floor_row, box_top - 10);
  EXPECT_GT(left.at<uint8_t>(floor_row, u), 50);
  EXPECT_LT(left.at<uint8_t>(floor_row, u), 100);
  EXPECT_GT(left.at<uint8_t>(static_cast<int>(wall_bottom) - 5, u), 180);
  EXPECT_GT(left.at<uint8_t>(static_cast<int>(cam.cy_px), u), 180);
}

TEST(StereoRenderer, CalibrationErrorShiftsTheRightImageVertically) {
  const World w = wall_world(3.0);
  RenderOptions shifted;
  shifted.right_dy_px = 2.0;
  StereoRenderer ideal(w, Phase::kTeach, test_camera());
  StereoRenderer bad(w, Phase::kTeach, test_camera(), shifted);
  cv::Mat l1, r1, l2, r2;
  ideal.render(Pose2{}, 0.0, l1, r1);
  bad.render(Pose2{}, 0.0, l2, r2);
  EXPECT_EQ(cv::norm(l1, l2, cv::NORM_INF), 0.0);  // the left camera is untouched
  cv::Mat diff;
  cv::absdiff(r2.rowRange(2, 480), r1.rowRange(0, 478), diff);
  EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
  EXPECT_GT(cv::norm(r1, r2, cv::NORM_L1), 1000.0);
}

TEST(StereoRenderer, PixelNoiseHasTheConfiguredSpread) {
  const World w = wall_world(3.0, Texture::kPlain);
  RenderOptions noisy;
  noisy.noise_sigma = 4.0;
  StereoRenderer clean(w, Phase::kTeach, test_camera());
  StereoRenderer renderer(w, Phase::kTeach, test_camera(), noisy);
  cv::Mat l1, r1, l2, r2;
  clean.render(Pose2{}, 0.0, l1, r1);
  renderer.render(Pose2{}, 0.0, l2, r2);
  cv::Mat d;
  cv::subtract(l2, l1, d, cv::noArray(), CV_64F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(d, mean, stddev);
  EXPECT_NEAR(mean[0], 0.0, 0.1);
  EXPECT_NEAR(stddev[0], 4.0, 0.3);
}

TEST(StereoRenderer, SameSeedGivesIdenticalImagesAndReusesTheBuffers) {
  World w = wall_world(3.0, Texture::kPosters);
  RenderOptions noisy;
  noisy.noise_sigma = 2.0;
  noisy.noise_seed = 9;
  StereoRenderer a(w, Phase::kTeach, test_camera(), noisy);
  StereoRenderer b(w, Phase::kTeach, test_camera(), noisy);
  cv::Mat la, ra, lb, rb;
  a.render(Pose2{0.1, 0.2, 0.05}, 0.1, la, ra);
  b.render(Pose2{0.1, 0.2, 0.05}, 0.1, lb, rb);
  EXPECT_EQ(cv::norm(la, lb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ra, rb, cv::NORM_INF), 0.0);
  const uint8_t* data = la.data;
  a.render(Pose2{0.1, 0.2, 0.05}, 0.1, la, ra);
  EXPECT_EQ(la.data, data);  // rendered into the caller's buffer, no reallocation
  EXPECT_GT(cv::norm(la, lb, cv::NORM_L1), 0.0);  // the noise moved on to the next frame
}

TEST(StereoRenderer, MovedBoxesAppearInTheRepeatPhase) {
  const World w = parse_world(
      "[[wall]]\nfrom = [6.0, 10.0]\nto = [6.0, -10.0]\n[[box]]\ncenter = [3.0, 2.0]\n"
      "size = [0.5, 0.5]\n[robot]\nstart = [0.0, 0.0, 0.0]\n[[repeat.move]]\nbox = 0\n"
      "offset = [0.0, -2.0]\n",
      "move.toml");
  StereoRenderer renderer(w, Phase::kTeach, test_camera());
  cv::Mat left, right;
  StereoTruth truth;
  renderer.render(Pose2{}, 0.0, left, right, &truth);
  EXPECT_NEAR(truth.left[320].depth_m, 6.0, 1e-9);
  renderer.set_phase(Phase::kRepeat);
  renderer.render(Pose2{}, 0.0, left, right, &truth);
  EXPECT_NEAR(truth.left[320].depth_m, 2.75, 1e-9);
  EXPECT_EQ(truth.left[320].surface, 4);  // box 0, face 3 (the one facing -x)
}

}  // namespace
}  // namespace scooter::sim

namespace scooter::sim {
namespace {

TEST(StereoRenderer, YawErrorOfTheRightCameraBiasesDisparityByFocalTimesAngle) {
  const CameraModel cam = test_camera();
  RenderOptions skewed;
  skewed.right_yaw_rad = 0.5 * 3.14159265358979 / 180.0;
  StereoRenderer renderer(wall_world(3.0), Phase::kTeach, cam, skewed);
  cv::Mat left, right;
  renderer.render(Pose2{}, 0.0, left, right);
  // Turning the right camera left moves the scene right in its image: disparity drops by
  // about f * tan(angle) near the image centre.
  const double ideal = cam.focal_px * cam.baseline_m / 3.0;
  const double expected = ideal - cam.focal_px * std::tan(skewed.right_yaw_rad);
  EXPECT_NEAR(match_disparity(left, right, 320, 240, 60), expected, 0.5);
  EXPECT_GT(ideal - match_disparity(left, right, 320, 240, 60), 2.5);
}

TEST(StereoRenderer, RejectsAnInvalidCameraModel) {
  CameraModel cam = test_camera();
  cam.baseline_m = 0.0;
  try {
    StereoRenderer renderer(wall_world(3.0), Phase::kTeach, cam);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("baseline_m"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::sim

#include <opencv2/calib3d.hpp>

namespace scooter::sim {
namespace {

TEST(StereoRenderer, DenseStereoOnTheLabAgreesWithTheTrueDepth) {
  // An independent matcher (OpenCV's StereoBM) on a rendered view of the lab, with
  // occlusions, boxes and box tops: where it finds a disparity on the nearest surface of
  // a column, that disparity is f B / Z of the renderer's ground truth.
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  const World w = load_world(std::string(dir != nullptr ? dir : ".") + "/sim/worlds/lab.toml");
  const CameraModel cam;
  StereoRenderer renderer(w, Phase::kTeach, cam);
  cv::Mat left, right, disparity;
  StereoTruth truth;
  renderer.render(Pose2{2.5, 1.8, 0.3}, 0.4, left, right, &truth);
  auto bm = cv::StereoBM::create(64, 11);
  bm->compute(left, right, disparity);

  std::vector<double> errors;
  for (int u = 80; u < cam.width - 20; u += 3) {
    const ColumnTruth& t = truth.left[static_cast<size_t>(u)];
    if (t.surface < 0) continue;
    const Surface& s = renderer.surfaces()[static_cast<size_t>(t.surface)];
    // Rows of the column where the nearest surface is seen (away from its edges).
    const double top = cam.cy_px - (s.height_m - cam.camera_height_m) * cam.focal_px / t.depth_m;
    const double bottom = cam.cy_px + cam.camera_height_m * cam.focal_px / t.depth_m;
    const double expected = cam.focal_px * cam.baseline_m / t.depth_m;
    for (int v = std::max(20, static_cast<int>(top) + 8);
         v < std::min(cam.height - 20, static_cast<int>(bottom) - 8); v += 3) {
      const int16_t d = disparity.at<int16_t>(v, u);
      if (d <= 0) continue;  // no match (untextured, occluded)
      errors.push_back(std::abs(d / 16.0 - expected));
    }
  }
  ASSERT_GT(errors.size(), 500u);
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.3);
  EXPECT_LT(errors[errors.size() * 8 / 10], 0.5);
}

}  // namespace
}  // namespace scooter::sim
