// The edge-density attention operator (see attention.hpp).
#include "estimation/attention.hpp"

#include <algorithm>
#include <cstdlib>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

void require(bool ok, const std::string& field, double value, const char* expected) {
  if (!ok) {
    throw std::invalid_argument("attention: " + field + " = " + std::to_string(value) +
                                ", expected " + expected);
  }
}

}  // namespace

void AttentionParams::validate() const {
  require(window_px >= 3 && window_px % 2 == 1 && window_px <= 201, "window_px", window_px,
          "an odd number of pixels in 3..201");
  require(suppression_px >= 1 && suppression_px <= 200, "suppression_px", suppression_px,
          "1..200 px");
  require(max_candidates >= 1 && max_candidates <= 10000, "max_candidates", max_candidates,
          "1..10000");
  require(border_px >= 0 && border_px <= 1000, "border_px", border_px, "0..1000 px");
  require(min_density_fraction >= 0.0 && min_density_fraction < 1.0, "min_density_fraction",
          min_density_fraction, "[0, 1)");
}

void edge_magnitude(const cv::Mat& grey, cv::Mat& gx, cv::Mat& gy, cv::Mat& magnitude) {
  cv::Sobel(grey, gx, CV_16S, 1, 0, 3);
  cv::Sobel(grey, gy, CV_16S, 0, 1, 3);
  magnitude.create(grey.rows, grey.cols, CV_16U);
  for (int y = 0; y < grey.rows; ++y) {
    const int16_t* ax = gx.ptr<int16_t>(y);
    const int16_t* ay = gy.ptr<int16_t>(y);
    uint16_t* m = magnitude.ptr<uint16_t>(y);
    for (int x = 0; x < grey.cols; ++x) {
      m[x] = static_cast<uint16_t>(std::abs(ax[x]) + std::abs(ay[x]));
    }
  }
}

double edge_density_brute_force(const cv::Mat& magnitude, int window_px, int x, int y) {
  const int r = window_px / 2;
  if (x - r < 0 || y - r < 0 || x + r >= magnitude.cols || y + r >= magnitude.rows) return 0.0;
  double sum = 0.0;
  for (int v = y - r; v <= y + r; ++v) {
    for (int u = x - r; u <= x + r; ++u) sum += magnitude.at<uint16_t>(v, u);
  }
  return sum;
}

AttentionOperator::AttentionOperator(const AttentionParams& params, int width, int height)
    : params_(params), width_(width), height_(height) {
  params_.validate();
  if (width < params_.window_px || height < params_.window_px) {
    throw std::invalid_argument("attention: image " + std::to_string(width) + "x" +
                                std::to_string(height) + " is smaller than the " +
                                std::to_string(params_.window_px) + " px window");
  }
  gx_.create(height, width, CV_16S);
  gy_.create(height, width, CV_16S);
  magnitude_.create(height, width, CV_16U);
  integral_.create(height + 1, width + 1, CV_32S);
  density_.create(height, width, CV_32F);
  dilated_.create(height, width, CV_32F);
  kernel_ = cv::getStructuringElement(
      cv::MORPH_RECT, {2 * params_.suppression_px + 1, 2 * params_.suppression_px + 1});
  // Every local maximum is at least one pixel from the next; a plateau of equal D could give
  // more, which are dropped past this capacity (the strongest come first once sorted anyway).
  maxima_.reserve(static_cast<size_t>(width) * height / 16 + 16);
  candidates_.reserve(static_cast<size_t>(params_.max_candidates));
}

const std::vector<Candidate>& AttentionOperator::detect(const cv::Mat& grey) {
  if (grey.type() != CV_8UC1 || grey.cols != width_ || grey.rows != height_) {
    throw std::invalid_argument("attention: expected an 8-bit grey image of " +
                                std::to_string(width_) + "x" + std::to_string(height_) +
                                ", got type " + std::to_string(grey.type()) + " of " +
                                std::to_string(grey.cols) + "x" + std::to_string(grey.rows));
  }
  edge_magnitude(grey, gx_, gy_, magnitude_);

  // Integral image: ii(y, x) = sum of the magnitude over rows < y and columns < x. At most
  // 2040 x 640 x 480 < 2^31, so int32 holds it.
  integral_.row(0).setTo(0);
  for (int y = 0; y < height_; ++y) {
    const uint16_t* m = magnitude_.ptr<uint16_t>(y);
    const int32_t* above = integral_.ptr<int32_t>(y);
    int32_t* ii = integral_.ptr<int32_t>(y + 1);
    ii[0] = 0;
    int32_t run = 0;
    for (int x = 0; x < width_; ++x) {
      run += m[x];
      ii[x + 1] = above[x + 1] + run;
    }
  }

  // Sim and Dudek 001 IV: D(x, y) = sum of edge magnitudes over the window centred at (x, y).
  const int r = params_.window_px / 2;
  density_.setTo(0.0f);
  float d_max = 0.0f;
  for (int y = r; y < height_ - r; ++y) {
    const int32_t* top = integral_.ptr<int32_t>(y - r);
    const int32_t* bottom = integral_.ptr<int32_t>(y + r + 1);
    float* d = density_.ptr<float>(y);
    for (int x = r; x < width_ - r; ++x) {
      const int32_t s = bottom[x + r + 1] - bottom[x - r] - top[x + r + 1] + top[x - r];
      d[x] = static_cast<float>(s);
      d_max = std::max(d_max, d[x]);
    }
  }

  // Local maxima: D equal to its dilation over the suppression square.
  cv::dilate(density_, dilated_, kernel_, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  const float threshold = std::max(static_cast<float>(params_.min_density_fraction) * d_max,
                                   std::nextafter(0.0f, 1.0f));
  const int margin = std::max(params_.border_px, r);
  maxima_.clear();
  for (int y = margin; y < height_ - margin; ++y) {
    const float* d = density_.ptr<float>(y);
    const float* m = dilated_.ptr<float>(y);
    for (int x = margin; x < width_ - margin; ++x) {
      if (d[x] >= threshold && d[x] >= m[x] && maxima_.size() < maxima_.capacity()) {
        maxima_.push_back({x, y, d[x]});
      }
    }
  }
  std::sort(maxima_.begin(), maxima_.end(), [](const Candidate& a, const Candidate& b) {
    if (a.density != b.density) return a.density > b.density;
    return a.y != b.y ? a.y < b.y : a.x < b.x;
  });
  // Plateaus give several equal maxima close together: keep the first of each.
  candidates_.clear();
  const int s = params_.suppression_px;
  for (const Candidate& c : maxima_) {
    if (candidates_.size() >= static_cast<size_t>(params_.max_candidates)) break;
    const bool near = std::any_of(candidates_.begin(), candidates_.end(), [&](const Candidate& k) {
      return std::abs(k.x - c.x) <= s && std::abs(k.y - c.y) <= s;
    });
    if (!near) candidates_.push_back(c);
  }
  return candidates_;
}

}  // namespace scooter::estimation
