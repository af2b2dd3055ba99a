// Object points from sparse matches (Kidono, Miura, Shirai 2002, sec. 2.2-2.3): floor and
// ceiling points removed by height, a disparity histogram per image column, the nearest
// well-supported disparity as that column's object point, its robot-frame position by
// Eq. (2) and its covariance by Eq. (3)-(4).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "estimation/edge_stereo.hpp"
#include "estimation/observation.hpp"
#include "estimation/stereo_params.hpp"

namespace scooter::estimation {

// Eq. (2): position in the head frame (x forward, y left, origin at the stereo centre) of
// a point seen at horizontal image positions xl_px, xr_px (relative to the principal
// point; image x to the right) by cameras of focal length f px and baseline 2a m.
Eigen::Vector2d stereo_position(double xl_px, double xr_px, double focal_px, double baseline_m);

// d stereo_position / d [X_l, X_r], analytic.
Eigen::Matrix2d stereo_position_jacobian(double xl_px, double xr_px, double focal_px,
                                         double baseline_m);

// Eq. (3)-(4): head-frame covariance for independent image errors of sigma_px on X_l, X_r.
Eigen::Matrix2d stereo_covariance(double xl_px, double xr_px, double focal_px, double baseline_m,
                                  double sigma_px);

// Votes a column's histogram bin at this disparity needs (Kidono et al. sec. 2.2's
// threshold, raised with disparity by histogram_votes_per_px).
int bin_threshold(const StereoParams& params, int disparity_bin);

struct ObjectPointStats {
  int used = 0;                  // matches that voted
  int floor = 0;                 // removed below floor_limit_m
  int ceiling = 0;               // removed above ceiling_limit_m
  int beyond_range = 0;          // matches farther than max_range_m (+ range_vote_margin_px)
  int beyond_range_columns = 0;  // columns whose disparity puts them beyond max_range_m
  int columns = 0;               // columns that produced an object point
};

class ObjectPointExtractor {
 public:
  // Preallocates the per-column histograms. Throws std::invalid_argument on bad params.
  explicit ObjectPointExtractor(const StereoParams& params);

  // Replaces `points` (capacity reserved by the caller: image width) with at most one object
  // point per image column, columns ascending, in the robot frame for head angle pan_rad.
  // Does not allocate when points.capacity() >= width.
  void extract(const std::vector<StereoMatch>& matches, double pan_rad,
               std::vector<ObjectPoint>& points);

  const ObjectPointStats& stats() const { return stats_; }

 private:
  StereoParams params_;
  int bins_ = 0;                         // disparity bins per column: 0 .. max_disparity_px + 1
  std::vector<uint16_t> histogram_;      // width x bins_, votes of the column and its neighbours
  std::vector<uint16_t> bin_threshold_;  // votes a bin needs, by bin (bin_threshold())
  std::vector<uint8_t> own_;             // width x bins_, 1 where the column itself has a match
  std::vector<int16_t> selected_;        // chosen bin per column, -1 = none
  std::vector<double> sum_;              // sum of the chosen bin's sub-pixel disparities
  std::vector<int> count_;
  std::vector<uint8_t> kept_;  // per match of the current call: 1 = votes (width x height)
  ObjectPointStats stats_;
};

}  // namespace scooter::estimation
