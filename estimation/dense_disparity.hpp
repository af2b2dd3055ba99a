// Dense disparity for stages that ask for it (Moon et al. sec. 3.1, reference planes):
// cv::StereoBM on the rectified grey pair, output in OpenCV's fixed-point convention.
#pragma once

#include <opencv2/calib3d.hpp>
#include <opencv2/core/mat.hpp>

namespace scooter::estimation {

struct DenseDisparityParams {
  int num_disparities = 64;  // multiple of 16
  int block_size = 15;       // odd, 5..255
  int uniqueness_ratio = 10;
  int texture_threshold = 10;
};

class DenseDisparity {
 public:
  // Throws std::invalid_argument naming a bad parameter.
  DenseDisparity(const DenseDisparityParams& params, int width, int height);
  // left, right: rectified CV_8UC1 images of the configured size. Result: CV_16S,
  // disparity x 16, invalid pixels <= 0 (StereoBM's convention: (min disparity - 1) x 16).
  const cv::Mat& compute(const cv::Mat& left, const cv::Mat& right);
  const cv::Mat& disparity() const { return disparity_; }

 private:
  cv::Ptr<cv::StereoBM> matcher_;
  cv::Mat disparity_;
};

}  // namespace scooter::estimation
