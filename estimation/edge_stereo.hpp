// Sparse edge-point stereo (Kidono, Miura, Shirai 2002, sec. 2.1, Eq. 1): high-contrast
// edge pixels of the right image are matched along the same row of the left image by a
// 5x5 SAD. The hot path of the stereo stage: vectorized (AVX2) and allocation-free.
#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "estimation/stereo_params.hpp"

namespace scooter::estimation {

// One accepted match: right-image pixel and its sub-pixel disparity; the left-image
// column is x_right + disparity_px.
struct StereoMatch {
  int16_t x_right = 0;
  int16_t y = 0;
  float disparity_px = 0.0f;
  uint16_t cost = 0;  // SAD at the integer minimum
};

// std::lround for a value >= 0 (a disparity), exact and inline: lround is a libm call,
// and it ran once or twice per match.
inline int round_positive(float v) {
  const int i = static_cast<int>(v);
  return i + (v - static_cast<float>(i) >= 0.5f ? 1 : 0);
}

struct MatchStats {
  int features = 0;          // edge pixels searched
  int matched = 0;           // accepted
  int rejected_cost = 0;     // minimum SAD above max_sad
  int rejected_unique = 0;   // second best too close to the best
  int rejected_range = 0;    // minimum at the end of the search range (or no range)
  int rejected_lr = 0;       // failed the left-right check
  int dropped_features = 0;  // edge pixels beyond the feature budget
  // Accepted without the left-right check because the object-point stage drops them
  // (match_use: floor, ceiling, beyond max range; see check_unused_matches); they are in
  // matches() and disparity().
  int unchecked_unused = 0;
};

// Instruction sets the matcher may use; the best one the CPU has up to this is chosen.
// Every level gives bit-identical results.
enum class SimdLevel : uint8_t { kScalar, kAvx2 };

class EdgeStereoMatcher {
 public:
  // Preallocates every buffer for params.camera's image size. Throws
  // std::invalid_argument on invalid params.
  explicit EdgeStereoMatcher(const StereoParams& params, SimdLevel max_level = SimdLevel::kAvx2);

  // left, right: rectified CV_8UC1 images of the configured size (the caller checks;
  // see stereo_pipeline.hpp). Does not allocate.
  void match(const cv::Mat& left, const cv::Mat& right);

  const std::vector<StereoMatch>& matches() const { return matches_; }
  // Sparse disparity in left-image coordinates as cv::StereoBM writes it: CV_16S,
  // disparity x 16, 0 where no match.
  const cv::Mat& disparity() const { return disparity_; }
  const MatchStats& stats() const { return stats_; }
  SimdLevel simd_level() const { return level_; }

  // The matching cost for right pixel (x, y) at disparity d, straight from the definition:
  // the 5x5 SAD of Eq. (1), each row's 5-pixel part saturated at 255. For tests and
  // tools, not for the loop.
  static int reference_sad(const cv::Mat& left, const cv::Mat& right, int x, int y, int d);

 private:
  struct Feature {
    int16_t x;
    int16_t y;
  };
  // A match that passed the right-to-left tests, waiting for the left-right check.
  struct Candidate {
    StereoMatch match;
    int16_t x_left;
    int16_t disparity;  // integer minimum
    bool check;
    bool consistent;
  };

  void detect_features(const cv::Mat& right);
  void sort_features_by_column();
  void pad_images(const cv::Mat& left, const cv::Mat& right);
  // Costs of one right-image feature over the search range into costs_ (lane k is
  // disparity min + k), using and refilling the per-column row cache; returns the lane of
  // the smallest cost (the first on ties).
  int feature_costs(int x, int y);
  // Left-right check of one candidate; candidates come sorted by x_left then row, so the
  // left rows' SADs are cached like the right ones (lr_tag_ reset per left column).
  bool left_right_consistent(int x_left, int y, int disparity);
  void check_candidates();
  void row_sad(const uint8_t* ref, int x, const uint8_t* search, int offset, uint8_t* out) const;
  // costs = sum of the five row SADs (kNoCost outside lanes [lo, hi)); returns the argmin.
  int sum_rows_argmin(const uint8_t* const rows[5], int lo, int hi, uint16_t* costs) const;

  StereoParams params_;
  SimdLevel level_ = SimdLevel::kScalar;
  bool simd_ = false;  // level_ == kAvx2
  int width_ = 0;
  int height_ = 0;
  int slots_ = 0;      // disparities searched
  int lanes_ = 0;      // slots_ rounded up to 16
  int pad_front_ = 0;  // columns of padding before x = 0 in right_pad_
  int stride_ = 0;     // row stride of the padded images

  std::vector<uint8_t> left_pad_;
  std::vector<uint8_t> right_pad_;
  std::vector<int16_t> gradient_row_;
  std::vector<Feature> features_;
  std::vector<Feature> sorted_;
  std::vector<int> column_start_;
  // Row cache: 5 rows of 5-wide row SADs of the current column, slot = row % 5.
  std::vector<uint8_t> row_sad_;
  std::vector<uint8_t> lr_rows_;
  int row_tag_[5] = {-1, -1, -1, -1, -1};
  std::vector<uint16_t> costs_;
  std::vector<uint16_t> lr_costs_;
  int lr_tag_[5] = {-1, -1, -1, -1, -1};
  std::vector<Candidate> candidates_;
  int candidate_count_ = 0;
  std::vector<int> order_;
  std::vector<int> order_scratch_;
  std::vector<int> buckets_;

  std::vector<uint16_t> distinct_limit_;  // by minimum cost 0..max_sad
  std::vector<StereoMatch> matches_;
  cv::Mat disparity_;
  MatchStats stats_;
};

}  // namespace scooter::estimation
