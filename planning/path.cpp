// Lines and arcs: poses along them and exact point projection (for the cross-track error
// of the follower and the progress along the path).
#include "planning/path.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "estimation/pose.hpp"

namespace scooter::planning {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

Eigen::Vector2d unit(double heading) {
  return {std::cos(heading), std::sin(heading)};
}

// The projection onto a given point of the segment at u, with the signed offset measured
// against the tangent there (exact in the interior, where p - q is along the normal).
Projection at(const Segment& seg, double u, const Eigen::Vector2d& p) {
  const Pose2 q = seg.pose_at(u);
  const Eigen::Vector2d d = p - q.position();
  Projection r;
  r.s = u;
  r.heading = q.heading;
  r.curvature = seg.curvature();
  r.cross_track = cross(unit(q.heading), d);
  r.distance = d.norm();
  r.valid = true;
  return r;
}

}  // namespace

Segment Segment::line(const Eigen::Vector2d& start, double heading, double length) {
  Segment s;
  s.kind = Kind::kLine;
  s.start = start;
  s.start_heading = estimation::wrap_angle(heading);
  s.length = std::max(0.0, length);
  return s;
}

Segment Segment::arc(const Eigen::Vector2d& center, double radius, double start_heading,
                     double sweep) {
  Segment s;
  s.kind = Kind::kArc;
  s.center = center;
  s.radius = radius;
  s.start_heading = estimation::wrap_angle(start_heading);
  s.sweep = sweep;
  s.length = radius * std::abs(sweep);
  const double sigma = sweep >= 0.0 ? 1.0 : -1.0;
  s.start =
      center + sigma * radius * Eigen::Vector2d(std::sin(start_heading), -std::cos(start_heading));
  return s;
}

Segment Segment::arc_from(const Pose2& start, double radius, double sweep) {
  const double sigma = sweep >= 0.0 ? 1.0 : -1.0;
  const Eigen::Vector2d center =
      start.position() +
      sigma * radius * Eigen::Vector2d(-std::sin(start.heading), std::cos(start.heading));
  Segment s = arc(center, radius, start.heading, sweep);
  s.start = start.position();  // exactly, not through the centre
  return s;
}

double Segment::curvature() const {
  if (kind == Kind::kLine || radius <= 0.0) return 0.0;
  return (sweep >= 0.0 ? 1.0 : -1.0) / radius;
}

Pose2 Segment::pose_at(double u) const {
  u = std::clamp(u, 0.0, length);
  if (kind == Kind::kLine) {
    return {start.x() + u * std::cos(start_heading), start.y() + u * std::sin(start_heading),
            start_heading};
  }
  const double sigma = sweep >= 0.0 ? 1.0 : -1.0;
  const double h = start_heading + sigma * u / radius;
  return {center.x() + sigma * radius * std::sin(h), center.y() - sigma * radius * std::cos(h),
          estimation::wrap_angle(h)};
}

Projection project_onto(const Segment& seg, const Eigen::Vector2d& p) {
  if (seg.kind == Segment::Kind::kLine) {
    const double u = (p - seg.start).dot(unit(seg.start_heading));
    return at(seg, std::clamp(u, 0.0, seg.length), p);
  }
  // Arc: the angle of p about the centre, measured from the start in the sweep direction.
  const double sigma = seg.sweep >= 0.0 ? 1.0 : -1.0;
  const Eigen::Vector2d r0 = seg.start - seg.center;
  const Eigen::Vector2d rp = p - seg.center;
  if (rp.squaredNorm() < 1e-24) return at(seg, 0.0, p);  // the centre: every point is nearest
  double delta = sigma * std::atan2(cross(r0, rp), r0.dot(rp));
  if (delta < 0.0) delta += kTwoPi;
  const double sweep = std::abs(seg.sweep);
  if (delta <= sweep) return at(seg, delta * seg.radius, p);
  // Outside the swept angle: the nearer end (by angle, which is by distance on a circle).
  return (delta - sweep < kTwoPi - delta) ? at(seg, seg.length, p) : at(seg, 0.0, p);
}

void Path::append(const Segment& segment) {
  if (!(segment.length > 1e-12)) return;
  starts_.push_back(length_);
  segments_.push_back(segment);
  length_ += segment.length;
}

std::size_t Path::segment_at(double s) const {
  if (segments_.empty()) return 0;
  // The last start <= s.
  const auto it = std::upper_bound(starts_.begin(), starts_.end(), s);
  if (it == starts_.begin()) return 0;
  return static_cast<std::size_t>(it - starts_.begin()) - 1;
}

Pose2 Path::pose_at(double s) const {
  if (segments_.empty()) return {};
  s = std::clamp(s, 0.0, length_);
  const std::size_t i = segment_at(s);
  return segments_[i].pose_at(s - starts_[i]);
}

double Path::curvature_at(double s) const {
  if (segments_.empty()) return 0.0;
  return segments_[segment_at(std::clamp(s, 0.0, length_))].curvature();
}

Projection Path::project(const Eigen::Vector2d& p, double hint_s, double behind_m,
                         double ahead_m) const {
  Projection best;
  if (segments_.empty()) return best;
  const double lo = hint_s - std::max(0.0, behind_m);
  const double hi = hint_s + std::max(0.0, ahead_m);
  best.distance = std::numeric_limits<double>::infinity();
  for (std::size_t i = segment_at(lo); i < segments_.size() && starts_[i] <= hi; ++i) {
    Projection r = project_onto(segments_[i], p);
    // Ties (a junction, or the same distance on two passes) go to the earlier segment:
    // only a strictly nearer one replaces it.
    if (r.distance < best.distance - 1e-12) {
      r.s += starts_[i];
      r.segment = i;
      best = r;
    }
  }
  return best;
}

Projection Path::project(const Eigen::Vector2d& p) const {
  return project(p, 0.0, 0.0, length_);
}

}  // namespace scooter::planning
