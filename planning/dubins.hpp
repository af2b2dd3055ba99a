// Dubins paths: the shortest forward paths of bounded curvature between two poses, made of
// at most three pieces, each an arc of the minimum radius or a straight line (Dubins 1957;
// the six words LSL RSR LSR RSL RLR LRL, in the closed form of Shkel and Lumelsky 2001).
#pragma once

#include <array>
#include <cstdint>

#include "planning/path.hpp"

namespace scooter::planning {

enum class DubinsWord : uint8_t { kLSL, kRSR, kLSR, kRSL, kRLR, kLRL };
const char* dubins_word_name(DubinsWord word);

struct DubinsPath {
  Pose2 start;
  double radius = 1.0;  // m
  DubinsWord word = DubinsWord::kLSL;
  std::array<double, 3> lengths{0, 0, 0};  // metres of each piece
  bool valid = false;

  double length() const { return lengths[0] + lengths[1] + lengths[2]; }
  // The pose after travelling u metres (clamped to the path).
  Pose2 pose_at(double u) const;
  // The pieces as segments (zero-length pieces are dropped).
  void append_to(Path& path) const;
};

// The shortest of the six words from start to goal with turning radius `radius` (> 0).
DubinsPath dubins_shortest(const Pose2& start, const Pose2& goal, double radius);
// One word; invalid when that word has no solution for these poses.
DubinsPath dubins_word(const Pose2& start, const Pose2& goal, double radius, DubinsWord word);

}  // namespace scooter::planning
