// DenseDisparity, our block-matching SAD: the true disparity of shifted textures and of a rendered
// room, agreement with cv::StereoBM, invalid pixels where there is no texture, and named refusals
// of bad parameters (no allocation in compute(): dense_disparity_alloc_test.cpp).
#include "estimation/dense_disparity.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

// A textured image whose rows are shifted by a disparity growing with the row (like a floor),
// fractional, 6.3 .. 29.3 px; columns [200, 260) of rows [80, 150) in the left image are plain.
struct ShiftedPair {
  cv::Mat left, right;
  static double truth(int y) { return 6.3 + 23.0 * y / 240.0; }
  static bool plain(double x, int y) { return x >= 200.0 && x < 260.0 && y >= 80 && y < 150; }
};

double texture(double x, int y) {
  if (ShiftedPair::plain(x, y)) return 128.0;
  return 40.0 + 175.0 * (0.6 * testing::value_noise(x, y, 3.0, 7) +
                         0.4 * testing::value_noise(x, y, 1.5, 8));
}

ShiftedPair shifted_pair() {
  ShiftedPair p;
  p.left.create(240, 320, CV_8UC1);
  p.right.create(240, 320, CV_8UC1);
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      // Box-average the texture over the pixel so that a fractional shift is a true resampling.
      double l = 0.0, r = 0.0;
      for (int s = 0; s < 4; ++s) {
        const double u = x + (s + 0.5) / 4.0;
        l += texture(u, y);
        r += texture(u + ShiftedPair::truth(y), y);
      }
      p.left.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(l / 4.0);
      p.right.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(r / 4.0);
    }
  }
  return p;
}

TEST(DenseDisparity, FindsTheTrueShiftWithinOnePixelOnTexture) {
  const ShiftedPair pair = shifted_pair();
  DenseDisparity dense(DenseDisparityParams{48, 11, 10, 10}, 320, 240);
  const cv::Mat& d = dense.compute(pair.left, pair.right);
  ASSERT_EQ(d.type(), CV_16SC1);
  int textured = 0, valid = 0, close = 0, subpixel = 0;
  for (int y = 10; y < 230; ++y) {
    for (int x = 60; x < 310; ++x) {
      if (x >= 190 && x < 270 && y >= 70 && y < 160) continue;  // near the plain patch
      ++textured;
      const int v = d.at<int16_t>(y, x);
      if (v <= 0) continue;
      ++valid;
      const double err = std::abs(v / 16.0 - ShiftedPair::truth(y));
      close += err <= 1.0 ? 1 : 0;
      subpixel += err <= 0.35 ? 1 : 0;
    }
  }
  EXPECT_GT(valid, textured * 80 / 100) << valid << " of " << textured;
  EXPECT_GE(close, valid * 95 / 100) << close << " of " << valid;
  EXPECT_GE(subpixel, valid * 70 / 100) << subpixel << " of " << valid << " within 0.35 px";
}

TEST(DenseDisparity, PlainRegionsAreInvalid) {
  const ShiftedPair pair = shifted_pair();
  DenseDisparity dense(DenseDisparityParams{48, 11, 10, 10}, 320, 240);
  const cv::Mat& d = dense.compute(pair.left, pair.right);
  int inside = 0, invalid = 0;
  for (int y = 80 + 7; y < 150 - 7; ++y) {
    for (int x = 200 + 7; x < 260 - 7; ++x) {
      ++inside;
      invalid += d.at<int16_t>(y, x) <= 0 ? 1 : 0;
    }
  }
  EXPECT_EQ(invalid, inside);
  // The left border, where not every disparity is inside the right image, too.
  for (int y = 0; y < 240; y += 17) EXPECT_LE(d.at<int16_t>(y, 40), 0) << "row " << y;
  // Without the texture threshold, the prefiltered SAD is 0 at every disparity there: not unique.
  DenseDisparity no_texture(DenseDisparityParams{48, 11, 10, 0}, 320, 240);
  EXPECT_LE(no_texture.compute(pair.left, pair.right).at<int16_t>(115, 230), 0);
}

testing::RenderedPair room(CameraModel& cam, double& camera_height) {
  cam.width = 320;
  cam.height = 240;
  cam.focal_px = 250;
  cam.cx_px = 159.5;
  cam.cy_px = 119.5;
  cam.baseline_m = 0.24;
  camera_height = 1.0;
  testing::Scene scene;
  scene.planes.push_back(testing::vertical_wall(-9, 4.0, 9, 4.0, camera_height, 3.0, 5));
  scene.planes.push_back(testing::vertical_wall(-0.6, 2.0, 0.6, 2.0, camera_height, 1.6, 9));
  scene.planes.push_back(testing::floor_plane(camera_height, 11));
  return testing::render(scene, cam);
}

TEST(DenseDisparity, RenderedRoomWithinOnePixelOfTruthAndOfStereoBm) {
  CameraModel cam;
  double camera_height = 0.0;
  const testing::RenderedPair pair = room(cam, camera_height);
  DenseDisparity dense({}, 320, 240);
  const cv::Mat& d = dense.compute(pair.left, pair.right);
  const cv::Ptr<cv::StereoBM> bm = cv::StereoBM::create(64, 15);
  bm->setUniquenessRatio(10);
  bm->setTextureThreshold(10);
  cv::Mat peer;
  bm->compute(pair.left, pair.right, peer);

  // Truth from the right camera's depth map: disparity f b / Z at the left pixel x = xr + d.
  cv::Mat truth(240, 320, CV_64FC1, cv::Scalar(0.0));
  for (int y = 0; y < 240; ++y) {
    for (int xr = 0; xr < 320; ++xr) {
      const double z = pair.depth_right.at<double>(y, xr);
      if (z <= 0.0) continue;
      const double disp = cam.focal_px * cam.baseline_m / z;
      const int xl = static_cast<int>(std::lround(xr + disp));
      if (xl < 320) truth.at<double>(y, xl) = disp;
    }
  }
  int valid = 0, close = 0, both = 0, agree = 0;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      const int v = d.at<int16_t>(y, x), w = peer.at<int16_t>(y, x);
      const double t = truth.at<double>(y, x);
      if (v <= 0 || t <= 0.0) continue;
      // Skip pixels whose 15x15 window crosses a depth edge: block matching fattens them.
      bool edge = false;
      for (int dx = -8; dx <= 8 && !edge; dx += 2) {
        const int xx = std::clamp(x + dx, 0, 319);
        edge = std::abs(truth.at<double>(y, xx) - t) > 1.5;
      }
      if (edge) continue;
      ++valid;
      close += std::abs(v / 16.0 - t) <= 1.0 ? 1 : 0;
      if (w > 0) {
        ++both;
        agree += std::abs(v - w) <= 16 ? 1 : 0;
      }
    }
  }
  EXPECT_GT(valid, 15000);
  EXPECT_GE(close, valid * 95 / 100) << close << " of " << valid;
  EXPECT_GT(both, valid * 70 / 100);
  EXPECT_GE(agree, both * 95 / 100) << agree << " of " << both;
}

TEST(DenseDisparity, LeftRightCheckRemovesOcclusionsOnly) {
  CameraModel cam;
  double camera_height = 0.0;
  const testing::RenderedPair pair = room(cam, camera_height);
  DenseDisparity plain({}, 320, 240);
  DenseDisparityParams checked_params;
  checked_params.left_right_max_diff = 1;
  DenseDisparity checked(checked_params, 320, 240);
  const cv::Mat& a = plain.compute(pair.left, pair.right);
  const cv::Mat& b = checked.compute(pair.left, pair.right);
  int kept = 0, removed = 0, changed = 0, removed_beside_box = 0;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      const int va = a.at<int16_t>(y, x), vb = b.at<int16_t>(y, x);
      if (vb > 0) {
        ++kept;
        changed += vb != va ? 1 : 0;
      } else if (va > 0) {
        ++removed;
        // The near box (2 m, 30 px) hides a strip of the wall (4 m, 15 px) from the right camera
        // just left of its left edge, at x around 160 - 0.6 / 2 x 250 = 85.
        removed_beside_box += x >= 60 && x < 110 ? 1 : 0;
      }
    }
  }
  EXPECT_EQ(changed, 0);  // the check only removes pixels
  EXPECT_GT(kept, 20000);
  EXPECT_GT(removed, 50);
  EXPECT_GT(removed_beside_box, removed / 4) << removed_beside_box << " of " << removed;
}

TEST(DenseDisparity, LargeBlocksUseWideSumsAndStillMatch) {
  const ShiftedPair pair = shifted_pair();
  DenseDisparity dense(DenseDisparityParams{32, 35, 10, 10}, 320, 240);  // 62 x 35^2 > 65535
  const cv::Mat& d = dense.compute(pair.left, pair.right);
  int valid = 0, close = 0;
  for (int y = 20; y < 220; ++y) {
    for (int x = 60; x < 300; ++x) {
      if (x >= 170 && x < 290 && y >= 50 && y < 180) continue;
      const int v = d.at<int16_t>(y, x);
      if (v <= 0 || ShiftedPair::truth(y) > 30.0) continue;
      ++valid;
      close += std::abs(v / 16.0 - ShiftedPair::truth(y)) <= 1.0 ? 1 : 0;
    }
  }
  EXPECT_GT(valid, 10000);
  EXPECT_GE(close, valid * 95 / 100) << close << " of " << valid;
}

// Regions of interest give the whole image's disparities inside them and invalid pixels
// everywhere else: on the rendered room and the shifted texture, with and without the
// left-right check, 16- and 32-bit window sums, AVX2 and portable kernels, regions at the
// image's borders, overlapping, one pixel wide, and added with extend().
struct RoiCase {
  const char* name;
  DenseDisparityParams params;
  bool room;
};

int differences_in_and_out(const cv::Mat& full, const cv::Mat& roi,
                           const std::vector<DisparityRoi>& rois, int& inside, int& valid_inside,
                           int& valid_outside) {
  int differ = 0;
  inside = valid_inside = valid_outside = 0;
  for (int y = 0; y < full.rows; ++y) {
    for (int x = 0; x < full.cols; ++x) {
      bool in = false;
      for (const DisparityRoi& q : rois)
        in = in || (x >= q.x0 && x <= q.x1 && y >= q.y0 && y <= q.y1);
      const int16_t a = full.at<int16_t>(y, x), b = roi.at<int16_t>(y, x);
      if (in) {
        ++inside;
        valid_inside += a > 0 ? 1 : 0;
        differ += a != b ? 1 : 0;
      } else {
        valid_outside += b > 0 ? 1 : 0;
        differ += b != DenseDisparity::kInvalid ? 1 : 0;
      }
    }
  }
  return differ;
}

TEST(DenseDisparity, RegionsOfInterestEqualTheWholeImageInsideAndAreInvalidOutside) {
  CameraModel cam;
  double camera_height = 0.0;
  const testing::RenderedPair room_pair = room(cam, camera_height);
  const ShiftedPair shifted = shifted_pair();
  DenseDisparityParams checked;
  checked.left_right_max_diff = 1;
  const RoiCase cases[] = {
      {"room, defaults", {}, true},
      {"room, left-right check", checked, true},
      {"shifted, 48 x 11", DenseDisparityParams{48, 11, 10, 10}, false},
      {"shifted, 32 x 35 (32-bit sums)", DenseDisparityParams{32, 35, 10, 10}, false},
  };
  const std::vector<DisparityRoi> rois = {
      {100, 30, 180, 120},   // inside
      {0, 0, 70, 40},        // the top-left corner: partly outside the computable area
      {250, 200, 319, 239},  // the bottom-right corner
      {150, 100, 220, 160},  // overlaps the first
      {200, 10, 200, 230},   // one column
      {90, 170, 300, 170},   // one row
  };
  // A lattice: every third row and column of a region from (61, 3); partly uncomputable.
  const DisparityRoi grid{61, 3, 250, 200, 3};
  for (const RoiCase& c : cases) {
    const cv::Mat& left = c.room ? room_pair.left : shifted.left;
    const cv::Mat& right = c.room ? room_pair.right : shifted.right;
    for (const bool avx2 : {true, false}) {
      SCOPED_TRACE(std::string(c.name) + (avx2 ? ", AVX2" : ", portable"));
      DenseDisparity dense(c.params, 320, 240);
      dense.set_avx2(avx2);
      if (!avx2) {
        EXPECT_FALSE(dense.avx2());
      }
      const cv::Mat full = dense.compute(left, right).clone();
      const cv::Mat roi = dense.compute(left, right, rois).clone();
      int inside = 0, valid_inside = 0, valid_outside = 0;
      EXPECT_EQ(differences_in_and_out(full, roi, rois, inside, valid_inside, valid_outside), 0);
      EXPECT_GT(valid_inside, inside / 3) << "the regions hold real disparities";
      EXPECT_EQ(valid_outside, 0);
      EXPECT_LT(dense.pixels_matched(), 320L * 240 / 2) << "only the regions were matched";
      // The same regions one at a time: compute the first, extend by the others.
      dense.compute(left, right, std::span(rois).first(1));
      dense.extend(left, right, std::span(rois).subspan(1));
      EXPECT_EQ(cv::countNonZero(dense.disparity() != roi), 0);
      // The lattice: the whole image's values on it, invalid between.
      const cv::Mat& sparse = dense.compute(left, right, std::span(&grid, 1));
      int on = 0, on_valid = 0, off = 0, differ = 0;
      for (int y = 0; y < 240; ++y) {
        for (int x = 0; x < 320; ++x) {
          const bool in = x >= grid.x0 && x <= grid.x1 && y >= grid.y0 && y <= grid.y1 &&
                          (x - grid.x0) % 3 == 0 && (y - grid.y0) % 3 == 0;
          const int16_t a = full.at<int16_t>(y, x), b = sparse.at<int16_t>(y, x);
          if (in) {
            ++on;
            on_valid += a > 0 ? 1 : 0;
            differ += a != b ? 1 : 0;
          } else {
            off += b != DenseDisparity::kInvalid ? 1 : 0;
          }
        }
      }
      EXPECT_EQ(differ, 0);
      EXPECT_EQ(off, 0);
      EXPECT_GT(on_valid, on / 3);
      EXPECT_LE(dense.pixels_matched(), on);
    }
  }
  // The whole image as one region is compute() of the whole image, and the kernels agree.
  DenseDisparity a({}, 320, 240), b({}, 320, 240);
  b.set_avx2(false);
  const cv::Mat whole = a.compute(room_pair.left, room_pair.right).clone();
  const DisparityRoi all{0, 0, 319, 239};
  EXPECT_EQ(
      cv::countNonZero(a.compute(room_pair.left, room_pair.right, std::span(&all, 1)) != whole), 0);
  EXPECT_EQ(cv::countNonZero(b.compute(room_pair.left, room_pair.right) != whole), 0);
  // No regions: everything invalid.
  const cv::Mat& none = a.compute(room_pair.left, room_pair.right, {});
  EXPECT_EQ(cv::countNonZero(none != DenseDisparity::kInvalid), 0);
}

TEST(DenseDisparity, RegionsOutsideTheImageAreRefusedByName) {
  const ShiftedPair pair = shifted_pair();
  DenseDisparity dense({}, 320, 240);
  const std::vector<DisparityRoi> bad = {{10, 10, 20, 20}, {300, 5, 320, 30}};
  try {
    dense.compute(pair.left, pair.right, bad);
    FAIL() << "accepted a region past the right border";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("region 1 = columns 300..320, rows 5..30"), std::string::npos) << m;
    EXPECT_NE(m.find("columns 0..319, rows 0..239"), std::string::npos) << m;
  }
  const std::vector<DisparityRoi> negative = {{-1, 0, 5, 5}};
  EXPECT_THROW(dense.extend(pair.left, pair.right, negative), std::invalid_argument);
  const std::vector<DisparityRoi> no_step = {{10, 10, 20, 20, 0}};
  try {
    dense.compute(pair.left, pair.right, no_step);
    FAIL() << "accepted step 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("region 0 has step = 0: expected 1..64"),
              std::string::npos)
        << e.what();
  }
  const std::vector<DisparityRoi> empty = {{50, 50, 40, 60}};  // x1 < x0: nothing, accepted
  EXPECT_NO_THROW(dense.compute(pair.left, pair.right, empty));
  EXPECT_EQ(dense.pixels_matched(), 0);
}

std::string refusal(const DenseDisparityParams& p, int width, int height) {
  try {
    DenseDisparity(p, width, height);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "accepted";
}

TEST(DenseDisparity, BadParametersAreRefusedByName) {
  DenseDisparityParams p;
  p.num_disparities = 40;
  EXPECT_NE(refusal(p, 320, 240).find("num_disparities = 40"), std::string::npos);
  p = {};
  p.block_size = 8;
  EXPECT_NE(refusal(p, 320, 240).find("block_size = 8"), std::string::npos);
  p = {};
  p.num_disparities = 96;
  p.block_size = 31;
  EXPECT_NE(refusal(p, 120, 100).find("num_disparities + block_size = 127"), std::string::npos);
  p = {};
  p.uniqueness_ratio = -1;
  EXPECT_NE(refusal(p, 320, 240).find("uniqueness_ratio = -1"), std::string::npos);
  p = {};
  p.texture_threshold = -3;
  EXPECT_NE(refusal(p, 320, 240).find("texture_threshold = -3"), std::string::npos);
  EXPECT_EQ(refusal({}, 320, 240), "accepted");

  DenseDisparity dense({}, 320, 240);
  const cv::Mat small(120, 160, CV_8UC1, cv::Scalar(0));
  try {
    dense.compute(small, small);
    FAIL() << "accepted 160x120 images for 320x240";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::estimation
