// Vertical line segments and their stereo matching (Moon, Miura, Shirai, sec. 2.2-2.4, 3.3-3.4).
//
// Extraction makes three passes over the image. Pass 1 (top-down, vector code): the Sobel
// x-gradient of each row, its local maxima along the row as edge pixels, and for each the
// longest chain of same-sign edge pixels ending at it, linked within one column from row to
// row (one missing row bridged, so sensor noise does not cut a long edge in two). Pass 2
// (bottom-up, vector code): the same from below, keeping only pixels on chains of at least the
// minimum length; textured surfaces have edge pixels everywhere but few long vertical chains.
// Both passes run as AVX2 where the CPU has it (32 pixels a step), else as portable code with
// the same results. Pass 3 (top-down): the kept pixels are linked into segments, each
// continuing the open segment that ended within one column of it, chosen without branches
// (the candidates' order is unpredictable on texture). Matching is dynamic programming over
// horizontal bands: every band row takes the segments of both images that cross it, in column
// order, and finds the order-preserving assignment of least cost; a pair is matched when it
// wins the majority of the bands both segments cross.
#include "estimation/vertical_segments.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <opencv2/core/hal/intrin.hpp>
#include <sstream>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SCOOTER_SEGMENTS_X86 1
#endif

#include "estimation/object_points.hpp"

namespace scooter::estimation {
namespace {

constexpr int kSideOffsetPx = 3;  // side intensities are read this far from the edge pixel
constexpr int kMaxGapRows = 1;    // rows without an edge pixel a segment may bridge
// A segment's rows must hold edge pixels at least this densely (bridged rows are the rest).
constexpr double kMinFill = 0.75;

template <typename T>
void require(bool ok, const char* field, T value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "vertical segment parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

StereoStatus check_image(const cv::Mat& m, const CameraModel& camera) {
  if (m.empty()) return StereoStatus::kEmptyImage;
  if (m.depth() != CV_8U) return StereoStatus::kUnsupportedDepth;
  if (m.channels() != 1) return StereoStatus::kUnsupportedChannels;
  if (m.cols != camera.width || m.rows != camera.height) return StereoStatus::kWrongSize;
  return StereoStatus::kOk;
}

StereoStatus check_pair(const cv::Mat& left, const cv::Mat& right, const CameraModel& camera) {
  if (left.empty() || right.empty()) return StereoStatus::kEmptyImage;
  if (left.size() != right.size()) return StereoStatus::kSizeMismatch;
  const StereoStatus l = check_image(left, camera);
  return l != StereoStatus::kOk ? l : check_image(right, camera);
}

std::string describe(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows) + " " + cv::typeToString(m.type());
}

#ifdef SCOOTER_SEGMENTS_X86
// AVX2 versions of passes 1 and 2 (32 pixels per step); the portable code below (the
// VerticalSegmentExtractor members of the same names) is the reference they must equal.

__attribute__((target("avx2"))) inline __m256i widen(const uint8_t* p) {
  return _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

__attribute__((target("avx2"))) inline __m256i load8(const int8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}

__attribute__((target("avx2"))) inline __m256i load16(const int16_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}

// Sobel x of columns 1 .. w - 2 straight from the three rows: [1 2 1]^T [-1 0 1].
// Columns 0, 1, w - 2 and w - 1 get 0: edge pixels lie in columns 2 .. w - 3.
__attribute__((target("avx2"))) void sobel_row_avx2(const uint8_t* above, const uint8_t* row,
                                                    const uint8_t* below, int w,
                                                    int16_t* gradient) {
  int x = 1;
  for (; x + 17 <= w; x += 16) {
    const __m256i a = _mm256_sub_epi16(widen(above + x + 1), widen(above + x - 1));
    const __m256i b = _mm256_sub_epi16(widen(row + x + 1), widen(row + x - 1));
    const __m256i c = _mm256_sub_epi16(widen(below + x + 1), widen(below + x - 1));
    const __m256i g = _mm256_add_epi16(_mm256_add_epi16(a, c), _mm256_slli_epi16(b, 1));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(gradient + x), g);
  }
  for (; x + 1 < w; ++x) {
    gradient[x] =
        static_cast<int16_t>((above[x + 1] - above[x - 1]) + 2 * (row[x + 1] - row[x - 1]) +
                             (below[x + 1] - below[x - 1]));
  }
  gradient[0] = 0;
  gradient[1] = 0;
  gradient[w - 2] = 0;
  gradient[w - 1] = 0;
}

// Longest same-sign chain ending within a column of x in row r, rising (> 0) or falling.
__attribute__((target("avx2"))) inline __m256i max3(const int8_t* r) {
  return _mm256_max_epi8(_mm256_max_epi8(load8(r - 1), load8(r)), load8(r + 1));
}
__attribute__((target("avx2"))) inline __m256i min3(const int8_t* r) {
  return _mm256_min_epi8(_mm256_min_epi8(load8(r - 1), load8(r)), load8(r + 1));
}

// 1 + the longer of the chains from the next row and across a bridged row (one row more),
// rising in the first result, falling in the second; saturating int8 arithmetic.
__attribute__((target("avx2"))) inline void extend_chains(const int8_t* next, const int8_t* bridged,
                                                          __m256i& rising, __m256i& falling) {
  const __m256i zero = _mm256_setzero_si256();
  const __m256i one = _mm256_set1_epi8(1);
  __m256i r2 = _mm256_max_epi8(max3(bridged), zero);
  r2 = _mm256_adds_epi8(r2, _mm256_min_epi8(r2, one));
  rising = _mm256_adds_epi8(_mm256_max_epi8(_mm256_max_epi8(max3(next), zero), r2), one);
  __m256i f2 = _mm256_max_epi8(_mm256_subs_epi8(zero, min3(bridged)), zero);
  f2 = _mm256_adds_epi8(f2, _mm256_min_epi8(f2, one));
  falling = _mm256_adds_epi8(
      _mm256_max_epi8(_mm256_max_epi8(_mm256_subs_epi8(zero, min3(next)), zero), f2), one);
}

// Pass 1 for one row: edge pixels (|g| >= link, >= the left neighbour's, > the right one's)
// and their signed chain lengths from above.
__attribute__((target("avx2"))) void chain_lengths_down_avx2(const int16_t* gradient,
                                                             const int8_t* above,
                                                             const int8_t* above2, int w, int link,
                                                             int8_t* out) {
  const __m256i threshold = _mm256_set1_epi16(static_cast<int16_t>(link - 1));
  const __m256i zero = _mm256_setzero_si256();
  for (int x = 0; x < w; x += 32) {
    __m256i edge[2], up[2];
    for (int half = 0; half < 2; ++half) {
      const int at = x + 16 * half;
      const __m256i g = load16(gradient + at);
      const __m256i m = _mm256_abs_epi16(g);
      const __m256i before = _mm256_abs_epi16(load16(gradient + at - 1));
      const __m256i after = _mm256_abs_epi16(load16(gradient + at + 1));
      edge[half] = _mm256_andnot_si256(
          _mm256_cmpgt_epi16(before, m),
          _mm256_and_si256(_mm256_cmpgt_epi16(m, threshold), _mm256_cmpgt_epi16(m, after)));
      up[half] = _mm256_cmpgt_epi16(g, zero);
    }
    // packs works within 128-bit lanes; the permute puts the 32 bytes back in column order.
    const __m256i is_edge = _mm256_permute4x64_epi64(_mm256_packs_epi16(edge[0], edge[1]), 0xD8);
    const __m256i rising = _mm256_permute4x64_epi64(_mm256_packs_epi16(up[0], up[1]), 0xD8);
    __m256i r, f;
    extend_chains(above + x, above2 + x, r, f);
    const __m256i chain = _mm256_or_si256(_mm256_and_si256(r, rising),
                                          _mm256_andnot_si256(rising, _mm256_subs_epi8(zero, f)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + x), _mm256_and_si256(chain, is_edge));
  }
}

// Pass 2 for one row: chain lengths from below into `up`, and `down` becomes the kept flags
// (-1 where the chain through the pixel spans at least `wanted` rows, else 0).
__attribute__((target("avx2"))) void keep_long_chains_avx2(int8_t* down, const int8_t* below,
                                                           const int8_t* below2, int w,
                                                           int8_t wanted, int8_t* up) {
  const __m256i zero = _mm256_setzero_si256();
  const __m256i above_wanted = _mm256_set1_epi8(wanted);
  const __m256i below_wanted = _mm256_set1_epi8(static_cast<int8_t>(-wanted));
  for (int x = 0; x < w; x += 32) {
    const __m256i d = load8(down + x);
    __m256i r, f;
    extend_chains(below + x, below2 + x, r, f);
    const __m256i u =
        _mm256_or_si256(_mm256_and_si256(r, _mm256_cmpgt_epi8(d, zero)),
                        _mm256_and_si256(_mm256_subs_epi8(zero, f), _mm256_cmpgt_epi8(zero, d)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(up + x), u);
    const __m256i through = _mm256_adds_epi8(d, u);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(down + x),
                        _mm256_or_si256(_mm256_cmpgt_epi8(through, above_wanted),
                                        _mm256_cmpgt_epi8(below_wanted, through)));
  }
}

// Bit i of masks[b] = the sign bit of kept[32 b + i] (pass 3's kept flags are -1 or 0).
__attribute__((target("avx2"))) void kept_masks_avx2(const int8_t* kept, int blocks,
                                                     uint32_t* masks) {
  for (int b = 0; b < blocks; ++b) {
    masks[b] = static_cast<uint32_t>(_mm256_movemask_epi8(load8(kept + 32 * b)));
  }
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

void VerticalSegmentParams::validate() const {
  require(min_length_px >= 3 && min_length_px <= 8192, "min_length_px", min_length_px,
          "3..8192 rows");
  require(link_gradient >= 1 && link_gradient <= 1020, "link_gradient", link_gradient,
          "1..1020 (|Sobel x| of an 8-bit image)");
  require(min_mean_gradient >= 1 && min_mean_gradient <= 1020, "min_mean_gradient",
          min_mean_gradient, "1..1020 (|Sobel x| of an 8-bit image)");
  require(std::isfinite(max_lean) && max_lean >= 0.0 && max_lean <= 1.0, "max_lean", max_lean,
          "0..1 columns per row");
  require(max_count >= 1 && max_count <= 100000, "max_count", max_count, "1..100000");
  require(std::isfinite(intensity_tolerance) && intensity_tolerance > 0.0 &&
              intensity_tolerance <= 255.0,
          "intensity_tolerance", intensity_tolerance, "a grey-level difference in (0, 255]");
  require(std::isfinite(max_match_cost) && max_match_cost >= 0.0 && max_match_cost <= 100.0,
          "max_match_cost", max_match_cost, "0..100");
  require(std::isfinite(min_length_similarity) && min_length_similarity >= 0.0 &&
              min_length_similarity <= 1.0,
          "min_length_similarity", min_length_similarity, "0..1 (Eq. 11)");
  require(std::isfinite(pan_sigma_rad) && pan_sigma_rad >= 0.0 && pan_sigma_rad <= 1.0,
          "pan_sigma_rad", pan_sigma_rad, "0..1 rad");
}

Eigen::Vector2d segment_position(double xl_px, double xr_px, double pan_rad,
                                 const CameraModel& camera, const Eigen::Vector2d& head_offset_m) {
  // Moon et al. Eq. (10) (= Kidono Eq. 2) in the head frame, then turned by the pan angle
  // about the head axis and moved by the head offset, as object points are.
  const Eigen::Vector2d head = stereo_position(xl_px, xr_px, camera.focal_px, camera.baseline_m);
  return head_offset_m + Eigen::Rotation2Dd(pan_rad).toRotationMatrix() * head;
}

Eigen::Matrix<double, 2, 3> segment_position_jacobian(double xl_px, double xr_px, double pan_rad,
                                                      const CameraModel& camera) {
  const Eigen::Vector2d head = stereo_position(xl_px, xr_px, camera.focal_px, camera.baseline_m);
  const double c = std::cos(pan_rad), s = std::sin(pan_rad);
  Eigen::Matrix2d rotation;
  rotation << c, -s, s, c;
  Eigen::Matrix2d d_rotation;  // d R(phi) / d phi
  d_rotation << -s, -c, c, -s;
  Eigen::Matrix<double, 2, 3> j;
  j.leftCols<2>() =
      rotation * stereo_position_jacobian(xl_px, xr_px, camera.focal_px, camera.baseline_m);
  j.col(2) = d_rotation * head;
  return j;
}

Eigen::Matrix2d segment_covariance(double xl_px, double xr_px, double pan_rad,
                                   const CameraModel& camera, double sigma_px,
                                   double pan_sigma_rad) {
  // Eq. (5) with Sigma_m = 0 (the segment is measured, not mapped): the image positions'
  // part (sigma_pixel each, sec. 2.2) and the pan angle's part of the robot state.
  const Eigen::Matrix<double, 2, 3> j = segment_position_jacobian(xl_px, xr_px, pan_rad, camera);
  const Eigen::Vector3d variances(sigma_px * sigma_px, sigma_px * sigma_px,
                                  pan_sigma_rad * pan_sigma_rad);
  return j * variances.asDiagonal() * j.transpose();
}

double length_similarity(double left_length, double right_length) {
  // Eq. (11): gamma(l_l, l_r) = min(l_l, l_r) / max(l_l, l_r).
  if (!(left_length > 0.0) || !(right_length > 0.0)) return 0.0;
  return std::min(left_length, right_length) / std::max(left_length, right_length);
}

std::string describe_segment_input_problem(const cv::Mat& left, const cv::Mat& right,
                                           const CameraModel& camera) {
  const StereoStatus status = check_pair(left, right, camera);
  if (status == StereoStatus::kOk) return {};
  if (status == StereoStatus::kEmptyImage) {
    const char* which =
        left.empty() && right.empty() ? "both images" : (left.empty() ? "left" : "right");
    return std::string("vertical segments: ") + which + " empty, expected " +
           std::to_string(camera.width) + "x" + std::to_string(camera.height) + " CV_8UC1 images";
  }
  return std::string("vertical segments: ") + to_string(status) + " (left " + describe(left) +
         ", right " + describe(right) + "; expected " + std::to_string(camera.width) + "x" +
         std::to_string(camera.height) + " CV_8UC1, the rectified grey images)";
}

// ---------------------------------------------------------------------------------------------
// Extraction

VerticalSegmentExtractor::VerticalSegmentExtractor(const CameraModel& camera,
                                                   const VerticalSegmentParams& params,
                                                   SimdLevel max_level)
    : camera_(camera), params_(params) {
  camera_.validate();
  params_.validate();
  if (max_level >= SimdLevel::kAvx2 && cpu_has_avx2()) level_ = SimdLevel::kAvx2;
  const auto width = static_cast<size_t>(camera_.width);
  const auto height = static_cast<size_t>(camera_.height);
  stride_ = static_cast<size_t>(camera_.width + 2 * kPad);
  smooth_.assign(stride_, 0);
  magnitude_.assign(stride_, 0);
  chains_.assign(height * stride_, 0);
  gradients_.assign(height * stride_, 0);
  for (auto& u : up_) u.assign(stride_, 0);
  zero_row_.assign(stride_, 0);
  // Edge pixels of a row are never adjacent (local maxima), so a row holds at most width / 2;
  // open segments end in one of the last two rows, and the current row starts up to width / 2
  // more: 1.5 width tracks at most. Track ids are stored + 1 (0 = none) in 16 bits.
  const size_t pool = 2 * width + 2;
  tracks_.assign(pool, Track{});
  last_row_.assign(pool + 1, kNoRow);
  free_.reserve(pool);
  for (auto& ring : ends_) ring.assign(2 * width, 0);
  for (auto& list : row_pixels_) list.pixels.assign(width, 0);
  kept_masks_.assign((width + 31) / 32, 0);
}

void VerticalSegmentExtractor::close(const Track& t, std::vector<VerticalSegment>& out) {
  const int length = t.last - t.top + 1;
  if (length < params_.min_length_px) return;
  if (t.count < kMinFill * length) return;
  const double mean_gradient = static_cast<double>(t.sum_gradient) / t.count;
  if (mean_gradient < params_.min_mean_gradient) return;
  if (t.max_x - t.min_x > 1.0 + params_.max_lean * length) return;
  if (out.size() >= static_cast<size_t>(params_.max_count)) {
    ++dropped_;
    return;
  }
  VerticalSegment s;
  s.top_row = t.top;
  s.bottom_row = t.last;
  s.sign = t.sign;
  s.column_px = static_cast<float>(
      (static_cast<double>(t.sum_x) + static_cast<double>(t.sum_offset)) / t.count);
  s.mean_gradient = static_cast<float>(mean_gradient);
  s.left_intensity = static_cast<float>(static_cast<double>(t.sum_left) / t.count);
  s.right_intensity = static_cast<float>(static_cast<double>(t.sum_right) / t.count);
  out.push_back(s);
}

void VerticalSegmentExtractor::sobel_row(const uint8_t* above, const uint8_t* row,
                                         const uint8_t* below, int16_t* gradient) {
  // Sobel x = [1 2 1]^T (vertical smoothing) times [-1 0 1], and its magnitude; 8 or 16
  // pixels per step with OpenCV's universal intrinsics, the ragged ends in scalar code.
  const int w = camera_.width;
  int16_t* smooth = smooth_.data() + kPad;
  int16_t* magnitude = magnitude_.data() + kPad;
  int x = 0;
#if CV_SIMD128
  for (; x + 16 <= w; x += 16) {
    cv::v_uint16x8 a0, a1, b0, b1, c0, c1;
    cv::v_expand(cv::v_load(above + x), a0, a1);
    cv::v_expand(cv::v_load(row + x), b0, b1);
    cv::v_expand(cv::v_load(below + x), c0, c1);
    cv::v_store(reinterpret_cast<uint16_t*>(smooth + x), a0 + (b0 + b0) + c0);
    cv::v_store(reinterpret_cast<uint16_t*>(smooth + x + 8), a1 + (b1 + b1) + c1);
  }
#endif
  for (; x < w; ++x) smooth[x] = static_cast<int16_t>(above[x] + 2 * row[x] + below[x]);
  gradient[0] = 0;
  gradient[w - 1] = 0;
  magnitude[0] = 0;
  magnitude[w - 1] = 0;
  x = 1;
#if CV_SIMD128
  for (; x + 9 <= w; x += 8) {
    const cv::v_int16x8 g = cv::v_load(smooth + x + 1) - cv::v_load(smooth + x - 1);
    cv::v_store(gradient + x, g);
    cv::v_store(magnitude + x, cv::v_reinterpret_as_s16(cv::v_abs(g)));
  }
#endif
  for (; x + 1 < w; ++x) {
    gradient[x] = static_cast<int16_t>(smooth[x + 1] - smooth[x - 1]);
    magnitude[x] = static_cast<int16_t>(std::abs(int{gradient[x]}));
  }
  // Edge pixels lie in columns 2 .. w - 3 (their neighbours have a gradient).
  gradient[1] = 0;
  gradient[w - 2] = 0;
  magnitude[1] = 0;
  magnitude[w - 2] = 0;
}

// Inlined into the linking loop: it runs once per kept edge pixel.
[[gnu::always_inline]] inline void VerticalSegmentExtractor::add_pixel(int x, int y,
                                                                       const uint8_t* row,
                                                                       const int16_t* gradient) {
  const int w = camera_.width;
  const int g = gradient[x];
  const int m = std::abs(g);
  const int a = std::abs(int{gradient[x - 1]});
  const int c = std::abs(int{gradient[x + 1]});
  const int sign_index = g > 0 ? 1 : 0;
  const size_t slot =
      static_cast<size_t>(sign_index) * static_cast<size_t>(w) + static_cast<size_t>(x);

  // The open segment this pixel continues: same sign (separate halves of the ring rows),
  // within a column, ended in the row above (preferred: x, then x - 1, then x + 1) or the one
  // before it, and not continued since. Chosen without branches, the lowest priority first so
  // that a better candidate overrides it. last_row_[0] is kNoRow, so an empty slot (id 0)
  // never qualifies.
  const uint16_t* e1 = row_ends_[1] + slot;
  const uint16_t* e2 = row_ends_[2] + slot;
  const auto w1 = static_cast<int16_t>(y - 1);
  const auto w2 = static_cast<int16_t>(y - 2);
  const int16_t* last_row = last_row_.data();
  int id = 0;
  id = last_row[e2[1]] == w2 ? e2[1] : id;
  id = last_row[e2[-1]] == w2 ? e2[-1] : id;
  id = last_row[e2[0]] == w2 ? e2[0] : id;
  id = last_row[e1[1]] == w1 ? e1[1] : id;
  id = last_row[e1[-1]] == w1 ? e1[-1] : id;
  id = last_row[e1[0]] == w1 ? e1[0] : id;
  const auto y16 = static_cast<int16_t>(y);
  const auto x16 = static_cast<int16_t>(x);
  if (id == 0) {
    if (free_.empty()) return;  // cannot happen (see the constructor); stay safe
    id = free_.back();
    free_.pop_back();
    Track& t = tracks_[static_cast<size_t>(id - 1)];
    t = Track{};
    t.top = y16;
    t.min_x = x16;
    t.max_x = x16;
    t.sign = static_cast<int8_t>(sign_index ? 1 : -1);
  }
  Track& t = tracks_[static_cast<size_t>(id - 1)];
  // Sub-pixel column: vertex of the parabola through |Sobel x| at x - 1, x, x + 1.
  const int curvature = a - 2 * m + c;
  const float offset =
      curvature < 0 ? std::clamp(0.5f * static_cast<float>(a - c) / static_cast<float>(curvature),
                                 -0.5f, 0.5f)
                    : 0.0f;
  t.last = y16;
  ++t.count;
  t.sum_x += x;
  t.sum_offset += offset;
  t.sum_gradient += m;
  t.min_x = std::min(t.min_x, x16);
  t.max_x = std::max(t.max_x, x16);
  t.sum_left += row[std::max(0, x - kSideOffsetPx)];
  t.sum_right += row[std::min(w - 1, x + kSideOffsetPx)];
  last_row_[static_cast<size_t>(id)] = y16;
  row_ends_[0][slot] = static_cast<uint16_t>(id);
  *row_list_end_++ = static_cast<uint32_t>(id) << 16 | static_cast<uint32_t>(slot);
}

void VerticalSegmentExtractor::close_ended(int r, std::vector<VerticalSegment>& out) {
  const RowList& list = row_pixels_[static_cast<size_t>(r % kRingRows)];
  for (const uint32_t* e = list.pixels.data(); e != list.pixels.data() + list.count; ++e) {
    const uint32_t id = *e >> 16;
    if (last_row_[id] != r) continue;  // continued since
    close(tracks_[id - 1], out);
    last_row_[id] = kNoRow;
    free_.push_back(static_cast<int>(id));
  }
}

void VerticalSegmentExtractor::end_row(int y, bool last, std::vector<VerticalSegment>& out) {
  row_pixels_[static_cast<size_t>(y % kRingRows)].count = static_cast<int>(
      row_list_end_ - row_pixels_[static_cast<size_t>(y % kRingRows)].pixels.data());
  // Segments whose newest pixel is in row y - 2 missed rows y - 1 and y: more than may be
  // bridged, so they are complete. At the last row every open segment is.
  if (last) {
    close_ended(y, out);
    if (y >= 1) close_ended(y - 1, out);
  }
  if (y < 2) return;
  close_ended(y - 2, out);
  // Row y - 2's slots are reused by row y + 1: clear the ones it set.
  RowList& list = row_pixels_[static_cast<size_t>((y - 2) % kRingRows)];
  uint16_t* ends = ends_[static_cast<size_t>((y - 2) % kRingRows)].data();
  for (const uint32_t* e = list.pixels.data(); e != list.pixels.data() + list.count; ++e) {
    ends[*e & 0xFFFFu] = 0;
  }
  list.count = 0;
}

namespace {

// Longest same-sign chains among three neighbours: chains are stored signed (+length for a
// rising edge, -length for a falling one, 0 = no edge pixel).
inline int8_t rising_chain(const int8_t* r, int x) {
  return std::max<int8_t>({r[x - 1], r[x], r[x + 1], 0});
}
inline int8_t falling_chain(const int8_t* r, int x) {
  return static_cast<int8_t>(-std::min<int8_t>({r[x - 1], r[x], r[x + 1], 0}));
}
inline int8_t extend(int8_t next, int8_t bridged) {
  // 1 + the longer of the chain from the next row and the one across a bridged row (which
  // spans one row more), saturated at 127.
  const int b = bridged > 0 ? bridged + 1 : 0;
  return static_cast<int8_t>(std::min(127, 1 + std::max<int>(next, b)));
}

}  // namespace

void VerticalSegmentExtractor::chain_lengths_down(int y) {
  // Edge pixels of the row (sobel_row has run): |Sobel x| >= link_gradient and a local maximum
  // along the row (>= the left neighbour, > the right one, so two neighbours are never both
  // edge pixels). Each gets 1 + the longest chain of its sign ending within a column of it in
  // the row above, or two rows above (a bridged row counts as one), signed by its sign.
  const int16_t* magnitude = magnitude_.data() + kPad;
  const int16_t* gradient = gradient_row(y);
  const int w = camera_.width;
  const auto link = static_cast<int16_t>(params_.link_gradient);
  int8_t* out = chain_row(y);
  const int8_t* above = chain_row(y - 1);
  const int8_t* above2 = y >= 2 ? chain_row(y - 2) : zero_row_.data() + kPad;
  int x = 0;
#if CV_SIMD128
  const cv::v_int16x8 threshold = cv::v_setall_s16(link);
  const cv::v_int16x8 zero16 = cv::v_setzero_s16();
  const cv::v_int8x16 zero = cv::v_setzero_s8();
  const cv::v_int8x16 one = cv::v_setall_s8(1);
  auto max3 = [](const int8_t* r, int at) {
    return cv::v_max(cv::v_max(cv::v_load(r + at - 1), cv::v_load(r + at)), cv::v_load(r + at + 1));
  };
  auto min3 = [](const int8_t* r, int at) {
    return cv::v_min(cv::v_min(cv::v_load(r + at - 1), cv::v_load(r + at)), cv::v_load(r + at + 1));
  };
  for (; x < w; x += 16) {
    cv::v_int16x8 edge[2], rising[2];
    for (int half = 0; half < 2; ++half) {
      const int at = x + 8 * half;
      const cv::v_int16x8 m = cv::v_load(magnitude + at);
      edge[half] = (m >= threshold) & (m >= cv::v_load(magnitude + at - 1)) &
                   (m > cv::v_load(magnitude + at + 1));
      rising[half] = cv::v_load(gradient + at) > zero16;
    }
    const cv::v_int8x16 is_edge = cv::v_pack(edge[0], edge[1]);
    const cv::v_int8x16 up = cv::v_pack(rising[0], rising[1]);
    // Saturating int8 arithmetic throughout.
    cv::v_int8x16 r2 = cv::v_max(max3(above2, x), zero);
    r2 = r2 + cv::v_min(r2, one);
    const cv::v_int8x16 r = cv::v_max(cv::v_max(max3(above, x), zero), r2) + one;
    cv::v_int8x16 f2 = cv::v_max(zero - min3(above2, x), zero);
    f2 = f2 + cv::v_min(f2, one);
    const cv::v_int8x16 f = cv::v_max(cv::v_max(zero - min3(above, x), zero), f2) + one;
    cv::v_store(out + x, ((r & up) | ((zero - f) & ~up)) & is_edge);
  }
#else
  for (; x < w; ++x) {
    const int m = magnitude[x];
    if (!(m >= link && m >= magnitude[x - 1] && m > magnitude[x + 1])) {
      out[x] = 0;
    } else if (gradient[x] > 0) {
      out[x] = extend(rising_chain(above, x), rising_chain(above2, x));
    } else {
      out[x] = static_cast<int8_t>(-extend(falling_chain(above, x), falling_chain(above2, x)));
    }
  }
#endif
}

void VerticalSegmentExtractor::keep_long_chains(int y) {
  // The same from below; an edge pixel is kept (-1) when the longest chain through it spans
  // at least min_length_px rows, else dropped (0). Chains here may branch and take every
  // neighbour, so they are at least as long as the segments the linking forms: nothing a
  // segment needs is dropped.
  const int w = camera_.width;
  const int h = camera_.height;
  const auto wanted = static_cast<int8_t>(std::min(params_.min_length_px, 126));
  const int8_t* zero_row = zero_row_.data() + kPad;
  int8_t* down = chain_row(y);
  int8_t* out = up_row(y);
  const int8_t* below = y + 1 < h - 1 ? up_row(y + 1) : zero_row;
  const int8_t* below2 = y + 2 < h - 1 ? up_row(y + 2) : zero_row;
  int x = 0;
#if CV_SIMD128
  const cv::v_int8x16 zero = cv::v_setzero_s8();
  const cv::v_int8x16 one = cv::v_setall_s8(1);
  const cv::v_int8x16 above_wanted = cv::v_setall_s8(wanted);
  const cv::v_int8x16 below_wanted = cv::v_setall_s8(static_cast<int8_t>(-wanted));
  auto max3 = [](const int8_t* r, int at) {
    return cv::v_max(cv::v_max(cv::v_load(r + at - 1), cv::v_load(r + at)), cv::v_load(r + at + 1));
  };
  auto min3 = [](const int8_t* r, int at) {
    return cv::v_min(cv::v_min(cv::v_load(r + at - 1), cv::v_load(r + at)), cv::v_load(r + at + 1));
  };
  for (; x < w; x += 16) {
    const cv::v_int8x16 d = cv::v_load(down + x);
    const cv::v_int8x16 rising = d > zero;
    const cv::v_int8x16 falling = d < zero;
    cv::v_int8x16 r2 = cv::v_max(max3(below2, x), zero);
    r2 = r2 + cv::v_min(r2, one);
    const cv::v_int8x16 r = cv::v_max(cv::v_max(max3(below, x), zero), r2) + one;
    cv::v_int8x16 f2 = cv::v_max(zero - min3(below2, x), zero);
    f2 = f2 + cv::v_min(f2, one);
    const cv::v_int8x16 f = cv::v_max(cv::v_max(zero - min3(below, x), zero), f2) + one;
    const cv::v_int8x16 u = (r & rising) | ((zero - f) & falling);
    cv::v_store(out + x, u);
    // Rows spanned through this pixel: down + up - 1 >= wanted, i.e. |down + up| > wanted.
    const cv::v_int8x16 through = d + u;
    cv::v_store(down + x, (through > above_wanted) | (through < below_wanted));
  }
#else
  for (; x < w; ++x) {
    const int8_t d = down[x];
    if (d == 0) {
      out[x] = 0;
      continue;
    }
    const int8_t u =
        d > 0 ? extend(rising_chain(below, x), rising_chain(below2, x))
              : static_cast<int8_t>(-extend(falling_chain(below, x), falling_chain(below2, x)));
    out[x] = u;
    down[x] = std::abs(d + u) > wanted ? -1 : 0;
  }
#endif
}

int VerticalSegmentExtractor::extract(const cv::Mat& grey, std::vector<VerticalSegment>& out) {
  out.clear();
  dropped_ = 0;
  const int w = camera_.width, h = camera_.height;
  const bool avx2 = level_ == SimdLevel::kAvx2;

  // Pass 1, top-down: Sobel x (kept for pass 3), edge pixels and the longest chain ending at
  // each. Pass 2, bottom-up: the longest chain starting at each, keeping only pixels on
  // chains of min_length_px rows. Textured surfaces have edge pixels everywhere but few long
  // vertical chains, so the linking (pass 3) sees a small part of them; the first two passes
  // are vector code.
  for (int y = 1; y + 1 < h; ++y) {
    int16_t* gradient = gradient_row(y);
    const uint8_t* above = grey.ptr<uint8_t>(y - 1);
    const uint8_t* row = grey.ptr<uint8_t>(y);
    const uint8_t* below = grey.ptr<uint8_t>(y + 1);
#ifdef SCOOTER_SEGMENTS_X86
    if (avx2) {
      sobel_row_avx2(above, row, below, w, gradient);
      chain_lengths_down_avx2(gradient, chain_row(y - 1),
                              y >= 2 ? chain_row(y - 2) : zero_row_.data() + kPad, w,
                              params_.link_gradient, chain_row(y));
      continue;
    }
#endif
    sobel_row(above, row, below, gradient);
    chain_lengths_down(y);
  }
  if (avx2) {
#ifdef SCOOTER_SEGMENTS_X86
    const auto wanted = static_cast<int8_t>(std::min(params_.min_length_px, 126));
    const int8_t* zero_row = zero_row_.data() + kPad;
    for (int y = h - 2; y >= 1; --y) {
      keep_long_chains_avx2(chain_row(y), y + 1 < h - 1 ? up_row(y + 1) : zero_row,
                            y + 2 < h - 1 ? up_row(y + 2) : zero_row, w, wanted, up_row(y));
    }
#endif
  } else {
    for (int y = h - 2; y >= 1; --y) keep_long_chains(y);
  }

  // Pass 3, top-down: link the kept edge pixels into segments.
  free_.clear();
  for (int id = static_cast<int>(tracks_.size()); id >= 1; --id) free_.push_back(id);
  std::fill(last_row_.begin(), last_row_.end(), kNoRow);
  for (auto& r : ends_) std::fill(r.begin(), r.end(), uint16_t{0});
  for (auto& list : row_pixels_) list.count = 0;
  for (int y = 1; y + 1 < h; ++y) {
    const int8_t* kept = chain_row(y);
    for (int back = 0; back < kRingRows; ++back) {
      row_ends_[back] = ends_[static_cast<size_t>((y - back + kRingRows) % kRingRows)].data();
    }
    row_list_end_ = row_pixels_[static_cast<size_t>(y % kRingRows)].pixels.data();
    const uint8_t* row = grey.ptr<uint8_t>(y);
    const int16_t* gradient = gradient_row(y);
    // The row's kept flags as one bit per column, 32 columns a word; then the set bits.
    uint32_t* masks = kept_masks_.data();
    const int blocks = (w + 31) / 32;
#ifdef SCOOTER_SEGMENTS_X86
    if (avx2) {
      kept_masks_avx2(kept, blocks, masks);
    } else
#endif
    {
      for (int b = 0; b < blocks; ++b) {
        const int8_t* k = kept + 32 * b;
        uint32_t bits = 0;
#if CV_SIMD128
        bits = static_cast<uint32_t>(cv::v_signmask(cv::v_load(k))) |
               static_cast<uint32_t>(cv::v_signmask(cv::v_load(k + 16))) << 16;
#else
        for (int i = 0; i < 32; ++i) bits |= k[i] != 0 ? 1u << i : 0u;
#endif
        masks[b] = bits;
      }
    }
    for (int b = 0; b < blocks; ++b) {
      for (uint32_t bits = masks[b]; bits != 0; bits &= bits - 1) {
        add_pixel(32 * b + __builtin_ctz(bits), y, row, gradient);
      }
    }
    end_row(y, y + 2 == h, out);
  }
  std::sort(out.begin(), out.end(), [](const VerticalSegment& p, const VerticalSegment& q) {
    return p.column_px != q.column_px ? p.column_px < q.column_px : p.top_row < q.top_row;
  });
  return dropped_;
}

// ---------------------------------------------------------------------------------------------
// Matching

VerticalSegmentStereo::VerticalSegmentStereo(const StereoParams& stereo,
                                             const VerticalSegmentParams& params,
                                             SimdLevel max_level)
    : stereo_(stereo),
      params_(params),
      left_extractor_(stereo.camera, params, max_level),
      right_extractor_(stereo.camera, params, max_level) {
  stereo_.validate();
  const auto count = static_cast<size_t>(params_.max_count);
  left_.reserve(count);
  right_.reserve(count);
  matches_.reserve(count);
  // Every segment crosses at least one band row: bands are half a minimum length apart.
  band_step_ = std::max(1, params_.min_length_px / 2);
  band_count_ = (stereo_.camera.height - band_step_ / 2 + band_step_ - 1) / band_step_;
  for (BandLists* lists : {&band_left_, &band_right_}) {
    lists->members.assign(static_cast<size_t>(band_count_) * kBandCapacity, 0);
    lists->count.assign(static_cast<size_t>(band_count_), 0);
    lists->overflow.assign(static_cast<size_t>(band_count_), 0);
  }
  score_.assign((kBandCapacity + 1) * (kBandCapacity + 1), 0.0f);
  move_.assign((kBandCapacity + 1) * (kBandCapacity + 1), 0);
  band_cost_.assign(kBandCapacity * kBandCapacity, -1.0f);
  votes_.assign(count * kVoteSlots, Vote{});
  chosen_.assign(count, -1);
  owner_.assign(count, -1);
}

double VerticalSegmentStereo::pair_cost(const VerticalSegment& left,
                                        const VerticalSegment& right) const {
  if (left.sign != right.sign) return -1.0;
  const double d = static_cast<double>(left.column_px) - static_cast<double>(right.column_px);
  if (d < stereo_.min_disparity_px - 0.5 || d > stereo_.max_disparity_px + 0.5) return -1.0;
  const double gamma = length_similarity(left.length(), right.length());
  const double mean_length = 0.5 * (left.length() + right.length());
  const double ends =
      (std::abs(left.top_row - right.top_row) + std::abs(left.bottom_row - right.bottom_row)) /
      mean_length;
  // Both sides' intensities count, the more different one at half weight: beside a boundary
  // edge, the background side shows a different part of the background in each camera.
  const double dl = std::abs(static_cast<double>(left.left_intensity - right.left_intensity));
  const double dr = std::abs(static_cast<double>(left.right_intensity - right.right_intensity));
  const double sides =
      (std::min(dl, dr) + 0.5 * std::max(dl, dr)) / (2.0 * params_.intensity_tolerance);
  const double cost = (1.0 - gamma) + 0.5 * ends + sides;
  return cost <= params_.max_match_cost ? cost : -1.0;
}

void VerticalSegmentStereo::add_vote(int right, int left, float cost) {
  Vote* slots = votes_.data() + static_cast<size_t>(right) * kVoteSlots;
  Vote* weakest = slots;
  for (int k = 0; k < kVoteSlots; ++k) {
    if (slots[k].left == left) {
      ++slots[k].votes;
      slots[k].cost += cost;
      return;
    }
    if (slots[k].votes < weakest->votes) weakest = slots + k;
  }
  if (weakest->votes == 0) *weakest = Vote{left, 1, cost};
}

void VerticalSegmentStereo::fill_bands(const std::vector<VerticalSegment>& segments,
                                       BandLists& lists) const {
  // Each segment, in column order, joins the lists of the band rows (band_step_ / 2 +
  // k band_step_) it crosses; a full list keeps its first kBandCapacity members.
  std::fill(lists.count.begin(), lists.count.end(), 0);
  std::fill(lists.overflow.begin(), lists.overflow.end(), uint8_t{0});
  const int half = band_step_ / 2;
  for (size_t i = 0; i < segments.size(); ++i) {
    const int top = segments[i].top_row - half, bottom = segments[i].bottom_row - half;
    if (bottom < 0) continue;
    const int first = top <= 0 ? 0 : (top + band_step_ - 1) / band_step_;
    const int last = std::min(bottom / band_step_, band_count_ - 1);
    for (int k = first; k <= last; ++k) {
      int& count = lists.count[static_cast<size_t>(k)];
      if (count >= kBandCapacity) {
        lists.overflow[static_cast<size_t>(k)] = 1;
        continue;
      }
      lists.members[static_cast<size_t>(k) * kBandCapacity + static_cast<size_t>(count++)] =
          static_cast<int>(i);
    }
  }
}

void VerticalSegmentStereo::match_band(int band) {
  const auto k = static_cast<size_t>(band);
  if (band_left_.overflow[k] || band_right_.overflow[k]) ++stats_.band_overflows;
  const int n = band_right_.count[k];
  const int m = band_left_.count[k];
  if (n == 0 || m == 0) return;
  ++stats_.bands;
  const int* band_right = band_right_.members.data() + k * kBandCapacity;
  const int* band_left = band_left_.members.data() + k * kBandCapacity;

  // Order-preserving assignment by dynamic programming (the segment-based DP matching cited
  // in sec. 3.3): score(i, j) is the best total reward of the first i right and j left
  // segments; a valid pair rewards 1 + max_cost - cost, so more matches win over fewer
  // slightly better ones, and among as many the cheaper set wins.
  const int stride = m + 1;
  const auto reward_base = static_cast<float>(1.0 + params_.max_match_cost);
  // Pair costs only within the disparity range: both lists are in column order, so the left
  // partners a right segment may have are a window [lo, hi) that moves right with it.
  const double min_d = stereo_.min_disparity_px - 0.5, max_d = stereo_.max_disparity_px + 0.5;
  std::fill(band_cost_.begin(), band_cost_.begin() + static_cast<long>(n) * m, -1.0f);
  for (int i = 0, lo = 0, hi = 0; i < n; ++i) {
    const VerticalSegment& r = right_[static_cast<size_t>(band_right[i])];
    const auto column = static_cast<double>(r.column_px);
    auto left_column = [&](int j) {
      return static_cast<double>(left_[static_cast<size_t>(band_left[j])].column_px);
    };
    while (lo < m && left_column(lo) - column < min_d) ++lo;
    hi = std::max(hi, lo);
    while (hi < m && left_column(hi) - column <= max_d) ++hi;
    for (int j = lo; j < hi; ++j) {
      const VerticalSegment& l = left_[static_cast<size_t>(band_left[j])];
      band_cost_[static_cast<size_t>(i * m + j)] = static_cast<float>(pair_cost(l, r));
    }
  }
  for (int j = 0; j <= m; ++j) score_[static_cast<size_t>(j)] = 0.0f;
  for (int i = 1; i <= n; ++i) {
    score_[static_cast<size_t>(i * stride)] = 0.0f;
    for (int j = 1; j <= m; ++j) {
      float best = score_[static_cast<size_t>((i - 1) * stride + j)];
      uint8_t move = 0;
      const float skip_left = score_[static_cast<size_t>(i * stride + j - 1)];
      if (skip_left > best) {
        best = skip_left;
        move = 1;
      }
      const float c = band_cost_[static_cast<size_t>((i - 1) * m + (j - 1))];
      if (c >= 0.0f) {
        const float take = score_[static_cast<size_t>((i - 1) * stride + j - 1)] + reward_base - c;
        if (take > best) {
          best = take;
          move = 2;
        }
      }
      score_[static_cast<size_t>(i * stride + j)] = best;
      move_[static_cast<size_t>(i * stride + j)] = move;
    }
  }
  for (int i = n, j = m; i > 0 && j > 0;) {
    const uint8_t move = move_[static_cast<size_t>(i * stride + j)];
    if (move == 2) {
      add_vote(band_right[i - 1], band_left[j - 1],
               band_cost_[static_cast<size_t>((i - 1) * m + (j - 1))]);
      --i;
      --j;
    } else if (move == 1) {
      --j;
    } else {
      --i;
    }
  }
}

int VerticalSegmentStereo::shared_bands(const VerticalSegment& a, const VerticalSegment& b) const {
  // Band rows are band_step_ / 2 + k band_step_; count those in the rows both segments span.
  const int lo = std::max(a.top_row, b.top_row) - band_step_ / 2;
  const int hi = std::min(a.bottom_row, b.bottom_row) - band_step_ / 2;
  if (hi < 0 || hi < lo) return 0;
  const int first = lo <= 0 ? 0 : (lo + band_step_ - 1) / band_step_;
  return hi / band_step_ - first + 1;
}

void VerticalSegmentStereo::resolve(double pan_rad) {
  const CameraModel& cam = stereo_.camera;
  // Each right segment takes the partner of most band votes, if that pair won most of the
  // bands both segments cross (a partner hidden in part is judged on the part it shows).
  std::fill(owner_.begin(), owner_.begin() + static_cast<long>(left_.size()), -1);
  auto best_vote = [&](int r) -> const Vote* {
    const Vote* slots = votes_.data() + static_cast<size_t>(r) * kVoteSlots;
    const Vote* best = nullptr;
    for (int k = 0; k < kVoteSlots; ++k) {
      if (slots[k].votes == 0) continue;
      if (!best || slots[k].votes > best->votes ||
          (slots[k].votes == best->votes && slots[k].cost < best->cost))
        best = slots + k;
    }
    return best;
  };
  for (size_t r = 0; r < right_.size(); ++r) {
    chosen_[r] = -1;
    const Vote* v = best_vote(static_cast<int>(r));
    if (!v) continue;
    if (2 * v->votes <= shared_bands(left_[static_cast<size_t>(v->left)], right_[r])) {
      ++stats_.rejected_vote;
      continue;
    }
    chosen_[r] = v->left;
    // One left segment, one partner: the one with more votes, then the lower mean cost.
    int& owner = owner_[static_cast<size_t>(v->left)];
    if (owner >= 0) {
      const Vote* o = best_vote(owner);
      const bool mine =
          v->votes > o->votes || (v->votes == o->votes && v->cost / v->votes < o->cost / o->votes);
      ++stats_.rejected_vote;
      if (!mine) {
        chosen_[r] = -1;
        continue;
      }
      chosen_[static_cast<size_t>(owner)] = -1;
    }
    owner = static_cast<int>(r);
  }

  const double fb = cam.focal_px * cam.baseline_m;
  const double sigma = stereo_.sigma_disparity_px;
  for (size_t r = 0; r < right_.size(); ++r) {
    if (chosen_[r] < 0) continue;
    const VerticalSegment& rs = right_[r];
    const VerticalSegment& ls = left_[static_cast<size_t>(chosen_[r])];
    const Vote* v = best_vote(static_cast<int>(r));
    // Moon et al. sec. 3.4, Eq. (11): pairs of dissimilar lengths are no stable landmarks.
    const double gamma = length_similarity(ls.length(), rs.length());
    if (gamma < params_.min_length_similarity) {
      ++stats_.rejected_similarity;
      continue;
    }
    const double xr = static_cast<double>(rs.column_px) - cam.cx_px;
    const double xl = static_cast<double>(ls.column_px) - cam.cx_px;
    const double d = xl - xr;
    SegmentMatch match;
    match.left = chosen_[r];
    match.right = static_cast<int>(r);
    match.disparity_px = static_cast<float>(d);
    match.length_similarity = static_cast<float>(gamma);
    match.cost = v->cost / static_cast<float>(v->votes);
    match.position = segment_position(xl, xr, pan_rad, cam, stereo_.head_offset_m);
    match.covariance = segment_covariance(xl, xr, pan_rad, cam, sigma, params_.pan_sigma_rad);
    // Eq. (7)-(9): d = x_l - x_r + nu with sigma_nu^2 = 2 sigma_pixel^2; the disparity does not
    // depend on the robot state in the head frame, and the segment is not a map feature.
    match.disparity_variance_px2 = 2.0 * sigma * sigma;
    const double z = fb / d;
    match.top_height_m =
        static_cast<float>(stereo_.camera_height_m - (rs.top_row - cam.cy_px) * z / cam.focal_px);
    match.bottom_height_m = static_cast<float>(stereo_.camera_height_m -
                                               (rs.bottom_row - cam.cy_px) * z / cam.focal_px);
    if (!(d > 0.0) || !match.position.allFinite() || !match.covariance.allFinite() ||
        !std::isfinite(match.top_height_m) || !std::isfinite(match.bottom_height_m)) {
      ++stats_.rejected_non_finite;
      continue;
    }
    matches_.push_back(match);
  }
  stats_.matched = static_cast<int>(matches_.size());
}

StereoStatus VerticalSegmentStereo::process(const cv::Mat& left, const cv::Mat& right,
                                            double pan_rad) {
  stats_ = SegmentStats{};
  left_.clear();
  right_.clear();
  matches_.clear();
  const StereoStatus status = check_pair(left, right, stereo_.camera);
  if (status != StereoStatus::kOk) return status;
  stats_.dropped_segments = left_extractor_.extract(left, left_);
  stats_.dropped_segments += right_extractor_.extract(right, right_);
  stats_.left_segments = static_cast<int>(left_.size());
  stats_.right_segments = static_cast<int>(right_.size());
  std::fill(votes_.begin(), votes_.begin() + static_cast<long>(right_.size() * kVoteSlots), Vote{});
  if (!left_.empty() && !right_.empty()) {
    fill_bands(left_, band_left_);
    fill_bands(right_, band_right_);
    for (int band = 0; band < band_count_; ++band) match_band(band);
  }
  resolve(pan_rad);
  return StereoStatus::kOk;
}

}  // namespace scooter::estimation
