// Range checks of the stereo stage's numbers; each failure names the field, the value
// and what was expected, so a start-up error points straight at the setting.
#include "estimation/stereo_params.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

template <typename T>
void require(bool ok, const char* field, T value, const std::string& expected) {
  if (ok) return;
  std::ostringstream message;
  message << "stereo parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

bool finite_positive(double v) {
  return std::isfinite(v) && v > 0.0;
}

}  // namespace

void CameraModel::validate() const {
  require(width >= 16 && width <= 8192, "camera.width", width, "16..8192 px");
  require(height >= 16 && height <= 8192, "camera.height", height, "16..8192 px");
  require(finite_positive(focal_px), "camera.focal_px", focal_px, "a finite value > 0");
  require(std::isfinite(cx_px) && cx_px >= 0.0 && cx_px <= width - 1, "camera.cx_px", cx_px,
          "0..width-1 (" + std::to_string(width - 1) + ")");
  require(std::isfinite(cy_px) && cy_px >= 0.0 && cy_px <= height - 1, "camera.cy_px", cy_px,
          "0..height-1 (" + std::to_string(height - 1) + ")");
  require(finite_positive(baseline_m) && baseline_m < 10.0, "camera.baseline_m", baseline_m,
          "a finite value in (0, 10) m");
}

void StereoParams::validate() const {
  camera.validate();
  require(head_offset_m.allFinite(), "head_offset_m", head_offset_m.transpose(),
          "finite x, y in m");
  require(std::isfinite(camera_height_m) && camera_height_m >= 0.0, "camera_height_m",
          camera_height_m, "a finite value >= 0 m");
  require(min_disparity_px >= 1 && min_disparity_px <= 254, "min_disparity_px", min_disparity_px,
          "1..254");
  const int widest = std::min(255, camera.width - 6);
  require(max_disparity_px > min_disparity_px && max_disparity_px <= widest, "max_disparity_px",
          max_disparity_px,
          "min_disparity_px+1 .. " + std::to_string(widest) + " (at most 255 and width - 6)");
  require(edge_threshold >= 1 && edge_threshold <= 1020, "edge_threshold", edge_threshold,
          "1..1020 (|Sobel x| of an 8-bit image)");
  require(max_sad >= 0 && max_sad <= 6375, "max_sad", max_sad, "0..6375 (25 x 255)");
  require(std::isfinite(uniqueness) && uniqueness >= 0.0 && uniqueness <= 10.0, "uniqueness",
          uniqueness, "0..10");
  require(distinct_margin >= 0 && distinct_margin <= 6375, "distinct_margin", distinct_margin,
          "0..6375 (SAD units of a 5x5 window)");
  require(feature_row_step >= 1 && feature_row_step <= 8, "feature_row_step", feature_row_step,
          "1..8 (1 = every row)");
  require(max_features >= 0, "max_features", max_features, ">= 0 (0 = width x height)");
  require(std::isfinite(floor_limit_m), "floor_limit_m", floor_limit_m, "a finite height in m");
  require(std::isfinite(ceiling_limit_m) && ceiling_limit_m > floor_limit_m, "ceiling_limit_m",
          ceiling_limit_m,
          "a finite height above floor_limit_m (" + std::to_string(floor_limit_m) + " m)");
  require(histogram_threshold >= 1, "histogram_threshold", histogram_threshold, ">= 1");
  require(finite_positive(max_range_m), "max_range_m", max_range_m, "a finite value > 0 m");
  require(std::isfinite(histogram_votes_per_px) && histogram_votes_per_px >= 0.0 &&
              histogram_votes_per_px <= 100.0,
          "histogram_votes_per_px", histogram_votes_per_px, "0..100 votes per px of disparity");
  require(std::isfinite(range_vote_margin_px) && range_vote_margin_px >= 0.0 &&
              range_vote_margin_px <= 16.0,
          "range_vote_margin_px", range_vote_margin_px, "0..16 px");
  require(finite_positive(sigma_disparity_px), "sigma_disparity_px", sigma_disparity_px,
          "a finite value > 0 px");
  require(range_bins >= 0 && range_bins <= 100000, "range_bins", range_bins,
          "0 (one per column) .. 100000");
}

}  // namespace scooter::estimation
