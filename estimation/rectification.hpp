// Stereo calibration and rectification: the OpenCV stereo calibration file (M1 D1 M2 D2 R T,
// as OpenCV's stereo_calib writes), checked at start-up with clear errors; rectification
// maps computed once (stereoRectify, initUndistortRectifyMap) and applied per frame (remap).
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "estimation/stereo_params.hpp"

namespace scooter::estimation {

// Camera 1 is the left camera, camera 2 the right one; X2 = R X1 + T (OpenCV's convention).
struct StereoCalibration {
  cv::Mat M1, D1, M2, D2, R, T;  // CV_64F: 3x3, 1xN, 3x3, 1xN, 3x3, 3x1
  cv::Size image_size;           // 0x0 when the file does not say
};

// Reads a YAML/XML/JSON file holding M1 D1 M2 D2 R T (and optionally image_width,
// image_height). R may also be a 3x1 Rodrigues vector. Throws std::runtime_error naming the
// file, the key and what is wrong (missing, wrong shape, non-finite, singular, not a
// rotation, not a horizontal pair).
StereoCalibration load_stereo_calibration(const std::string& path);

// Writes the file load_stereo_calibration reads (for scooter-calibrate and tests).
void save_stereo_calibration(const std::string& path, const StereoCalibration& calibration);

// The checks load_stereo_calibration applies; `source` names the origin in messages.
void validate_calibration(const StereoCalibration& calibration, const std::string& source);

class Rectifier {
 public:
  // Computes the rectification and the remap tables once for images of image_size.
  // Throws std::runtime_error on an invalid calibration or size.
  Rectifier(const StereoCalibration& calibration, cv::Size image_size);

  // The rectified pair's model (shared focal length and principal point, baseline |T|).
  const CameraModel& camera() const { return camera_; }

  // Undistorts and rectifies both images into left_out / right_out (cv::remap, bilinear).
  // The outputs are reused once sized, but cv::remap itself allocates a few small
  // buffers inside OpenCV on every call: not yet strictly allocation-free.
  void apply(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out,
             cv::Mat& right_out) const;

 private:
  CameraModel camera_;
  cv::Mat left_map1_, left_map2_, right_map1_, right_map2_;
};

}  // namespace scooter::estimation
