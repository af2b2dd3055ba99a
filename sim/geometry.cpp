// Plane geometry of the simulated world (see geometry.hpp).
#include "sim/geometry.hpp"

#include <algorithm>
#include <limits>
#include <numbers>

namespace scooter::sim {
namespace {

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Sign of the turn a -> b -> c, with a tolerance relative to the lengths involved.
int orientation(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const double v = cross(b - a, c - a);
  const double eps = 1e-12 * std::max(1.0, (b - a).squaredNorm() + (c - a).squaredNorm());
  if (v > eps) return 1;
  if (v < -eps) return -1;
  return 0;
}

bool on_segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
  return p.x() <= std::max(a.x(), b.x()) + 1e-12 && p.x() >= std::min(a.x(), b.x()) - 1e-12 &&
         p.y() <= std::max(a.y(), b.y()) + 1e-12 && p.y() >= std::min(a.y(), b.y()) - 1e-12;
}

}  // namespace

double wrap_angle(double a) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  a = std::fmod(a + std::numbers::pi, kTwoPi);
  if (a <= 0.0) a += kTwoPi;
  return a - std::numbers::pi;
}

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (len2 <= 0.0) return (p - a).norm();
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

bool segments_intersect(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                        const Eigen::Vector2d& q0, const Eigen::Vector2d& q1) {
  const int o1 = orientation(p0, p1, q0);
  const int o2 = orientation(p0, p1, q1);
  const int o3 = orientation(q0, q1, p0);
  const int o4 = orientation(q0, q1, p1);
  if (o1 != o2 && o3 != o4) return true;
  if (o1 == 0 && on_segment(p0, p1, q0)) return true;
  if (o2 == 0 && on_segment(p0, p1, q1)) return true;
  if (o3 == 0 && on_segment(q0, q1, p0)) return true;
  if (o4 == 0 && on_segment(q0, q1, p1)) return true;
  return false;
}

double segment_segment_distance(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                                const Eigen::Vector2d& q0, const Eigen::Vector2d& q1) {
  if (segments_intersect(p0, p1, q0, q1)) return 0.0;
  return std::min({point_segment_distance(p0, q0, q1), point_segment_distance(p1, q0, q1),
                   point_segment_distance(q0, p0, p1), point_segment_distance(q1, p0, p1)});
}

Rectangle Rectangle::from_center(const Eigen::Vector2d& c, const Eigen::Vector2d& size,
                                 double yaw) {
  const Eigen::Vector2d ex(std::cos(yaw), std::sin(yaw));
  const Eigen::Vector2d ey(-ex.y(), ex.x());
  const Eigen::Vector2d hx = 0.5 * size.x() * ex;
  const Eigen::Vector2d hy = 0.5 * size.y() * ey;
  return Rectangle{{c - hx - hy, c + hx - hy, c + hx + hy, c - hx + hy}};
}

bool Rectangle::contains(const Eigen::Vector2d& p) const {
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = corners[static_cast<size_t>(i)];
    const Eigen::Vector2d& b = corners[static_cast<size_t>((i + 1) % 4)];
    if (cross(b - a, p - a) < 0.0) return false;
  }
  return true;
}

double Rectangle::distance_to_segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  if (contains(a) || contains(b)) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i) {
    d = std::min(d, segment_segment_distance(corners[static_cast<size_t>(i)],
                                             corners[static_cast<size_t>((i + 1) % 4)], a, b));
  }
  return d;
}

}  // namespace scooter::sim
