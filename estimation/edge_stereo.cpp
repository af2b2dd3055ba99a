// Sparse edge-point stereo: Sobel-x edge features of the right image, 5x5 SAD search
// along the left image's row (Kidono, Miura, Shirai 2002, Eq. 1), distinctness test,
// equiangular sub-pixel refinement and an optional left-right check.
//
// Speed comes from two things. A row's 5-pixel SAD is computed for 32 disparities at a
// time (AVX2, 8-bit saturating: one broadcast right pixel against 32 consecutive left
// pixels). And features are visited column by column, rows ascending, so a feature reuses
// the row SADs its upper neighbour computed: a vertical edge costs about one row per pixel
// instead of five. The left-right check does the same in left-image column order.
#include "estimation/edge_stereo.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SCOOTER_HAVE_X86 1
#endif

namespace scooter::estimation {
namespace {

constexpr int kWindowRadius = 2;  // 5x5 window of Eq. (1)
constexpr int kLaneBlock = 32;    // disparities per AVX2 register of 8-bit row SADs
constexpr uint16_t kNoCost = std::numeric_limits<uint16_t>::max();

int round_up(int value, int multiple) {
  return (value + multiple - 1) / multiple * multiple;
}

// out[k] = min(255, sum_{i=-2..2} |search[x + i + offset + k] - ref[x + i]|), k < lanes.
// One row's part of Eq. (1), saturated at 255 (a mean difference of 51 grey levels): a
// candidate that far off in one row is far worse than any match max_sad accepts, and
// 8-bit lanes do 32 disparities per instruction.
void row_sad_scalar(const uint8_t* ref, int x, const uint8_t* search, int offset, int lanes,
                    uint8_t* out) {
  for (int k = 0; k < lanes; ++k) {
    int sum = 0;
    for (int i = -kWindowRadius; i <= kWindowRadius; ++i) {
      sum += std::abs(int{search[x + i + offset + k]} - int{ref[x + i]});
    }
    out[k] = static_cast<uint8_t>(std::min(sum, 255));
  }
}

// costs = sum of five row SADs; lanes outside [lo, hi) become kNoCost.
void sum_rows_scalar(const uint8_t* const rows[5], int lanes, int lo, int hi, uint16_t* costs) {
  for (int k = 0; k < lanes; ++k) {
    costs[k] =
        (k < lo || k >= hi)
            ? kNoCost
            : static_cast<uint16_t>(rows[0][k] + rows[1][k] + rows[2][k] + rows[3][k] + rows[4][k]);
  }
}

// Index of the smallest cost in [0, lanes) (the first one on ties).
int argmin_scalar(const uint16_t* costs, int lanes) {
  int best = 0;
  for (int k = 1; k < lanes; ++k) {
    if (costs[k] < costs[best]) best = k;
  }
  return best;
}

// True when no lane farther than 1 from `best` costs `limit` or less.
bool distinct_scalar(const uint16_t* costs, int lanes, int best, uint16_t limit) {
  for (int k = 0; k < lanes; ++k) {
    if (std::abs(k - best) > 1 && costs[k] <= limit) return false;
  }
  return true;
}

void abs_gradient_row_scalar(const uint8_t* above, const uint8_t* row, const uint8_t* below,
                             int width, int16_t* out) {
  for (int x = 1; x + 1 < width; ++x) {
    const int gx = (above[x + 1] - above[x - 1]) + 2 * (row[x + 1] - row[x - 1]) +
                   (below[x + 1] - below[x - 1]);
    out[x] = static_cast<int16_t>(std::abs(gx));
  }
}

#ifdef SCOOTER_HAVE_X86
__attribute__((target("avx2"))) inline __m256i load(const uint8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}

__attribute__((target("avx2"))) inline __m256i abs_diff_u8(__m256i a, __m256i b) {
  return _mm256_or_si256(_mm256_subs_epu8(a, b), _mm256_subs_epu8(b, a));
}

__attribute__((target("avx2"))) void row_sad_avx2(const uint8_t* ref, int x, const uint8_t* search,
                                                  int offset, int lanes, uint8_t* out) {
  // Written out: GCC keeps a loop over the five broadcasts in memory.
  const __m256i r0 = _mm256_set1_epi8(static_cast<char>(ref[x - 2]));
  const __m256i r1 = _mm256_set1_epi8(static_cast<char>(ref[x - 1]));
  const __m256i r2 = _mm256_set1_epi8(static_cast<char>(ref[x]));
  const __m256i r3 = _mm256_set1_epi8(static_cast<char>(ref[x + 1]));
  const __m256i r4 = _mm256_set1_epi8(static_cast<char>(ref[x + 2]));
  const uint8_t* base = search + x - kWindowRadius + offset;
  for (int c = 0; c < lanes; c += 32) {
    const uint8_t* b = base + c;
    __m256i acc = abs_diff_u8(load(b), r0);
    acc = _mm256_adds_epu8(acc, abs_diff_u8(load(b + 1), r1));
    acc = _mm256_adds_epu8(acc, abs_diff_u8(load(b + 2), r2));
    acc = _mm256_adds_epu8(acc, abs_diff_u8(load(b + 3), r3));
    acc = _mm256_adds_epu8(acc, abs_diff_u8(load(b + 4), r4));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + c), acc);
  }
}

__attribute__((target("avx2"))) inline __m256i load_widened(const uint8_t* p) {
  return _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

// Index of the first lane holding target_value (it is one of the lanes).
__attribute__((target("avx2"))) int find_first_avx2(const uint16_t* costs, int lanes,
                                                    uint16_t target_value) {
  const __m256i target = _mm256_set1_epi16(static_cast<int16_t>(target_value));
  for (int c = 0; c < lanes; c += 16) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(costs + c));
    const auto bits = static_cast<uint32_t>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(v, target)));
    if (bits != 0) return c + __builtin_ctz(bits) / 2;
  }
  return 0;  // not reached
}

__attribute__((target("avx2"))) inline uint16_t horizontal_min_avx2(__m256i m) {
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256(m, 1));
  return static_cast<uint16_t>(_mm_extract_epi16(_mm_minpos_epu16(m128), 0));
}

// sum_rows_scalar and argmin_scalar in one pass: the minimum is kept in a register while
// the sums are stored, and only the index search reads them again. Lanes are masked only
// where [lo, hi) does not cover them all (near the image borders).
__attribute__((target("avx2"))) int sum_rows_argmin_avx2(const uint8_t* const rows[5], int lanes,
                                                         int lo, int hi, uint16_t* costs) {
  __m256i m = _mm256_set1_epi16(-1);
  if (lo <= 0 && hi >= lanes) {
    for (int c = 0; c < lanes; c += 16) {
      __m256i s = _mm256_add_epi16(load_widened(rows[0] + c), load_widened(rows[1] + c));
      s = _mm256_add_epi16(s,
                           _mm256_add_epi16(load_widened(rows[2] + c), load_widened(rows[3] + c)));
      s = _mm256_add_epi16(s, load_widened(rows[4] + c));
      m = _mm256_min_epu16(m, s);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(costs + c), s);
    }
  } else {
    const __m256i step = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    const __m256i lo_v = _mm256_set1_epi16(static_cast<int16_t>(lo - 1));
    const __m256i hi_v = _mm256_set1_epi16(static_cast<int16_t>(hi));
    for (int c = 0; c < lanes; c += 16) {
      __m256i s = _mm256_add_epi16(load_widened(rows[0] + c), load_widened(rows[1] + c));
      s = _mm256_add_epi16(s,
                           _mm256_add_epi16(load_widened(rows[2] + c), load_widened(rows[3] + c)));
      s = _mm256_add_epi16(s, load_widened(rows[4] + c));
      const __m256i idx = _mm256_add_epi16(step, _mm256_set1_epi16(static_cast<int16_t>(c)));
      const __m256i inside =
          _mm256_and_si256(_mm256_cmpgt_epi16(idx, lo_v), _mm256_cmpgt_epi16(hi_v, idx));
      s = _mm256_or_si256(s, _mm256_andnot_si256(inside, _mm256_set1_epi16(-1)));
      m = _mm256_min_epu16(m, s);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(costs + c), s);
    }
  }
  return find_first_avx2(costs, lanes, horizontal_min_avx2(m));
}

__attribute__((target("avx2"))) bool distinct_avx2(const uint16_t* costs, int lanes, int best,
                                                   uint16_t limit) {
  // Count the lanes at or below the limit, then take away best - 1 .. best + 1.
  const __m256i limit_v = _mm256_set1_epi16(static_cast<int16_t>(limit));
  int at_most = 0;
  for (int c = 0; c < lanes; c += 16) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(costs + c));
    const __m256i le = _mm256_cmpeq_epi16(_mm256_min_epu16(v, limit_v), v);
    at_most += __builtin_popcount(static_cast<uint32_t>(_mm256_movemask_epi8(le)));
  }
  int near = 0;
  for (int k = std::max(0, best - 1); k <= std::min(lanes - 1, best + 1); ++k) {
    near += costs[k] <= limit ? 2 : 0;  // two mask bits per lane
  }
  return at_most == near;
}

__attribute__((target("avx2"))) void abs_gradient_row_avx2(const uint8_t* above, const uint8_t* row,
                                                           const uint8_t* below, int width,
                                                           int16_t* out) {
  int x = 1;
  for (; x + 16 + 1 <= width; x += 16) {
    const __m256i a = _mm256_sub_epi16(load_widened(above + x + 1), load_widened(above + x - 1));
    const __m256i m = _mm256_sub_epi16(load_widened(row + x + 1), load_widened(row + x - 1));
    const __m256i b = _mm256_sub_epi16(load_widened(below + x + 1), load_widened(below + x - 1));
    const __m256i g = _mm256_add_epi16(_mm256_add_epi16(a, b), _mm256_slli_epi16(m, 1));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + x), _mm256_abs_epi16(g));
  }
  abs_gradient_row_scalar(above + x - 1, row + x - 1, below + x - 1, width - x + 1, out + x - 1);
}

// Bit 2k set where g[k] >= threshold and g[k] is a maximum along the row (g[k] >= g[k-1],
// g[k] > g[k+1]), k < 16: the feature test of detect_features, 16 pixels at a time.
__attribute__((target("avx2"))) uint32_t edge_mask_avx2(const int16_t* g, int threshold) {
  const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g));
  const __m256i before = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g - 1));
  const __m256i after = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(g + 1));
  const __m256i strong =
      _mm256_cmpgt_epi16(v, _mm256_set1_epi16(static_cast<int16_t>(threshold - 1)));
  const __m256i not_below = _mm256_andnot_si256(_mm256_cmpgt_epi16(before, v), strong);
  const __m256i peak = _mm256_and_si256(not_below, _mm256_cmpgt_epi16(v, after));
  return static_cast<uint32_t>(_mm256_movemask_epi8(peak)) & 0x55555555u;
}

bool cpu_has_avx2() {
  return __builtin_cpu_supports("avx2") != 0;
}
#else
bool cpu_has_avx2() {
  return false;
}
#endif

}  // namespace

EdgeStereoMatcher::EdgeStereoMatcher(const StereoParams& params, SimdLevel max_level)
    : params_(params) {
  params_.validate();
  if (max_level >= SimdLevel::kAvx2 && cpu_has_avx2()) level_ = SimdLevel::kAvx2;
  simd_ = level_ >= SimdLevel::kAvx2;
  width_ = params_.camera.width;
  height_ = params_.camera.height;
  slots_ = params_.disparity_slots();
  lanes_ = round_up(slots_, kLaneBlock);
  pad_front_ = round_up(params_.max_disparity_px + 2 * kLaneBlock, 32);
  const int pad_back = params_.min_disparity_px + lanes_ + 2 * kLaneBlock;
  stride_ = round_up(pad_front_ + width_ + pad_back, 32);

  const size_t image_bytes = static_cast<size_t>(stride_) * static_cast<size_t>(height_);
  left_pad_.assign(image_bytes, 0);
  right_pad_.assign(image_bytes, 0);
  gradient_row_.assign(static_cast<size_t>(width_) + 32, 0);
  const int capacity = params_.max_features > 0 ? params_.max_features : width_ * height_;
  features_.resize(static_cast<size_t>(capacity));
  sorted_.resize(static_cast<size_t>(capacity));
  column_start_.assign(static_cast<size_t>(width_) + 1, 0);
  row_sad_.assign(static_cast<size_t>(5 * lanes_), 0);
  lr_rows_.assign(static_cast<size_t>(5 * lanes_), 0);
  costs_.assign(static_cast<size_t>(lanes_), 0);
  lr_costs_.assign(static_cast<size_t>(lanes_), 0);
  matches_.reserve(static_cast<size_t>(capacity));
  candidates_.resize(static_cast<size_t>(capacity));
  order_.resize(static_cast<size_t>(capacity));
  order_scratch_.resize(static_cast<size_t>(capacity));
  buckets_.resize(static_cast<size_t>(std::max(width_, height_)) + 1);
  disparity_.create(height_, width_, CV_16SC1);
  disparity_.setTo(0);
  // floor(c * (1 + uniqueness)) + distinct_margin for every cost c <= max_sad: the loop looks
  // it up instead of a double multiply and floor per feature.
  distinct_limit_.resize(static_cast<size_t>(params_.max_sad) + 1);
  for (int c = 0; c <= params_.max_sad; ++c) {
    distinct_limit_[static_cast<size_t>(c)] = static_cast<uint16_t>(
        std::min(65534.0, std::floor(c * (1.0 + params_.uniqueness)) + params_.distinct_margin));
  }
}

int EdgeStereoMatcher::reference_sad(const cv::Mat& left, const cv::Mat& right, int x, int y,
                                     int d) {
  if (left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size()) {
    throw std::invalid_argument("reference_sad: expected two CV_8UC1 images of one size");
  }
  if (x - kWindowRadius < 0 || x + d + kWindowRadius >= left.cols || y - kWindowRadius < 0 ||
      y + kWindowRadius >= left.rows || x + kWindowRadius >= left.cols) {
    throw std::invalid_argument("reference_sad: window at x=" + std::to_string(x) +
                                " y=" + std::to_string(y) + " d=" + std::to_string(d) +
                                " leaves the image");
  }
  int sum = 0;
  for (int j = -kWindowRadius; j <= kWindowRadius; ++j) {
    int row = 0;
    for (int i = -kWindowRadius; i <= kWindowRadius; ++i) {
      row +=
          std::abs(int{left.at<uint8_t>(y + j, x + i + d)} - int{right.at<uint8_t>(y + j, x + i)});
    }
    sum += std::min(row, 255);
  }
  return sum;
}

void EdgeStereoMatcher::pad_images(const cv::Mat& left, const cv::Mat& right) {
  for (int y = 0; y < height_; ++y) {
    const size_t row =
        static_cast<size_t>(y) * static_cast<size_t>(stride_) + static_cast<size_t>(pad_front_);
    std::memcpy(left_pad_.data() + row, left.ptr<uint8_t>(y), static_cast<size_t>(width_));
    std::memcpy(right_pad_.data() + row, right.ptr<uint8_t>(y), static_cast<size_t>(width_));
  }
}

void EdgeStereoMatcher::detect_features(const cv::Mat& right) {
  const int threshold = params_.edge_threshold;
  const int capacity = static_cast<int>(features_.size());
  // A feature needs its 5x5 window inside the image and at least one disparity to search.
  const int x_last = width_ - 1 - kWindowRadius - params_.min_disparity_px;
  int count = 0;
  int16_t* g = gradient_row_.data();
  // High contrast and a maximum along the row: one feature per edge crossing.
  auto add = [&](int x, int y) {
    if (count == capacity) {
      ++stats_.dropped_features;
      return;
    }
    features_[static_cast<size_t>(count++)] = {static_cast<int16_t>(x), static_cast<int16_t>(y)};
  };
  for (int y = kWindowRadius; y < height_ - kWindowRadius; y += params_.feature_row_step) {
    const uint8_t* above = right.ptr<uint8_t>(y - 1);
    const uint8_t* row = right.ptr<uint8_t>(y);
    const uint8_t* below = right.ptr<uint8_t>(y + 1);
    int x = kWindowRadius;
#ifdef SCOOTER_HAVE_X86
    if (simd_) {
      abs_gradient_row_avx2(above, row, below, width_, g);
      for (; x + 16 <= x_last + 1; x += 16) {
        for (uint32_t bits = edge_mask_avx2(g + x, threshold); bits != 0; bits &= bits - 1) {
          add(x + __builtin_ctz(bits) / 2, y);
        }
      }
    } else {
      abs_gradient_row_scalar(above, row, below, width_, g);
    }
#else
    abs_gradient_row_scalar(above, row, below, width_, g);
#endif
    for (; x <= x_last; ++x) {
      if (g[x] >= threshold && g[x] >= g[x - 1] && g[x] > g[x + 1]) add(x, y);
    }
  }
  stats_.features = count;
}

void EdgeStereoMatcher::sort_features_by_column() {
  std::fill(column_start_.begin(), column_start_.end(), 0);
  for (int i = 0; i < stats_.features; ++i) {
    ++column_start_[static_cast<size_t>(features_[static_cast<size_t>(i)].x) + 1];
  }
  for (int x = 0; x < width_; ++x) column_start_[x + 1] += column_start_[x];
  // Scatter in row-major order: rows stay ascending within a column. column_start_[x]
  // advances to the next free slot, and ends as the start of column x + 1.
  for (int i = 0; i < stats_.features; ++i) {
    const Feature f = features_[static_cast<size_t>(i)];
    sorted_[static_cast<size_t>(column_start_[static_cast<size_t>(f.x)]++)] = f;
  }
}

void EdgeStereoMatcher::row_sad(const uint8_t* ref, int x, const uint8_t* search, int offset,
                                uint8_t* out) const {
#ifdef SCOOTER_HAVE_X86
  if (simd_) {
    row_sad_avx2(ref, x, search, offset, lanes_, out);
    return;
  }
#endif
  row_sad_scalar(ref, x, search, offset, lanes_, out);
}

int EdgeStereoMatcher::sum_rows_argmin(const uint8_t* const rows[5], int lo, int hi,
                                       uint16_t* costs) const {
#ifdef SCOOTER_HAVE_X86
  if (simd_) return sum_rows_argmin_avx2(rows, lanes_, lo, hi, costs);
#endif
  sum_rows_scalar(rows, lanes_, lo, hi, costs);
  return argmin_scalar(costs, lanes_);
}

int EdgeStereoMatcher::feature_costs(int x, int y) {
  const int valid = std::min(params_.max_disparity_px, width_ - 1 - kWindowRadius - x) -
                    params_.min_disparity_px + 1;
  const uint8_t* rows[5];
  for (int j = -kWindowRadius; j <= kWindowRadius; ++j) {
    const int r = y + j;
    const int slot = r % 5;
    uint8_t* out = row_sad_.data() + static_cast<size_t>(slot * lanes_);
    if (row_tag_[slot] != r) {
      const size_t offset =
          static_cast<size_t>(r) * static_cast<size_t>(stride_) + static_cast<size_t>(pad_front_);
      row_sad(right_pad_.data() + offset, x, left_pad_.data() + offset, params_.min_disparity_px,
              out);
      row_tag_[slot] = r;
    }
    rows[j + kWindowRadius] = out;
  }
  return sum_rows_argmin(rows, 0, valid, costs_.data());
}

bool EdgeStereoMatcher::left_right_consistent(int x_left, int y, int disparity) {
  // Search the right image for the left pixel: lane k is disparity max - k.
  const int dmax = params_.max_disparity_px;
  const int lo = std::max(0, dmax - (x_left - kWindowRadius));
  const uint8_t* rows[5];
  for (int j = -kWindowRadius; j <= kWindowRadius; ++j) {
    const int r = y + j;
    const int slot = r % 5;
    uint8_t* out = lr_rows_.data() + static_cast<size_t>(slot * lanes_);
    if (lr_tag_[slot] != r) {
      const size_t offset =
          static_cast<size_t>(r) * static_cast<size_t>(stride_) + static_cast<size_t>(pad_front_);
      row_sad(left_pad_.data() + offset, x_left, right_pad_.data() + offset, -dmax, out);
      lr_tag_[slot] = r;
    }
    rows[j + kWindowRadius] = out;
  }
  const int best = sum_rows_argmin(rows, lo, slots_, lr_costs_.data());
  return lr_costs_[static_cast<size_t>(best)] != kNoCost &&
         std::abs((dmax - best) - disparity) <= 1;
}

void EdgeStereoMatcher::check_candidates() {
  // Candidates to check, sorted by row and then (stably) by left column: a counting sort
  // each, so that neighbouring rows of one left column follow each other.
  int n = 0;
  for (int i = 0; i < candidate_count_; ++i) {
    if (candidates_[static_cast<size_t>(i)].check) order_scratch_[static_cast<size_t>(n++)] = i;
  }
  auto counting_sort = [&](const std::vector<int>& in, std::vector<int>& out, int keys, auto key) {
    std::fill(buckets_.begin(), buckets_.begin() + keys + 1, 0);
    for (int k = 0; k < n; ++k)
      ++buckets_[static_cast<size_t>(key(in[static_cast<size_t>(k)])) + 1];
    for (int b = 0; b < keys; ++b)
      buckets_[static_cast<size_t>(b) + 1] += buckets_[static_cast<size_t>(b)];
    for (int k = 0; k < n; ++k) {
      const int i = in[static_cast<size_t>(k)];
      out[static_cast<size_t>(buckets_[static_cast<size_t>(key(i))]++)] = i;
    }
  };
  counting_sort(order_scratch_, order_, height_,
                [&](int i) { return int{candidates_[static_cast<size_t>(i)].match.y}; });
  counting_sort(order_, order_scratch_, width_,
                [&](int i) { return int{candidates_[static_cast<size_t>(i)].x_left}; });
  int column = -1;
  for (int k = 0; k < n; ++k) {
    Candidate& c = candidates_[static_cast<size_t>(order_scratch_[static_cast<size_t>(k)])];
    if (c.x_left != column) {
      column = c.x_left;
      std::fill(std::begin(lr_tag_), std::end(lr_tag_), -1);
    }
    c.consistent = left_right_consistent(c.x_left, c.match.y, c.disparity);
  }
}

void EdgeStereoMatcher::match(const cv::Mat& left, const cv::Mat& right) {
  stats_ = MatchStats{};
  // Only the last pair's matches are non-zero in disparity_: clearing them is a few
  // thousand stores instead of the whole image (Mat::setTo would also allocate).
  for (const StereoMatch& m : matches_) {
    disparity_.at<int16_t>(m.y, m.x_right + round_positive(m.disparity_px)) = 0;
  }
  matches_.clear();
  candidate_count_ = 0;
  pad_images(left, right);
  detect_features(right);
  sort_features_by_column();

  const int dmin = params_.min_disparity_px;
  uint16_t* costs = costs_.data();
  int begin = 0;
  for (int x = 0; x < width_; ++x) {
    const int end = column_start_[static_cast<size_t>(x)];
    std::fill(std::begin(row_tag_), std::end(row_tag_), -1);
    for (int i = begin; i < end; ++i) {
      const Feature f = sorted_[static_cast<size_t>(i)];
      const int best = feature_costs(f.x, f.y);
      const uint16_t c0 = costs[best];
      if (c0 == kNoCost) {
        ++stats_.rejected_range;
        continue;
      }
      if (c0 > params_.max_sad) {
        ++stats_.rejected_cost;
        continue;
      }
      // A minimum at either end of the range may lie outside it: no parabola, no match.
      if (best == 0 || best + 1 >= lanes_ || costs[best + 1] == kNoCost) {
        ++stats_.rejected_range;
        continue;
      }
      // Distinct: every cost farther than 1 px from the best exceeds best * (1 + u) + margin.
      // The margin is what rejects periodic texture: there the true and a period-shifted
      // match cost about the same, and which is lower is decided by noise and sampling, so
      // a small best cost beats the runner-up by a small ratio-free difference.
      const uint16_t limit = distinct_limit_[c0];
#ifdef SCOOTER_HAVE_X86
      const bool distinct = simd_ ? distinct_avx2(costs, lanes_, best, limit)
                                  : distinct_scalar(costs, lanes_, best, limit);
#else
      const bool distinct = distinct_scalar(costs, lanes_, best, limit);
#endif
      if (!distinct) {
        ++stats_.rejected_unique;
        continue;
      }
      // Equiangular (V) fit through the costs at best - 1, best, best + 1: two lines of
      // equal and opposite slope, the steeper side's slope. A SAD grows about linearly with
      // a small shift, which the V models; the parabola (made for squared costs) pulled the
      // estimates toward whole pixels (docs/results.md, sub-pixel).
      const int cm = costs[best - 1];
      const int cp = costs[best + 1];
      const int rise = std::max(cm, cp) - int{c0};
      const float offset =
          rise > 0 ? static_cast<float>(cm - cp) / static_cast<float>(2 * rise) : 0.0f;
      const float disparity = static_cast<float>(dmin + best) + std::clamp(offset, -0.5f, 0.5f);
      const int x_left = f.x + round_positive(disparity);
      // Where the search range is cut short by the image border the true match may lie
      // outside the left image; a wrong match there is only caught by the left-right
      // check, so the border band always gets it.
      const bool truncated = f.x + kWindowRadius + params_.max_disparity_px >= width_;
      // A match the object-point stage drops anyway (floor, ceiling, beyond max range)
      // is not worth a second search: the check changes no object point.
      const bool wanted = params_.left_right_check || truncated;
      const bool votes = !wanted || params_.check_unused_matches ||
                         match_use(params_, f.x, f.y, disparity) == MatchUse::kVote;
      if (wanted && !votes) ++stats_.unchecked_unused;
      const bool check = wanted && votes;
      candidates_[static_cast<size_t>(candidate_count_++)] = {{f.x, f.y, disparity, c0},
                                                              static_cast<int16_t>(x_left),
                                                              static_cast<int16_t>(dmin + best),
                                                              check,
                                                              true};
    }
    begin = end;
  }
  check_candidates();
  for (int i = 0; i < candidate_count_; ++i) {
    const Candidate& c = candidates_[static_cast<size_t>(i)];
    if (c.check && !c.consistent) {
      ++stats_.rejected_lr;
      continue;
    }
    matches_.push_back(c.match);
    disparity_.at<int16_t>(c.match.y, c.x_left) =
        static_cast<int16_t>(round_positive(c.match.disparity_px * 16.0f));
  }
  stats_.matched = static_cast<int>(matches_.size());
}

}  // namespace scooter::estimation
