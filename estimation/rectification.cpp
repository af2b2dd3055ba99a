// Loading and checking OpenCV stereo calibrations, and rectifying pairs with them.
#include "estimation/rectification.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

namespace scooter::estimation {
namespace {

[[noreturn]] void fail(const std::string& source, const std::string& key,
                       const std::string& problem) {
  throw std::runtime_error("stereo calibration " + source + ": " + key + " " + problem);
}

std::string shape(const cv::Mat& m) {
  return std::to_string(m.rows) + "x" + std::to_string(m.cols);
}

void check_finite(const cv::Mat& m, const std::string& source, const std::string& key) {
  if (!cv::checkRange(m, true, nullptr, -1e12, 1e12)) {
    fail(source, key, "has a non-finite (NaN or Inf) or absurd entry");
  }
}

void check_intrinsics(const cv::Mat& m, const std::string& source, const std::string& key) {
  if (m.rows != 3 || m.cols != 3) fail(source, key, "is " + shape(m) + ", expected 3x3");
  check_finite(m, source, key);
  const double fx = m.at<double>(0, 0), fy = m.at<double>(1, 1);
  if (!(fx > 0.0) || !(fy > 0.0)) {
    fail(source, key,
         "has focal lengths fx=" + std::to_string(fx) + " fy=" + std::to_string(fy) +
             ", expected both > 0");
  }
  if (std::abs(cv::determinant(m)) < 1e-9) fail(source, key, "is singular (determinant 0)");
}

void check_distortion(const cv::Mat& d, const std::string& source, const std::string& key) {
  const int n = static_cast<int>(d.total());
  if ((d.rows != 1 && d.cols != 1) || (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
    fail(source, key, "is " + shape(d) + ", expected a vector of 4, 5, 8, 12 or 14 coefficients");
  }
  check_finite(d, source, key);
}

cv::Mat read_matrix(const cv::FileStorage& fs, const std::string& source, const char* key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) fail(source, key, "is missing");
  cv::Mat m;
  try {
    node >> m;
  } catch (const cv::Exception& e) {
    fail(source, key, "is not a matrix (" + std::string(e.what()) + ")");
  }
  if (m.empty()) fail(source, key, "is empty or not a matrix");
  cv::Mat out;
  m.convertTo(out, CV_64F);
  return out;
}

}  // namespace

void validate_calibration(const StereoCalibration& c, const std::string& source) {
  check_intrinsics(c.M1, source, "M1");
  check_intrinsics(c.M2, source, "M2");
  check_distortion(c.D1, source, "D1");
  check_distortion(c.D2, source, "D2");
  if (c.R.rows != 3 || c.R.cols != 3) fail(source, "R", "is " + shape(c.R) + ", expected 3x3");
  check_finite(c.R, source, "R");
  const double det = cv::determinant(c.R);
  const double orthogonality = cv::norm(c.R.t() * c.R, cv::Mat::eye(3, 3, CV_64F), cv::NORM_INF);
  if (std::abs(det) < 1e-9) fail(source, "R", "is singular (determinant 0)");
  if (std::abs(det - 1.0) > 1e-3 || orthogonality > 1e-3) {
    fail(source, "R",
         "is not a rotation (det " + std::to_string(det) + ", |R^T R - I| " +
             std::to_string(orthogonality) + ")");
  }
  if (c.T.total() != 3) fail(source, "T", "is " + shape(c.T) + ", expected 3x1");
  check_finite(c.T, source, "T");
  const cv::Mat t = c.T.reshape(1, 3);
  const double tx = t.at<double>(0), ty = t.at<double>(1);
  if (cv::norm(t) < 1e-6) fail(source, "T", "is zero: the cameras coincide");
  if (std::abs(tx) < std::abs(ty))
    fail(source, "T", "is mostly vertical: expected a horizontal pair");
  if (tx > 0.0) {
    fail(source, "T",
         "has x = " + std::to_string(tx) +
             " > 0: camera 2 is left of camera 1, expected camera 1 = left");
  }
}

StereoCalibration load_stereo_calibration(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) fail(path, "file", "cannot be opened or parsed");
  } catch (const cv::Exception& e) {
    fail(path, "file", "cannot be parsed: " + std::string(e.what()));
  }
  StereoCalibration c;
  c.M1 = read_matrix(fs, path, "M1");
  c.D1 = read_matrix(fs, path, "D1");
  c.M2 = read_matrix(fs, path, "M2");
  c.D2 = read_matrix(fs, path, "D2");
  c.R = read_matrix(fs, path, "R");
  c.T = read_matrix(fs, path, "T");
  if (c.R.total() == 3) {
    check_finite(c.R, path, "R");
    cv::Mat rotation;
    cv::Rodrigues(c.R, rotation);
    c.R = rotation;
  }
  int w = 0, h = 0;
  if (!fs["image_width"].empty()) fs["image_width"] >> w;
  if (!fs["image_height"].empty()) fs["image_height"] >> h;
  c.image_size = cv::Size(w, h);
  validate_calibration(c, path);
  return c;
}

void save_stereo_calibration(const std::string& path, const StereoCalibration& c) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw std::runtime_error("stereo calibration " + path + ": cannot write");
  fs << "M1" << c.M1 << "D1" << c.D1 << "M2" << c.M2 << "D2" << c.D2 << "R" << c.R << "T" << c.T;
  if (c.image_size.area() > 0) {
    fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height;
  }
}

Rectifier::Rectifier(const StereoCalibration& c, cv::Size image_size) {
  validate_calibration(c, "(in memory)");
  if (image_size.width < 16 || image_size.height < 16) {
    throw std::runtime_error("rectifier: image size " + std::to_string(image_size.width) + "x" +
                             std::to_string(image_size.height) + " is too small");
  }
  if (c.image_size.area() > 0 && c.image_size != image_size) {
    throw std::runtime_error("rectifier: calibration is for " + std::to_string(c.image_size.width) +
                             "x" + std::to_string(c.image_size.height) + " images, camera gives " +
                             std::to_string(image_size.width) + "x" +
                             std::to_string(image_size.height));
  }
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(c.M1, c.D1, c.M2, c.D2, image_size, c.R, c.T, r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, 0.0, image_size);
  cv::initUndistortRectifyMap(c.M1, c.D1, r1, p1, image_size, CV_16SC2, left_map1_, left_map2_);
  cv::initUndistortRectifyMap(c.M2, c.D2, r2, p2, image_size, CV_16SC2, right_map1_, right_map2_);
  camera_.width = image_size.width;
  camera_.height = image_size.height;
  camera_.focal_px = p1.at<double>(0, 0);
  camera_.cx_px = p1.at<double>(0, 2);
  camera_.cy_px = p1.at<double>(1, 2);
  camera_.baseline_m = -p2.at<double>(0, 3) / p2.at<double>(0, 0);
  try {
    camera_.validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(std::string("rectifier: the rectified camera is unusable: ") +
                             e.what());
  }
}

void Rectifier::apply(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out,
                      cv::Mat& right_out) const {
  cv::remap(left, left_out, left_map1_, left_map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(right, right_out, right_map1_, right_map2_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
}

}  // namespace scooter::estimation
