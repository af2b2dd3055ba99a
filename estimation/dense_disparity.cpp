// Block-matching SAD in place of cv::StereoBM, with StereoBM's prefilter, tests and output
// convention, but allocation-free: x-Sobel prefilter clipped to +-31, window SAD from column
// sums updated incrementally down the image and a running sum along each row (O(W H D)),
// winner-take-all, uniqueness and texture tests, equiangular sub-pixel fit, left-right check.
// The row kernels are plain loops over the disparities that GCC vectorizes; they are compiled
// twice, once for AVX2, chosen at run time like estimation/edge_stereo.cpp.
#include "estimation/dense_disparity.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

#if defined(__x86_64__) || defined(__i386__)
#define SCOOTER_HAVE_X86 1
#endif

namespace scooter::estimation {
namespace {

constexpr int kCap = DenseDisparity::kPrefilterCap;

// |a - b| in 8 bits, which the vectorizer maps to unsigned max, min and subtract.
[[gnu::always_inline]] inline uint8_t abs_diff(uint8_t a, uint8_t b) {
  return static_cast<uint8_t>(std::max(a, b) - std::min(a, b));
}

// Everything one run of the matcher needs; the buffers belong to DenseDisparity.
template <typename Cost>
struct Job {
  const uint8_t* left;   // prefiltered, width x height, contiguous
  const uint8_t* right;  // prefiltered
  int width, height, num_disparities, block_size;
  int uniqueness_ratio, texture_threshold, left_right_max_diff;
  uint16_t* column_sad;      // width x num_disparities
  uint16_t* column_texture;  // width
  Cost* window;              // (valid columns) x num_disparities
  Cost* right_best;          // width
  int16_t* right_best_d;     // width
  int16_t* out;              // width x height, row stride out_step elements
  size_t out_step;
};

// Column sums of columns x0..x1: add image row `add` and take away row `sub` (< 0: nothing).
// Disparity index k = D - 1 - d, so that the right pixels x - d of one column are contiguous
// in k.
template <typename Cost>
[[gnu::always_inline]] inline void update_columns(const Job<Cost>& j, int x0, int x1, int add,
                                                  int sub) {
  const int d_count = j.num_disparities;
  const uint8_t* la = j.left + static_cast<size_t>(add) * j.width;
  const uint8_t* ra = j.right + static_cast<size_t>(add) * j.width;
  const uint8_t* ls = sub >= 0 ? j.left + static_cast<size_t>(sub) * j.width : nullptr;
  const uint8_t* rs = sub >= 0 ? j.right + static_cast<size_t>(sub) * j.width : nullptr;
  for (int x = x0; x <= x1; ++x) {
    uint16_t* __restrict c = j.column_sad + static_cast<size_t>(x) * d_count;
    const uint8_t* __restrict rpa = ra + x - d_count + 1;
    const uint8_t lva = la[x];
    if (ls != nullptr) {
      const uint8_t* __restrict rps = rs + x - d_count + 1;
      const uint8_t lvs = ls[x];
      for (int k = 0; k < d_count; ++k) {
        c[k] = static_cast<uint16_t>(c[k] + abs_diff(lva, rpa[k]) - abs_diff(lvs, rps[k]));
      }
      j.column_texture[x] =
          static_cast<uint16_t>(j.column_texture[x] + std::abs(lva - kCap) - std::abs(lvs - kCap));
    } else {
      for (int k = 0; k < d_count; ++k) c[k] = static_cast<uint16_t>(c[k] + abs_diff(lva, rpa[k]));
      j.column_texture[x] = static_cast<uint16_t>(j.column_texture[x] + std::abs(lva - kCap));
    }
  }
}

// One output row from the column sums of the rows centred on y: window costs at columns
// wx0..wx1 (the outputs' columns, widened by D - 1 on both sides for the left-right check),
// outputs at columns ox0..ox1. Every sum is exact integer arithmetic, so a region gives the very
// values the whole image gives at its pixels.
template <typename Cost>
[[gnu::always_inline]] inline void match_row(const Job<Cost>& j, int y, int wx0, int wx1, int ox0,
                                             int ox1, int step) {
  const int d_count = j.num_disparities, r = j.block_size / 2;
  const size_t dn = static_cast<size_t>(d_count);

  // Window sums along the row: Cost at column x = Cost at x - 1 + column x + r - column x - r - 1.
  Cost* w = j.window;
  for (int k = 0; k < d_count; ++k) w[k] = 0;
  for (int xx = wx0 - r; xx <= wx0 + r; ++xx) {
    const uint16_t* c = j.column_sad + xx * dn;
    for (int k = 0; k < d_count; ++k) w[k] = static_cast<Cost>(w[k] + c[k]);
  }
  for (int x = wx0 + 1; x <= wx1; ++x) {
    Cost* __restrict cur = j.window + static_cast<size_t>(x - wx0) * dn;
    const Cost* __restrict prev = cur - dn;
    const uint16_t* __restrict a = j.column_sad + static_cast<size_t>(x + r) * dn;
    const uint16_t* __restrict s = j.column_sad + static_cast<size_t>(x - r - 1) * dn;
    for (int k = 0; k < d_count; ++k) cur[k] = static_cast<Cost>(prev[k] + a[k] - s[k]);
  }

  // The right image's winner at each right column xr = x - d, from the same costs.
  const bool lr = j.left_right_max_diff >= 0;
  if (lr) {
    std::fill(j.right_best, j.right_best + j.width, std::numeric_limits<Cost>::max());
    std::fill(j.right_best_d, j.right_best_d + j.width, static_cast<int16_t>(-1));
    for (int x = wx0; x <= wx1; ++x) {
      const Cost* __restrict cur = j.window + static_cast<size_t>(x - wx0) * dn;
      Cost* __restrict rb = j.right_best + (x - d_count + 1);
      int16_t* __restrict rd = j.right_best_d + (x - d_count + 1);
      for (int k = 0; k < d_count; ++k) {
        const bool better = cur[k] < rb[k];
        rd[k] = better ? static_cast<int16_t>(d_count - 1 - k) : rd[k];
        rb[k] = better ? cur[k] : rb[k];
      }
    }
  }

  int texture = 0;
  for (int xx = ox0 - r; xx <= ox0 + r; ++xx) texture += j.column_texture[xx];
  int16_t* out = j.out + static_cast<size_t>(y) * j.out_step;
  for (int x = ox0; x <= ox1; ++x) {
    if (x > ox0) texture += j.column_texture[x + r] - j.column_texture[x - r - 1];
    if (step > 1 && (x - ox0) % step != 0) continue;  // a strided region: its lattice only
    if (texture < j.texture_threshold) continue;      // StereoBM's textureThreshold
    const Cost* __restrict cur = j.window + static_cast<size_t>(x - wx0) * dn;
    // Winner-take-all as one vectorizable minimum of cost x 256 + k: the first k on ties.
    uint32_t key = std::numeric_limits<uint32_t>::max();
    for (int k = 0; k < d_count; ++k) {
      key = std::min(key, static_cast<uint32_t>(cur[k]) << 8 | static_cast<uint32_t>(k));
    }
    const int best = static_cast<int>(key & 0xFFu);
    const Cost best_cost = cur[best];
    if (j.uniqueness_ratio > 0) {
      // StereoBM's uniquenessRatio: no disparity farther than 1 from the best within the ratio.
      const unsigned limit = static_cast<unsigned>(best_cost) +
                             static_cast<unsigned>(best_cost) * j.uniqueness_ratio / 100;
      int rival = 0;
      for (int k = 0; k < d_count; ++k) {
        rival |= static_cast<int>(cur[k] <= limit) &
                 static_cast<int>(static_cast<unsigned>(k - best + 1) > 2u);
      }
      if (rival != 0) continue;
    }
    const int d = d_count - 1 - best;
    if (lr) {
      const int rd = j.right_best_d[x - d];
      if (rd < 0 || std::abs(rd - d) > j.left_right_max_diff) continue;
    }
    if (best > 0 && best < d_count - 1) {
      // Equiangular fit through the costs at d - 1, d, d + 1 (StereoBM's own fit), x16.
      const int p = static_cast<int>(cur[best + 1]), n = static_cast<int>(cur[best - 1]);
      const int den = p + n - 2 * static_cast<int>(best_cost) + std::abs(p - n);
      out[x] = static_cast<int16_t>((d * 256 + (den != 0 ? (p - n) * 256 / den : 0) + 15) >> 4);
    } else {
      out[x] = static_cast<int16_t>(d * 16);
    }
    if (out[x] <= 0) out[x] = DenseDisparity::kInvalid;  // disparity 0 is not a match here
  }
}

// The outputs of columns ox0..ox1, rows oy0..oy1 (inside the computable area: every window
// and every disparity inside the image), every step-th row and column from ox0, oy0. The whole
// image is the region x_lo..x_hi, r..H-1-r, step 1.
template <typename Cost>
[[gnu::always_inline]] inline void match_body(const Job<Cost>& j, int ox0, int ox1, int oy0,
                                              int oy1, int step) {
  const int d_count = j.num_disparities, r = j.block_size / 2;
  const int x_lo = d_count - 1 + r, x_hi = j.width - 1 - r;
  const int widen = j.left_right_max_diff >= 0 ? d_count - 1 : 0;
  const int wx0 = std::max(x_lo, ox0 - widen), wx1 = std::min(x_hi, ox1 + widen);
  const int cx0 = wx0 - r, cx1 = wx1 + r;  // columns whose sums the windows need
  std::memset(j.column_sad + static_cast<size_t>(cx0) * d_count, 0,
              sizeof(uint16_t) * static_cast<size_t>(cx1 - cx0 + 1) * d_count);
  std::memset(j.column_texture + cx0, 0, sizeof(uint16_t) * static_cast<size_t>(cx1 - cx0 + 1));
  for (int y = oy0 - r; y <= oy0 + r; ++y) update_columns(j, cx0, cx1, y, -1);
  for (int y = oy0; y <= oy1; ++y) {
    if (y > oy0) update_columns(j, cx0, cx1, y + r, y - r - 1);
    if (step == 1 || (y - oy0) % step == 0) match_row(j, y, wx0, wx1, ox0, ox1, step);
  }
}

template <typename Cost>
void match_portable(const Job<Cost>& j, int ox0, int ox1, int oy0, int oy1, int step) {
  match_body(j, ox0, ox1, oy0, oy1, step);
}

#ifdef SCOOTER_HAVE_X86
template <typename Cost>
__attribute__((target("avx2"))) void match_avx2(const Job<Cost>& j, int ox0, int ox1, int oy0,
                                                int oy1, int step) {
  match_body(j, ox0, ox1, oy0, oy1, step);
}
bool cpu_has_avx2() {
  return __builtin_cpu_supports("avx2") != 0;
}
#else
template <typename Cost>
void match_avx2(const Job<Cost>& j, int ox0, int ox1, int oy0, int oy1, int step) {
  match_body(j, ox0, ox1, oy0, oy1, step);
}
bool cpu_has_avx2() {
  return false;
}
#endif

// StereoBM's PREFILTER_XSOBEL of row y: the 3x3 Sobel x derivative clipped to +-cap, offset
// by cap (cap on the image's border rows and columns).
void prefilter_xsobel_row(const cv::Mat& src, int y, uint8_t* dst) {
  const int w = src.cols, h = src.rows;
  uint8_t* o = dst + static_cast<size_t>(y) * w;
  if (y == 0 || y == h - 1) {
    std::memset(o, kCap, static_cast<size_t>(w));
    return;
  }
  const uint8_t* a = src.ptr<uint8_t>(y - 1);
  const uint8_t* m = src.ptr<uint8_t>(y);
  const uint8_t* b = src.ptr<uint8_t>(y + 1);
  o[0] = o[w - 1] = kCap;
  for (int x = 1; x + 1 < w; ++x) {
    const int g = (a[x + 1] - a[x - 1]) + 2 * (m[x + 1] - m[x - 1]) + (b[x + 1] - b[x - 1]);
    o[x] = static_cast<uint8_t>(std::clamp(g, -kCap, kCap) + kCap);
  }
}

}  // namespace

DenseDisparity::DenseDisparity(const DenseDisparityParams& p, int width, int height)
    : params_(p), width_(width), height_(height) {
  if (width < 16 || height < 5) {
    throw std::invalid_argument("dense disparity: image size " + std::to_string(width) + "x" +
                                std::to_string(height) + ": expected at least 16x5");
  }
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
  if (p.num_disparities + p.block_size > width) {
    throw std::invalid_argument("dense disparity: num_disparities + block_size = " +
                                std::to_string(p.num_disparities + p.block_size) +
                                ": expected at most the image width " + std::to_string(width) +
                                " (no column would have every disparity inside the image)");
  }
  if (p.uniqueness_ratio < 0 || p.texture_threshold < 0) {
    throw std::invalid_argument(
        "dense disparity: uniqueness_ratio = " + std::to_string(p.uniqueness_ratio) +
        ", texture_threshold = " + std::to_string(p.texture_threshold) + ": must be >= 0");
  }
  avx2_ = cpu_has_avx2();
  prefiltered_.assign(static_cast<size_t>(height), uint8_t{0});
  const size_t w = static_cast<size_t>(width), dn = static_cast<size_t>(p.num_disparities);
  const size_t columns = w - (dn - 1) - static_cast<size_t>(p.block_size / 2) * 2;
  disparity_.create(height, width, CV_16SC1);
  left_pf_.resize(w * height);
  right_pf_.resize(w * height);
  column_sad_.resize(w * dn);
  column_texture_.resize(w);
  right_best_d_.resize(w);
  const long max_window = 2L * kCap * p.block_size * p.block_size;
  if (max_window <= std::numeric_limits<uint16_t>::max()) {
    cost16_.window.resize(columns * dn);
    cost16_.right_best.resize(w);
  } else {
    cost32_.window.resize(columns * dn);
    cost32_.right_best.resize(w);
  }
}

void DenseDisparity::check_images(const cv::Mat& left, const cv::Mat& right) const {
  if (left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.cols != width_ ||
      left.rows != height_ || right.size() != left.size()) {
    throw std::invalid_argument("dense disparity: expected two CV_8UC1 images of " +
                                std::to_string(width_) + "x" + std::to_string(height_));
  }
}

void DenseDisparity::check_regions(std::span<const DisparityRoi> rois) const {
  for (size_t i = 0; i < rois.size(); ++i) {
    const DisparityRoi& q = rois[i];
    if (q.x1 < q.x0 || q.y1 < q.y0) continue;  // empty: nothing to compute
    if (q.step < 1 || q.step > 64) {
      throw std::invalid_argument("dense disparity: region " + std::to_string(i) +
                                  " has step = " + std::to_string(q.step) +
                                  ": expected 1..64 (every step-th row and column)");
    }
    if (q.x0 < 0 || q.y0 < 0 || q.x1 >= width_ || q.y1 >= height_) {
      throw std::invalid_argument(
          "dense disparity: region " + std::to_string(i) + " = columns " + std::to_string(q.x0) +
          ".." + std::to_string(q.x1) + ", rows " + std::to_string(q.y0) + ".." +
          std::to_string(q.y1) + ": expected inside the image, columns 0.." +
          std::to_string(width_ - 1) + ", rows 0.." + std::to_string(height_ - 1));
    }
  }
}

void DenseDisparity::clear_output() {
  for (int y = 0; y < height_; ++y) {
    int16_t* row = disparity_.ptr<int16_t>(y);
    std::fill(row, row + width_, kInvalid);
  }
  std::fill(prefiltered_.begin(), prefiltered_.end(), uint8_t{0});
  pixels_ = 0;
}

void DenseDisparity::match(const cv::Mat& left, const cv::Mat& right, const DisparityRoi& q) {
  // The computable area: every window and every disparity inside the image; outside it the
  // output stays invalid, as for the whole image.
  const int r = params_.block_size / 2;
  // A strided region keeps its lattice x0 + i step, y0 + j step.
  const int step = std::max(1, q.step);
  const auto first_on_lattice = [step](int from, int lo) {
    return lo <= from ? from : from + (lo - from + step - 1) / step * step;
  };
  const int ox0 = first_on_lattice(q.x0, params_.num_disparities - 1 + r);
  const int ox1 = std::min(q.x1, width_ - 1 - r);
  const int oy0 = first_on_lattice(q.y0, r), oy1 = std::min(q.y1, height_ - 1 - r);
  if (ox1 < ox0 || oy1 < oy0) return;
  for (int y = oy0 - r; y <= oy1 + r; ++y) {
    if (prefiltered_[static_cast<size_t>(y)] != 0) continue;
    prefilter_xsobel_row(left, y, left_pf_.data());
    prefilter_xsobel_row(right, y, right_pf_.data());
    prefiltered_[static_cast<size_t>(y)] = 1;
  }
  pixels_ += static_cast<long>((ox1 - ox0) / step + 1) * ((oy1 - oy0) / step + 1);
  const auto run = [&](auto& buffers) {
    using Cost = typename std::remove_reference_t<decltype(buffers.window)>::value_type;
    const Job<Cost> job{left_pf_.data(),
                        right_pf_.data(),
                        width_,
                        height_,
                        params_.num_disparities,
                        params_.block_size,
                        params_.uniqueness_ratio,
                        params_.texture_threshold,
                        params_.left_right_max_diff,
                        column_sad_.data(),
                        column_texture_.data(),
                        buffers.window.data(),
                        buffers.right_best.data(),
                        right_best_d_.data(),
                        disparity_.ptr<int16_t>(0),
                        disparity_.step1()};
    if (avx2_) {
      match_avx2(job, ox0, ox1, oy0, oy1, step);
    } else {
      match_portable(job, ox0, ox1, oy0, oy1, step);
    }
  };
  if (!cost16_.window.empty()) {
    run(cost16_);
  } else {
    run(cost32_);
  }
}

const cv::Mat& DenseDisparity::compute(const cv::Mat& left, const cv::Mat& right) {
  check_images(left, right);
  clear_output();
  match(left, right, DisparityRoi{0, 0, width_ - 1, height_ - 1});
  return disparity_;
}

const cv::Mat& DenseDisparity::compute(const cv::Mat& left, const cv::Mat& right,
                                       std::span<const DisparityRoi> rois) {
  check_images(left, right);
  check_regions(rois);
  clear_output();
  for (const DisparityRoi& q : rois) match(left, right, q);
  return disparity_;
}

const cv::Mat& DenseDisparity::extend(const cv::Mat& left, const cv::Mat& right,
                                      std::span<const DisparityRoi> rois) {
  check_images(left, right);
  check_regions(rois);
  for (const DisparityRoi& q : rois) match(left, right, q);
  return disparity_;
}

void DenseDisparity::set_avx2(bool on) {
  avx2_ = on && cpu_has_avx2();
}

}  // namespace scooter::estimation
