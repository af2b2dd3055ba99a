// Exploration policies for building the visual map (Sim and Dudek 2003, section V): the six
// policies SeedSpreader, Concentric, FigureEight, Random, Triangle and Star as sequences of
// targets, turned into the paper's primitives (a rotation or a translation) from the pose
// estimate, and the safety bumper (the paper's sonar, here the stereo object points) that
// declares an action unsafe when its swept line or arc comes within a margin of an obstacle.
// Pure computation; next_action() and check() do not allocate.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "estimation/observation.hpp"

namespace scooter::planning {

enum class ExplorationPolicy : uint8_t {
  kSeedSpreader,
  kConcentric,
  kFigureEight,
  kRandom,
  kTriangle,
  kStar
};

inline constexpr std::array<ExplorationPolicy, 6> kExplorationPolicies = {
    ExplorationPolicy::kSeedSpreader, ExplorationPolicy::kConcentric,
    ExplorationPolicy::kFigureEight,  ExplorationPolicy::kRandom,
    ExplorationPolicy::kTriangle,     ExplorationPolicy::kStar};

// Lower-case names: seedspreader, concentric, figureeight, random, triangle, star.
const char* to_string(ExplorationPolicy policy);
// The paper's spelling (SeedSpreader, FigureEight, ...), for tables.
const char* paper_name(ExplorationPolicy policy);
// Accepts the lower-case names only; nullopt otherwise.
std::optional<ExplorationPolicy> parse_exploration_policy(std::string_view name);
// "seedspreader, concentric, figureeight, random, triangle, star" (for messages and --help).
std::string exploration_policy_choices();

struct ExplorationParams {
  // The translation between observations; also how much the rings, figure-eights, triangles
  // (in inradius) and star rays grow per round, and the seed spreader's zig-zag amplitude.
  double step_m = 0.2;
  double seed_width_m = 2.8;       // SeedSpreader: length of a lane (lanes are 2 step_m apart)
  int min_ring_points = 6;         // fewest points (and star rays) of a round
  double random_step_min_m = 0.1;  // Random: a step's length is uniform in [min, max]
  double random_step_max_m = 0.3;
  // A heading error below this is not rotated away before a translation.
  double heading_tolerance_rad = 5.0 * 3.14159265358979323846 / 180.0;
  // The camera must reach the map heading with the pan head at each observation, so the body
  // heading stays within this of it; a translation is driven forward or in reverse to keep it.
  double max_heading_offset_rad = 3.14159265358979323846 / 2.0;
  double map_heading_rad = 0.0;
  // Rotations pivot about the rear axle's centre, this far behind the pose's front wheel
  // (the scooter turns by a K-turn of full-lock arcs, which leaves the rear axle in place).
  double wheelbase_m = 1.0;

  // Throws std::invalid_argument naming the field, its value and what was expected.
  void validate() const;
};

// One of the paper's primitives. Rotations are body rotations about the pivot; translations
// are straight, forward (+) or in reverse (-).
struct ExplorationAction {
  enum class Kind : uint8_t { kRotate, kTranslate };
  Kind kind = Kind::kTranslate;
  double rotate_rad = 0.0;                           // + = left (counter-clockwise)
  double translate_m = 0.0;                          // + = forward
  Eigen::Vector2d target = Eigen::Vector2d::Zero();  // the pivot's target (world)
};

// The rear-axle centre of a pose (front wheel x, y, heading).
Eigen::Vector2d pivot_of(const Eigen::Vector3d& pose, double wheelbase_m);
// The pose after the action executed exactly from pose (what the planner expects).
Eigen::Vector3d apply_action(const ExplorationAction& action, const Eigen::Vector3d& pose,
                             double wheelbase_m);

// The targets of a policy about its origin (the start: the room's centre, or for SeedSpreader
// its corner), round by round; the robot's pivot goes from one to the next.
class ExplorationPlanner {
 public:
  // Throws std::invalid_argument on bad params. seed drives Random (splitmix64, the same
  // sequence on every platform).
  ExplorationPlanner(ExplorationPolicy policy, const ExplorationParams& params,
                     const Eigen::Vector2d& origin, uint64_t seed);

  // Plan (2003 V): the next primitive from the pose estimate. A rotation first turns the body
  // to face the current target (forward or reversed, whichever keeps the heading within
  // max_heading_offset of the map heading and turns less), unless the heading is within the
  // tolerance or the last action was a rotation; then the translation to it, which consumes
  // the target. Targets already within a quarter step are skipped.
  ExplorationAction next_action(const Eigen::Vector3d& pose_estimate);

  // The policy's k-th target offset from the origin (deterministic policies only; Random's
  // targets depend on the pose and are drawn by next_action). For tests and plots.
  Eigen::Vector2d target_offset(int64_t index) const;
  int round() const { return round_; }  // of the current target (1-based)
  int64_t targets_used() const { return used_; }
  ExplorationPolicy policy() const { return policy_; }
  const ExplorationParams& params() const { return params_; }
  const Eigen::Vector2d& origin() const { return origin_; }

  // Targets per round of a deterministic policy (round >= 1).
  int points_in_round(int round) const;
  // Target i (0-based) of a round, offset from the origin.
  Eigen::Vector2d point(int round, int index) const;

 private:
  double uniform();  // [0, 1)
  void advance();

  ExplorationPolicy policy_;
  ExplorationParams params_;
  Eigen::Vector2d origin_;
  uint64_t rng_state_;
  int round_ = 1, index_ = 0;
  int64_t used_ = 0;
  bool last_rotate_ = false;
  std::optional<Eigen::Vector2d> random_target_;
};

struct SafetyCheck {
  bool safe = true;
  double clearance_m = 0.0;  // least distance of a confirmed point to the swept body line
  Eigen::Vector2d nearest = Eigen::Vector2d::Zero();  // that point (world); valid if any
  bool any_point = false;
};

// The safety bumper (2003 V-A; the paper uses its sonar ring): a ring of the latest obstacle
// points in the world frame, from the stereo object points of the pairs the robot has seen.
// An action is unsafe when the segment between the front wheel and the pivot, swept along the
// action (a straight line, or the front wheel's arc about the pivot for a rotation), comes
// within margin_m of a confirmed point. The margin counts from the body's centre line (half
// the width plus a clearance). A point is confirmed when a point of a pair taken from another
// viewpoint (at least min_baseline_m away) lies within support_m of it: a single stereo
// mismatch does not stop the robot, a surface seen from two places does (as the teach map
// verifies its points from a second viewpoint).
class SafetyBumper {
 public:
  // Throws std::invalid_argument naming a capacity below 1 or a distance that is not positive.
  SafetyBumper(int capacity, double margin_m, double wheelbase_m, double support_m,
               double min_baseline_m);

  // Robot-frame object points of a pair seen from robot_pose (estimated), into the ring; those
  // nearer than min_range_m to the sensor (robot frame) are left out (see explore.* keys).
  void add(const std::vector<estimation::ObjectPoint>& points, const Eigen::Vector3d& robot_pose,
           const Eigen::Vector2d& sensor = Eigen::Vector2d::Zero(), double min_range_m = 0.0);
  // One world point seen from the viewpoint (world).
  void add_world(const Eigen::Vector2d& point, const Eigen::Vector2d& viewpoint);

  SafetyCheck check(const ExplorationAction& action, const Eigen::Vector3d& pose) const;
  // Whether remembered point i is confirmed from a second viewpoint.
  bool confirmed(int i) const;

  int size() const { return size_; }
  double margin_m() const { return margin_m_; }

 private:
  struct Seen {
    Eigen::Vector2d point = Eigen::Vector2d::Zero();
    Eigen::Vector2d viewpoint = Eigen::Vector2d::Zero();
  };
  std::vector<Seen> points_;
  int next_ = 0, size_ = 0;
  double margin_m_, wheelbase_m_, support_m_, min_baseline_m_;
};

}  // namespace scooter::planning
