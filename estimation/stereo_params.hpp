// The plain numbers the stereo stage runs on: the rectified camera model and the
// thresholds of matching, object-point extraction and the range profile. The app maps
// the configuration onto these structs; validate() names the field that is out of range.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace scooter::estimation {

// A rectified stereo pair: both cameras share focal length, principal point and image
// size; the left camera sits baseline_m to the left of the right one (DESIGN.md sec. 7).
struct CameraModel {
  double focal_px = 500.0;
  double cx_px = 319.5;
  double cy_px = 239.5;
  int width = 640;
  int height = 480;
  double baseline_m = 0.12;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

struct StereoParams {
  CameraModel camera;

  // Mounting: the head's pan axis (where the stereo centre sits) in the robot frame
  // (x forward, y left), and the optical axes' height above the floor.
  Eigen::Vector2d head_offset_m = Eigen::Vector2d::Zero();
  double camera_height_m = 1.0;

  // Sparse edge-point matching (Kidono, Miura, Shirai 2002, sec. 2.1, Eq. 1).
  int min_disparity_px = 1;  // searched range is [min, max], inclusive
  int max_disparity_px = 64;
  int edge_threshold = 100;  // minimum |Sobel x| of a feature in the right image (0..1020)
  int max_sad = 1000;        // accept a 5x5 SAD minimum only up to this (0..6375)
  double uniqueness = 0.15;  // second-best (outside +-1 px) must exceed best * (1 + this)
  // ... plus this many SAD units: on periodic texture a period-shifted match costs about as
  // much as the true one, and a low best cost (a near-perfect window) beat a runner-up only
  // tens of units higher by a ratio that passed (docs/results.md, simulator worlds).
  int distinct_margin = 60;
  // Left-right check everywhere (rejects the half-occluded band beside each near object);
  // when off, the border band where the image edge cuts the search short still gets it.
  bool left_right_check = true;
  // The check is skipped for matches that cannot become object points (match_use: floor,
  // ceiling, beyond max_range_m), which keeps every object point the same at a third less
  // checking; true checks those too, for a disparity image checked all over (tools).
  bool check_unused_matches = false;
  int max_features = 0;  // feature budget per pair; 0 = width * height
  // Features are taken from every n-th image row only. An object point needs a handful of
  // votes per column, and a column of a 480-row image offers dozens; every second row
  // halves the matching time and keeps the columns (docs/performance.md, stereo).
  int feature_row_step = 2;

  // Object points (sec. 2.2): matched points below the floor limit or above the ceiling
  // limit are dropped; a column's disparity bin needs this many votes.
  double floor_limit_m = 0.10;
  double ceiling_limit_m = 1.90;
  int histogram_threshold = 4;
  // A range-dependent threshold: a bin at disparity d needs at least
  // max(histogram_threshold, ceil(histogram_votes_per_px * d)) votes. A surface near the
  // camera covers many image rows and gives a true column dozens of votes; a wrong match
  // (period shift, phantom) that reaches the flat threshold there has a handful
  // (docs/results.md). 0 = the flat threshold of Kidono et al. sec. 2.2.
  double histogram_votes_per_px = 0.0;
  double max_range_m = 6.0;
  // Matches vote down to this many px of disparity below the one of max_range_m; the range
  // limit then applies to the column's disparity (the mean of its voters). Cutting each
  // match at the limit instead keeps only the nearer half of a surface's matches just
  // beyond it, and their mean puts the surface inside the range (docs/results.md).
  // 0 = the limit applies to each match.
  double range_vote_margin_px = 1.0;

  // Uncertainty (Eq. 3): standard deviation of each of X_l and X_r, px (Moon et al.
  // sec. 2.2, sigma_pixel). The disparity's sigma is sqrt(2) times this.
  double sigma_disparity_px = 0.5;

  // Range profile (Fig. 5): number of equal angular bins across the field of view;
  // 0 = one per image column.
  int range_bins = 0;

  int disparity_slots() const { return max_disparity_px - min_disparity_px + 1; }
  void validate() const;
};

// What the object-point stage (Kidono et al. sec. 2.2) makes of a match at right-image
// pixel (x_right, y) with this disparity: a vote, or dropped and why (beyond range: farther
// than max_range_m by more than range_vote_margin_px of disparity). One definition for
// the extractor and for the matcher, which skips the left-right check of matches that
// cannot vote.
enum class MatchUse : uint8_t { kVote, kInvalid, kBeyondRange, kFloor, kCeiling };

inline MatchUse match_use(const StereoParams& p, int x_right, int y, float disparity_px) {
  const double d = static_cast<double>(disparity_px);
  if (!(d > 0.0) || x_right < 0 || x_right >= p.camera.width) return MatchUse::kInvalid;
  // Depth z = f b / d; the height above the optical axis is (cy - y) z / f = (cy - y) b / d.
  const double b_over_d = p.camera.baseline_m / d;
  if (d < p.camera.focal_px * p.camera.baseline_m / p.max_range_m - p.range_vote_margin_px)
    return MatchUse::kBeyondRange;
  const double height = p.camera_height_m - (y - p.camera.cy_px) * b_over_d;
  if (height < p.floor_limit_m) return MatchUse::kFloor;
  if (height > p.ceiling_limit_m) return MatchUse::kCeiling;
  return MatchUse::kVote;
}

}  // namespace scooter::estimation
