// The exploration policies and the safety bumper (see exploration.hpp).
#include "planning/exploration.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "estimation/pose.hpp"

namespace scooter::planning {
namespace {

constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kSampleSpacingM = 0.05;  // of the swept line or arc in the safety check
constexpr int kMaxSamples = 256;          // (farther apart on a longer sweep)

Eigen::Vector2d rotate(double a, const Eigen::Vector2d& v) {
  return {std::cos(a) * v.x() - std::sin(a) * v.y(), std::sin(a) * v.x() + std::cos(a) * v.y()};
}

double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                        const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

void require(bool ok, const char* field, double value, const char* expected) {
  if (!ok) {
    throw std::invalid_argument(std::string("exploration: ") + field + " = " +
                                std::to_string(value) + ": expected " + expected);
  }
}

}  // namespace

const char* to_string(ExplorationPolicy policy) {
  switch (policy) {
    case ExplorationPolicy::kSeedSpreader:
      return "seedspreader";
    case ExplorationPolicy::kConcentric:
      return "concentric";
    case ExplorationPolicy::kFigureEight:
      return "figureeight";
    case ExplorationPolicy::kRandom:
      return "random";
    case ExplorationPolicy::kTriangle:
      return "triangle";
    case ExplorationPolicy::kStar:
      return "star";
  }
  return "?";
}

const char* paper_name(ExplorationPolicy policy) {
  switch (policy) {
    case ExplorationPolicy::kSeedSpreader:
      return "SeedSpreader";
    case ExplorationPolicy::kConcentric:
      return "Concentric";
    case ExplorationPolicy::kFigureEight:
      return "FigureEight";
    case ExplorationPolicy::kRandom:
      return "Random";
    case ExplorationPolicy::kTriangle:
      return "Triangle";
    case ExplorationPolicy::kStar:
      return "Star";
  }
  return "?";
}

std::optional<ExplorationPolicy> parse_exploration_policy(std::string_view name) {
  for (ExplorationPolicy p : kExplorationPolicies) {
    if (name == to_string(p)) return p;
  }
  return std::nullopt;
}

std::string exploration_policy_choices() {
  std::string out;
  for (ExplorationPolicy p : kExplorationPolicies) {
    if (!out.empty()) out += ", ";
    out += to_string(p);
  }
  return out;
}

void ExplorationParams::validate() const {
  require(std::isfinite(step_m) && step_m > 0.0, "step_m", step_m, "a positive length");
  require(std::isfinite(seed_width_m) && seed_width_m >= step_m, "seed_width_m", seed_width_m,
          "at least step_m");
  require(min_ring_points >= 3, "min_ring_points", min_ring_points, "at least 3");
  require(std::isfinite(random_step_min_m) && random_step_min_m > 0.0, "random_step_min_m",
          random_step_min_m, "a positive length");
  require(std::isfinite(random_step_max_m) && random_step_max_m >= random_step_min_m,
          "random_step_max_m", random_step_max_m, "at least random_step_min_m");
  require(std::isfinite(heading_tolerance_rad) && heading_tolerance_rad >= 0.0 &&
              heading_tolerance_rad < M_PI / 2.0,
          "heading_tolerance_rad", heading_tolerance_rad, "in [0, pi/2)");
  require(std::isfinite(max_heading_offset_rad) && max_heading_offset_rad > 0.0 &&
              max_heading_offset_rad <= M_PI,
          "max_heading_offset_rad", max_heading_offset_rad, "in (0, pi]");
  require(std::isfinite(map_heading_rad), "map_heading_rad", map_heading_rad, "a finite angle");
  require(std::isfinite(wheelbase_m) && wheelbase_m > 0.0, "wheelbase_m", wheelbase_m,
          "a positive length");
}

Eigen::Vector2d pivot_of(const Eigen::Vector3d& pose, double wheelbase_m) {
  return pose.head<2>() - wheelbase_m * Eigen::Vector2d(std::cos(pose.z()), std::sin(pose.z()));
}

Eigen::Vector3d apply_action(const ExplorationAction& action, const Eigen::Vector3d& pose,
                             double wheelbase_m) {
  if (action.kind == ExplorationAction::Kind::kTranslate) {
    return {pose.x() + action.translate_m * std::cos(pose.z()),
            pose.y() + action.translate_m * std::sin(pose.z()), pose.z()};
  }
  const Eigen::Vector2d pivot = pivot_of(pose, wheelbase_m);
  const double heading = estimation::wrap_angle(pose.z() + action.rotate_rad);
  return {pivot.x() + wheelbase_m * std::cos(heading), pivot.y() + wheelbase_m * std::sin(heading),
          heading};
}

ExplorationPlanner::ExplorationPlanner(ExplorationPolicy policy, const ExplorationParams& params,
                                       const Eigen::Vector2d& origin, uint64_t seed)
    : policy_(policy), params_(params), origin_(origin), rng_state_(seed) {
  params_.validate();
  if (!origin.allFinite()) {
    throw std::invalid_argument("exploration: the origin is not finite");
  }
}

double ExplorationPlanner::uniform() {
  // splitmix64 (Steele, Lea, Flood 2014): the same numbers on every platform.
  uint64_t z = (rng_state_ += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

int ExplorationPlanner::points_in_round(int k) const {
  const double s = params_.step_m;
  const int ring = std::max(params_.min_ring_points, static_cast<int>(std::lround(kTwoPi * k)));
  switch (policy_) {
    case ExplorationPolicy::kSeedSpreader:
      return std::max(1, static_cast<int>(std::lround(params_.seed_width_m / s))) + 1;
    case ExplorationPolicy::kConcentric:
      return ring;
    case ExplorationPolicy::kFigureEight:
      return 2 * ring;
    case ExplorationPolicy::kTriangle: {
      const double side = std::sqrt(3.0) * 2.0 * k * s;
      return 1 + 3 * std::max(2, static_cast<int>(std::lround(side / s)));
    }
    case ExplorationPolicy::kStar:
      return 2 * k * ring;
    case ExplorationPolicy::kRandom:
      return 1;
  }
  return 1;
}

Eigen::Vector2d ExplorationPlanner::point(int k, int i) const {
  const double s = params_.step_m;
  const int ring = std::max(params_.min_ring_points, static_cast<int>(std::lround(kTwoPi * k)));
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  switch (policy_) {
    case ExplorationPolicy::kSeedSpreader: {
      // 2003 V-a: lanes (boustrophedon) 2 s apart, zig-zagging by s across the lane so that
      // the map spans two dimensions from the first pass.
      const int m = points_in_round(k) - 1;
      const int lane = k - 1;
      const int along = lane % 2 == 0 ? i : m - i;
      p = {along * s, 2.0 * lane * s + (i % 2 == 1 ? s : 0.0)};
      break;
    }
    case ExplorationPolicy::kConcentric: {
      // 2003 V-b: circles of radius k s about the start, alternating direction.
      const double dir = k % 2 == 1 ? 1.0 : -1.0;
      const double a = dir * kTwoPi * i / ring;
      p = k * s * Eigen::Vector2d(std::cos(a), std::sin(a));
      break;
    }
    case ExplorationPolicy::kFigureEight: {
      // 2003 V-c: two loops of radius k s touching at the start (left loop counter-clockwise,
      // right loop clockwise), both leaving it along the map heading.
      const double r = k * s;
      const bool left = i < ring;
      const double t = kTwoPi * ((left ? i : i - ring) + 1) / ring;
      p = left ? Eigen::Vector2d(r * std::sin(t), r - r * std::cos(t))
               : Eigen::Vector2d(r * std::sin(t), -r + r * std::cos(t));
      break;
    }
    case ExplorationPolicy::kTriangle: {
      // 2003 V-e: equilateral triangles of inradius k s (sides s apart from round to round),
      // a target every s along each side, starting and ending at the first vertex.
      const double rho = 2.0 * k * s;
      const int n = (points_in_round(k) - 1) / 3;
      const auto vertex = [&](int m) {
        const double a = M_PI / 2.0 + kTwoPi * (m % 3) / 3.0;
        return Eigen::Vector2d(rho * std::cos(a), rho * std::sin(a));
      };
      if (i == 0) {
        p = vertex(0);
      } else {
        const int side = (i - 1) / n, j = (i - 1) % n + 1;
        p = vertex(side) + (vertex(side + 1) - vertex(side)) * (static_cast<double>(j) / n);
      }
      break;
    }
    case ExplorationPolicy::kStar: {
      // 2003 V-f: out along a ray to k s and back to the start, a target every s; the rays of
      // round k are as many as Concentric's ring k has points (half a spacing apart from the
      // previous round's) so that the observation poses are about Concentric's.
      const int ray = i / (2 * k), r = i % (2 * k);
      const double dist = (r < k ? r + 1 : 2 * k - 1 - r) * s;
      const double a = kTwoPi * ray / ring + (k % 2 == 0 ? M_PI / ring : 0.0);
      p = dist * Eigen::Vector2d(std::cos(a), std::sin(a));
      break;
    }
    case ExplorationPolicy::kRandom:
      break;
  }
  return rotate(params_.map_heading_rad, p);
}

Eigen::Vector2d ExplorationPlanner::target_offset(int64_t index) const {
  int k = 1;
  while (index >= points_in_round(k)) {
    index -= points_in_round(k);
    ++k;
  }
  return point(k, static_cast<int>(index));
}

void ExplorationPlanner::advance() {
  ++used_;
  if (policy_ == ExplorationPolicy::kRandom) {
    random_target_.reset();
    ++round_;
    return;
  }
  if (++index_ >= points_in_round(round_)) {
    index_ = 0;
    ++round_;
  }
}

ExplorationAction ExplorationPlanner::next_action(const Eigen::Vector3d& pose) {
  const Eigen::Vector2d pivot = pivot_of(pose, params_.wheelbase_m);
  Eigen::Vector2d target = pivot;
  for (int guard = 0; guard < 100000; ++guard) {
    if (policy_ == ExplorationPolicy::kRandom) {
      if (!random_target_) {
        // 2003 V-d: a random step in a random direction.
        const double a = kTwoPi * uniform();
        const double len = params_.random_step_min_m +
                           (params_.random_step_max_m - params_.random_step_min_m) * uniform();
        random_target_ = pivot + len * Eigen::Vector2d(std::cos(a), std::sin(a));
      }
      target = *random_target_;
    } else {
      target = origin_ + point(round_, index_);
    }
    if ((target - pivot).norm() >= 0.25 * params_.step_m) break;
    advance();
  }
  const Eigen::Vector2d d = target - pivot;
  const double along = std::atan2(d.y(), d.x());
  // Forward along d, or reversed; the heading must stay within reach of the map heading.
  const double options[2] = {along, estimation::wrap_angle(along + M_PI)};
  int best = -1;
  for (int o = 0; o < 2; ++o) {
    const double offset = std::abs(estimation::wrap_angle(options[o] - params_.map_heading_rad));
    if (offset > params_.max_heading_offset_rad + 1e-9) continue;
    if (best < 0 || std::abs(estimation::wrap_angle(options[o] - pose.z())) <
                        std::abs(estimation::wrap_angle(options[best] - pose.z()))) {
      best = o;
    }
  }
  if (best < 0) {  // an offset below 90 deg leaves neither: the one nearer the map heading
    best = std::abs(estimation::wrap_angle(options[0] - params_.map_heading_rad)) <=
                   std::abs(estimation::wrap_angle(options[1] - params_.map_heading_rad))
               ? 0
               : 1;
  }
  ExplorationAction action;
  action.target = target;
  const double error = estimation::wrap_angle(options[best] - pose.z());
  if (!last_rotate_ && std::abs(error) > params_.heading_tolerance_rad) {
    action.kind = ExplorationAction::Kind::kRotate;
    action.rotate_rad = error;
    last_rotate_ = true;
    return action;
  }
  last_rotate_ = false;
  action.kind = ExplorationAction::Kind::kTranslate;
  action.translate_m = (best == 0 ? 1.0 : -1.0) * d.norm();
  advance();
  return action;
}

SafetyBumper::SafetyBumper(int capacity, double margin_m, double wheelbase_m, double support_m,
                           double min_baseline_m)
    : margin_m_(margin_m),
      wheelbase_m_(wheelbase_m),
      support_m_(support_m),
      min_baseline_m_(min_baseline_m) {
  if (capacity < 1) {
    throw std::invalid_argument("safety bumper: capacity " + std::to_string(capacity) +
                                ": expected at least 1 point");
  }
  const auto positive = [](double v, const char* what) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw std::invalid_argument(std::string("safety bumper: ") + what + " " + std::to_string(v) +
                                  " m: expected a positive distance");
    }
  };
  positive(margin_m, "margin");
  positive(wheelbase_m, "wheelbase");
  positive(support_m, "support distance");
  positive(min_baseline_m, "viewpoint baseline");
  points_.resize(static_cast<size_t>(capacity));
}

void SafetyBumper::add_world(const Eigen::Vector2d& point, const Eigen::Vector2d& viewpoint) {
  if (!point.allFinite() || !viewpoint.allFinite()) return;
  points_[static_cast<size_t>(next_)] = {point, viewpoint};
  next_ = (next_ + 1) % static_cast<int>(points_.size());
  size_ = std::min(size_ + 1, static_cast<int>(points_.size()));
}

void SafetyBumper::add(const std::vector<estimation::ObjectPoint>& points,
                       const Eigen::Vector3d& robot_pose, const Eigen::Vector2d& sensor,
                       double min_range_m) {
  for (const estimation::ObjectPoint& p : points) {
    if ((p.position - sensor).squaredNorm() < min_range_m * min_range_m) continue;
    add_world(robot_pose.head<2>() + rotate(robot_pose.z(), p.position), robot_pose.head<2>());
  }
}

bool SafetyBumper::confirmed(int i) const {
  const Seen& a = points_[static_cast<size_t>(i)];
  for (int j = 0; j < size_; ++j) {
    const Seen& b = points_[static_cast<size_t>(j)];
    if ((b.point - a.point).squaredNorm() <= support_m_ * support_m_ &&
        (b.viewpoint - a.viewpoint).squaredNorm() >= min_baseline_m_ * min_baseline_m_) {
      return true;
    }
  }
  return false;
}

SafetyCheck SafetyBumper::check(const ExplorationAction& action,
                                const Eigen::Vector3d& pose) const {
  // Samples of the action: the front wheel and the pivot at each, the body line between.
  const double sweep = action.kind == ExplorationAction::Kind::kTranslate
                           ? std::abs(action.translate_m)
                           : wheelbase_m_ * std::abs(action.rotate_rad);
  const int samples =
      std::min(kMaxSamples, 1 + static_cast<int>(std::ceil(sweep / kSampleSpacingM)));
  std::array<std::array<Eigen::Vector2d, 2>, kMaxSamples + 1> body;
  for (int k = 0; k <= samples; ++k) {
    ExplorationAction part = action;
    part.translate_m *= static_cast<double>(k) / samples;
    part.rotate_rad *= static_cast<double>(k) / samples;
    const Eigen::Vector3d at = apply_action(part, pose, wheelbase_m_);
    body[static_cast<size_t>(k)] = {at.head<2>(), pivot_of(at, wheelbase_m_)};
  }
  SafetyCheck result;
  result.clearance_m = std::numeric_limits<double>::infinity();
  for (int i = 0; i < size_; ++i) {
    const Eigen::Vector2d& p = points_[static_cast<size_t>(i)].point;
    double d = std::numeric_limits<double>::infinity();
    for (int k = 0; k <= samples; ++k) {
      const auto& line = body[static_cast<size_t>(k)];
      d = std::min(d, segment_distance(p, line[0], line[1]));
    }
    // Only points that would decide (nearer than the best so far) pay for the confirmation.
    if (d < result.clearance_m && confirmed(i)) {
      result.clearance_m = d;
      result.nearest = p;
      result.any_point = true;
    }
  }
  result.safe = !(result.clearance_m < margin_m_);
  return result;
}

}  // namespace scooter::planning
