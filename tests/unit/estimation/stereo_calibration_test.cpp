// Calibration files and rectification: a file written and read back, each kind of bad
// matrix refused with the file and key named, a distorted and rotated pair rectified back
// to the model it came from, and the StereoBM wrapper's parameter checks and output.
// Chessboard calibration: a known rig recovered from rendered board pairs, pairs without
// the board named and skipped, and every refusal with its message.
#include "estimation/stereo_calibration.hpp"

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
#include "tests/unit/estimation/chessboard_scene.hpp"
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

TEST(DenseDisparity, FindsTheWallInOpenCvsFixedPoint) {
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

// --- Chessboard calibration (scooter-calibrate's library part) ---

class ChessboardCalibration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_ = new testing::ChessboardRig;
    poses_ = new std::vector<testing::BoardPose>(testing::twelve_poses(*rig_));
    pairs_ = new std::vector<ChessboardPair>;
    for (size_t i = 0; i < poses_->size(); ++i) {
      const uint32_t seed = static_cast<uint32_t>(2 * i + 1);
      pairs_->push_back({"pose" + std::to_string(i),
                         testing::render_view(*rig_, 1, (*poses_)[i], seed),
                         testing::render_view(*rig_, 2, (*poses_)[i], seed + 1)});
    }
  }
  static void TearDownTestSuite() {
    delete pairs_;
    delete poses_;
    delete rig_;
  }
  static ChessboardCalibrationOptions options() {
    ChessboardCalibrationOptions o;
    o.square_m = rig_->square_m;
    return o;
  }
  static testing::ChessboardRig* rig_;
  static std::vector<testing::BoardPose>* poses_;
  static std::vector<ChessboardPair>* pairs_;
};
testing::ChessboardRig* ChessboardCalibration::rig_ = nullptr;
std::vector<testing::BoardPose>* ChessboardCalibration::poses_ = nullptr;
std::vector<ChessboardPair>* ChessboardCalibration::pairs_ = nullptr;

double rotation_angle_deg(const cv::Mat& a, const cv::Matx33d& b) {
  cv::Mat rel = a * cv::Mat(b).t(), r_vec;
  cv::Rodrigues(rel, r_vec);
  return cv::norm(r_vec) * 180.0 / 3.14159265358979323846;
}

TEST_F(ChessboardCalibration, DetectorFindsTheRenderedCornersToSubPixelAccuracy) {
  for (const size_t i : {size_t{0}, size_t{7}}) {
    for (const int camera : {1, 2}) {
      const cv::Mat& image = camera == 1 ? (*pairs_)[i].left : (*pairs_)[i].right;
      std::vector<cv::Point2f> corners;
      ASSERT_TRUE(find_chessboard_corners(image, rig_->board, corners)) << i << " " << camera;
      const std::vector<cv::Point2f> truth = testing::true_corners(*rig_, camera, (*poses_)[i]);
      ASSERT_EQ(corners.size(), truth.size());
      double sum = 0.0, worst = 0.0;
      for (size_t k = 0; k < corners.size(); ++k) {
        const double e = cv::norm(corners[k] - truth[k]);
        sum += e;
        worst = std::max(worst, e);
      }
      EXPECT_LT(sum / static_cast<double>(corners.size()), 0.15)
          << "pose " << i << " camera " << camera;
      EXPECT_LT(worst, 0.5) << "pose " << i << " camera " << camera;
    }
  }
}

TEST_F(ChessboardCalibration, RecoversTheRigAndWritesAFileTheDaemonReads) {
  const ChessboardCalibrationResult r =
      calibrate_stereo_from_chessboards(*pairs_, rig_->board, options());
  EXPECT_EQ(r.used.size(), 12u);
  EXPECT_TRUE(r.skipped.empty());
  EXPECT_LT(r.left_rms_px, 0.5);
  EXPECT_LT(r.right_rms_px, 0.5);
  EXPECT_LT(r.stereo_rms_px, 0.5);
  const StereoCalibration& c = r.calibration;
  EXPECT_EQ(c.image_size, rig_->image_size);
  for (const int i : {0, 1}) {
    EXPECT_NEAR(c.M1.at<double>(i, i), rig_->K1(i, i), 0.01 * rig_->K1(i, i)) << i;
    EXPECT_NEAR(c.M2.at<double>(i, i), rig_->K2(i, i), 0.01 * rig_->K2(i, i)) << i;
    EXPECT_NEAR(c.M1.at<double>(i, 2), rig_->K1(i, 2), 5.0) << i;
    EXPECT_NEAR(c.M2.at<double>(i, 2), rig_->K2(i, 2), 5.0) << i;
  }
  EXPECT_NEAR(c.D1.at<double>(0), rig_->D1(0), 0.02);
  EXPECT_NEAR(c.D2.at<double>(0), rig_->D2(0), 0.02);
  EXPECT_NEAR(cv::norm(c.T), rig_->baseline_m, 0.02 * rig_->baseline_m);
  EXPECT_LT(c.T.at<double>(0), 0.0);
  EXPECT_LT(rotation_angle_deg(c.R, rig_->R()), 0.3);

  // Through the daemon's own reader and into a rectifier.
  const std::string path = temp_file("chessboard_calib.yml");
  save_stereo_calibration(path, c);
  const StereoCalibration back = load_stereo_calibration(path);
  EXPECT_LT(cv::norm(back.M1, c.M1, cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(back.T, c.T, cv::NORM_INF), 1e-12);
  EXPECT_EQ(back.image_size, rig_->image_size);
  const Rectifier rect(back, rig_->image_size);
  EXPECT_NEAR(rect.camera().baseline_m, rig_->baseline_m, 0.02 * rig_->baseline_m);
  std::filesystem::remove(path);
}

// What stereo needs from a calibration: after rectification a point lies on the same row in
// both images, and its disparity gives its depth. Checked on a board pose not used to calibrate.
TEST_F(ChessboardCalibration, RectifiedCornersOfANewPoseShareRowsAndGiveTheTrueDepth) {
  const StereoCalibration c =
      calibrate_stereo_from_chessboards(*pairs_, rig_->board, options()).calibration;
  const testing::BoardPose pose = testing::board_pose(*rig_, {0.05, 0.02, 0.75}, 12, -8, 3);
  const std::vector<cv::Point2f> left = testing::true_corners(*rig_, 1, pose);
  const std::vector<cv::Point2f> right = testing::true_corners(*rig_, 2, pose);
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(c.M1, c.D1, c.M2, c.D2, c.image_size, c.R, c.T, r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, 0.0, c.image_size);
  std::vector<cv::Point2f> left_rect, right_rect;
  cv::undistortPoints(left, left_rect, c.M1, c.D1, r1, p1);
  cv::undistortPoints(right, right_rect, c.M2, c.D2, r2, p2);
  const double focal = p1.at<double>(0, 0), baseline = -p2.at<double>(0, 3) / focal;
  const cv::Matx33d rect1(r1);
  const std::vector<cv::Point3f> board = chessboard_object_points(rig_->board, rig_->square_m);
  double worst_row = 0.0, worst_depth = 0.0;
  for (size_t k = 0; k < board.size(); ++k) {
    worst_row =
        std::max(worst_row, static_cast<double>(std::abs(left_rect[k].y - right_rect[k].y)));
    const cv::Vec3d in_cam1 = pose.rotation * cv::Vec3d(static_cast<double>(board[k].x),
                                                        static_cast<double>(board[k].y), 0.0) +
                              pose.translation;
    const double true_depth = (rect1 * in_cam1)[2];
    const double depth = focal * baseline / static_cast<double>(left_rect[k].x - right_rect[k].x);
    worst_depth = std::max(worst_depth, std::abs(depth - true_depth) / true_depth);
  }
  EXPECT_LT(worst_row, 0.5);
  EXPECT_LT(worst_depth, 0.01);
}

TEST_F(ChessboardCalibration, KeepingEachCamerasIntrinsicsAlsoRecoversTheRig) {
  ChessboardCalibrationOptions o = options();
  o.refine_intrinsics = false;
  const ChessboardCalibrationResult r = calibrate_stereo_from_chessboards(*pairs_, rig_->board, o);
  EXPECT_LT(r.stereo_rms_px, 0.5);
  EXPECT_NEAR(cv::norm(r.calibration.T), rig_->baseline_m, 0.02 * rig_->baseline_m);
  EXPECT_NEAR(r.calibration.M1.at<double>(0, 0), rig_->K1(0, 0), 0.01 * rig_->K1(0, 0));
}

TEST_F(ChessboardCalibration, PairsWithoutTheBoardInBothImagesAreNamedAndSkipped) {
  std::vector<ChessboardPair> pairs(pairs_->begin(), pairs_->end());
  const testing::BoardPose& p = (*poses_)[3];
  pairs.insert(pairs.begin() + 2, {"no_right", testing::render_view(*rig_, 1, p, 100),
                                   testing::render_view(*rig_, 2, p, 101, false)});
  pairs.push_back({"no_left", testing::render_view(*rig_, 1, p, 102, false),
                   testing::render_view(*rig_, 2, p, 103)});
  pairs.push_back({"no_board", testing::render_view(*rig_, 1, p, 104, false),
                   testing::render_view(*rig_, 2, p, 105, false)});
  cv::Mat small;
  cv::resize((*pairs_)[0].left, small, {320, 240});
  pairs.push_back({"small", small, small});
  const ChessboardCalibrationResult r =
      calibrate_stereo_from_chessboards(pairs, rig_->board, options());
  ASSERT_EQ(r.skipped.size(), 4u);
  EXPECT_EQ(r.skipped[0].name, "no_right");
  EXPECT_EQ(r.skipped[0].index, 2u);
  EXPECT_EQ(r.skipped[0].reason, PairSkip::kBoardNotFoundRight);
  EXPECT_EQ(r.skipped[1].name, "no_left");
  EXPECT_EQ(r.skipped[1].reason, PairSkip::kBoardNotFoundLeft);
  EXPECT_EQ(r.skipped[2].name, "no_board");
  EXPECT_EQ(r.skipped[2].reason, PairSkip::kBoardNotFoundBoth);
  EXPECT_EQ(r.skipped[3].name, "small");
  EXPECT_EQ(r.skipped[3].reason, PairSkip::kSizeDiffers);
  EXPECT_NE(r.skipped[3].detail.find("320x240"), std::string::npos) << r.skipped[3].detail;
  EXPECT_NE(r.skipped[3].detail.find("640x480"), std::string::npos) << r.skipped[3].detail;
  EXPECT_STREQ(to_string(PairSkip::kBoardNotFoundRight), "board not found in the right image");
  ASSERT_EQ(r.used.size(), 12u);
  EXPECT_EQ(r.used[2].name, "pose2");
  EXPECT_EQ(r.used[2].index, 3u);
  EXPECT_NEAR(cv::norm(r.calibration.T), rig_->baseline_m, 0.02 * rig_->baseline_m);
}

TEST_F(ChessboardCalibration, TooFewUsablePairsAreRefusedSayingHowManyWereFoundAndNeeded) {
  std::vector<ChessboardPair> pairs(pairs_->begin(), pairs_->begin() + 4);
  pairs.push_back({"blank", cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)),
                   cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))});
  try {
    calibrate_stereo_from_chessboards(pairs, rig_->board, options());
    FAIL() << "calibrated from 4 pairs";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("both images of 4 of 5 pairs, at least 6 are needed"),
              std::string::npos)
        << e.what();
  }
  ChessboardCalibrationOptions o = options();
  o.min_pairs = 4;
  EXPECT_NO_THROW(calibrate_stereo_from_chessboards(pairs, rig_->board, o));
}

TEST_F(ChessboardCalibration, SwappedCamerasAreRefused) {
  std::vector<ChessboardPair> swapped;
  for (const ChessboardPair& p : *pairs_) swapped.push_back({p.name, p.right, p.left});
  try {
    calibrate_stereo_from_chessboards(swapped, rig_->board, options());
    FAIL() << "accepted a swapped pair";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("left and right images swapped"), std::string::npos)
        << e.what();
  }
}

TEST_F(ChessboardCalibration, ColourImagesAreConvertedAndOthersRefusedNamingThePair) {
  ChessboardDetections detections(rig_->board);
  cv::Mat left_bgr, right_bgra;
  cv::cvtColor((*pairs_)[0].left, left_bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor((*pairs_)[0].right, right_bgra, cv::COLOR_GRAY2BGRA);
  EXPECT_FALSE(detections.add({"colour", left_bgr, right_bgra}).has_value());
  EXPECT_EQ(detections.usable(), 1u);
  auto message = [&](const cv::Mat& left, const cv::Mat& right) {
    try {
      detections.add({"bad", left, right});
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  cv::Mat deep;
  (*pairs_)[0].left.convertTo(deep, CV_16UC1);
  EXPECT_EQ(message(cv::Mat(), (*pairs_)[0].right), "pair bad: left image is empty");
  EXPECT_EQ(message((*pairs_)[0].left, deep),
            "pair bad: right image has 16-bit samples, expected 8-bit");
  EXPECT_NE(message(cv::Mat(480, 640, CV_8UC2), (*pairs_)[0].right).find("2 channels"),
            std::string::npos);
}

TEST(ChessboardBoard, BoardStringsAreParsedOrRefusedQuotingTheText) {
  EXPECT_EQ(parse_board_corners("9x6"), cv::Size(9, 6));
  EXPECT_EQ(parse_board_corners("7X10"), cv::Size(7, 10));
  for (const char* bad : {"", "9", "x6", "9x", "9x6x2", "nine", "9 x 6", "-9x6", "9x6.5", "2x6"}) {
    try {
      parse_board_corners(bad);
      ADD_FAILURE() << "accepted \"" << bad << "\"";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("\"") + bad + "\""), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find("COLSxROWS"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(ChessboardDetections(cv::Size(2, 6)), std::invalid_argument);
}

TEST(ChessboardBoard, NonPositiveSquaresAndTooFewPairsAreRefusedNamingTheField) {
  for (const double square : {0.0, -0.03, std::nan("")}) {
    ChessboardCalibrationOptions o;
    o.square_m = square;
    try {
      o.validate();
      ADD_FAILURE() << "accepted square_m " << square;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("square_m = "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("expected a square size > 0 m"), std::string::npos)
          << e.what();
    }
  }
  ChessboardCalibrationOptions o;
  o.square_m = 0.03;
  o.min_pairs = 2;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  o.min_pairs = 3;
  EXPECT_NO_THROW(o.validate());
}

TEST(ChessboardBoard, RightCornersFoundFromAnotherEndAreReorderedLikeTheLeft) {
  for (const cv::Size board : {cv::Size(9, 6), cv::Size(7, 7)}) {
    testing::ChessboardRig rig;
    rig.board = board;
    const testing::BoardPose pose = testing::board_pose(rig, {0.06, 0.0, 0.8}, 15, -10, 5);
    const std::vector<cv::Point2f> left = testing::true_corners(rig, 1, pose);
    const std::vector<cv::Point2f> right = testing::true_corners(rig, 2, pose);
    const int w = board.width, h = board.height;
    // The right corners as a detector starting from another corner of the grid would list
    // them: a half turn, and for the square grid the quarter turns too.
    std::vector<std::vector<cv::Point2f>> found{right, {right.rbegin(), right.rend()}};
    if (w == h) {
      std::vector<cv::Point2f> quarter(right.size());
      for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w; ++c) {
          const auto at = [w](int row, int col) {
            return static_cast<size_t>(row) * static_cast<size_t>(w) + static_cast<size_t>(col);
          };
          quarter[at(r, c)] = right[at(w - 1 - c, r)];
        }
      }
      found.push_back(quarter);
      found.push_back({quarter.rbegin(), quarter.rend()});
    }
    for (size_t k = 0; k < found.size(); ++k) {
      std::vector<cv::Point2f> aligned = found[k];
      align_corner_order(left, board, aligned);
      ASSERT_EQ(aligned.size(), right.size());
      for (size_t i = 0; i < right.size(); ++i) {
        ASSERT_EQ(aligned[i], right[i]) << board << " ordering " << k << " corner " << i;
      }
    }
  }
}

TEST(ChessboardBoard, ObjectPointsAreRowByRowSquareApart) {
  const std::vector<cv::Point3f> p = chessboard_object_points({4, 3}, 0.025);
  ASSERT_EQ(p.size(), 12u);
  EXPECT_FLOAT_EQ(p[1].x, 0.025f);
  EXPECT_FLOAT_EQ(p[4].y, 0.025f);
  EXPECT_FLOAT_EQ(p[11].x, 0.075f);
  EXPECT_FLOAT_EQ(p[11].y, 0.05f);
}

}  // namespace
}  // namespace scooter::estimation
