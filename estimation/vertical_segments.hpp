// Vertical line segments from a rectified stereo pair (Moon, Miura, Shirai, sec. 3.3): Sobel
// x-gradient, edge pixels linked column-wise into segments, segments of the two images matched
// by order-preserving dynamic programming, the length-similarity filter of Eq. (11), and each
// match's position with its covariance (Eq. 4-9). Pure computation, allocation-free after
// construction; the input of the landmark work (issue 9).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "estimation/edge_stereo.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/stereo_pipeline.hpp"

namespace scooter::estimation {

struct VerticalSegmentParams {
  // Extraction: a pixel is an edge pixel where |Sobel x| >= link_gradient and is a local
  // maximum along its row; edge pixels of one gradient sign are linked from row to row when
  // their columns differ by at most 1. A segment is kept when it has at least min_length_px
  // rows, a mean |Sobel x| of at least min_mean_gradient, and leans by at most
  // 1 + max_lean * length columns over its length.
  int min_length_px = 20;
  int link_gradient = 40;
  int min_mean_gradient = 80;
  double max_lean = 0.05;
  int max_count = 512;  // segments kept per image (capacity, preallocated)

  // Matching: a pair's cost is the sum of the length dissimilarity (1 - Eq. 11), half the
  // endpoint difference relative to the mean length, and the side intensity differences (the
  // smaller plus half the larger) divided by 2 x intensity_tolerance; pairs costing more than
  // max_match_cost are not matched, nor those whose length similarity (Eq. 11) is below
  // min_length_similarity. Config keys: stereo.segment_* (config/schema.cpp); pan_sigma_rad
  // is motion.pan_stddev_deg.
  double intensity_tolerance = 20.0;  // grey levels
  double max_match_cost = 1.0;
  double min_length_similarity = 0.7;

  // Standard deviation of the pan angle reading, rad: its part of Eq. (5) (Sigma_x's phi);
  // 0 = the head angle is taken as exact.
  double pan_sigma_rad = 0.0;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

// One vertical segment of one image. Rows are inclusive; columns in image pixels.
struct VerticalSegment {
  int16_t top_row = 0;
  int16_t bottom_row = 0;
  int8_t sign = 0;               // +1: brighter on the right (Sobel x > 0), -1: darker
  float column_px = 0.0f;        // mean sub-pixel column of its edge pixels
  float mean_gradient = 0.0f;    // mean |Sobel x|
  float left_intensity = 0.0f;   // mean grey level 3 px left of the edge
  float right_intensity = 0.0f;  // mean grey level 3 px right of the edge

  int length() const { return bottom_row - top_row + 1; }
};

// A matched pair of segments: its place in the robot frame with covariance.
struct SegmentMatch {
  int left = 0;   // index into left_segments()
  int right = 0;  // index into right_segments()
  float disparity_px = 0.0f;
  float length_similarity = 0.0f;                        // Eq. (11)
  float cost = 0.0f;                                     // matching cost of the pair
  Eigen::Vector2d position = Eigen::Vector2d::Zero();    // robot frame (x forward, y left), m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // robot frame, m^2 (Eq. 4-5)
  double disparity_variance_px2 = 0.0;                   // Eq. (9), sigma_d^2
  float top_height_m = 0.0f;     // height above the floor of the segment's top end
  float bottom_height_m = 0.0f;  // and of its bottom end
};

struct SegmentStats {
  int left_segments = 0;
  int right_segments = 0;
  int dropped_segments = 0;     // beyond max_count (both images)
  int bands = 0;                // row bands matched by dynamic programming
  int band_overflows = 0;       // bands with more segments than the DP table holds (cut)
  int matched = 0;              // pairs that passed every test
  int rejected_vote = 0;        // no majority partner over the bands
  int rejected_similarity = 0;  // Eq. (11) below min_length_similarity
  int rejected_non_finite = 0;  // position or covariance not finite
};

// Head-frame geometry of a matched vertical line at horizontal image positions xl_px, xr_px
// (relative to the principal point), seen with head angle pan_rad: the robot-frame position
// (Eq. 10 / Kidono Eq. 2, rotated by the pan angle, plus the head offset).
Eigen::Vector2d segment_position(double xl_px, double xr_px, double pan_rad,
                                 const CameraModel& camera, const Eigen::Vector2d& head_offset_m);

// d segment_position / d [x_l, x_r, phi], analytic (the dJ/di and dJ/dx of Eq. 5).
Eigen::Matrix<double, 2, 3> segment_position_jacobian(double xl_px, double xr_px, double pan_rad,
                                                      const CameraModel& camera);

// Eq. (4)-(5): robot-frame covariance for independent errors of sigma_px on x_l and x_r
// (sec. 2.2: a segment's position has the sigma of one pixel) and of pan_sigma_rad on phi.
Eigen::Matrix2d segment_covariance(double xl_px, double xr_px, double pan_rad,
                                   const CameraModel& camera, double sigma_px,
                                   double pan_sigma_rad);

// Eq. (11): min(l_l, l_r) / max(l_l, l_r); 0 when either length is not positive.
double length_similarity(double left_length, double right_length);

// Why a pair cannot be processed for segments (empty, sizes, not CV_8UC1), naming sizes
// and types; empty when it can. Allocates: for tools and start-up.
std::string describe_segment_input_problem(const cv::Mat& left, const cv::Mat& right,
                                           const CameraModel& camera);

// Vertical segments of one image.
class VerticalSegmentExtractor {
 public:
  // Preallocates for camera's image size. Throws std::invalid_argument on bad params.
  // max_level kScalar forces the portable code (128-bit universal intrinsics where OpenCV has
  // them) even where the CPU has AVX2; both give the same segments.
  VerticalSegmentExtractor(const CameraModel& camera, const VerticalSegmentParams& params,
                           SimdLevel max_level = SimdLevel::kAvx2);

  // grey: CV_8UC1 of the configured size (checked by the caller). Replaces `out` (capacity
  // reserved: max_count) with the image's segments sorted by column. Does not allocate.
  // Returns the number of segments dropped for lack of capacity.
  int extract(const cv::Mat& grey, std::vector<VerticalSegment>& out);

  SimdLevel simd_level() const { return level_; }

 private:
  struct Track {
    int16_t top = 0;
    int16_t last = 0;  // last row with an edge pixel
    int16_t min_x = 0;
    int16_t max_x = 0;
    int8_t sign = 0;
    int count = 0;  // edge pixels
    int sum_x = 0;  // integer columns; their sub-pixel offsets in sum_offset
    float sum_offset = 0.0f;
    int sum_gradient = 0;
    int sum_left = 0;
    int sum_right = 0;
  };
  static constexpr int kRingRows = 3;  // rows y, y - 1, y - 2
  static constexpr int16_t kNoRow = INT16_MIN;

  static constexpr int kPad = 32;  // zero columns either side of every row buffer

  void sobel_row(const uint8_t* above, const uint8_t* row, const uint8_t* below, int16_t* gradient);
  void chain_lengths_down(int y);
  void keep_long_chains(int y);
  void add_pixel(int x, int y, const uint8_t* row, const int16_t* gradient);
  void end_row(int y, bool last, std::vector<VerticalSegment>& out);
  void close_ended(int r, std::vector<VerticalSegment>& out);
  void close(const Track& t, std::vector<VerticalSegment>& out);
  // Per row: signed chain lengths of the edge pixels from above (+ rising, - falling), then
  // the kept-pixel flags (-1 kept, 0 not).
  int8_t* chain_row(int y) { return chains_.data() + static_cast<size_t>(y) * stride_ + kPad; }
  // Chain lengths from below, three rows rolling.
  int8_t* up_row(int y) { return up_[static_cast<size_t>(y % kRingRows)].data() + kPad; }
  // Sobel x of row y (pass 1), read again by the linking; 0 in columns 0, 1, w - 2, w - 1.
  int16_t* gradient_row(int y) {
    return gradients_.data() + static_cast<size_t>(y) * stride_ + kPad;
  }

  CameraModel camera_;
  VerticalSegmentParams params_;
  SimdLevel level_ = SimdLevel::kScalar;
  size_t stride_ = 0;  // row buffers: width + 2 kPad
  std::vector<int8_t> chains_;
  std::vector<int16_t> gradients_;  // height x stride_
  std::vector<int8_t> up_[kRingRows];
  std::vector<int8_t> zero_row_;
  std::vector<int16_t> smooth_;     // vertical [1 2 1] of the row (portable code)
  std::vector<int16_t> magnitude_;  // |Sobel x| of the current row (portable code)
  std::vector<Track> tracks_;       // pool, by id - 1
  std::vector<int16_t> last_row_;   // by id: newest row of the track; kNoRow when free or id 0
  std::vector<int> free_;           // free track ids
  // Per row of the ring: the track id of the edge pixel in each slot (sign_index x width + x),
  // 0 = none (y >= -1: row 1 looks two rows up).
  std::vector<uint16_t> ends_[kRingRows];
  // Edge pixels of each ring row: track id << 16 | slot, in column order (ids and slots are
  // below 2 x 8192 + 3, the widest camera.width allowed).
  struct RowList {
    std::vector<uint32_t> pixels;  // width entries (edge pixels are never adjacent)
    int count = 0;
  };
  RowList row_pixels_[kRingRows];
  uint16_t* row_ends_[kRingRows] = {};  // ring rows of y, y - 1, y - 2 while linking row y
  uint32_t* row_list_end_ = nullptr;    // next entry of row y's list
  std::vector<uint32_t> kept_masks_;    // row y's kept pixels, one bit per column
  int dropped_ = 0;
};

// Both images' segments and their matches: the segment part of the stereo stage.
class VerticalSegmentStereo {
 public:
  // stereo: camera, disparity range, head offset, camera height and sigma_disparity_px
  // (sigma_pixel of Moon et al. sec. 2.2). Preallocates everything. Throws
  // std::invalid_argument on bad params. max_level: as for VerticalSegmentExtractor.
  VerticalSegmentStereo(const StereoParams& stereo, const VerticalSegmentParams& params,
                        SimdLevel max_level = SimdLevel::kAvx2);

  // left, right: rectified CV_8UC1 images of the configured size. On anything but kOk the
  // results are empty. Never throws; does not allocate.
  StereoStatus process(const cv::Mat& left, const cv::Mat& right, double pan_rad);

  const std::vector<VerticalSegment>& left_segments() const { return left_; }
  const std::vector<VerticalSegment>& right_segments() const { return right_; }
  const std::vector<SegmentMatch>& matches() const { return matches_; }
  const SegmentStats& stats() const { return stats_; }
  const StereoParams& stereo_params() const { return stereo_; }
  const VerticalSegmentParams& params() const { return params_; }
  SimdLevel simd_level() const { return left_extractor_.simd_level(); }

  // The matching cost of two segments (their order aside), or a negative value where they
  // cannot match (signs differ, disparity outside the range, cost above max_match_cost).
  double pair_cost(const VerticalSegment& left, const VerticalSegment& right) const;

 private:
  struct Vote {
    int left = -1;
    int votes = 0;
    float cost = 0.0f;
  };
  static constexpr int kVoteSlots = 3;
  static constexpr int kBandCapacity = 128;  // segments per image in one DP band

  // Per band row: the indices of the segments crossing it, in column order.
  struct BandLists {
    std::vector<int> members;  // band_count_ x kBandCapacity
    std::vector<int> count;
    std::vector<uint8_t> overflow;  // more segments crossed it than it holds
  };

  void fill_bands(const std::vector<VerticalSegment>& segments, BandLists& lists) const;
  void match_band(int band);
  void add_vote(int right, int left, float cost);
  void resolve(double pan_rad);
  int shared_bands(const VerticalSegment& a, const VerticalSegment& b) const;

  StereoParams stereo_;
  VerticalSegmentParams params_;
  VerticalSegmentExtractor left_extractor_;
  VerticalSegmentExtractor right_extractor_;
  std::vector<VerticalSegment> left_;
  std::vector<VerticalSegment> right_;
  std::vector<SegmentMatch> matches_;
  SegmentStats stats_;

  int band_step_ = 1;
  int band_count_ = 0;
  BandLists band_left_;
  BandLists band_right_;
  std::vector<float> score_;      // (n+1) x (m+1) DP table
  std::vector<uint8_t> move_;     // traceback: 0 skip right, 1 skip left, 2 match
  std::vector<float> band_cost_;  // n x m pair costs
  std::vector<Vote> votes_;       // max_count x kVoteSlots, per right segment
  std::vector<int> chosen_;       // per right segment: left partner or -1
  std::vector<int> owner_;        // per left segment: right segment holding it or -1
};

}  // namespace scooter::estimation
