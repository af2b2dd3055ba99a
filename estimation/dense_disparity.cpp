// cv::StereoBM behind a small interface with its parameters checked once.
#include "estimation/dense_disparity.hpp"

#include <stdexcept>
#include <string>

namespace scooter::estimation {

DenseDisparity::DenseDisparity(const DenseDisparityParams& p, int width, int height) {
  if (p.num_disparities < 16 || p.num_disparities % 16 != 0 || p.num_disparities >= width) {
    throw std::invalid_argument(
        "dense disparity: num_disparities = " + std::to_string(p.num_disparities) +
        ": expected a multiple of 16, >= 16 and < the image width " + std::to_string(width));
  }
  if (p.block_size < 5 || p.block_size > 255 || p.block_size % 2 == 0 ||
      p.block_size >= std::min(width, height)) {
    throw std::invalid_argument("dense disparity: block_size = " + std::to_string(p.block_size) +
                                ": expected an odd value in 5..255 smaller than the image");
  }
  if (p.uniqueness_ratio < 0 || p.texture_threshold < 0) {
    throw std::invalid_argument(
        "dense disparity: uniqueness_ratio and texture_threshold must "
        "be >= 0");
  }
  matcher_ = cv::StereoBM::create(p.num_disparities, p.block_size);
  matcher_->setUniquenessRatio(p.uniqueness_ratio);
  matcher_->setTextureThreshold(p.texture_threshold);
  disparity_.create(height, width, CV_16SC1);
}

const cv::Mat& DenseDisparity::compute(const cv::Mat& left, const cv::Mat& right) {
  matcher_->compute(left, right, disparity_);
  return disparity_;
}

}  // namespace scooter::estimation
