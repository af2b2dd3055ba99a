// Dense disparity for stages that ask for it (Moon et al. sec. 3.1, reference planes): our own
// block-matching SAD on the rectified grey pair, in cv::StereoBM's output convention, with every
// buffer allocated in the constructor so that compute() allocates nothing.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <span>
#include <vector>

namespace scooter::estimation {

// What each parameter means, next to the cv::StereoBM parameter it stands for:
struct DenseDisparityParams {
  int num_disparities = 64;  // multiple of 16; disparities 0 .. num_disparities - 1 searched
  int block_size = 15;       // odd, 5..255: the SAD window is block_size x block_size
  // A match is refused when another disparity more than 1 px from the best has a cost within
  // uniqueness_ratio percent of the best (StereoBM's uniquenessRatio, same test). 0: off.
  int uniqueness_ratio = 10;
  // A pixel is invalid when the window's sum of |prefiltered left - prefilter cap| is below
  // this (StereoBM's textureThreshold, same sum on the same x-Sobel prefilter). 0: off.
  int texture_threshold = 10;
  // Left-right check: the right image's best disparity at x - d must be within this many
  // pixels of d (StereoBM's disp12MaxDiff). < 0: off, as in StereoBM by default.
  int left_right_max_diff = -1;
};

// A region of interest: the output pixels of columns x0..x1 and rows y0..y1 (inclusive), or with
// step > 1 only those of the lattice x0 + i step, y0 + j step in it (the window sums are still
// carried over every row and column; a lattice saves the matching of the pixels between). An
// empty one (x1 < x0 or y1 < y0) is nothing to compute.
struct DisparityRoi {
  int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  int step = 1;  // 1..64
};

class DenseDisparity {
 public:
  // Throws std::invalid_argument naming a bad parameter.
  DenseDisparity(const DenseDisparityParams& params, int width, int height);
  // left, right: rectified CV_8UC1 images of the configured size (otherwise throws
  // std::invalid_argument: a programming error, not a run-time condition). Result: CV_16S,
  // disparity x 16, invalid pixels <= 0 (StereoBM's convention: (min disparity - 1) x 16 = -16).
  // Allocates nothing.
  const cv::Mat& compute(const cv::Mat& left, const cv::Mat& right);
  // Only inside the regions: there the very disparities the whole image gives (every sum is
  // exact integer arithmetic; overlapping regions are computed twice, to the same values), every
  // other pixel invalid. Costs about the regions' area (plus block_size rows and columns each,
  // and D - 1 columns on both sides with the left-right check on). Throws
  // std::invalid_argument for bad images or a region not inside the image. Allocates nothing.
  const cv::Mat& compute(const cv::Mat& left, const cv::Mat& right,
                         std::span<const DisparityRoi> rois);
  // More regions of the same pair as the last compute (the same images, unchanged): the
  // pixels already computed stay. Same refusals; allocates nothing.
  const cv::Mat& extend(const cv::Mat& left, const cv::Mat& right,
                        std::span<const DisparityRoi> rois);
  const cv::Mat& disparity() const { return disparity_; }
  // Output pixels matched since the last compute (regions counted as often as computed).
  long pixels_matched() const { return pixels_; }
  // The AVX2 kernels when the CPU has them (the default), else the portable ones; false forces
  // the portable code (tests compare the two).
  void set_avx2(bool on);
  bool avx2() const { return avx2_; }

  static constexpr int kPrefilterCap = 31;  // StereoBM's default preFilterCap
  static constexpr int16_t kInvalid = -16;

 private:
  template <typename Cost>
  struct CostBuffers {
    std::vector<Cost> window;      // [x][k]: window SAD of one row, k = D - 1 - d
    std::vector<Cost> right_best;  // [x]: left-right check, the right image's best cost
  };

  void check_images(const cv::Mat& left, const cv::Mat& right) const;
  void check_regions(std::span<const DisparityRoi> rois) const;
  void clear_output();
  void match(const cv::Mat& left, const cv::Mat& right, const DisparityRoi& roi);

  DenseDisparityParams params_;
  int width_, height_;
  long pixels_ = 0;
  bool avx2_ = false;
  cv::Mat disparity_;
  std::vector<uint8_t> left_pf_, right_pf_;  // x-Sobel prefiltered, 0 .. 2 * kPrefilterCap
  std::vector<uint16_t> column_sad_;         // [x][k]: SAD summed over block_size rows
  std::vector<uint16_t> column_texture_;     // [x]: sum over block_size rows of |pf - cap|
  CostBuffers<uint16_t> cost16_;             // blocks whose window sums fit 16 bits (<= 32)
  CostBuffers<uint32_t> cost32_;             // larger blocks
  std::vector<int16_t> right_best_d_;        // [x]: the right image's best disparity
  std::vector<uint8_t> prefiltered_;         // [y]: 1 once row y of both images is prefiltered
};

}  // namespace scooter::estimation
