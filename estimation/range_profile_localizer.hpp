// Range-profile localization (Kidono, Miura, Shirai 2002, section 2.5, Eq. 11-13, 17):
// candidate poses inside the predicted uncertainty region are scored by comparing the
// observed range profile with the one the map predicts there; the best is the fix.
// Two ways to use a fix: the paper's region reset, and an EKF measurement update.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/observation.hpp"
#include "estimation/pose.hpp"

namespace scooter::estimation {

// An absolute deadline the search checks between refinement levels. now_ns is a plain
// function pointer (with a context for virtual clocks) so no std::function is involved;
// a null now_ns means "no deadline".
struct SearchDeadline {
  int64_t at_ns = std::numeric_limits<int64_t>::max();
  int64_t (*now_ns)(const void* context) = nullptr;
  const void* context = nullptr;

  bool expired() const { return now_ns != nullptr && now_ns(context) >= at_ns; }
};

// How a fix's uncertainty is derived from the similarity surface: the likelihood-weighted
// spread of the first level's candidates (flat directions carry no information), or a
// quadratic fit of the surface's curvature around the best candidate.
enum class FixCovariance : uint8_t { kSpread, kCurvature };

// The per-direction difference the similarity sums: the paper's |D_o - D_m| in metres
// (Kidono Eq. 11, every direction weighted alike), or the difference in units of its
// standard deviation, squared and capped (a robust Gaussian negative log-likelihood). The
// standard deviation is the observed range's from the disparity noise (Kidono Eq. 2-4:
// it grows with range squared) combined with the map profile's own (map_range_sigma_m), so
// near directions count for what they are worth and far, noisy ones no longer dominate.
enum class Similarity : uint8_t { kRange, kNormalized };

// A variance standing for "no information" where a covariance is shown (m^2 or rad^2).
inline constexpr double kFlatVariance = 1.0e4;

struct LocalizerParams {
  int subdivisions = 3;                          // n x n subregions per level (paper: 3 x 3)
  double region_sigma = 3.0;                     // the uncertainty region is +-3 sigma
  double min_region_halfwidth_m = 0.10;          // never search a smaller region
  int max_levels = 5;                            // coarse-to-fine levels (1 = the paper's search)
  double min_subregion_m = 0.004;                // do not refine below this subregion size
  double orientation_sigma = 3.0;                // orientations within +-3 sigma_theta
  double min_orientation_halfwidth_rad = 0.035;  // 2 deg
  double orientation_step_rad = 0.0044;          // 0.25 deg
  int max_orientations = 121;
  int orientation_refine_steps = 3;         // finer levels search +-this many steps around the
                                            // coarser level's best orientation
  std::size_t max_scored_directions = 240;  // observed directions used in Eq. (11), evenly
  std::size_t min_scored_directions = 40;   // fewer directions with an object: no fix
  double profile_bin_rad = 0.0044;          // resolution of the predicted range profile
  double bin_merge_m = 0.1;          // a bin's range: mean of its points within this of the nearest
  double point_gap_m = 0.15;         // largest gap between neighbouring points of a surface
  double surface_tolerance_m = 0.3;  // range step between neighbouring samples of a surface
  double refine_overlap = 0.5;       // next level searches the chosen subregion grown by
                                     // this fraction (0 = strictly inside it)
  double max_range_m = 6.0;          // the paper's 6 m
  std::size_t max_nearby_points = 50'000;
  std::size_t max_profile_bins = 4096;
  double min_alpha = 0.0;                       // fixes less distinct than this are not accepted
  double surface_min_spacing_m = 0.02;          // fit the similarity surface on no finer a grid
  double surface_min_orientation_rad = 0.0175;  // and over no less than +-1 deg
  double max_residual_m = 0.5;                  // Eq. (11) per-direction difference capped at this
  bool unknown_at_mean = false;  // a direction the map has no point in costs the mean residual
                                 // of the known ones at the prediction (false: max_residual_m)
  FixCovariance fix_covariance = FixCovariance::kCurvature;
  Similarity similarity = Similarity::kRange;
  double focal_baseline_px_m = 48.0;     // f * B of the stereo head: disparity = this / depth
  double sigma_disparity_px = 0.5;       // standard deviation of one disparity
  double max_normalized_residual = 3.0;  // kNormalized: |residual| / sigma is capped at this
  double map_range_sigma_m = 0.02;       // kNormalized: the map profile's own range sigma
  bool reset_to_first_level = true;      // region reset: circumscribe the first level's subregion
  double min_fix_sigma_m = 0.03;         // added to a fix's position standard deviation (EKF)
  double min_fix_sigma_rad = 0.0087;     // and to its heading's (0.5 deg)
  double measurement_inflation = 4.0;    // neighbouring columns see the same surface, and
                                         // consecutive fixes the same map points and stereo
                                         // errors: correlated, so the surface is optimistic
};

struct LocalizationFix {
  bool valid = false;     // a fix was computed
  bool accepted = false;  // valid and alpha >= min_alpha
  const char* reason = "";
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();  // i*, phi*(i*) as a front-wheel pose
  double similarity = 0.0;         // S(i*, phi*(i*)), Eq. (13): sum of |D_o - D_m| in m
                                   // (kRange) or of min(e^2, cap^2) / 2 (kNormalized)
  double mean_similarity = 0.0;    // S-bar over the first-level candidates
  double similarity_stddev = 0.0;  // sigma of those
  double alpha = 0.0;              // Eq. (17): (S-bar - S*) / sigma
  int levels = 0;                  // coarse-to-fine levels completed
  int positions = 0;               // candidate positions scored
  std::size_t nearby_points = 0;   // map points the predicted profiles were cast from
  bool nearby_truncated = false;   // more than max_nearby_points were near
  // The chosen subregion: axes (columns, world) and half-widths along them.
  Eigen::Matrix2d region_axes = Eigen::Matrix2d::Identity();
  Eigen::Vector2d region_halfwidth = Eigen::Vector2d::Zero();
  double orientation_halfwidth_rad = 0.0;
  // The paper's reset: the 3-sigma ellipse circumscribing the chosen subregion.
  Eigen::Matrix3d region_covariance = Eigen::Matrix3d::Zero();
  // The fix as a measurement (EKF): its information (inverse covariance; singular where the
  // surface is flat) and its covariance (kFlatVariance along directions without information).
  Eigen::Matrix3d measurement_covariance = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d measurement_information = Eigen::Matrix3d::Zero();
  bool surface_curvature_ok = false;  // false: the region covariance was used instead
};

class RangeProfileLocalizer {
 public:
  // Throws std::invalid_argument naming the parameter if one is out of range.
  explicit RangeProfileLocalizer(const LocalizerParams& params);

  // Allocation-free. The observed profile's bearings are robot-frame and ascending.
  LocalizationFix localize(const ObjectMap& map, const RangeProfile& observed,
                           const PoseEstimate& predicted, const SearchDeadline& deadline = {});

  // The profile the map predicts from `camera` (world) for robot-frame bearings with the
  // robot heading `theta`; for tests and diagnostics (allocates the result).
  std::vector<double> predicted_profile(const ObjectMap& map, const Eigen::Vector2d& camera,
                                        double theta, const std::vector<double>& bearing_rad);

  const LocalizerParams& params() const { return params_; }
  // The factor on the fix covariance (LocalizerParams::measurement_inflation) for the next
  // fixes; the daemon sets it per mode. Throws std::invalid_argument unless finite and > 0.
  void set_measurement_inflation(double factor);

 private:
  struct Frame;  // per-call geometry of the search
  void gather(const ObjectMap& map, const Frame& frame, LocalizationFix& fix);
  void cast(const Eigen::Vector2d& camera, const Frame& frame);
  double score(const RangeProfile& observed, const Frame& frame, int first, int last,
               int* best_orientation);
  double score_at(const RangeProfile& observed, const Frame& frame, double offset_rad) const;
  double score_at(const RangeProfile& observed, const Frame& frame, double offset_rad,
                  std::size_t* known_out) const;
  double nll_scale(double best_score, double n_scored) const;
  Eigen::Matrix2d spread_information(double mean_residual, const Eigen::Vector2d& half) const;
  double orientation_information(const RangeProfile& observed, const Frame& frame,
                                 double n_scored) const;
  void set_spread_measurement(const Eigen::Matrix2d& position_info, double orientation_info,
                              LocalizationFix& fix) const;

  LocalizerParams params_;
  double unknown_cost_ = 0.0;  // Eq. (11) charge of a direction the map has no point in
  std::vector<Eigen::Vector2d> nearby_;
  std::vector<int> point_bin_;  // per nearby point: its bin in the last cast, or -1
  std::vector<double> point_range_;
  std::vector<double> bin_sum_;
  std::vector<int> bin_count_;
  std::vector<uint32_t> scored_;       // observed directions scored by Eq. (11)
  std::vector<double> scored_range_;   // kNormalized: D_o per scored direction
  std::vector<double> scored_var_;     // and its variance
  std::vector<double> scored_weight_;  // 1 / sigma at the current search level
  double residual_cost_cap_ = 0.0;     // a direction's largest cost
  std::vector<double> bins_;
  std::vector<double> exact_;
  std::vector<int> left_event_;
  std::vector<double> level_scores_;
  std::vector<int> level_orientations_;
  std::vector<double> first_level_scores_;
  mutable std::vector<double> orientation_scores_;
};

// The paper's use of a fix: the pose becomes the fix, the position uncertainty region is
// reset to circumscribe the chosen subregion, orientation uncertainty to the search step.
// With only_when_due, the pose is returned unchanged unless region_reset_due().
PoseEstimate apply_fix_region_reset(const PoseEstimate& predicted, const LocalizationFix& fix,
                                    bool only_when_due = false);
// True when the predicted position region is larger (determinant) than the one the reset
// would set: the paper's once-per-viewpoint reset rather than one per frame.
bool region_reset_due(const PoseEstimate& predicted, const LocalizationFix& fix);

struct EkfUpdate {
  PoseEstimate pose;
  bool applied = false;
  double nis = 0.0;  // normalized innovation squared
};
// The fix as a direct measurement of (x, y, theta) with fix.measurement_information;
// rejected (pose unchanged) when its NIS exceeds gate_chi2 (3 degrees of freedom).
EkfUpdate apply_fix_ekf(const PoseEstimate& predicted, const LocalizationFix& fix,
                        double gate_chi2 = 16.27);

}  // namespace scooter::estimation
