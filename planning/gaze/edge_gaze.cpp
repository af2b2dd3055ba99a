// The attentive boundary edge and the pan that keeps it in view (see edge_gaze.hpp).
#include "planning/gaze/edge_gaze.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace scooter::planning {
namespace {

void require(bool ok, const char* field, double value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "edge gaze parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

double wrap(double a) {
  return std::remainder(a, 2.0 * std::numbers::pi);
}

}  // namespace

AttentiveEdge attentive_edge(std::span<const estimation::ReferencePlane> planes, int plane,
                             int edge) {
  AttentiveEdge out;
  if (plane < 0 || static_cast<size_t>(plane) >= planes.size() || (edge != 0 && edge != 1))
    return out;
  const estimation::ReferencePlane& p = planes[static_cast<size_t>(plane)];
  const estimation::BoundaryEdge& e = edge == 0 ? p.m1 : p.m2;
  const estimation::BoundaryEdge& o = edge == 0 ? p.m2 : p.m1;
  if (!e.position.allFinite() || !e.covariance.allFinite() || !o.position.allFinite()) return out;
  out.valid = true;
  out.plane = plane;
  out.edge = edge;
  out.position = e.position;
  out.covariance = e.covariance;
  out.other = o.position;
  return out;
}

void EdgeGazeParams::validate() const {
  constexpr double kPi = std::numbers::pi;
  require(std::isfinite(pan_min_rad) && pan_min_rad >= -kPi, "pan_min_rad", pan_min_rad,
          "a finite angle in [-pi, pan_max_rad) rad");
  require(std::isfinite(pan_max_rad) && pan_max_rad <= kPi && pan_max_rad > pan_min_rad,
          "pan_max_rad", pan_max_rad, "a finite angle in (pan_min_rad, pi] rad");
  require(std::isfinite(max_rate_rad_s) && max_rate_rad_s > 0.0, "max_rate_rad_s", max_rate_rad_s,
          "a finite rate > 0 rad/s");
  require(std::isfinite(margin_px) && margin_px >= 0.0 && margin_px <= 1000.0, "margin_px",
          margin_px, "0..1000 px");
  require(std::isfinite(margin_sigma) && margin_sigma >= 0.0 && margin_sigma <= 10.0,
          "margin_sigma", margin_sigma, "0..10");
}

EdgeGaze edge_gaze(const EdgeGazeRequest& request, const estimation::StereoParams& stereo,
                   const EdgeGazeParams& params) {
  EdgeGaze out;
  const double current = std::isfinite(request.current_pan_rad) ? request.current_pan_rad : 0.0;
  out.pan_rad = std::clamp(current, params.pan_min_rad, params.pan_max_rad);
  out.view_pan_rad = out.pan_rad;
  out.window_lo_rad = 1.0;
  out.window_hi_rad = -1.0;
  const Eigen::Vector3d& x = request.pose.mean;
  if (!x.allFinite() || !request.pose.covariance.allFinite() || !request.edge.allFinite() ||
      !request.edge_covariance.allFinite() || !request.aim.allFinite() ||
      !std::isfinite(request.time_s) || request.time_s < 0.0) {
    return out;
  }
  // The stereo centre sits on the pan axis (DESIGN.md section 7): body-frame vectors from it.
  const double ct = std::cos(x(2)), st = std::sin(x(2));
  Eigen::Matrix2d r;
  r << ct, -st, st, ct;
  const Eigen::Vector2d centre = x.head<2>() + r * stereo.head_offset_m;
  const Eigen::Vector2d d = request.edge - centre;  // world
  const double r2 = d.squaredNorm();
  if (!(r2 > 1e-6)) return out;
  out.distance_m = std::sqrt(r2);
  out.bearing_rad = wrap(std::atan2(d.y(), d.x()) - x(2));
  // Bearing variance: d bearing / d edge = g, / d centre = -g, / d theta = -1 (and the pan
  // axis swinging with theta).
  const Eigen::Vector2d g(-d.y() / r2, d.x() / r2);
  Eigen::Matrix2d dr;  // d R(theta) / d theta
  dr << -st, -ct, ct, -st;
  Eigen::RowVector3d j_pose;
  j_pose << -g.x(), -g.y(), -1.0 - g.dot(dr * stereo.head_offset_m);
  const double var =
      j_pose * request.pose.covariance * j_pose.transpose() + g.dot(request.edge_covariance * g);
  out.sigma_rad = std::sqrt(std::max(var, 0.0));

  // Each camera sees the edge at angle alpha (left of its axis); its column relative to the
  // principal point is -f tan(alpha). Inside [margin, width - 1 - margin]:
  // alpha in [-atan((w - 1 - cx - m) / f), atan((cx - m) / f)], for the stereo centre less the
  // cameras' offset of half a baseline (at most asin(B/2 / distance) of angle).
  const estimation::CameraModel& cam = stereo.camera;
  const double m = params.margin_px;
  const double hi_px = cam.cx_px - m, lo_px = cam.width - 1.0 - cam.cx_px - m;
  if (!(hi_px > 0.0 && lo_px > 0.0)) return out;
  const double offset = std::asin(std::min(1.0, 0.5 * cam.baseline_m / out.distance_m));
  const double spread = offset + params.margin_sigma * out.sigma_rad;
  const double alpha_hi = std::atan(hi_px / cam.focal_px) - spread;
  const double alpha_lo = -std::atan(lo_px / cam.focal_px) + spread;
  // alpha = bearing - pan: the pans that keep it in view, within the head's range.
  out.window_lo_rad = std::max(out.bearing_rad - alpha_hi, params.pan_min_rad);
  out.window_hi_rad = std::min(out.bearing_rad - alpha_lo, params.pan_max_rad);
  if (!(out.window_lo_rad <= out.window_hi_rad)) return out;
  out.in_view = true;
  const Eigen::Vector2d a = request.aim - centre;
  const double aim_pan =
      a.squaredNorm() > 1e-6 ? wrap(std::atan2(a.y(), a.x()) - x(2)) : out.bearing_rad;
  out.view_pan_rad = std::clamp(aim_pan, out.window_lo_rad, out.window_hi_rad);
  const double reach = params.max_rate_rad_s * request.time_s;
  out.pan_rad = std::clamp(out.view_pan_rad, current - reach, current + reach);
  out.pan_rad = std::clamp(out.pan_rad, params.pan_min_rad, params.pan_max_rad);
  // Reachable: the step lands inside the window (it may stop short of view_pan_rad).
  out.reachable =
      out.pan_rad >= out.window_lo_rad - 1e-12 && out.pan_rad <= out.window_hi_rad + 1e-12;
  return out;
}

}  // namespace scooter::planning
