// Ground truth of a world phase: the true surfaces and the queries measured against
// them — clearance of a point or a robot footprint, collisions, and the distance from
// a map point to the nearest true surface (map error).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sim/geometry.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

struct NearestSurface {
  int index = -1;  // into surfaces(), -1 when the world has none
  double distance = 0.0;
};

class GroundTruth {
 public:
  GroundTruth(const World& world, Phase phase);

  const std::vector<Surface>& surfaces() const { return surfaces_; }
  const std::vector<Rectangle>& boxes() const { return boxes_; }

  // Nearest surface to a floor point (2-D distance to its segment).
  NearestSurface nearest_surface(const Eigen::Vector2d& p) const;
  // Distance from a floor point to the nearest obstacle: 0 inside a box.
  double clearance(const Eigen::Vector2d& p) const;
  // Distance from a footprint to the nearest obstacle: 0 on contact (overlap or touching).
  double clearance(const Rectangle& footprint) const;
  bool collides(const Rectangle& footprint) const { return clearance(footprint) <= 0.0; }
  // Index of the box whose (filled) rectangle contains p, or -1.
  int box_containing(const Eigen::Vector2d& p) const;
  // Distance from a 3-D point to the nearest true surface (each a finite vertical
  // rectangle), for the map error of DESIGN.md section 9.
  double distance_to_surface(const Eigen::Vector3d& p) const;
  // The same in the floor plane (map points without height).
  double distance_to_surface(const Eigen::Vector2d& p) const;

 private:
  std::vector<Surface> surfaces_;
  std::vector<Rectangle> boxes_;
};

}  // namespace scooter::sim
