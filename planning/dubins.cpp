// Dubins paths in closed form. In the frame where the goal lies on the x axis at normalised
// distance d = D / radius, with alpha and beta the start and goal headings relative to the
// line between them, each word gives its three normalised lengths (t, p, q) directly
// (Shkel and Lumelsky 2001, "Classification of the Dubins set", section 3).
#include "planning/dubins.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace scooter::planning {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Angle into [0, 2 pi).
double mod2pi(double a) {
  double r = std::fmod(a, kTwoPi);
  if (r < 0.0) r += kTwoPi;
  // fmod can return 2 pi - tiny for -tiny; fold it to 0 so a straight piece stays straight.
  if (r >= kTwoPi - 1e-12) r = 0.0;
  return r;
}

// Turn direction of each piece: +1 left, -1 right, 0 straight.
constexpr int kPieces[6][3] = {
    {1, 0, 1}, {-1, 0, -1}, {1, 0, -1}, {-1, 0, 1}, {-1, 1, -1}, {1, -1, 1},
};

// Normalised (t, p, q) of one word, false when it has no solution.
bool solve(DubinsWord word, double alpha, double beta, double d, double out[3]) {
  const double sa = std::sin(alpha), sb = std::sin(beta);
  const double ca = std::cos(alpha), cb = std::cos(beta);
  const double cab = std::cos(alpha - beta);
  switch (word) {
    case DubinsWord::kLSL: {
      const double p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb);
      if (p2 < 0.0) return false;
      const double th = std::atan2(cb - ca, d + sa - sb);
      out[0] = mod2pi(-alpha + th);
      out[1] = std::sqrt(p2);
      out[2] = mod2pi(beta - th);
      return true;
    }
    case DubinsWord::kRSR: {
      const double p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa);
      if (p2 < 0.0) return false;
      const double th = std::atan2(ca - cb, d - sa + sb);
      out[0] = mod2pi(alpha - th);
      out[1] = std::sqrt(p2);
      out[2] = mod2pi(-beta + th);
      return true;
    }
    case DubinsWord::kLSR: {
      const double p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb);
      if (p2 < 0.0) return false;
      const double p = std::sqrt(p2);
      const double th = std::atan2(-ca - cb, d + sa + sb) - std::atan2(-2.0, p);
      out[0] = mod2pi(-alpha + th);
      out[1] = p;
      out[2] = mod2pi(-beta + th);
      return true;
    }
    case DubinsWord::kRSL: {
      const double p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb);
      if (p2 < 0.0) return false;
      const double p = std::sqrt(p2);
      const double th = std::atan2(ca + cb, d - sa - sb) - std::atan2(2.0, p);
      out[0] = mod2pi(alpha - th);
      out[1] = p;
      out[2] = mod2pi(beta - th);
      return true;
    }
    case DubinsWord::kRLR: {
      const double c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0;
      if (std::abs(c) > 1.0) return false;
      const double p = mod2pi(kTwoPi - std::acos(c));
      const double t = mod2pi(alpha - std::atan2(ca - cb, d - sa + sb) + p / 2.0);
      out[0] = t;
      out[1] = p;
      out[2] = mod2pi(alpha - beta - t + p);
      return true;
    }
    case DubinsWord::kLRL: {
      const double c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0;
      if (std::abs(c) > 1.0) return false;
      const double p = mod2pi(kTwoPi - std::acos(c));
      const double t = mod2pi(-alpha - std::atan2(ca - cb, d + sa - sb) + p / 2.0);
      out[0] = t;
      out[1] = p;
      out[2] = mod2pi(beta - alpha - t + p);
      return true;
    }
  }
  return false;
}

// The pose after `u` metres of a piece with turn direction `dir` from `p`.
Pose2 advance(const Pose2& p, int dir, double u, double radius) {
  if (dir == 0) {
    return {p.x + u * std::cos(p.heading), p.y + u * std::sin(p.heading), p.heading};
  }
  const double sigma = dir;
  const double h1 = p.heading + sigma * u / radius;
  // Centre to the side of the turn; the point is at the same radius, rotated.
  const double cx = p.x - sigma * radius * std::sin(p.heading);
  const double cy = p.y + sigma * radius * std::cos(p.heading);
  return {cx + sigma * radius * std::sin(h1), cy - sigma * radius * std::cos(h1), h1};
}

}  // namespace

const char* dubins_word_name(DubinsWord word) {
  static constexpr const char* kNames[] = {"LSL", "RSR", "LSR", "RSL", "RLR", "LRL"};
  return kNames[static_cast<int>(word)];
}

DubinsPath dubins_word(const Pose2& start, const Pose2& goal, double radius, DubinsWord word) {
  DubinsPath path;
  path.start = start;
  path.radius = radius;
  path.word = word;
  if (!(radius > 0.0)) return path;
  const double dx = goal.x - start.x, dy = goal.y - start.y;
  const double d = std::hypot(dx, dy) / radius;
  const double phi = (d > 0.0) ? std::atan2(dy, dx) : 0.0;
  const double alpha = mod2pi(start.heading - phi);
  const double beta = mod2pi(goal.heading - phi);
  double n[3];
  if (!solve(word, alpha, beta, d, n)) return path;
  for (int i = 0; i < 3; ++i) path.lengths[i] = n[i] * radius;
  path.valid = true;
  return path;
}

DubinsPath dubins_shortest(const Pose2& start, const Pose2& goal, double radius) {
  DubinsPath best;
  best.start = start;
  best.radius = radius;
  double best_length = std::numeric_limits<double>::infinity();
  for (int w = 0; w < 6; ++w) {
    const DubinsPath p = dubins_word(start, goal, radius, static_cast<DubinsWord>(w));
    if (p.valid && p.length() < best_length) {
      best_length = p.length();
      best = p;
    }
  }
  return best;
}

Pose2 DubinsPath::pose_at(double u) const {
  Pose2 p = start;
  const int* dirs = kPieces[static_cast<int>(word)];
  for (int i = 0; i < 3; ++i) {
    const double step = std::min(std::max(u, 0.0), lengths[i]);
    p = advance(p, dirs[i], step, radius);
    u -= lengths[i];
    if (u <= 0.0) break;
  }
  return p;
}

void DubinsPath::append_to(Path& path) const {
  Pose2 p = start;
  const int* dirs = kPieces[static_cast<int>(word)];
  for (int i = 0; i < 3; ++i) {
    if (lengths[i] > 1e-9) {
      if (dirs[i] == 0) {
        path.append(Segment::line(p.position(), p.heading, lengths[i]));
      } else {
        path.append(Segment::arc_from(p, radius, dirs[i] * lengths[i] / radius));
      }
    }
    p = advance(p, dirs[i], lengths[i], radius);
  }
}

}  // namespace scooter::planning
