// Plane geometry of the simulated world: poses on the floor, segments (the footprints
// of vertical surfaces), rectangles (robot footprints, boxes) and the distance and
// intersection tests that world validation, collisions and ground truth are built on.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>

namespace scooter::sim {

// A pose on the floor: position and heading (rad, counter-clockwise from world x).
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double theta = 0.0;
};

// Wraps an angle to (-pi, pi].
double wrap_angle(double a);

// Distance from point p to the closed segment a-b.
double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b);

// True when the closed segments p0-p1 and q0-q1 share at least one point.
bool segments_intersect(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                        const Eigen::Vector2d& q0, const Eigen::Vector2d& q1);

// Distance between two closed segments (0 when they intersect).
double segment_segment_distance(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                                const Eigen::Vector2d& q0, const Eigen::Vector2d& q1);

// An oriented rectangle given by its four corners, counter-clockwise.
struct Rectangle {
  std::array<Eigen::Vector2d, 4> corners;

  // Centre c, extents along the rectangle's own x and y axes, rotation yaw (rad).
  static Rectangle from_center(const Eigen::Vector2d& c, const Eigen::Vector2d& size, double yaw);
  bool contains(const Eigen::Vector2d& p) const;
  // Distance from the rectangle (as a filled area) to the segment a-b; 0 when they touch
  // or the segment lies inside.
  double distance_to_segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;
};

}  // namespace scooter::sim
