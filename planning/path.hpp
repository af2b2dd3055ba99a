// A planned path of the front wheel's contact point: straight lines and circular arcs
// (Kidono, Miura, Shirai 2002, section 3.1), not a polyline. Poses at arc length and the
// projection of a point onto the path are exact against the segments; the projection
// searches a window around a hint so the follower's per-cycle call is cheap and
// allocation-free.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace scooter::planning {

// A pose on the floor: position and heading (rad, CCW). For the robot it is the front
// wheel's contact point; on a path the heading is the path tangent.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double heading = 0.0;
  Eigen::Vector2d position() const { return {x, y}; }
};

// One segment: a Line (curvature 0) or an Arc of a circle (centre, radius, start heading,
// signed sweep: + = counter-clockwise, a left turn).
struct Segment {
  enum class Kind : unsigned char { kLine, kArc };

  Kind kind = Kind::kLine;
  Eigen::Vector2d start = Eigen::Vector2d::Zero();
  double start_heading = 0.0;  // path tangent at the start, rad
  double length = 0.0;         // m, >= 0
  // Arcs only.
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius = 0.0;  // m, > 0
  double sweep = 0.0;   // rad, signed

  static Segment line(const Eigen::Vector2d& start, double heading, double length);
  static Segment arc(const Eigen::Vector2d& center, double radius, double start_heading,
                     double sweep);
  // The arc leaving `start` with tangent `heading` and signed curvature 1/radius * sign.
  static Segment arc_from(const Pose2& start, double radius, double sweep);

  double curvature() const;       // signed, 1/m (+ = left)
  Pose2 pose_at(double u) const;  // u = arc length from the segment start, clamped
  Pose2 end_pose() const { return pose_at(length); }
};

// The closest point of a path to a query point.
struct Projection {
  double s = 0.0;            // arc length from the path start, m
  double cross_track = 0.0;  // signed distance, + = the point lies left of the path
  double heading = 0.0;      // path tangent at s
  double curvature = 0.0;    // signed curvature at s
  double distance = 0.0;     // |cross_track|, or more past an end of the path
  std::size_t segment = 0;   // index of the segment s lies on
  bool valid = false;        // false for an empty path
};

class Path {
 public:
  Path() = default;

  // Makes room for n segments so that append() and copy-assignment of a path with at most
  // n segments do not allocate.
  void reserve(std::size_t n) {
    segments_.reserve(n);
    starts_.reserve(n);
  }
  std::size_t capacity() const { return segments_.capacity(); }
  void clear() {
    segments_.clear();
    starts_.clear();
    length_ = 0.0;
  }
  // Appends a segment (zero-length segments are dropped).
  void append(const Segment& segment);

  bool empty() const { return segments_.empty(); }
  std::size_t size() const { return segments_.size(); }
  const Segment& segment(std::size_t i) const { return segments_[i]; }
  const std::vector<Segment>& segments() const { return segments_; }
  double segment_start_s(std::size_t i) const { return starts_[i]; }
  double length() const { return length_; }

  // The segment containing s (clamped to the path), by binary search.
  std::size_t segment_at(double s) const;
  // Pose (tangent heading) at arc length s, clamped to [0, length].
  Pose2 pose_at(double s) const;
  double curvature_at(double s) const;
  Pose2 start_pose() const { return pose_at(0.0); }
  Pose2 end_pose() const { return pose_at(length_); }

  // Exact projection of p onto the segments that overlap [hint_s - behind_m,
  // hint_s + ahead_m]; the nearest wins. Allocation-free.
  Projection project(const Eigen::Vector2d& p, double hint_s, double behind_m,
                     double ahead_m) const;
  // Exact projection onto the whole path.
  Projection project(const Eigen::Vector2d& p) const;

 private:
  std::vector<Segment> segments_;
  std::vector<double> starts_;  // arc length at each segment start
  double length_ = 0.0;
};

// Exact projection onto one segment (s relative to the segment start).
Projection project_onto(const Segment& segment, const Eigen::Vector2d& p);

}  // namespace scooter::planning
