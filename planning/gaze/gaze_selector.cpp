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
  }
  return "?";
}

GazeSelector::GazeSelector(const estimation::ObjectMap& map, const ObservableAreas& areas,
                           const estimation::StereoParams& stereo, const GazeParams& params)
    : map_(map), areas_(areas), view_(stereo), params_(params) {
  params_.validate();
  candidates_.resize(params_.max_points);
  evaluated_.reserve(static_cast<std::size_t>(params_.max_candidates));
}

std::pair<double, double> GazeSelector::reachable(double current_pan_rad, double time_s) const {
  const double reach = params_.max_rate_rad_s * std::max(0.0, time_s);
  const double from = std::clamp(current_pan_rad, params_.pan_min_rad, params_.pan_max_rad);
  return {std::max(params_.pan_min_rad, from - reach), std::min(params_.pan_max_rad, from + reach)};
}

bool GazeSelector::prepare(const estimation::PoseEstimate& viewpoint) {
  candidate_count_ = 0;
  truncated_ = false;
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

  const double range = view_.stereo().max_range_m;
  const Eigen::Vector2d half(range, range);
  map_.for_each_in_box(camera_ - half, camera_ + half,
                       [&](estimation::PointId id, const estimation::MapPoint& point) {
                         const Eigen::Vector2d rel = point.position - camera_;
                         if (rel.squaredNorm() > range * range) return;
                         if (!areas_.observable(id, camera_)) return;
                         if (candidate_count_ == candidates_.size()) {
                           truncated_ = true;
                           return;
                         }
                         Candidate& c = candidates_[candidate_count_++];
                         c.position = point.position;
                         c.covariance = point.covariance;
                         c.bearing_rad =
                             estimation::wrap_angle(std::atan2(rel.y(), rel.x()) - theta_);
                       });
  std::sort(candidates_.begin(), candidates_.begin() + static_cast<long>(candidate_count_),
            [](const Candidate& a, const Candidate& b) { return a.bearing_rad < b.bearing_rad; });
  return true;
}

bool GazeSelector::evaluate_prepared(double pan_rad, const SearchDeadline* deadline,
                                     GazeEvaluation& out) const {
  // Kidono et al. 2002, Eq. (14): observing point i constrains the robot position to
  // Lambda_l = Lambda_m + Lambda_e(psi), both in the world frame (Lambda_e from the image
  // position the point will have at psi, view_model.hpp). Eq. (15): the constraints fuse
  // by maximum likelihood like Eq. (10), U^-1 = sum Lambda_l^-1; U is the covariance of the
  // robot's (x, y) position that the observation alone gives.
  Eigen::Matrix2d information = prior_information_;
  int seen = 0;
  const double axis = theta_ + pan_rad;
  const double half = view_.half_field_of_view_rad();
  const auto begin = candidates_.begin();
  const auto end = candidates_.begin() + static_cast<long>(candidate_count_);
  auto by_bearing = [](const Candidate& c, double b) { return c.bearing_rad < b; };
  std::size_t visited = 0;
  auto visit = [&](double lo, double hi) {
    for (auto it = std::lower_bound(begin, end, lo, by_bearing); it != end && it->bearing_rad <= hi;
         ++it) {
      if ((++visited & 255u) == 0 && deadline != nullptr && deadline->expired()) return false;
      Eigen::Matrix2d lambda_e;
      if (!view_.predict(it->position, camera_, axis, margin_px_, &lambda_e)) continue;
      const Eigen::Matrix2d lambda_l = it->covariance + lambda_e;
      const double det = lambda_l(0, 0) * lambda_l(1, 1) - lambda_l(0, 1) * lambda_l(1, 0);
      if (!(det > 0.0)) continue;
      information(0, 0) += lambda_l(1, 1) / det;
      information(1, 1) += lambda_l(0, 0) / det;
      information(0, 1) -= lambda_l(0, 1) / det;
      information(1, 0) -= lambda_l(1, 0) / det;
      ++seen;
    }
    return true;
  };
  // The window [pan - half, pan + half] of body-frame bearings, split where it wraps.
  const double lo = pan_rad - half, hi = pan_rad + half;
  bool complete = visit(std::max(lo, -kPi), std::min(hi, kPi));
  if (complete && lo < -kPi) complete = visit(lo + 2.0 * kPi, kPi);
  if (complete && hi > kPi) complete = visit(-kPi, hi - 2.0 * kPi);
  if (!complete) return false;
  const double det = information.determinant();
  out.points_in_view = seen;
  out.log_det_u = det > 0.0 ? -std::log(det) : kInf;  // |U| = 1 / |U^-1|
  return true;
}

GazeEvaluation GazeSelector::evaluate(const estimation::PoseEstimate& viewpoint, double pan_rad) {
  GazeEvaluation out;
  if (!std::isfinite(pan_rad) || !prepare(viewpoint)) return out;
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
  const Eigen::Vector2d rel = position - camera_;
  if (rel.norm() > view_.stereo().max_range_m || !areas_.observable(nearest, camera_)) {
    return false;
  }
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
  const auto [lo, hi] = reachable(current, finite_request ? request.time_to_viewpoint_s : 0.0);
  choice.reachable_min_rad = lo;
  choice.reachable_max_rad = hi;
  choice.pan_rad = std::clamp(current, lo, hi);
  if (!finite_request || !prepare(request.viewpoint)) {
    choice.rule = GazeRule::kRejected;
    return choice;
  }
  choice.points_considered = static_cast<int>(candidate_count_);
  choice.points_truncated = truncated_;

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

  switch (params_.policy) {
    case GazePolicy::kForward:
      return finish_at(std::clamp(0.0, lo, hi), GazeRule::kForward);
    case GazePolicy::kSweep: {
      // The teach sweep's triangle: 0 -> +A -> 0 -> -A -> 0 over one period.
      double phase = std::fmod(request.time_s / params_.sweep_period_s, 1.0);
      if (phase < 0.0) phase += 1.0;
      const double p = 4.0 * phase;
      const double tri = p < 1.0 ? p : (p < 3.0 ? 2.0 - p : p - 4.0);
      return finish_at(std::clamp(params_.sweep_amplitude_rad * tri, lo, hi), GazeRule::kSweep);
    }
    case GazePolicy::kPlanned:
      break;
  }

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
  auto try_pan = [&](double pan) {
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
