// Range-profile localization of Kidono, Miura, Shirai 2002, section 2.5: the uncertainty
// region split into n x n subregions (refined coarse-to-fine while the deadline allows),
// orientations per candidate, the map's range profile cast from the object points near
// the robot, the similarity of Eq. (11) minimized by Eq. (12-13), distinctiveness Eq. (17).
#include "estimation/range_profile_localizer.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("range-profile localizer: " + what);
}

// A bin of the map's profile with no map point near its direction.
constexpr double kNoMapPoint = -1.0;

Eigen::Matrix2d rotation(double theta) {
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return r;
}

}  // namespace

// The geometry of one search, fixed before any candidate is scored.
struct RangeProfileLocalizer::Frame {
  Eigen::Vector3d predicted = Eigen::Vector3d::Zero();
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();   // camera centre, robot frame
  Eigen::Matrix2d rot = Eigen::Matrix2d::Identity();  // R(theta_hat)
  double range = 6.0;
  double rel_lo = 0.0;  // bearing of bin 0's lower edge, relative to theta_hat
  int bin_count = 0;
  double orient_half = 0.0;
  double orient_step = 0.0;
  int orient_count = 1;
  std::size_t stride = 1;  // every stride-th observed direction is scored
};

RangeProfileLocalizer::RangeProfileLocalizer(const LocalizerParams& params) : params_(params) {
  require(params.subdivisions >= 1 && params.subdivisions <= 15,
          "subdivisions must be in 1..15, got " + std::to_string(params.subdivisions));
  require(std::isfinite(params.region_sigma) && params.region_sigma > 0.0,
          "region_sigma must be > 0");
  require(std::isfinite(params.min_region_halfwidth_m) && params.min_region_halfwidth_m > 0.0,
          "min_region_halfwidth_m must be > 0");
  require(params.max_levels >= 1 && params.max_levels <= 12,
          "max_levels must be in 1..12, got " + std::to_string(params.max_levels));
  require(std::isfinite(params.min_subregion_m) && params.min_subregion_m >= 0.0,
          "min_subregion_m must be >= 0");
  require(std::isfinite(params.orientation_sigma) && params.orientation_sigma >= 0.0,
          "orientation_sigma must be >= 0");
  require(std::isfinite(params.min_orientation_halfwidth_rad) &&
              params.min_orientation_halfwidth_rad >= 0.0,
          "min_orientation_halfwidth_rad must be >= 0");
  require(std::isfinite(params.orientation_step_rad) && params.orientation_step_rad > 0.0,
          "orientation_step_rad must be > 0, got " + std::to_string(params.orientation_step_rad));
  require(params.max_orientations >= 1 && params.max_orientations <= 10'001,
          "max_orientations must be in 1..10001");
  require(std::isfinite(params.profile_bin_rad) && params.profile_bin_rad > 0.0,
          "profile_bin_rad must be > 0, got " + std::to_string(params.profile_bin_rad));
  require(std::isfinite(params.point_gap_m) && params.point_gap_m > 0.0,
          "point_gap_m must be > 0, got " + std::to_string(params.point_gap_m));
  require(std::isfinite(params.surface_tolerance_m) && params.surface_tolerance_m >= 0.0,
          "surface_tolerance_m must be >= 0");
  require(std::isfinite(params.refine_overlap) && params.refine_overlap >= 0.0 &&
              params.refine_overlap < params.subdivisions - 1.0 + 1e-9,
          "refine_overlap must be in 0..subdivisions-1");
  require(std::isfinite(params.max_range_m) && params.max_range_m > 0.0,
          "max_range_m must be > 0, got " + std::to_string(params.max_range_m));
  require(std::isfinite(params.surface_min_spacing_m) && params.surface_min_spacing_m >= 0.0,
          "surface_min_spacing_m must be >= 0");
  require(std::isfinite(params.surface_min_orientation_rad) &&
              params.surface_min_orientation_rad >= 0.0,
          "surface_min_orientation_rad must be >= 0");
  require(params.orientation_refine_steps >= 1, "orientation_refine_steps must be >= 1");
  require(params.max_scored_directions >= 2, "max_scored_directions must be >= 2");
  require(params.min_scored_directions >= 2, "min_scored_directions must be >= 2");
  require(params.max_nearby_points > 0, "max_nearby_points must be > 0");
  require(params.max_profile_bins >= 4, "max_profile_bins must be >= 4");
  require(std::isfinite(params.min_alpha), "min_alpha must be finite");
  require(std::isfinite(params.measurement_inflation) && params.measurement_inflation > 0.0,
          "measurement_inflation must be > 0");
  require(std::isfinite(params.bin_merge_m) && params.bin_merge_m >= 0.0,
          "bin_merge_m must be >= 0, got " + std::to_string(params.bin_merge_m));
  require(std::isfinite(params.max_residual_m) && params.max_residual_m > 0.0,
          "max_residual_m must be > 0");
  require(std::isfinite(params.min_fix_sigma_m) && params.min_fix_sigma_m >= 0.0,
          "min_fix_sigma_m must be >= 0");
  require(std::isfinite(params.min_fix_sigma_rad) && params.min_fix_sigma_rad >= 0.0,
          "min_fix_sigma_rad must be >= 0");
  require(std::isfinite(params.focal_baseline_px_m) && params.focal_baseline_px_m > 0.0,
          "focal_baseline_px_m must be > 0, got " + std::to_string(params.focal_baseline_px_m));
  require(std::isfinite(params.sigma_disparity_px) && params.sigma_disparity_px > 0.0,
          "sigma_disparity_px must be > 0, got " + std::to_string(params.sigma_disparity_px));
  require(
      std::isfinite(params.max_normalized_residual) && params.max_normalized_residual > 0.0,
      "max_normalized_residual must be > 0, got " + std::to_string(params.max_normalized_residual));
  require(std::isfinite(params.map_range_sigma_m) && params.map_range_sigma_m >= 0.0,
          "map_range_sigma_m must be >= 0, got " + std::to_string(params.map_range_sigma_m));
  nearby_.reserve(params.max_nearby_points);
  scored_range_.reserve(params.max_scored_directions);
  scored_var_.reserve(params.max_scored_directions);
  scored_weight_.reserve(params.max_scored_directions);
  point_bin_.resize(params.max_nearby_points);
  point_range_.resize(params.max_nearby_points);
  bin_sum_.resize(params.max_profile_bins);
  bin_count_.resize(params.max_profile_bins);
  scored_.reserve(params.max_scored_directions);
  bins_.resize(params.max_profile_bins);
  exact_.resize(params.max_profile_bins);
  left_event_.resize(params.max_profile_bins);
  const auto per_level = static_cast<std::size_t>(params.subdivisions * params.subdivisions);
  level_scores_.resize(per_level);
  level_orientations_.resize(per_level);
  first_level_scores_.resize(per_level);
  orientation_scores_.resize(static_cast<std::size_t>(params.max_orientations | 1));
}

void RangeProfileLocalizer::gather(const ObjectMap& map, const Frame& frame, LocalizationFix& fix) {
  nearby_.clear();
  // All camera centres of the search lie within `slack` of the nominal one.
  const Eigen::Vector2d camera = frame.predicted.head<2>() + frame.rot * frame.origin;
  const double slack = fix.region_halfwidth.norm();
  const double reach = frame.range + slack;
  // Bounding box of the viewing sector from the nominal camera, grown by the slack.
  Eigen::Vector2d lo = camera, hi = camera;
  const double w_lo = frame.predicted.z() + frame.rel_lo;
  const double w_hi = w_lo + frame.bin_count * params_.profile_bin_rad;
  auto extend = [&](double bearing) {
    const Eigen::Vector2d p =
        camera + reach * Eigen::Vector2d(std::cos(bearing), std::sin(bearing));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  extend(w_lo);
  extend(w_hi);
  for (int k = -8; k <= 8; ++k) {
    const double axis = k * std::numbers::pi / 2;
    if (axis > w_lo && axis < w_hi) extend(axis);
  }
  lo.array() -= slack;
  hi.array() += slack;
  const double reach2 = reach * reach;
  map.for_each_in_box(lo, hi, [&](PointId, const MapPoint& m) {
    if (m.tentative || (m.position - camera).squaredNorm() > reach2) return;
    if (nearby_.size() == nearby_.capacity()) {
      fix.nearby_truncated = true;
      return;
    }
    nearby_.push_back(m.position);
  });
  fix.nearby_points = nearby_.size();
}

// The map's range profile seen from `camera`. Object points are samples of surfaces, so
// a bare point per direction would let farther surfaces show through the gaps between
// them. So: (1) every bin keeps the nearest point falling into it; (2) each such sample is
// joined to the next sample in bearing order that lies on the same surface (range within
// surface_tolerance_m, lateral gap at most point_gap_m), skipping farther samples seen
// through the gap, and the segment is drawn as a lower envelope; (3) bins still empty take
// their nearest sample if it is within half a gap, else nothing was there (max range).
void RangeProfileLocalizer::cast(const Eigen::Vector2d& camera, const Frame& frame) {
  const double bin = params_.profile_bin_rad;
  const double inv_bin = 1.0 / bin;
  const int count = frame.bin_count;
  const int last = count - 1;
  const double range = frame.range;
  constexpr double kEmpty = std::numeric_limits<double>::infinity();
  std::fill(exact_.begin(), exact_.begin() + count, kEmpty);
  const double range2 = range * range;
  for (std::size_t i = 0; i < nearby_.size(); ++i) {
    const Eigen::Vector2d v = nearby_[i] - camera;
    const double r2 = v.squaredNorm();
    point_bin_[i] = -1;
    if (r2 > range2 || r2 < 1e-6) continue;
    const double rel = wrap_angle(std::atan2(v.y(), v.x()) - frame.predicted.z()) - frame.rel_lo;
    const int own = static_cast<int>(std::floor(rel * inv_bin));
    if (own < 0 || own > last) continue;
    point_bin_[i] = own;
    point_range_[i] = std::sqrt(r2);
    exact_[own] = std::min(exact_[own], point_range_[i]);
  }
  // The nearest point of a bin is biased towards the camera (the minimum of noisy samples of
  // one surface); the bin takes the mean of the points within bin_merge_m of the nearest.
  if (params_.bin_merge_m > 0.0) {
    std::fill(bin_sum_.begin(), bin_sum_.begin() + count, 0.0);
    std::fill(bin_count_.begin(), bin_count_.begin() + count, 0);
    for (std::size_t i = 0; i < nearby_.size(); ++i) {
      const int own = point_bin_[i];
      if (own < 0 || point_range_[i] > exact_[own] + params_.bin_merge_m) continue;
      bin_sum_[own] += point_range_[i];
      ++bin_count_[own];
    }
    for (int i = 0; i < count; ++i) {
      if (bin_count_[i] > 1) exact_[i] = bin_sum_[i] / bin_count_[i];
    }
  }
  std::copy(exact_.begin(), exact_.begin() + count, bins_.begin());
  const double tolerance = params_.surface_tolerance_m;
  for (int p = 0; p < last; ++p) {
    const double rp = exact_[p];
    if (rp == kEmpty) continue;
    const int window = std::min(last - p, static_cast<int>(params_.point_gap_m / (rp * bin)) + 1);
    for (int q = p + 1; q <= p + window; ++q) {
      const double rq = exact_[q];
      if (rq == kEmpty || std::abs(rq - rp) > tolerance) continue;
      for (int j = p + 1; j < q; ++j) {
        const double t = static_cast<double>(j - p) / (q - p);
        bins_[j] = std::min(bins_[j], (1.0 - t) * rp + t * rq);
      }
      break;
    }
  }
  // Nearest filled bin on the left (forward sweep), then on the right (backward sweep).
  int last_filled = -1;
  for (int i = 0; i < count; ++i) {
    if (bins_[i] != kEmpty) last_filled = i;
    left_event_[i] = last_filled;
  }
  int next_filled = -1;
  for (int i = last; i >= 0; --i) {
    if (bins_[i] != kEmpty && left_event_[i] == i) {
      next_filled = i;
      continue;
    }
    const int l = left_event_[i], r = next_filled;
    const int dl = l >= 0 ? i - l : count, dr = r >= 0 ? r - i : count;
    const int nearest = dl <= dr ? l : r;
    double value = kNoMapPoint;
    if (nearest >= 0) {
      const double rn = bins_[nearest];
      if (std::min(dl, dr) * bin * rn <= 0.5 * params_.point_gap_m) value = std::min(rn, range);
    }
    bins_[i] = value;
  }
}

// Kidono Eq. (11): S = sum over theta of |D_o(theta) - D_m(theta + offset)|, the map's
// profile interpolated linearly between bin centres. With Similarity::kNormalized the term is
// min(e^2, cap^2) / 2 with e = (D_o - D_m) / sigma: the difference in standard deviations of
// the observed range (stereo, growing with range squared) and of the map's (a constant).
double RangeProfileLocalizer::score_at(const RangeProfile& observed, const Frame& frame,
                                       double offset_rad, std::size_t* known_out) const {
  const double inv_bin = 1.0 / params_.profile_bin_rad;
  const int last = frame.bin_count - 1;
  double sum = 0.0;
  std::size_t unknown = 0;
  const bool normalized = params_.similarity == Similarity::kNormalized;
  for (std::size_t i = 0; i < scored_.size(); ++i) {
    const uint32_t k = scored_[i];
    const double f = (observed.bearing_rad[k] + offset_rad - frame.rel_lo) * inv_bin - 0.5;
    const double fl = std::floor(f);
    const int i0 = std::clamp(static_cast<int>(fl), 0, last);
    const int i1 = std::min(i0 + 1, last);
    const double t = std::clamp(f - fl, 0.0, 1.0);
    const double b0 = bins_[i0], b1 = bins_[i1];
    if (b0 == kNoMapPoint || b1 == kNoMapPoint) {
      ++unknown;
      continue;
    }
    const double predicted = (1.0 - t) * b0 + t * b1;
    // Eq. (11), each direction's difference capped: a direction where a box moved (repeat)
    // or a false match costs the same at every candidate instead of drowning the rest.
    if (normalized) {
      const double e = scored_weight_[i] * (scored_range_[i] - predicted);
      sum += std::min(0.5 * e * e, residual_cost_cap_);
    } else {
      sum += std::min(std::abs(std::min(observed.range_m[k], frame.range) - predicted),
                      params_.max_residual_m);
    }
  }
  // A direction with an object where the map has no point at all is one the map does not
  // know yet: in teach the map always ends ahead of the robot. Charged the full residual,
  // such directions pull every fix backwards (candidates behind the robot see more of the
  // known map). They are charged unknown_cost_ instead, the mean residual of the known
  // directions at the predicted pose: one constant for every candidate of the search, so
  // a candidate gains by covering a direction only if it matches there better than that.
  if (known_out != nullptr) *known_out = scored_.size() - unknown;
  return sum + static_cast<double>(unknown) * unknown_cost_;
}

double RangeProfileLocalizer::score_at(const RangeProfile& observed, const Frame& frame,
                                       double offset_rad) const {
  return score_at(observed, frame, offset_rad, nullptr);
}

// Kidono Eq. (12): the best orientation for the candidate whose profile is in bins_.
double RangeProfileLocalizer::score(const RangeProfile& observed, const Frame& frame, int first,
                                    int last, int* best_orientation) {
  double best = std::numeric_limits<double>::infinity();
  for (int j = first; j <= last; ++j) {
    const double s = score_at(observed, frame, -frame.orient_half + j * frame.orient_step);
    if (s < best) {
      best = s;
      *best_orientation = j;
    }
  }
  return best;
}

// The fix's information from the spread of the likelihood over the candidates of the first
// level, which spans the whole uncertainty region. S is a Laplace negative log-likelihood
// with scale b = S*/N (the mean absolute residual), inflated for correlated neighbouring
// columns, so candidate i weighs exp(-(S_i - S*) / (inflation b)). The weighted spread W
// of the candidates is the likelihood seen through the window of the grid (spread U, a
// Gaussian window as an approximation): the likelihood's information is W^-1 - U^-1, zero
// where the similarity surface is flat across the region (along a corridor), never
// negative. A peak inside one cell is resolved no finer than the cell (W + cell^2/12).
// The scale that turns S into a negative log-likelihood: the paper's S is a Laplace one with
// scale b = S* / N (the mean absolute residual); the normalized S is one already.
double RangeProfileLocalizer::nll_scale(double best_score, double n_scored) const {
  if (params_.similarity == Similarity::kNormalized) return 1.0;
  return std::max(best_score / std::max(n_scored, 1.0), 1e-4);
}

Eigen::Matrix2d RangeProfileLocalizer::spread_information(double mean_residual,
                                                          const Eigen::Vector2d& half) const {
  const int n = params_.subdivisions;
  if (n < 2) return Eigen::Matrix2d::Zero();
  const double temperature = params_.measurement_inflation * mean_residual;
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n * n; ++i) best = std::min(best, level_scores_[i]);
  double total = 0.0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  Eigen::Matrix2d second = Eigen::Matrix2d::Zero();
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      const Eigen::Vector2d local(-half(0) + (2 * a + 1) * half(0) / n,
                                  -half(1) + (2 * b + 1) * half(1) / n);
      const double w = std::exp(-(level_scores_[a * n + b] - best) / temperature);
      total += w;
      mean += w * local;
      second += w * local * local.transpose();
    }
  }
  mean /= total;
  const Eigen::Vector2d cell = 2.0 * half / n;
  Eigen::Matrix2d spread = second / total - mean * mean.transpose();
  spread.diagonal() += cell.cwiseProduct(cell) / 12.0;
  const Eigen::Vector2d window = cell.cwiseProduct(cell) * (n * n - 1) / 12.0;
  Eigen::Matrix2d info = spread.inverse();
  info.diagonal() -= window.cwiseInverse();
  // Clamp to positive semi-definite: a direction the grid cannot tell apart carries nothing.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(0.5 * (info + info.transpose()));
  const Eigen::Vector2d values = eigen.eigenvalues().cwiseMax(0.0);
  return eigen.eigenvectors() * values.asDiagonal() * eigen.eigenvectors().transpose();
}

// The same for the orientation, over every orientation scored at the fix's position.
double RangeProfileLocalizer::orientation_information(const RangeProfile& observed,
                                                      const Frame& frame, double n_scored) const {
  if (frame.orient_count < 3) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (int j = 0; j < frame.orient_count; ++j) {
    orientation_scores_[j] = score_at(observed, frame, -frame.orient_half + j * frame.orient_step);
    best = std::min(best, orientation_scores_[j]);
  }
  const double temperature = params_.measurement_inflation * nll_scale(best, n_scored);
  double total = 0.0, mean = 0.0, second = 0.0;
  for (int j = 0; j < frame.orient_count; ++j) {
    const double offset = -frame.orient_half + j * frame.orient_step;
    const double w = std::exp(-(orientation_scores_[j] - best) / temperature);
    total += w;
    mean += w * offset;
    second += w * offset * offset;
  }
  mean /= total;
  const double step2 = frame.orient_step * frame.orient_step;
  const double spread = second / total - mean * mean + step2 / 12.0;
  const double window = step2 * (frame.orient_count * frame.orient_count - 1) / 12.0;
  return std::max(1.0 / spread - 1.0 / window, 0.0);
}

// The fix's measurement in information form (flat directions have none), plus the floor
// min_fix_sigma as a covariance added to it: (L^-1 + F)^-1 = L (I + F L)^-1.
void RangeProfileLocalizer::set_spread_measurement(const Eigen::Matrix2d& position_info,
                                                   double orientation_info,
                                                   LocalizationFix& fix) const {
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  info.topLeftCorner<2, 2>() = position_info;
  info(2, 2) = orientation_info;
  Eigen::Matrix3d floor = Eigen::Matrix3d::Zero();
  floor.diagonal() << params_.min_fix_sigma_m * params_.min_fix_sigma_m,
      params_.min_fix_sigma_m * params_.min_fix_sigma_m,
      params_.min_fix_sigma_rad * params_.min_fix_sigma_rad;
  info = info * (Eigen::Matrix3d::Identity() + floor * info).inverse();
  fix.measurement_information = 0.5 * (info + info.transpose());
  // For display: the covariance, with directions of no information shown as kFlatVariance.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(fix.measurement_information);
  Eigen::Vector3d variance;
  for (int i = 0; i < 3; ++i) {
    const double v = eigen.eigenvalues()(i);
    variance(i) = v > 1.0 / kFlatVariance ? 1.0 / v : kFlatVariance;
  }
  fix.measurement_covariance =
      eigen.eigenvectors() * variance.asDiagonal() * eigen.eigenvectors().transpose();
}

void RangeProfileLocalizer::set_measurement_inflation(double factor) {
  if (!std::isfinite(factor) || factor <= 0.0) {
    throw std::invalid_argument("measurement_inflation must be > 0, got " + std::to_string(factor));
  }
  params_.measurement_inflation = factor;
}

LocalizationFix RangeProfileLocalizer::localize(const ObjectMap& map, const RangeProfile& observed,
                                                const PoseEstimate& predicted,
                                                const SearchDeadline& deadline) {
  LocalizationFix fix;
  const std::size_t n_obs = observed.bearing_rad.size();
  if (n_obs < 2 || observed.range_m.size() != n_obs) {
    fix.reason = "range profile has fewer than 2 directions or mismatched lengths";
    return fix;
  }
  for (std::size_t k = 0; k < n_obs; ++k) {
    if (!std::isfinite(observed.bearing_rad[k]) || !std::isfinite(observed.range_m[k]) ||
        (k > 0 && !(observed.bearing_rad[k] > observed.bearing_rad[k - 1]))) {
      fix.reason = "range profile has a non-finite value or bearings that do not ascend";
      return fix;
    }
  }
  if (!predicted.mean.allFinite() || !predicted.covariance.allFinite() ||
      !observed.origin.allFinite()) {
    fix.reason = "predicted pose or camera origin is not finite";
    return fix;
  }

  Frame frame;
  frame.predicted = predicted.mean;
  frame.origin = observed.origin;
  frame.rot = rotation(predicted.mean.z());
  frame.range = std::min(params_.max_range_m, observed.max_range_m);
  const double sigma_theta = std::sqrt(std::max(predicted.covariance(2, 2), 0.0));
  frame.orient_half =
      std::max(params_.orientation_sigma * sigma_theta, params_.min_orientation_halfwidth_rad);
  int count = 2 * static_cast<int>(std::ceil(frame.orient_half / params_.orientation_step_rad)) + 1;
  count = std::min(count, params_.max_orientations | 1);
  frame.orient_count = count;
  frame.orient_step = count > 1 ? 2.0 * frame.orient_half / (count - 1) : 0.0;
  if (count == 1) frame.orient_half = 0.0;
  // The directions scored: those where the observation saw an object (a direction with
  // none says little: a plain wall looks the same as open space), evenly thinned out.
  const bool have_valid = observed.valid.size() == n_obs;
  std::size_t valid_count = 0;
  for (std::size_t k = 0; k < n_obs; ++k) valid_count += !have_valid || observed.valid[k];
  if (valid_count < params_.min_scored_directions) {
    fix.reason = "too few observed directions with an object in range";
    return fix;
  }
  frame.stride = (valid_count + params_.max_scored_directions - 1) / params_.max_scored_directions;
  scored_.clear();
  for (std::size_t k = 0, v = 0; k < n_obs; ++k) {
    if (have_valid && !observed.valid[k]) continue;
    if (v++ % frame.stride == 0) scored_.push_back(static_cast<uint32_t>(k));
  }
  const double n_scored = static_cast<double>(scored_.size());
  residual_cost_cap_ = params_.max_residual_m;
  if (params_.similarity == Similarity::kNormalized) {
    const double cap = params_.max_normalized_residual;
    residual_cost_cap_ = 0.5 * cap * cap;
    // The optical axis is the middle of the field of view (the profile spans it evenly).
    const double axis = 0.5 * (observed.bearing_rad.front() + observed.bearing_rad.back());
    const double map_var = params_.map_range_sigma_m * params_.map_range_sigma_m;
    scored_range_.clear();
    scored_var_.clear();
    scored_weight_.clear();
    for (const uint32_t k : scored_) {
      // Kidono Eq. (2-4) along the ray: depth Z = f B / d, sigma_Z = Z^2 sigma_d / (f B),
      // and the range D = Z / cos(beta) has sigma_D = sigma_Z / cos(beta).
      const double cos_beta = std::max(std::cos(observed.bearing_rad[k] - axis), 0.1);
      const double range = std::min(observed.range_m[k], frame.range);
      const double depth = range * cos_beta;
      const double sigma_stereo =
          depth * depth * params_.sigma_disparity_px / (params_.focal_baseline_px_m * cos_beta);
      scored_range_.push_back(range);
      scored_var_.push_back(sigma_stereo * sigma_stereo + map_var);
      scored_weight_.push_back(1.0 / std::sqrt(scored_var_.back()));
    }
  }
  const double bin = params_.profile_bin_rad;
  frame.rel_lo = observed.bearing_rad.front() - frame.orient_half - bin;
  const double rel_hi = observed.bearing_rad.back() + frame.orient_half + bin;
  frame.bin_count = static_cast<int>(std::ceil((rel_hi - frame.rel_lo) / bin)) + 1;
  if (frame.bin_count > static_cast<int>(bins_.size()) ||
      rel_hi - frame.rel_lo >= 2.0 * std::numbers::pi) {
    fix.reason = "field of view plus orientation range exceeds max_profile_bins";
    return fix;
  }

  // The uncertainty region: +-region_sigma along the eigenvectors of the position covariance.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(
      predicted.covariance.topLeftCorner<2, 2>());
  const Eigen::Matrix2d axes = eigen.eigenvectors();
  Eigen::Vector2d half;
  for (int a = 0; a < 2; ++a) {
    half(a) = std::max(params_.region_sigma * std::sqrt(std::max(eigen.eigenvalues()(a), 0.0)),
                       params_.min_region_halfwidth_m);
  }
  fix.region_axes = axes;
  fix.region_halfwidth = half;
  gather(map, frame, fix);
  if (nearby_.empty()) {
    fix.reason = "no map points near the predicted pose";
    return fix;
  }

  const int n = params_.subdivisions;
  const Eigen::Vector2d offset_camera = frame.rot * frame.origin;
  unknown_cost_ = residual_cost_cap_;
  if (params_.unknown_at_mean) {
    cast(predicted.mean.head<2>() + offset_camera, frame);
    std::size_t known = 0;
    const double s = score_at(observed, frame, 0.0, &known);  // unknown ones at the cap
    const double unknown = static_cast<double>(scored_.size() - known);
    if (known > 0) {
      unknown_cost_ = std::min((s - unknown * residual_cost_cap_) / known, residual_cost_cap_);
    }
  }
  Eigen::Vector2d centre = predicted.mean.head<2>();
  Eigen::Vector2d best_position = centre;
  int best_orientation = frame.orient_count / 2;
  int orient_first = 0, orient_last = frame.orient_count - 1;
  double best_score = std::numeric_limits<double>::infinity();
  Eigen::Vector2d chosen_half = half;
  bool have_surface = false;
  Eigen::Matrix2d surface_cov_local = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d spread_info_local = Eigen::Matrix2d::Zero();
  Eigen::Vector2d first_chosen_half = half / n;

  for (int level = 0; level < params_.max_levels; ++level) {
    if (level > 0 &&
        (deadline.expired() || 2.0 * chosen_half.maxCoeff() < params_.min_subregion_m)) {
      break;
    }
    if (params_.similarity == Similarity::kNormalized) {
      // The truth lies anywhere in a candidate's cell, not at its centre: the residuals of a
      // level are widened by that (uniform over the cell, c^2 / 12 per axis), so a coarse
      // level does not saturate every precise near direction at the cap and can still tell
      // its cells apart; at the finest level the widening is negligible.
      const Eigen::Vector2d cell = 2.0 * half / n;
      const double cell_var = cell.squaredNorm() / 12.0;
      for (std::size_t i = 0; i < scored_var_.size(); ++i) {
        scored_weight_[i] = 1.0 / std::sqrt(scored_var_[i] + cell_var);
      }
    }
    int best_index = 0;
    double level_best = std::numeric_limits<double>::infinity();
    Eigen::Vector2d level_best_position = centre;
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) {
        const Eigen::Vector2d local(-half(0) + (2 * a + 1) * half(0) / n,
                                    -half(1) + (2 * b + 1) * half(1) / n);
        const Eigen::Vector2d position = centre + axes * local;
        cast(position + offset_camera, frame);
        int orientation = 0;
        const double s = score(observed, frame, orient_first, orient_last, &orientation);
        const int index = a * n + b;
        level_scores_[index] = s;
        level_orientations_[index] = orientation;
        if (s < level_best) {
          level_best = s;
          best_index = index;
          level_best_position = position;
        }
      }
    }
    fix.positions += n * n;
    if (level == 0) {
      std::copy(level_scores_.begin(), level_scores_.end(), first_level_scores_.begin());
      spread_info_local = spread_information(nll_scale(level_best, n_scored), half);
    }

    // The curvature of S over this level's grid: a least-squares quadratic in the local
    // axes, S = c + g^T d + d^T A d / 2, accumulated as fixed-size normal equations.
    // Below surface_min_spacing_m the scores vary with how points fall into bins more than
    // with the pose, and a fit there would invent curvature.
    if (n >= 3 && 2.0 * half.minCoeff() / n >= params_.surface_min_spacing_m) {
      Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
      for (int a = 0; a < n; ++a) {
        for (int b = 0; b < n; ++b) {
          const double u = -1.0 + (2.0 * a + 1.0) / n;  // in units of half
          const double v = -1.0 + (2.0 * b + 1.0) / n;
          Eigen::Matrix<double, 6, 1> row;
          row << 1.0, u, v, u * u, u * v, v * v;
          normal += row * row.transpose();
          rhs += row * level_scores_[a * n + b];
        }
      }
      const Eigen::Matrix<double, 6, 1> beta = normal.ldlt().solve(rhs);
      Eigen::Matrix2d hessian;
      hessian << 2.0 * beta(3) / (half(0) * half(0)), beta(4) / (half(0) * half(1)),
          beta(4) / (half(0) * half(1)), 2.0 * beta(5) / (half(1) * half(1));
      const double det = hessian.determinant();
      if (hessian(0, 0) > 0.0 && det > 0.0 && std::isfinite(det)) {
        // S acts as a Laplace negative log-likelihood with scale b = S* / N (the mean
        // absolute residual), so cov = b * A^-1, inflated for correlated columns.
        const double b_scale = nll_scale(level_best, n_scored);
        surface_cov_local = params_.measurement_inflation * b_scale * hessian.inverse();
        const Eigen::Vector2d cell = 2.0 * half / n;
        surface_cov_local.diagonal() += cell.cwiseProduct(cell) / 12.0;
        have_surface = true;
      }
    }

    best_score = level_best;
    best_position = level_best_position;
    best_orientation = level_orientations_[best_index];
    // Finer levels search orientations only near the best of this one.
    orient_first = std::max(0, best_orientation - params_.orientation_refine_steps);
    orient_last =
        std::min(frame.orient_count - 1, best_orientation + params_.orientation_refine_steps);
    centre = level_best_position;
    chosen_half = half / n;  // the chosen subregion
    if (level == 0) first_chosen_half = chosen_half;
    half = chosen_half * (1.0 + params_.refine_overlap);  // next search: it and a margin
    fix.levels = level + 1;
  }

  // Sub-step orientation by a parabola through the best orientation and its neighbours
  // m steps away (m steps span at least surface_min_orientation_rad, for the curvature).
  cast(best_position + offset_camera, frame);
  double offset = -frame.orient_half + best_orientation * frame.orient_step;
  double orientation_var =
      std::pow(frame.orient_half / std::max(params_.orientation_sigma, 1.0), 2);
  if (frame.orient_count >= 3 && best_orientation > 0 &&
      best_orientation < frame.orient_count - 1) {
    const double s_minus = score_at(observed, frame, offset - frame.orient_step);
    const double s_zero = score_at(observed, frame, offset);
    const double s_plus = score_at(observed, frame, offset + frame.orient_step);
    const double curvature = s_minus - 2.0 * s_zero + s_plus;
    if (curvature > 0.0) {
      offset += std::clamp(0.5 * (s_minus - s_plus) / curvature, -0.5, 0.5) * frame.orient_step;
    }
    const int m = std::max(
        1, static_cast<int>(std::ceil(params_.surface_min_orientation_rad / frame.orient_step)));
    const double wide = m * frame.orient_step;
    const double wide_curvature =
        (score_at(observed, frame, offset - wide) - 2.0 * score_at(observed, frame, offset) +
         score_at(observed, frame, offset + wide)) /
        (wide * wide);
    if (wide_curvature > 0.0) {
      const double b_scale = nll_scale(s_zero, n_scored);
      orientation_var = params_.measurement_inflation * b_scale / wide_curvature +
                        frame.orient_step * frame.orient_step / 12.0;
    }
  }
  double orientation_info = 0.0;
  if (params_.fix_covariance == FixCovariance::kSpread) {
    orientation_info = orientation_information(observed, frame, n_scored);
  }
  const double theta = wrap_angle(predicted.mean.z() + offset);
  // The search ran over camera centres; the robot's front wheel is behind the camera.
  const Eigen::Vector2d camera = best_position + offset_camera;
  fix.pose << camera - rotation(theta) * frame.origin, theta;
  fix.similarity = best_score;
  fix.region_halfwidth = chosen_half;
  fix.orientation_halfwidth_rad = 0.5 * frame.orient_step;

  // Kidono Eq. (17) over the first level's candidates.
  const auto first = static_cast<std::size_t>(n * n);
  double mean = 0.0;
  for (std::size_t i = 0; i < first; ++i) mean += first_level_scores_[i];
  mean /= static_cast<double>(first);
  double var = 0.0;
  double first_best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < first; ++i) {
    var += (first_level_scores_[i] - mean) * (first_level_scores_[i] - mean);
    first_best = std::min(first_best, first_level_scores_[i]);
  }
  fix.mean_similarity = mean;
  fix.similarity_stddev = first > 1 ? std::sqrt(var / static_cast<double>(first - 1)) : 0.0;
  fix.alpha = fix.similarity_stddev > 0.0 ? (mean - first_best) / fix.similarity_stddev : 0.0;

  // The paper's reset: the minimal ellipse around a rectangle of half-widths h has
  // semi-axes sqrt(2) h; that ellipse is the region_sigma one.
  Eigen::Matrix2d region_local = Eigen::Matrix2d::Zero();
  for (int a = 0; a < 2; ++a) {
    // The paper's search has one level; the refined subregion of the later levels is far
    // smaller than the fix's real error, and a reset to it makes the next search region
    // too small to contain the truth. So the first level's chosen subregion is the one.
    const double h = params_.reset_to_first_level ? first_chosen_half(a) : chosen_half(a);
    region_local(a, a) = std::pow(std::sqrt(2.0) * h / params_.region_sigma, 2);
  }
  fix.region_covariance.setZero();
  fix.region_covariance.topLeftCorner<2, 2>() = axes * region_local * axes.transpose();
  fix.region_covariance(2, 2) = frame.orient_step * frame.orient_step / 12.0;

  fix.surface_curvature_ok = have_surface;
  if (params_.fix_covariance == FixCovariance::kSpread) {
    set_spread_measurement(axes * spread_info_local * axes.transpose(), orientation_info, fix);
    fix.valid = true;
    fix.accepted = fix.alpha >= params_.min_alpha;
    fix.reason = fix.accepted ? "" : "fix not distinct enough (alpha below min_alpha)";
    return fix;
  }
  fix.measurement_covariance.setZero();
  const Eigen::Matrix2d position_cov =
      have_surface ? Eigen::Matrix2d(axes * surface_cov_local * axes.transpose())
                   : Eigen::Matrix2d(predicted.covariance.topLeftCorner<2, 2>());
  fix.measurement_covariance.topLeftCorner<2, 2>() =
      0.5 * (position_cov + position_cov.transpose());
  fix.measurement_covariance(2, 2) = orientation_var;
  // No fix is better than the map it was matched against: a floor on its uncertainty.
  fix.measurement_covariance(0, 0) += params_.min_fix_sigma_m * params_.min_fix_sigma_m;
  fix.measurement_covariance(1, 1) += params_.min_fix_sigma_m * params_.min_fix_sigma_m;
  fix.measurement_covariance(2, 2) += params_.min_fix_sigma_rad * params_.min_fix_sigma_rad;
  fix.measurement_information = fix.measurement_covariance.inverse();

  fix.valid = true;
  fix.accepted = fix.alpha >= params_.min_alpha;
  fix.reason = fix.accepted ? "" : "fix not distinct enough (alpha below min_alpha)";
  return fix;
}

std::vector<double> RangeProfileLocalizer::predicted_profile(
    const ObjectMap& map, const Eigen::Vector2d& camera, double theta,
    const std::vector<double>& bearing_rad) {
  std::vector<double> out;
  if (bearing_rad.size() < 2) return out;
  Frame frame;
  frame.predicted << camera, theta;
  frame.origin.setZero();
  frame.rot = rotation(theta);
  frame.range = params_.max_range_m;
  frame.rel_lo = bearing_rad.front() - params_.profile_bin_rad;
  frame.bin_count = std::min(static_cast<int>(bins_.size()),
                             static_cast<int>(std::ceil((bearing_rad.back() - bearing_rad.front()) /
                                                        params_.profile_bin_rad)) +
                                 3);
  LocalizationFix scratch;
  gather(map, frame, scratch);
  cast(camera, frame);
  RangeProfile probe;
  probe.bearing_rad = bearing_rad;
  const double inv_bin = 1.0 / params_.profile_bin_rad;
  for (double b : bearing_rad) {
    const double f = (b - frame.rel_lo) * inv_bin - 0.5;
    const int i0 = std::clamp(static_cast<int>(std::floor(f)), 0, frame.bin_count - 1);
    const int i1 = std::min(i0 + 1, frame.bin_count - 1);
    const double t = std::clamp(f - std::floor(f), 0.0, 1.0);
    const double b0 = bins_[i0] == kNoMapPoint ? frame.range : bins_[i0];
    const double b1 = bins_[i1] == kNoMapPoint ? frame.range : bins_[i1];
    out.push_back((1.0 - t) * b0 + t * b1);
  }
  return out;
}

bool region_reset_due(const PoseEstimate& predicted, const LocalizationFix& fix) {
  // The paper localizes once per viewpoint, after the motion has grown the region; a reset
  // at every frame replaces the pose by each fix's noise and the map drifts with it.
  return fix.region_covariance.topLeftCorner<2, 2>().determinant() <
         predicted.covariance.topLeftCorner<2, 2>().determinant();
}

PoseEstimate apply_fix_region_reset(const PoseEstimate& predicted, const LocalizationFix& fix,
                                    bool only_when_due) {
  if (!fix.accepted || (only_when_due && !region_reset_due(predicted, fix))) return predicted;
  return {fix.pose, fix.region_covariance};
}

// A direct measurement z = (x, y, theta) with H = I and information L (possibly singular:
// a direction without information is not corrected): P+ = (P^-1 + L)^-1 written as
// P - P L (I + P L)^-1 P, the gain K = P+ L, and the NIS against S = P + L^-1, that is
// v^T L (I + P L)^-1 v, which stays finite where L has no information.
EkfUpdate apply_fix_ekf(const PoseEstimate& predicted, const LocalizationFix& fix,
                        double gate_chi2) {
  EkfUpdate out;
  out.pose = predicted;
  if (!fix.accepted) return out;
  Eigen::Vector3d innovation = fix.pose - predicted.mean;
  innovation.z() = wrap_angle(innovation.z());
  const Eigen::Matrix3d& info = fix.measurement_information;
  const Eigen::Matrix3d& p = predicted.covariance;
  if (!info.allFinite() || !p.allFinite()) return out;
  const Eigen::PartialPivLU<Eigen::Matrix3d> lu(Eigen::Matrix3d::Identity() + p * info);
  if (!(std::abs(lu.determinant()) > 1e-12)) return out;
  const Eigen::Matrix3d m = lu.inverse();  // (I + P L)^-1
  out.nis = innovation.dot(info * (m * innovation));
  if (!(out.nis <= gate_chi2) || !std::isfinite(out.nis)) return out;
  const Eigen::Matrix3d posterior = m * p;  // (I + P L)^-1 P = (P^-1 + L)^-1
  const Eigen::Matrix3d gain = posterior * info;
  out.pose.mean = predicted.mean + gain * innovation;
  out.pose.mean.z() = wrap_angle(out.pose.mean.z());
  out.pose.covariance = 0.5 * (posterior + posterior.transpose());
  out.applied = true;
  return out;
}

}  // namespace scooter::estimation
