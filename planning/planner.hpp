// The path planner: the shortest safe path of the front wheel's contact point made of lines
// and arcs of the (scaled) minimum turning radius (Kidono, Miura, Shirai 2002, section 3.1).
// Hybrid-A* over (x, y, tangent heading) with straight and min-radius primitives, Dubins
// analytic expansion to the goal, then shortening by Dubins shortcuts where collision-free.
// Failures are named results; the search is bounded by an expansion count and a time limit.
//
// Collision model (one rule everywhere): the body is the sim's footprint rectangle (width w,
// length, front overhang ahead of the front wheel). Its core, the centre line shortened by
// w/2 at both ends, must lie outside the enlarged regions (clearance > w/2 + a: the grid's
// inflation), and its four corners must keep clearance > a. The core's stadium of radius
// w/2 + a reaches the bumpers plus a; only the rectangle's corners are covered by the
// corner checks instead. On an arc the body heading lags the path tangent by
// asin(L kappa), so poses are checked with the body heading the tricycle has there.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "planning/dubins.hpp"
#include "planning/grid_map.hpp"
#include "planning/path.hpp"

namespace scooter::planning {

// The body; its width w and the motion error a are the grid's (GridParams), so the
// inflation and the footprint can never disagree.
struct FootprintParams {
  double wheelbase_m = 1.0;        // L, front wheel to rear axle
  double length_m = 1.3;           // bumper to bumper (sim::PlantOptions::length_m)
  double front_overhang_m = 0.15;  // ahead of the front wheel
};

// Length of the shortest path of curvature <= 1/r from p to the point q, any final heading
// (exact when q is outside both turning circles of p, else the straight distance).
double dubins_to_point(const Pose2& p, const Eigen::Vector2d& q, double r);

// L / sin(max_steer): the smallest radius the front wheel's contact point can drive.
double min_turning_radius(double wheelbase_m, double max_steer_rad);

struct PlannerParams {
  FootprintParams footprint;
  double turning_radius_m = 1.71;        // arcs of the path (>= min_turning_radius)
  int heading_bins = 72;                 // lattice heading resolution
  double lattice_resolution_m = 0.1;     // lattice x, y resolution (closed set)
  double collision_step_m = 0.05;        // poses checked along every segment at this spacing
  double clearance_cost_weight = 0.5;    // extra cost per metre near the enlarged regions ...
  double clearance_cost_range_m = 0.25;  // ... falling linearly to 0 at this excess clearance
  double start_escape_m = 1.0;  // the first metres may leave an enlarged region the start is in
  // A goal where no heading keeps the margin a (the teach run may have stopped closer than a
  // to something) is accepted when the body itself is free there; then poses within this
  // distance of the goal are checked without the margin, as the start's escape is. The same
  // holds for a goal whose headings that keep the margin cannot be reached with it (the
  // search with the margin ends with no_path): it is searched again without it near the goal.
  double goal_escape_m = 1.0;
  double heuristic_weight = 1.5;  // f = g + weight * h (1 = admissible; shortening recovers)
  // Search backwards from the goal (its free headings are the roots) and connect to the start
  // by a Dubins path, instead of forwards from the start. The constrained end of a repeat is
  // the goal (a pocket the teach run ended in); from there the start's fixed heading makes the
  // Dubins distance to it an exact obstacle-free heuristic. The start's escape is then the
  // disc of start_escape_m around it.
  bool search_from_goal = true;
  std::size_t max_expansions = 200'000;
  double time_limit_ms = 10000.0;  // wall clock, a safety net; <= 0: none (lockstep)
  int shortcut_passes = 3;
  std::size_t max_segments = 256;  // longer results are refused (kTooManySegments)
};

struct Goal {
  double x = 0.0;
  double y = 0.0;
  std::optional<double> heading;  // tangent heading at the goal; any when empty
};

enum class PlanStatus : uint8_t {
  kOk,
  kInvalidInput,  // a pose or goal that is not finite, or bad parameters
  kStartOutsideMap,
  kStartInObstacle,  // the footprint at the start overlaps an occupied cell
  kGoalOutsideMap,
  kGoalInObstacle,   // no heading puts a free footprint on the goal
  kNoPath,           // the search space is exhausted
  kLimitReached,     // expansion or time limit before a path was found
  kTooManySegments,  // a path was found but has more than max_segments segments
};
const char* plan_status_name(PlanStatus status);

struct PlanStats {
  std::size_t expansions = 0;
  std::size_t analytic_attempts = 0;
  std::size_t shortcuts = 0;
  double search_length_m = 0.0;  // before shortening
  bool goal_relaxed = false;     // the goal is free, or reached, only without the margin a
  double search_ms = 0.0;        // of time_ms, the lattice search (the rest: checks, shortening)
  double time_ms = 0.0;
};

struct PlanResult {
  PlanStatus status = PlanStatus::kNoPath;
  Path path;
  PlanStats stats;
  bool ok() const { return status == PlanStatus::kOk; }
};

class Planner {
 public:
  // The grid must outlive the planner. Allocates the lattice's closed set.
  Planner(const GridMap& grid, const PlannerParams& params);

  PlanResult plan(const Pose2& start, const Goal& goal);

  // Footprint free with margin a (the rule in the file comment); `escape` relaxes the
  // margins to 0 (the start may sit closer than a). Returns the smallest excess clearance
  // over the enlarged regions seen (< 0 = blocked).
  double footprint_excess(const Pose2& body, bool escape = false) const;
  bool footprint_free(const Pose2& body) const { return footprint_excess(body) > 0.0; }
  // The body pose of the tricycle whose front wheel is at `p` on a segment of curvature
  // kappa: heading p.heading - asin(L kappa).
  Pose2 body_pose(const Pose2& p, double kappa) const;
  // Every pose along the segment at collision_step spacing (both ends included) is free;
  // cost (length weighted by the clearance penalty) is added to *cost when given.
  bool segment_free(const Segment& segment, double* cost = nullptr, double escape_until = -1.0,
                    double s_offset = 0.0) const;
  // The part [s0, s1] of a path is free: with the margin a, except over the path's last
  // goal_escape_m, which are checked without it (plan() may have waived it there).
  bool path_free(const Path& path, double s0, double s1) const;

  const PlannerParams& params() const { return params_; }
  const GridMap& grid() const { return grid_; }

  // The lattice nodes of the last search (diagnostics: where the search spent its effort).
  struct Node {
    Pose2 pose;
    double g = 0.0;
    int32_t parent = -1;
    double travel = 0.0;  // metres driven from the start
  };
  const std::vector<Node>& last_search() const { return nodes_; }

 private:
  struct Piece {  // a stretch between two waypoints of the path being shortened
    Pose2 from, to;
    std::vector<Segment> segments;
    double cost = 0.0;
  };

  std::size_t lattice_key(const Pose2& p, bool* inside) const;
  // The obstacle-aware distance from `seed` (the goal, or the start for a search from the goal).
  void compute_heuristic(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                         const Eigen::Vector2d& seed);
  double heuristic(const Pose2& p, const Goal& goal) const;
  // A search from the goal: lower bound of the length from the start to p (p's heading fixed).
  double heuristic_from_start(const Pose2& p) const;
  // The two searches; each leaves the chain start -> goal in *pieces, or returns a failure.
  PlanStatus search_forward(const Pose2& start, const Goal& goal, PlanStats& stats,
                            std::vector<Piece>* pieces);
  PlanStatus search_backward(const Pose2& start, const Goal& goal, PlanStats& stats,
                             std::vector<Piece>* pieces);
  bool time_out(std::size_t expansions) const;
  // Lower bound on the length of any free path of the front wheel from p to the goal (the
  // obstacle-aware 2-D distance less a cell diagonal); infinite where no path is.
  double obstacle_distance_bound(const Pose2& p) const;
  // Collision-free Dubins path from p to the goal (any heading: the best candidate).
  bool analytic_expansion(const Pose2& p, const Goal& goal, double g_escape, Piece* out) const;
  bool dubins_piece(const Pose2& from, const Pose2& to, double escape_until, Piece* out) const;
  Piece primitive_piece(const Pose2& from, const Pose2& to, double cost) const;
  void shorten(std::vector<Piece>& pieces, PlanStats& stats) const;
  // A goal of any heading: the chain's end from the earliest waypoint on is replaced by the
  // cheapest free Dubins path to the goal at any heading it may end in (the search fixed the
  // final heading to the root it happened to reach; see the definition).
  void free_final_heading(std::vector<Piece>& pieces, const Goal& goal, PlanStats& stats) const;
  double pen(double excess) const;

  const GridMap& grid_;
  PlannerParams params_;
  double step_m_;
  double heading_bin_;
  double body_reach_m_ = 0.0;  // farthest footprint point from the front wheel
  int lnx_, lny_;
  Eigen::Vector2d lorigin_;
  std::vector<uint32_t> stamp_;
  std::vector<float> best_g_;
  uint32_t generation_ = 0;
  std::vector<float> h2d_;             // obstacle-aware distance to the goal per lattice cell
  std::vector<double> goal_headings_;  // headings at which the body fits on the goal
  bool goal_relaxed_ = false;          // this plan's goal is free only without the margin a
  bool start_disc_ = false;            // a search from the goal: the start's escape is a disc
  Eigen::Vector2d start_xy_ = Eigen::Vector2d::Zero();
  Pose2 start_pose_{};
  std::chrono::steady_clock::time_point t0_{};
  Eigen::Vector2d goal_xy_ = Eigen::Vector2d::Zero();
  std::vector<Node> nodes_;
};

// When to plan again (issue 7 item 2): deviation beyond a limit, or the remaining path
// blocked on a (possibly newer) grid.
enum class ReplanReason : uint8_t { kNone, kDeviation, kBlocked };
const char* replan_reason_name(ReplanReason reason);

struct ReplanParams {
  double max_deviation_m = 0.5;
  double lookahead_m = 5.0;  // how much of the remaining path is checked
};

// The remaining path from progress s on: deviation |cross_track| > limit, or blocked on
// the planner's grid within the lookahead. Allocation-free.
ReplanReason replan_check(const Planner& planner, const Path& path, double s, double cross_track,
                          const ReplanParams& params);

}  // namespace scooter::planning
