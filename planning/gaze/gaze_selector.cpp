// Gaze selection (Kidono, Miura, Shirai 2002, sec. 3.2.2, Eq. 14-16). For a viewpoint the
// map points in range and observable from it (sec. 3.2.1) are gathered once, sorted by
// bearing; each pan psi then sums the information of the points its field of view holds.
#include "planning/gaze/gaze_selector.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace scooter::planning {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Distance from p to the arc (the circle's part from start to start + sweep).
double distance_to_arc(const ArcInfo& arc, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - arc.center;
  const double along = estimation::wrap_angle(std::atan2(d.y(), d.x()) - arc.start_rad);
  // Angle from the start in the arc's own direction, in [0, 2 pi).
  double u = arc.sweep_rad >= 0.0 ? along : -along;
  if (u < 0.0) u += 2.0 * kPi;
  if (u <= std::abs(arc.sweep_rad)) return std::abs(d.norm() - arc.radius_m);
  auto end_point = [&](double a) {
    return Eigen::Vector2d(arc.center + arc.radius_m * Eigen::Vector2d(std::cos(a), std::sin(a)));
  };
  return std::min((p - end_point(arc.start_rad)).norm(),
                  (p - end_point(arc.start_rad + arc.sweep_rad)).norm());
}

bool finite_arc(const ArcInfo& arc) {
  return arc.center.allFinite() && std::isfinite(arc.radius_m) && arc.radius_m > 0.0 &&
         std::isfinite(arc.start_rad) && std::isfinite(arc.sweep_rad);
}

}  // namespace

const char* to_string(GazeRule rule) {
  switch (rule) {
    case GazeRule::kMinUncertainty:
      return "min_uncertainty";
    case GazeRule::kNearestPoint:
      return "nearest_point";
    case GazeRule::kForward:
      return "forward";
    case GazeRule::kSweep:
      return "sweep";
    case GazeRule::kRejected:
      return "rejected";
    case GazeRule::kBoundaryEdge:
      return "boundary_edge";
  }
  return "?";
}

GazeSelector::GazeSelector(const estimation::ObjectMap& map, const ObservableAreas& areas,
                           const estimation::StereoParams& stereo, const GazeParams& params)
    : map_(map), areas_(areas), view_(stereo), params_(params) {
  params_.validate();
  staging_.resize(params_.max_points);
  staging_bin_.resize(params_.max_points);
  candidates_.resize(params_.max_points);
  bin_start_.resize(kBins + 1);
  evaluated_.reserve(static_cast<std::size_t>(params_.max_candidates));
}

std::pair<double, double> GazeSelector::reachable(double current_pan_rad, double time_s) const {
  const double reach = params_.max_rate_rad_s * std::max(0.0, time_s);
  const double from = std::clamp(current_pan_rad, params_.pan_min_rad, params_.pan_max_rad);
  return {std::max(params_.pan_min_rad, from - reach), std::min(params_.pan_max_rad, from + reach)};
}

int GazeSelector::bin_of(double bearing_rad) const {
  const int bin = static_cast<int>(std::floor((bearing_rad + kPi) * (kBins / (2.0 * kPi))));
  return std::clamp(bin, 0, kBins - 1);
}

bool GazeSelector::prepare(const estimation::PoseEstimate& viewpoint,
                           const SearchDeadline* deadline) {
  candidate_count_ = 0;
  stride_ = 1;
  if (!viewpoint.mean.allFinite() || !viewpoint.covariance.allFinite()) return false;
  theta_ = viewpoint.mean.z();
  camera_ = view_.camera_position(viewpoint.mean);
  const double sigma_theta = std::sqrt(std::max(0.0, viewpoint.covariance(2, 2)));
  margin_px_ = params_.fov_margin_sigma * view_.stereo().camera.focal_px * sigma_theta;
  prior_information_.setZero();
  if (params_.fuse_prior) {
    const Eigen::Matrix2d p = viewpoint.covariance.topLeftCorner<2, 2>();
    const double det = p.determinant();
    if (det > 0.0 && p(0, 0) > 0.0) prior_information_ = p.inverse();
  }

  // The points in range and observable from the viewpoint (sec. 3.2.1), from the areas'
  // point store, binned by their body-frame bearing so that a pan only visits the bins its
  // field of view covers. The stereo stage limits the depth along the optical axis
  // (object_points.cpp), so a point near the image border is seen out to
  // max_range / cos(angle off the axis).
  const double range = view_.stereo().max_range_m /
                       std::cos(std::min(view_.half_field_of_view_rad(), 80.0 * kPi / 180.0));
  const Eigen::Vector2d half(range, range);
  std::size_t staged = 0;
  std::size_t in_range = 0;
  bool expired = false;
  areas_.for_each_in_box(camera_ - half, camera_ + half, [&](const AreaPoint& p) {
    if (expired) return;
    const double rx = p.x - camera_.x(), ry = p.y - camera_.y();
    if (rx * rx + ry * ry > range * range) return;
    if ((in_range & 1023u) == 1023u && deadline != nullptr && deadline->expired()) {
      expired = true;
      return;
    }
    if (in_range++ % static_cast<std::size_t>(stride_) != 0) return;
    const double to_point = std::atan2(ry, rx);
    if (!areas_.observable_at_bearing(p, to_point + kPi)) return;
    if (staged == staging_.size()) {
      // Full: keep every other point and from now on every 2 stride-th point in range.
      for (std::size_t i = 0; 2 * i < staged; ++i) {
        staging_[i] = staging_[2 * i];
        staging_bin_[i] = staging_bin_[2 * i];
      }
      staged = (staged + 1) / 2;
      stride_ *= 2;
      if ((in_range - 1) % static_cast<std::size_t>(stride_) != 0) return;
      if (staged == staging_.size()) return;  // max_points = 1
    }
    staging_[staged] = {rx, ry, p.cxx, p.cxy, p.cyy};
    staging_bin_[staged] = static_cast<uint16_t>(bin_of(estimation::wrap_angle(to_point - theta_)));
    ++staged;
  });
  if (expired) return false;
  std::fill(bin_start_.begin(), bin_start_.end(), 0u);
  for (std::size_t i = 0; i < staged; ++i) ++bin_start_[staging_bin_[i] + 1u];
  for (int b = 0; b < kBins; ++b) bin_start_[b + 1] += bin_start_[b];
  for (std::size_t i = 0; i < staged; ++i) {
    // bin_start_[b] is used as the fill cursor of bin b, then restored below.
    candidates_[bin_start_[staging_bin_[i]]++] = staging_[i];
  }
  for (int b = kBins; b > 0; --b) bin_start_[b] = bin_start_[b - 1];
  bin_start_[0] = 0;
  candidate_count_ = staged;
  return true;
}

bool GazeSelector::evaluate_prepared(double pan_rad, const SearchDeadline* deadline,
                                     GazeEvaluation& out) const {
  // Kidono et al. 2002, Eq. (14): observing point i constrains the robot position to
  // Lambda_l = Lambda_m + Lambda_e(psi), both in the world frame, Lambda_e from the image
  // position the point will have at psi (the stereo model of view_model.hpp, inlined
  // here). Eq. (15): the constraints fuse by maximum likelihood like Eq. (10),
  // U^-1 = sum Lambda_l^-1: U is the covariance of the robot's (x, y) position that the
  // observation alone gives. The sum is formed in the head frame (R^T Lambda_l R for the
  // optical axis rotation R): |U| does not change under a rotation, and Lambda_e is
  // natively there.
  const double axis = theta_ + pan_rad;
  const double c = std::cos(axis), s = std::sin(axis);
  const auto& st = view_.stereo();
  const auto& cam = st.camera;
  const double fb = cam.focal_px * cam.baseline_m, b = cam.baseline_m;
  const double sigma2 = st.sigma_disparity_px * st.sigma_disparity_px;
  const double range = st.max_range_m;
  const double dmin = st.min_disparity_px, dmax = st.max_disparity_px;
  const double col_lo = margin_px_ - cam.cx_px, col_hi = (cam.width - 1) - margin_px_ - cam.cx_px;
  double i00 = 0.0, i11 = 0.0, i01 = 0.0;  // sum of Lambda_l^-1, head frame
  int seen = 0;
  std::size_t visited = 0;
  auto visit_bin = [&](int bin) {
    const Candidate* it = candidates_.data() + bin_start_[static_cast<std::size_t>(bin)];
    const Candidate* end = candidates_.data() + bin_start_[static_cast<std::size_t>(bin) + 1];
    for (; it != end; ++it) {
      const double forward = c * it->rx + s * it->ry;
      const double left = -s * it->rx + c * it->ry;
      if (!(forward > 0.0) || forward > range) continue;
      const double d = fb / forward;
      if (d < dmin || d > dmax) continue;
      // Inverse of Eq. (2): the image positions relative to the principal point.
      const double xr = -(left / b + 0.5) * d;
      const double xl = xr + d;
      if (xr < col_lo || xr > col_hi || xl < col_lo || xl > col_hi) continue;
      // Eq. (3)-(4): sigma^2 J J^T with J = d stereo_position / d [X_l, X_r].
      const double inv_d2 = 1.0 / (d * d);
      const double k = fb * inv_d2;
      const double e00 = 2.0 * sigma2 * k * k;
      const double e01 = -sigma2 * k * b * (xr + xl) * inv_d2;
      const double e11 = sigma2 * b * b * (xr * xr + xl * xl) * inv_d2 * inv_d2;
      // Lambda_m into the head frame.
      const double m00 = c * c * it->mxx + 2.0 * c * s * it->mxy + s * s * it->myy;
      const double m11 = s * s * it->mxx - 2.0 * c * s * it->mxy + c * c * it->myy;
      const double m01 = -c * s * it->mxx + (c * c - s * s) * it->mxy + c * s * it->myy;
      const double l00 = m00 + e00, l01 = m01 + e01, l11 = m11 + e11;
      const double det = l00 * l11 - l01 * l01;
      if (!(det > 0.0)) continue;
      const double inv_det = 1.0 / det;
      i00 += l11 * inv_det;
      i11 += l00 * inv_det;
      i01 -= l01 * inv_det;
      ++seen;
    }
    // The clock is read about every 2048 points, not per point.
    visited +=
        bin_start_[static_cast<std::size_t>(bin) + 1] - bin_start_[static_cast<std::size_t>(bin)];
    if (visited < 2048 || deadline == nullptr) return true;
    visited = 0;
    return !deadline->expired();
  };
  // The bins of body-frame bearings [pan - half, pan + half], wrapping at +-pi.
  const double half = view_.half_field_of_view_rad();
  const int first = static_cast<int>(std::floor((pan_rad - half + kPi) * (kBins / (2.0 * kPi))));
  const int last = static_cast<int>(std::floor((pan_rad + half + kPi) * (kBins / (2.0 * kPi))));
  for (int i = first; i <= last; ++i) {
    if (!visit_bin(((i % kBins) + kBins) % kBins)) return false;
  }
  // A subsample stands for all the points: its information counts stride times.
  const double w = static_cast<double>(stride_);
  const Eigen::Matrix2d& q = prior_information_;
  const double q00 = c * c * q(0, 0) + 2.0 * c * s * q(0, 1) + s * s * q(1, 1);
  const double q11 = s * s * q(0, 0) - 2.0 * c * s * q(0, 1) + c * c * q(1, 1);
  const double q01 = -c * s * q(0, 0) + (c * c - s * s) * q(0, 1) + c * s * q(1, 1);
  i00 = q00 + w * i00;
  i11 = q11 + w * i11;
  i01 = q01 + w * i01;
  const double det = i00 * i11 - i01 * i01;
  out.points_in_view = seen * stride_;
  out.log_det_u = det > 0.0 ? -std::log(det) : kInf;  // |U| = 1 / |U^-1|
  return true;
}

GazeEvaluation GazeSelector::evaluate(const estimation::PoseEstimate& viewpoint, double pan_rad) {
  GazeEvaluation out;
  if (!std::isfinite(pan_rad) || !prepare(viewpoint, nullptr)) return out;
  evaluate_prepared(pan_rad, nullptr, out);
  return out;
}

bool GazeSelector::nearest_point_pan(const ArcInfo& arc, double lo, double hi,
                                     GazeChoice& choice) const {
  // Kidono et al. 2002, sec. 3.2.2: entering a circular segment, look at the object point
  // nearest to the circular path among the points near it, whenever it is observable.
  const double reach = arc.radius_m + params_.arc_nearby_m;
  const Eigen::Vector2d half(reach, reach);
  double best = params_.arc_nearby_m;
  bool found = false;
  estimation::PointId nearest{};
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  map_.for_each_in_box(arc.center - half, arc.center + half,
                       [&](estimation::PointId id, const estimation::MapPoint& point) {
                         const double d = distance_to_arc(arc, point.position);
                         if (d <= best) {
                           best = d;
                           nearest = id;
                           position = point.position;
                           found = true;
                         }
                       });
  if (!found) return false;
  if (!areas_.observable(nearest, camera_)) return false;
  const Eigen::Vector2d rel = position - camera_;
  const double pan =
      std::clamp(estimation::wrap_angle(std::atan2(rel.y(), rel.x()) - theta_), lo, hi);
  if (!view_.predict(position, camera_, theta_ + pan, margin_px_, nullptr)) return false;
  choice.pan_rad = pan;
  choice.nearest_point = nearest;
  return true;
}

GazeChoice GazeSelector::select(const GazeRequest& request, const SearchDeadline& deadline) {
  GazeChoice choice;
  evaluated_.clear();
  const bool finite_request = std::isfinite(request.current_pan_rad) &&
                              std::isfinite(request.time_to_viewpoint_s) &&
                              std::isfinite(request.time_s);
  const double current = std::isfinite(request.current_pan_rad) ? request.current_pan_rad : 0.0;
  auto [lo, hi] = reachable(current, finite_request ? request.time_to_viewpoint_s : 0.0);
  // A caller's window (the pans that keep the attentive boundary edge in view): searched within
  // it where the head can get there, else left aside.
  if (request.pan_min_rad <= request.pan_max_rad && request.pan_min_rad <= hi &&
      request.pan_max_rad >= lo) {
    lo = std::max(lo, request.pan_min_rad);
    hi = std::min(hi, request.pan_max_rad);
  }
  choice.reachable_min_rad = lo;
  choice.reachable_max_rad = hi;
  choice.pan_rad = std::clamp(current, lo, hi);
  if (!finite_request || !request.viewpoint.mean.allFinite() ||
      !request.viewpoint.covariance.allFinite()) {
    choice.rule = GazeRule::kRejected;
    return choice;
  }
  // The baselines' pan does not depend on the map; U is evaluated at it for the report.
  switch (params_.policy) {
    case GazePolicy::kForward:
      choice.pan_rad = std::clamp(0.0, lo, hi);
      choice.rule = GazeRule::kForward;
      break;
    case GazePolicy::kSweep: {
      // The teach sweep's triangle: 0 -> +A -> 0 -> -A -> 0 over one period.
      double phase = std::fmod(request.time_s / params_.sweep_period_s, 1.0);
      if (phase < 0.0) phase += 1.0;
      const double p = 4.0 * phase;
      const double tri = p < 1.0 ? p : (p < 3.0 ? 2.0 - p : p - 4.0);
      choice.pan_rad = std::clamp(params_.sweep_amplitude_rad * tri, lo, hi);
      choice.rule = GazeRule::kSweep;
      break;
    }
    case GazePolicy::kPlanned:
    case GazePolicy::kLandmarks:  // the selector is its fallback: planned
      break;
  }
  if (!prepare(request.viewpoint, &deadline)) {
    choice.cut_by_deadline = true;  // expired while gathering: stay (or the baseline's pan)
    return choice;
  }
  choice.points_considered = static_cast<int>(candidate_count_) * stride_;
  choice.decimation = stride_;

  auto finish_at = [&](double pan, GazeRule rule) {
    choice.pan_rad = pan;
    choice.rule = rule;
    GazeEvaluation e;
    evaluate_prepared(pan, nullptr, e);
    choice.log_det_u = e.log_det_u;
    choice.points_in_view = e.points_in_view;
    choice.candidates_evaluated = 1;
    return choice;
  };
  if (params_.policy != GazePolicy::kPlanned && params_.policy != GazePolicy::kLandmarks)
    return finish_at(choice.pan_rad, choice.rule);

  if (request.entering_arc != nullptr) {
    if (!finite_arc(*request.entering_arc)) {
      choice.bad_arc = true;
    } else if (nearest_point_pan(*request.entering_arc, lo, hi, choice)) {
      return finish_at(choice.pan_rad, GazeRule::kNearestPoint);
    }
  }

  // Eq. (16): psi* = argmin |U(psi)| over the reachable pans, coarse to fine, anytime.
  choice.rule = GazeRule::kMinUncertainty;
  bool have_best = false;
  bool stop = false;
  auto try_pan = [&, lo = lo, hi = hi](double pan) {  // clang 14: no capture of bindings
    if (stop) return;
    pan = std::clamp(pan, lo, hi);
    for (const double e : evaluated_) {
      if (std::abs(e - pan) < 1e-9) return;
    }
    if (evaluated_.size() >= static_cast<std::size_t>(params_.max_candidates)) {
      stop = true;
      return;
    }
    GazeEvaluation e;
    if (deadline.expired() || !evaluate_prepared(pan, &deadline, e)) {
      choice.cut_by_deadline = true;
      stop = true;
      return;
    }
    evaluated_.push_back(pan);
    if (!have_best || e.log_det_u < choice.log_det_u) {
      have_best = true;
      choice.pan_rad = pan;
      choice.log_det_u = e.log_det_u;
      choice.points_in_view = e.points_in_view;
    }
  };
  // Staying where the head is first: the answer when nothing better is found in time.
  try_pan(current);
  // The coarse grid, aligned to multiples of the step so that psi = 0 is on it.
  const double coarse = params_.coarse_step_rad;
  try_pan(lo);
  for (double k = std::ceil(lo / coarse); k * coarse <= hi && !stop; k += 1.0) try_pan(k * coarse);
  try_pan(hi);
  // Halving steps about the best so far, down to the finest step.
  for (double step = 0.5 * coarse; !stop;) {
    const double s = std::max(step, params_.fine_step_rad);
    const double centre = choice.pan_rad;
    try_pan(centre - s);
    try_pan(centre + s);
    if (s <= params_.fine_step_rad) break;
    step *= 0.5;
  }
  choice.candidates_evaluated = static_cast<int>(evaluated_.size());
  return choice;
}

}  // namespace scooter::planning
