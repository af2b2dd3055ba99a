// The attention operator of Sim and Dudek (001 section IV): the edge density D(x, y), the sum
// of edge magnitudes over a window centred at (x, y), computed with an integral image; its
// local maxima are the landmark candidates. Pure computation; its own buffers are allocated at
// set-up (OpenCV's Sobel and dilation keep scratch of their own, so relocalization runs outside
// the real-time loop).
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

namespace scooter::estimation {

struct AttentionParams {
  int window_px = 21;       // edge-density window edge (odd), 001 IV "on the order of 20 by 20"
  int suppression_px = 10;  // a candidate is the largest D within this radius (Chebyshev)
  int max_candidates = 40;  // the strongest local maxima kept
  int border_px = 12;       // no candidate nearer the image edge (room for its appearance patch)
  double min_density_fraction = 0.1;  // of the image's largest D; flat regions are no candidates

  // Throws std::invalid_argument naming the field, its value and what was expected.
  void validate() const;
};

struct Candidate {
  int x = 0;
  int y = 0;
  float density = 0.0f;  // D(x, y), sum of |Sobel x| + |Sobel y| over the window
};

class AttentionOperator {
 public:
  // Buffers for images of width x height are allocated here; detect() reuses them.
  AttentionOperator(const AttentionParams& params, int width, int height);

  // Candidates of an 8-bit grey image of the constructed size, strongest first. Throws
  // std::invalid_argument on a wrong size or type (before any work).
  const std::vector<Candidate>& detect(const cv::Mat& grey);

  // D of the last image (CV_32F, zero where the window leaves the image).
  const cv::Mat& density() const { return density_; }
  const AttentionParams& params() const { return params_; }

 private:
  AttentionParams params_;
  int width_, height_;
  cv::Mat gx_, gy_, magnitude_, integral_, density_, dilated_, kernel_;
  std::vector<Candidate> maxima_;
  std::vector<Candidate> candidates_;
};

// D(x, y) by direct summation over the window of an edge-magnitude image (CV_32S or CV_16S
// converted): the reference that the integral image is tested against. Not for the loop.
double edge_density_brute_force(const cv::Mat& magnitude, int window_px, int x, int y);

// The edge magnitude |Sobel x| + |Sobel y| (3x3) of a grey image, CV_16U. Shared by the
// operator and the tests.
void edge_magnitude(const cv::Mat& grey, cv::Mat& gx, cv::Mat& gy, cv::Mat& magnitude);

}  // namespace scooter::estimation
