// Ground-truth queries against the true surfaces of a world phase (see ground_truth.hpp).
#include "sim/ground_truth.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace scooter::sim {

GroundTruth::GroundTruth(const World& world, Phase phase) : surfaces_(world.surfaces(phase)) {
  boxes_.reserve(world.boxes.size());
  for (size_t i = 0; i < world.boxes.size(); ++i) boxes_.push_back(world.box_rectangle(i, phase));
}

NearestSurface GroundTruth::nearest_surface(const Eigen::Vector2d& p) const {
  NearestSurface best{-1, std::numeric_limits<double>::infinity()};
  for (size_t i = 0; i < surfaces_.size(); ++i) {
    const double d = point_segment_distance(p, surfaces_[i].a, surfaces_[i].b);
    if (d < best.distance) best = NearestSurface{static_cast<int>(i), d};
  }
  return best;
}

double GroundTruth::clearance(const Eigen::Vector2d& p) const {
  if (box_containing(p) >= 0) return 0.0;
  return nearest_surface(p).distance;
}

double GroundTruth::clearance(const Rectangle& footprint) const {
  double d = std::numeric_limits<double>::infinity();
  for (const Surface& s : surfaces_) d = std::min(d, footprint.distance_to_segment(s.a, s.b));
  // A footprint wholly inside a box touches no face but still collides.
  for (const Rectangle& box : boxes_) {
    if (box.contains(footprint.corners[0])) return 0.0;
  }
  return d;
}

int GroundTruth::box_containing(const Eigen::Vector2d& p) const {
  for (size_t i = 0; i < boxes_.size(); ++i) {
    if (boxes_[i].contains(p)) return static_cast<int>(i);
  }
  return -1;
}

double GroundTruth::distance_to_surface(const Eigen::Vector3d& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const Surface& s : surfaces_) {
    const double horizontal = point_segment_distance(p.head<2>(), s.a, s.b);
    const double above = std::max({0.0, p.z() - s.height_m, -p.z()});
    best = std::min(best, std::hypot(horizontal, above));
  }
  return best;
}

double GroundTruth::distance_to_surface(const Eigen::Vector2d& p) const {
  return nearest_surface(p).distance;
}

}  // namespace scooter::sim
