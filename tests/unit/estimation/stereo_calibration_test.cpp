// Calibration files and rectification: a file written and read back, each kind of bad
// matrix refused with the file and key named, a distorted and rotated pair rectified back
// to the model it came from, and the StereoBM wrapper's parameter checks and output.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "estimation/dense_disparity.hpp"
#include "estimation/rectification.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation {
namespace {

StereoCalibration ideal(double focal, double baseline, cv::Size size) {
  StereoCalibration c;
  c.M1 = (cv::Mat_<double>(3, 3) << focal, 0, (size.width - 1) / 2.0, 0, focal,
          (size.height - 1) / 2.0, 0, 0, 1);
  c.M2 = c.M1.clone();
  c.D1 = cv::Mat::zeros(1, 5, CV_64F);
  c.D2 = cv::Mat::zeros(1, 5, CV_64F);
  c.R = cv::Mat::eye(3, 3, CV_64F);
  c.T = (cv::Mat_<double>(3, 1) << -baseline, 0, 0);
  c.image_size = size;
  return c;
}

std::string temp_file(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("scooter_stereo_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
           "_" + name))
      .string();
}

std::string load_error(const std::string& path) {
  try {
    load_stereo_calibration(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(StereoCalibration, WrittenFileReadsBackIdentically) {
  const StereoCalibration c = ideal(500, 0.12, {640, 480});
  for (const char* ext : {".yml", ".xml"}) {
    const std::string path = temp_file(std::string("calib") + ext);
    save_stereo_calibration(path, c);
    const StereoCalibration back = load_stereo_calibration(path);
    EXPECT_EQ(cv::norm(back.M1, c.M1, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(back.T, c.T, cv::NORM_INF), 0.0);
    EXPECT_EQ(back.image_size, c.image_size);
    std::filesystem::remove(path);
  }
}

TEST(StereoCalibration, BadFilesAreRefusedNamingFileKeyAndProblem) {
  const StereoCalibration good = ideal(500, 0.12, {640, 480});
  struct Case {
    const char* name;
    void (*spoil)(StereoCalibration&);
    const char* words;
  };
  const Case cases[] = {
      {"nan", [](StereoCalibration& c) { c.M2.at<double>(0, 2) = std::nan(""); },
       "M2 has a non-finite"},
      {"singular_r", [](StereoCalibration& c) { c.R = cv::Mat::zeros(3, 3, CV_64F); },
       "R is singular"},
      {"not_rotation", [](StereoCalibration& c) { c.R.at<double>(0, 1) = 0.5; },
       "R is not a rotation"},
      {"zero_focal", [](StereoCalibration& c) { c.M1.at<double>(0, 0) = 0; },
       "M1 has focal lengths"},
      {"shape", [](StereoCalibration& c) { c.M1 = cv::Mat::eye(2, 2, CV_64F); },
       "M1 is 2x2, expected 3x3"},
      {"swapped", [](StereoCalibration& c) { c.T.at<double>(0) = 0.12; },
       "camera 2 is left of camera 1"},
      {"distortion", [](StereoCalibration& c) { c.D1 = cv::Mat::zeros(1, 3, CV_64F); },
       "D1 is 1x3"},
  };
  for (const Case& k : cases) {
    StereoCalibration bad = good;
    bad.M1 = good.M1.clone();
    bad.M2 = good.M2.clone();
    bad.R = good.R.clone();
    bad.T = good.T.clone();
    k.spoil(bad);
    const std::string path = temp_file(std::string(k.name) + ".yml");
    {
      cv::FileStorage fs(path, cv::FileStorage::WRITE);
      fs << "M1" << bad.M1 << "D1" << bad.D1 << "M2" << bad.M2 << "D2" << bad.D2 << "R" << bad.R
         << "T" << bad.T;
    }
    const std::string message = load_error(path);
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(k.words), std::string::npos) << k.name << ": " << message;
    std::filesystem::remove(path);
  }
}

TEST(StereoCalibration, MissingKeysAndUnreadableFilesAreNamed) {
  const std::string path = temp_file("missing.yml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "M1" << cv::Mat::eye(3, 3, CV_64F);
  }
  EXPECT_NE(load_error(path).find("D1 is missing"), std::string::npos) << load_error(path);
  std::filesystem::remove(path);
  const std::string nowhere = temp_file("does_not_exist.yml");
  EXPECT_NE(load_error(nowhere).find("cannot be opened"), std::string::npos) << load_error(nowhere);
  const std::string garbage = temp_file("garbage.yml");
  std::ofstream(garbage) << "%YAML:1.0\nM1: [1, 2\n";
  EXPECT_FALSE(load_error(garbage).empty());
  std::filesystem::remove(garbage);
}

TEST(Rectifier, IdealCalibrationGivesTheSameModelAndImages) {
  const cv::Size size(320, 240);
  const Rectifier rect(ideal(250, 0.24, size), size);
  EXPECT_NEAR(rect.camera().focal_px, 250.0, 1e-6);
  EXPECT_NEAR(rect.camera().baseline_m, 0.24, 1e-9);
  EXPECT_NEAR(rect.camera().cx_px, 159.5, 1e-6);
  cv::Mat img(size, CV_8UC1);
  cv::randu(img, 0, 256);
  cv::Mat l, r;
  rect.apply(img, img, l, r);
  cv::Mat diff;
  cv::absdiff(l(cv::Rect(2, 2, 316, 236)), img(cv::Rect(2, 2, 316, 236)), diff);
  EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
}

TEST(Rectifier, DistortedRotatedPairIsRectifiedSoStereoFindsTheTrueDepth) {
  // Render an ideal rectified pair, then warp each image into a "raw" camera with
  // distortion and a small rotation; rectification must undo it.
  StereoParams p;
  p.camera.width = 320;
  p.camera.height = 240;
  p.camera.focal_px = 250;
  p.camera.cx_px = 159.5;
  p.camera.cy_px = 119.5;
  p.camera.baseline_m = 0.24;
  testing::Scene scene;
  scene.planes.push_back(testing::vertical_wall(-9, 2.5, 9, 2.5, p.camera_height_m, 3.0, 5));
  scene.planes[0].contrast = 0.5;
  const testing::RenderedPair pair = testing::render(scene, p.camera);

  StereoCalibration raw = ideal(250, 0.24, {320, 240});
  raw.D1 = (cv::Mat_<double>(1, 5) << -0.08, 0.01, 0, 0, 0);
  raw.D2 = (cv::Mat_<double>(1, 5) << -0.06, 0.01, 0, 0, 0);
  const cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.0, 0.01, 0.0);  // 0.57 deg yaw of camera 2
  cv::Rodrigues(rvec, raw.R);
  raw.T = raw.R * (cv::Mat_<double>(3, 1) << -0.24, 0, 0);
  // Raw image of camera i: for each raw pixel, where it falls in the ideal image.
  auto to_raw = [&](const cv::Mat& ideal_img, const cv::Mat& m, const cv::Mat& d,
                    const cv::Mat& rot) {
    cv::Mat map_x(240, 320, CV_32F), map_y(240, 320, CV_32F);
    std::vector<cv::Point2f> raw_px, ideal_px;
    for (int y = 0; y < 240; ++y) {
      for (int x = 0; x < 320; ++x)
        raw_px.emplace_back(static_cast<float>(x), static_cast<float>(y));
    }
    cv::undistortPoints(raw_px, ideal_px, m, d, rot, m);
    for (int y = 0; y < 240; ++y) {
      for (int x = 0; x < 320; ++x) {
        map_x.at<float>(y, x) = ideal_px[static_cast<size_t>(y * 320 + x)].x;
        map_y.at<float>(y, x) = ideal_px[static_cast<size_t>(y * 320 + x)].y;
      }
    }
    cv::Mat out;
    cv::remap(ideal_img, out, map_x, map_y, cv::INTER_LINEAR);
    return out;
  };
  // Camera 1 is the rectified frame itself; camera 2 is rotated by R relative to it.
  const cv::Mat left_raw = to_raw(pair.left, raw.M1, raw.D1, cv::Mat::eye(3, 3, CV_64F));
  const cv::Mat right_raw = to_raw(pair.right, raw.M2, raw.D2, raw.R.t());

  StereoPipeline rectified(p, raw);
  StereoPipeline unrectified(p);
  StereoObservation a, b;
  rectified.prepare(a);
  unrectified.prepare(b);
  ASSERT_EQ(rectified.process(left_raw, right_raw, 0.0, 0, a), StereoStatus::kOk);
  ASSERT_EQ(unrectified.process(left_raw, right_raw, 0.0, 0, b), StereoStatus::kOk);
  auto good_points = [](const StereoObservation& obs) {
    int n = 0;
    for (const ObjectPoint& o : obs.points) n += std::abs(o.position.x() - 2.5) < 0.1 ? 1 : 0;
    return n;
  };
  EXPECT_GT(good_points(a), 200);
  EXPECT_GT(good_points(a), 2 * good_points(b));  // without rectification it falls apart
}

TEST(Rectifier, CalibrationForAnotherImageSizeIsRefused) {
  try {
    Rectifier(ideal(500, 0.12, {640, 480}), cv::Size(320, 240));
    FAIL() << "accepted a 640x480 calibration for 320x240 images";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("640x480"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
  }
}

TEST(DenseDisparity, StereoBmFindsTheWallInOpenCvsFixedPoint) {
  StereoParams p;
  p.camera.width = 320;
  p.camera.height = 240;
  p.camera.focal_px = 250;
  p.camera.cx_px = 159.5;
  p.camera.cy_px = 119.5;
  p.camera.baseline_m = 0.24;
  testing::Scene scene;
  scene.planes.push_back(testing::vertical_wall(-9, 3.0, 9, 3.0, p.camera_height_m, 3.0, 5));
  const testing::RenderedPair pair = testing::render(scene, p.camera);
  DenseDisparity dense({}, 320, 240);
  const cv::Mat& d = dense.compute(pair.left, pair.right);
  ASSERT_EQ(d.type(), CV_16SC1);
  const double truth = 250 * 0.24 / 3.0 * 16;  // 20 px
  int valid = 0, close = 0;
  for (int y = 20; y < 200; ++y) {
    for (int x = 80; x < 300; ++x) {
      const int v = d.at<int16_t>(y, x);
      if (v <= 0) continue;
      ++valid;
      close += std::abs(v - truth) <= 16 ? 1 : 0;
    }
  }
  EXPECT_GT(valid, 20000);
  EXPECT_GE(close, valid * 95 / 100);
}

TEST(DenseDisparity, BadParametersAreNamed) {
  DenseDisparityParams bad;
  bad.num_disparities = 40;
  try {
    DenseDisparity(bad, 320, 240);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("num_disparities = 40"), std::string::npos) << e.what();
  }
  bad = {};
  bad.block_size = 8;
  EXPECT_THROW(DenseDisparity(bad, 320, 240), std::invalid_argument);
}

}  // namespace
}  // namespace scooter::estimation
