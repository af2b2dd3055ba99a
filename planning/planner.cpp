// Hybrid-A* with Dubins analytic expansion and Dubins shortcutting, over the planning grid
// (Kidono, Miura, Shirai 2002, section 3.1: the shortest path of lines and min-radius arcs
// outside the enlarged object regions).
#include "planning/planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <utility>

#include "estimation/pose.hpp"

namespace scooter::planning {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr int kGoalHeadings = 72;              // headings tried for a goal of any heading
constexpr std::size_t kGoalHeadingStride = 3;  // every third free one is a Dubins candidate

bool finite(const Pose2& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.heading);
}

// Joins consecutive lines of one heading and arcs of one circle and direction.
void append_merged(Path& path, std::vector<Segment>& out, const Segment& s) {
  (void)path;
  if (!(s.length > 1e-9)) return;
  if (!out.empty()) {
    Segment& last = out.back();
    const Eigen::Vector2d end = last.end_pose().position();
    if ((end - s.start).norm() < 1e-6 && last.kind == s.kind) {
      if (s.kind == Segment::Kind::kLine &&
          std::abs(estimation::wrap_angle(last.start_heading - s.start_heading)) < 1e-9) {
        last.length += s.length;
        return;
      }
      if (s.kind == Segment::Kind::kArc && (last.center - s.center).norm() < 1e-6 &&
          std::abs(last.radius - s.radius) < 1e-9 && (last.sweep >= 0.0) == (s.sweep >= 0.0)) {
        last.sweep += s.sweep;
        last.length = last.radius * std::abs(last.sweep);
        return;
      }
    }
  }
  out.push_back(s);
}

}  // namespace

double dubins_to_point(const Pose2& p, const Eigen::Vector2d& q, double r) {
  // Shortest path of bounded curvature to a point, any final heading: a turn then a straight
  // line (CS) when the point lies outside both turning circles (Bui, Soueres, Boissonnat and
  // Laumond 1994); inside one, a CC path may be shorter, so the straight distance is the bound.
  const Eigen::Vector2d dir(std::cos(p.heading), std::sin(p.heading));
  const Eigen::Vector2d left(-dir.y(), dir.x());
  double best = kInf;
  for (const double sigma : {1.0, -1.0}) {
    const Eigen::Vector2d c = p.position() + sigma * r * left;
    const Eigen::Vector2d v = q - c;
    const double d2 = v.squaredNorm();
    if (d2 < r * r) return (q - p.position()).norm();
    const double l = std::sqrt(d2 - r * r);
    // The tangent point is where the radius is perpendicular to the line to q; the turn
    // sweeps from the current radius direction (-sigma left) to it.
    const Eigen::Vector2d from = -sigma * left;
    const double beta = std::atan2(v.y(), v.x()) - sigma * std::atan2(l, r);  // to tangent pt
    double sweep = sigma * (beta - std::atan2(from.y(), from.x()));
    sweep = std::fmod(sweep, kTwoPi);
    if (sweep < 0.0) sweep += kTwoPi;
    best = std::min(best, r * sweep + l);
  }
  return best;
}

double min_turning_radius(double wheelbase_m, double max_steer_rad) {
  return wheelbase_m / std::sin(max_steer_rad);
}

const char* plan_status_name(PlanStatus status) {
  switch (status) {
    case PlanStatus::kOk:
      return "ok";
    case PlanStatus::kInvalidInput:
      return "invalid_input";
    case PlanStatus::kStartOutsideMap:
      return "start_outside_map";
    case PlanStatus::kStartInObstacle:
      return "start_in_obstacle";
    case PlanStatus::kGoalOutsideMap:
      return "goal_outside_map";
    case PlanStatus::kGoalInObstacle:
      return "goal_in_obstacle";
    case PlanStatus::kNoPath:
      return "no_path";
    case PlanStatus::kLimitReached:
      return "limit_reached";
    case PlanStatus::kTooManySegments:
      return "too_many_segments";
  }
  return "unknown";
}

const char* replan_reason_name(ReplanReason reason) {
  switch (reason) {
    case ReplanReason::kNone:
      return "none";
    case ReplanReason::kDeviation:
      return "deviation";
    case ReplanReason::kBlocked:
      return "blocked";
  }
  return "unknown";
}

Planner::Planner(const GridMap& grid, const PlannerParams& params) : grid_(grid), params_(params) {
  params_.heading_bins = std::max(8, params_.heading_bins);
  params_.lattice_resolution_m = std::max(params_.lattice_resolution_m, grid.resolution());
  params_.collision_step_m = std::max(params_.collision_step_m, 0.25 * grid.resolution());
  params_.turning_radius_m =
      std::max(params_.turning_radius_m, params_.footprint.wheelbase_m * (1.0 + 1e-9));
  heading_bin_ = kTwoPi / params_.heading_bins;
  {
    const FootprintParams& fp = params_.footprint;
    const double half_w = 0.5 * grid.params().robot_width_m;
    body_reach_m_ = std::max(std::hypot(fp.length_m - fp.front_overhang_m, half_w),
                             std::hypot(fp.front_overhang_m, half_w));
  }
  // A primitive turns exactly one heading bin on the arc and leaves its lattice cell.
  step_m_ = std::max(params_.turning_radius_m * heading_bin_,
                     std::sqrt(2.0) * params_.lattice_resolution_m * 1.01);
  lorigin_ = grid.origin();
  const Eigen::Vector2d ext = grid.extent_max() - grid.origin();
  lnx_ = std::max(1, static_cast<int>(std::ceil(ext.x() / params_.lattice_resolution_m)));
  lny_ = std::max(1, static_cast<int>(std::ceil(ext.y() / params_.lattice_resolution_m)));
  const std::size_t n = static_cast<std::size_t>(lnx_) * lny_ * params_.heading_bins;
  stamp_.assign(n, 0);
  best_g_.assign(n, 0.0f);
  h2d_.assign(static_cast<std::size_t>(lnx_) * lny_, 0.0f);
  goal_headings_.reserve(kGoalHeadings);
}

Pose2 Planner::body_pose(const Pose2& p, double kappa) const {
  const double lk = std::clamp(params_.footprint.wheelbase_m * kappa, -1.0, 1.0);
  return {p.x, p.y, p.heading - std::asin(lk)};
}

double Planner::footprint_excess(const Pose2& body, bool escape) const {
  const GridParams& gp = grid_.params();
  const double a = escape ? 0.0 : gp.motion_error_m;
  const double half_w = 0.5 * gp.robot_width_m;
  const double core_thr = half_w + a;
  const FootprintParams& fp = params_.footprint;
  const Eigen::Vector2d dir(std::cos(body.heading), std::sin(body.heading));
  const Eigen::Vector2d nrm(-dir.y(), dir.x());
  const Eigen::Vector2d p = body.position();
  const Eigen::Vector2d front = p + fp.front_overhang_m * dir;
  const Eigen::Vector2d rear = p - (fp.length_m - fp.front_overhang_m) * dir;
  double excess = kInf;
  // Corners first: cheap and the likeliest to touch when hugging an obstacle.
  const Eigen::Vector2d side = half_w * nrm;
  const Eigen::Vector2d corners[4] = {front + side, front - side, rear + side, rear - side};
  for (const Eigen::Vector2d& c : corners) {
    excess = std::min(excess, grid_.clearance(c) - a);
    if (excess <= 0.0) return excess;
  }
  // The core by sphere tracing: clearance d at q bounds it at q' by d - |q - q'| - 1.5 res
  // (two cells of discretization), so the next sample may skip that far.
  const double core_len = std::max(0.0, fp.length_m - 2.0 * half_w);
  const Eigen::Vector2d c0 = fp.length_m > 2.0 * half_w ? Eigen::Vector2d(rear + half_w * dir)
                                                        : Eigen::Vector2d(0.5 * (front + rear));
  const double res = grid_.resolution();
  double u = 0.0;
  for (;;) {
    const double e = grid_.clearance(c0 + u * dir) - core_thr;
    excess = std::min(excess, e);
    if (e <= 0.0) return e;
    if (u >= core_len) break;
    u = std::min(core_len, u + std::max(0.5 * res, e - 1.5 * res));
  }
  return excess;
}

double Planner::pen(double excess) const {
  if (params_.clearance_cost_weight <= 0.0 || params_.clearance_cost_range_m <= 0.0) return 0.0;
  return params_.clearance_cost_weight *
         std::max(0.0, 1.0 - excess / params_.clearance_cost_range_m);
}

bool Planner::segment_free(const Segment& seg, double* cost, double escape_until,
                           double s_offset) const {
  const int n = std::max(1, static_cast<int>(std::ceil(seg.length / params_.collision_step_m)));
  const double du = seg.length / n;
  const double kappa = seg.curvature();
  const double goal_r2 = params_.goal_escape_m * params_.goal_escape_m;
  const double start_r2 = params_.start_escape_m * params_.start_escape_m;
  // Sphere tracing along the segment: moving the front wheel by d along it moves no point of
  // the body by more than d (1 + |kappa| rho), rho the body's reach from the wheel, so an
  // excess e leaves the next (e - range - 1.5 res) / (1 + |kappa| rho) free and without
  // clearance cost (range: where the cost starts; 1.5 res: the look-ups' discretization).
  const double lipschitz = 1.0 + std::abs(kappa) * body_reach_m_;
  const double skip_floor =
      std::max(0.0, params_.clearance_cost_range_m) + 1.5 * grid_.resolution();
  double u = 0.0;
  double e = 0.0;
  bool escape = false;
  auto check = [&](double at) {
    const Pose2 p = seg.pose_at(at);
    escape = s_offset + at < escape_until ||
             (goal_relaxed_ && (p.position() - goal_xy_).squaredNorm() < goal_r2) ||
             (start_disc_ && (p.position() - start_xy_).squaredNorm() < start_r2);
    e = footprint_excess(body_pose(p, kappa), escape);
    return e > 0.0;
  };
  if (!check(0.0)) return false;
  while (u < seg.length) {
    const double skip = escape ? 0.0 : (e - skip_floor) / lipschitz;
    const double next = std::min(seg.length, u + std::max(du, skip));
    if (!check(next)) return false;
    if (cost != nullptr) *cost += (next - u) * (1.0 + pen(e));
    u = next;
  }
  return true;
}

bool Planner::path_free(const Path& path, double s0, double s1) const {
  if (path.empty()) return true;
  s0 = std::clamp(s0, 0.0, path.length());
  s1 = std::clamp(s1, s0, path.length());
  const double step = params_.collision_step_m;
  const double end = path.length();
  for (double s = s0;; s = std::min(s1, s + step)) {
    const Pose2 p = path.pose_at(s);
    // plan() waives the margin near a goal that is free, or can be reached, only without
    // it; a path is not told which, so its last goal_escape_m are held to the body alone.
    const bool escape = params_.goal_escape_m > 0.0 && s > end - params_.goal_escape_m;
    if (footprint_excess(body_pose(p, path.curvature_at(s)), escape) <= 0.0) return false;
    if (s >= s1) break;
  }
  return true;
}

std::size_t Planner::lattice_key(const Pose2& p, bool* inside) const {
  const int ix = static_cast<int>(std::floor((p.x - lorigin_.x()) / params_.lattice_resolution_m));
  const int iy = static_cast<int>(std::floor((p.y - lorigin_.y()) / params_.lattice_resolution_m));
  *inside = ix >= 0 && iy >= 0 && ix < lnx_ && iy < lny_;
  if (!*inside) return 0;
  double h = std::fmod(p.heading, kTwoPi);
  if (h < 0.0) h += kTwoPi;
  int ih = static_cast<int>(std::lround(h / heading_bin_)) % params_.heading_bins;
  return (static_cast<std::size_t>(iy) * lnx_ + ix) * params_.heading_bins + ih;
}

// Dijkstra on the lattice's x, y cells from the goal: the obstacle-aware half of the
// heuristic (Dolgov et al. 2010). A cell is passable when the front wheel could stand there
// in some free pose: its clearance exceeds the core threshold less the front wheel's
// distance to the core (a relaxation, so the heuristic stays a lower bound).
void Planner::compute_heuristic(const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                const Eigen::Vector2d& seed) {
  const GridParams& gp = grid_.params();
  const double half_w = 0.5 * gp.robot_width_m;
  const double wheel_to_core = std::max(0.0, half_w - params_.footprint.front_overhang_m);
  const double thr = std::max(0.0, grid_.inflation() - wheel_to_core -
                                       0.5 * params_.lattice_resolution_m - grid_.resolution());
  // Where the margin a is waived (the start's escape, a relaxed goal's approach) the bound
  // must be waived as well, or the heuristic would call drivable cells unreachable.
  const double thr_escape = std::max(0.0, thr - gp.motion_error_m);
  const double start_r = params_.start_escape_m + std::sqrt(2.0) * params_.lattice_resolution_m;
  const double goal_r =
      goal_relaxed_ ? params_.goal_escape_m + std::sqrt(2.0) * params_.lattice_resolution_m : -1.0;
  const double r = params_.lattice_resolution_m;
  std::fill(h2d_.begin(), h2d_.end(), std::numeric_limits<float>::infinity());
  auto passable = [&](int ix, int iy) {
    const Eigen::Vector2d c = lorigin_ + Eigen::Vector2d(ix + 0.5, iy + 0.5) * r;
    const double d = grid_.clearance(c);
    if (d > thr) return true;
    return d > thr_escape && ((c - start).norm() < start_r || (c - goal).norm() < goal_r);
  };
  const int gx = static_cast<int>(std::floor((seed.x() - lorigin_.x()) / r));
  const int gy = static_cast<int>(std::floor((seed.y() - lorigin_.y()) / r));
  if (gx < 0 || gy < 0 || gx >= lnx_ || gy >= lny_) return;
  using Item = std::pair<float, int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  h2d_[static_cast<std::size_t>(gy) * lnx_ + gx] = 0.0f;
  open.push({0.0f, gy * lnx_ + gx});
  static constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
  static constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  const float diag = static_cast<float>(std::sqrt(2.0) * r), straight = static_cast<float>(r);
  while (!open.empty()) {
    const auto [d, idx] = open.top();
    open.pop();
    if (d > h2d_[idx]) continue;
    const int ix = idx % lnx_, iy = idx / lnx_;
    for (int k = 0; k < 8; ++k) {
      const int nx = ix + kDx[k], ny = iy + kDy[k];
      if (nx < 0 || ny < 0 || nx >= lnx_ || ny >= lny_) continue;
      const int32_t nidx = ny * lnx_ + nx;
      const float nd = d + (k < 4 ? straight : diag);
      if (nd >= h2d_[nidx] || !passable(nx, ny)) continue;
      h2d_[nidx] = nd;
      open.push({nd, nidx});
    }
  }
}

double Planner::obstacle_distance_bound(const Pose2& p) const {
  const double r = params_.lattice_resolution_m;
  const int ix = static_cast<int>(std::floor((p.x - lorigin_.x()) / r));
  const int iy = static_cast<int>(std::floor((p.y - lorigin_.y()) / r));
  if (ix < 0 || iy < 0 || ix >= lnx_ || iy >= lny_) return kInf;
  // The 2-D distance is from cell centres: take off a cell diagonal to stay below the truth.
  return std::max(0.0, static_cast<double>(h2d_[static_cast<std::size_t>(iy) * lnx_ + ix]) -
                           std::sqrt(2.0) * r);
}

double Planner::heuristic(const Pose2& p, const Goal& goal) const {
  const double h2 = obstacle_distance_bound(p);
  if (!std::isfinite(h2)) return kInf;
  double hd;
  if (goal.heading) {
    hd = dubins_shortest(p, {goal.x, goal.y, *goal.heading}, params_.turning_radius_m).length();
  } else {
    hd = dubins_to_point(p, Eigen::Vector2d(goal.x, goal.y), params_.turning_radius_m);
  }
  return std::max(h2, hd);
}

double Planner::heuristic_from_start(const Pose2& p) const {
  const double h2 = obstacle_distance_bound(p);
  if (!std::isfinite(h2)) return kInf;
  return std::max(h2, dubins_shortest(start_pose_, p, params_.turning_radius_m).length());
}

bool Planner::dubins_piece(const Pose2& from, const Pose2& to, double escape_until,
                           Piece* out) const {
  const DubinsPath d = dubins_shortest(from, to, params_.turning_radius_m);
  if (!d.valid) return false;
  Path tmp;
  tmp.reserve(3);
  d.append_to(tmp);
  double cost = 0.0, s = 0.0;
  for (const Segment& seg : tmp.segments()) {
    if (!segment_free(seg, &cost, escape_until, s)) return false;
    s += seg.length;
  }
  out->from = from;
  out->to = to;
  out->segments = tmp.segments();
  out->cost = cost;
  return true;
}

bool Planner::analytic_expansion(const Pose2& p, const Goal& goal, double g_escape,
                                 Piece* out) const {
  // A collision-free path is never shorter than the obstacle-aware lower bound, so a Dubins
  // path shorter than it must collide somewhere: no need to check it. The 8-connected
  // distance exceeds a straight line by up to 1 / cos(22.5 deg): divided out here.
  constexpr double kOctileExcess = 1.0824;
  const double bound = obstacle_distance_bound(p) / kOctileExcess - 1e-6;
  if (goal.heading) {
    const Pose2 g{goal.x, goal.y, *goal.heading};
    if (dubins_shortest(p, g, params_.turning_radius_m).length() < bound) return false;
    return dubins_piece(p, g, g_escape, out);
  }
  // Any final heading: the turn-then-straight headings (exact shortest when the goal lies
  // outside both turning circles) and every lattice heading at which the body fits on the
  // goal (a heading where it does not can never end a path); the three shortest are checked.
  const double r = params_.turning_radius_m;
  constexpr int kMax = kGoalHeadings + 2;
  std::pair<double, double> order[kMax];
  int n = 0;
  for (double sigma : {1.0, -1.0}) {
    const Eigen::Vector2d c =
        p.position() + sigma * r * Eigen::Vector2d(-std::sin(p.heading), std::cos(p.heading));
    const Eigen::Vector2d v = Eigen::Vector2d(goal.x, goal.y) - c;
    const double dist = v.norm();
    if (dist > r) {
      const double l = std::sqrt(dist * dist - r * r);
      const double h = std::atan2(v.y(), v.x()) + sigma * std::atan2(r, l);
      if (footprint_excess({goal.x, goal.y, h}, goal_relaxed_) > 0.0) order[n++] = {0.0, h};
    }
  }
  for (std::size_t k = 0; k < goal_headings_.size(); k += kGoalHeadingStride) {
    order[n++] = {0.0, goal_headings_[k]};
  }
  for (int i = 0; i < n; ++i) {
    order[i].first = dubins_shortest(p, {goal.x, goal.y, order[i].second}, r).length();
  }
  for (int tries = 0; tries < 3; ++tries) {  // the three shortest not ruled out by the bound
    int best = -1;
    for (int i = 0; i < n; ++i) {
      if (order[i].first >= bound && (best < 0 || order[i].first < order[best].first)) best = i;
    }
    if (best < 0) return false;
    if (dubins_piece(p, {goal.x, goal.y, order[best].second}, g_escape, out)) return true;
    order[best].first = -kInf;  // tried
  }
  return false;
}

void Planner::shorten(std::vector<Piece>& pieces, PlanStats& stats) const {
  // From each waypoint the farthest later one a cheaper Dubins path reaches: galloping
  // (1, 2, 4, ... pieces ahead; every doubling is tried, since a shortcut may fail close by,
  // where the chain hugs an obstacle, and hold farther on), then bisection between the
  // farthest that held and the next that failed: O(log n) checks per waypoint, not n.
  std::vector<double> prefix;
  for (int pass = 0; pass < params_.shortcut_passes; ++pass) {
    bool changed = false;
    const std::size_t n = pieces.size();
    prefix.assign(n + 1, 0.0);
    for (std::size_t k = 0; k < n; ++k) prefix[k + 1] = prefix[k] + pieces[k].cost;
    std::vector<Piece> out;
    out.reserve(n);
    Piece cand;
    for (std::size_t i = 0; i < n;) {
      const double escape = i == 0 ? params_.start_escape_m : -1.0;
      std::size_t best_j = i;
      Piece best;
      auto holds = [&](std::size_t j) {
        if (!dubins_piece(pieces[i].from, pieces[j].to, escape, &cand)) return false;
        if (!(cand.cost < prefix[j + 1] - prefix[i] - 1e-6)) return false;
        best_j = j;
        best = cand;
        return true;
      };
      std::size_t lo = i, hi = n;  // lo: the farthest that held (i: none); hi: next failure
      for (std::size_t ahead = 1;; ahead *= 2) {
        const std::size_t j = std::min(n - 1, i + ahead);
        if (j <= lo && lo > i) break;
        if (j == i) break;
        if (holds(j)) {
          lo = j;
          hi = n;
        } else if (hi == n) {
          hi = j;
        }
        if (j == n - 1) break;
      }
      while (lo > i && hi < n && hi - lo > 1) {
        const std::size_t mid = lo + (hi - lo) / 2;
        if (holds(mid)) {
          lo = mid;
        } else {
          hi = mid;
        }
      }
      if (best_j > i) {
        out.push_back(std::move(best));
        ++stats.shortcuts;
        changed = true;
        i = best_j + 1;
      } else {
        out.push_back(std::move(pieces[i]));
        ++i;
      }
    }
    pieces = std::move(out);
    if (!changed) break;
  }
}

void Planner::free_final_heading(std::vector<Piece>& pieces, const Goal& goal,
                                 PlanStats& stats) const {
  // The search from the goal starts at every free heading there and ends where a Dubins path
  // from the start reaches one of its nodes, often a few primitives from the root: the path
  // then ends in steps of one heading bin that turn one way and back (a lateral offset
  // corrected by min-radius arcs 0.15 m long), which a tricycle with a limited steering rate
  // cannot follow, and nothing is left after them to steer out the error. Shortening keeps
  // the root's heading. The goal has none: from each waypoint in order, the shortest Dubins
  // paths to the goal at the turn-then-straight headings and at the free lattice headings
  // are checked, and the first waypoint with one cheaper than the rest of the chain ends it.
  if (goal.heading || pieces.empty()) return;
  const double r = params_.turning_radius_m;
  constexpr int kTries = 3;
  std::vector<double> suffix(pieces.size() + 1, 0.0);
  for (std::size_t k = pieces.size(); k-- > 0;) suffix[k] = suffix[k + 1] + pieces[k].cost;
  Piece cand;
  std::vector<std::pair<double, double>> order;  // (Dubins length, final heading)
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    const Pose2& from = pieces[i].from;
    order.clear();
    for (double sigma : {1.0, -1.0}) {
      const Eigen::Vector2d c =
          from.position() +
          sigma * r * Eigen::Vector2d(-std::sin(from.heading), std::cos(from.heading));
      const Eigen::Vector2d v = Eigen::Vector2d(goal.x, goal.y) - c;
      const double dist = v.norm();
      if (dist <= r) continue;
      const double h =
          std::atan2(v.y(), v.x()) + sigma * std::atan2(r, std::sqrt(dist * dist - r * r));
      if (footprint_excess({goal.x, goal.y, h}, goal_relaxed_) > 0.0) order.emplace_back(0.0, h);
    }
    for (double h : goal_headings_) order.emplace_back(0.0, h);
    for (auto& o : order) o.first = dubins_shortest(from, {goal.x, goal.y, o.second}, r).length();
    std::sort(order.begin(), order.end());
    const double escape = i == 0 ? params_.start_escape_m : -1.0;
    for (int t = 0; t < kTries && t < static_cast<int>(order.size()); ++t) {
      if (!(order[t].first < suffix[i])) break;  // cost >= length: cannot be cheaper
      if (!dubins_piece(from, {goal.x, goal.y, order[t].second}, escape, &cand)) continue;
      if (!(cand.cost < suffix[i] - 1e-6)) continue;
      pieces.resize(i);
      pieces.push_back(std::move(cand));
      ++stats.shortcuts;
      return;
    }
  }
}

bool Planner::time_out(std::size_t expansions) const {
  return (expansions & 255) == 0 && params_.time_limit_ms > 0.0 &&
         std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0_).count() >
             params_.time_limit_ms;
}

// One lattice primitive as a piece: a straight step or an arc of the turning radius from
// `from` to `to` (the chain of either search, walked from its last node to its root).
Planner::Piece Planner::primitive_piece(const Pose2& from, const Pose2& to, double cost) const {
  const double r = params_.turning_radius_m;
  Piece piece;
  piece.from = from;
  piece.to = to;
  const double dh = estimation::wrap_angle(to.heading - from.heading);
  if (std::abs(dh) < 1e-9) {
    piece.segments.push_back(Segment::line(from.position(), from.heading, step_m_));
  } else {
    piece.segments.push_back(Segment::arc_from(from, r, dh > 0 ? step_m_ / r : -step_m_ / r));
  }
  piece.cost = cost;
  return piece;
}

PlanStatus Planner::search_forward(const Pose2& start, const Goal& goal, PlanStats& stats,
                                   std::vector<Piece>* pieces) {
  compute_heuristic(start.position(), goal_xy_, goal_xy_);
  if (++generation_ == 0) {  // wrapped: clear the stamps once every 2^32 plans
    std::fill(stamp_.begin(), stamp_.end(), 0);
    generation_ = 1;
  }
  nodes_.clear();
  nodes_.push_back({start, 0.0, -1, 0.0});
  using Item = std::pair<double, int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  {
    bool inside = false;
    const std::size_t key = lattice_key(start, &inside);
    stamp_[key] = generation_;
    best_g_[key] = 0.0f;
    open.push({heuristic(start, goal), 0});
  }
  const double r = params_.turning_radius_m;
  const double weight = std::max(1.0, params_.heuristic_weight);
  Piece tail;
  int32_t last = -1;
  int countdown = 0;
  PlanStatus failure = PlanStatus::kNoPath;
  while (!open.empty()) {
    const auto [f, idx] = open.top();
    open.pop();
    const Node node = nodes_[idx];
    bool inside = false;
    const std::size_t key = lattice_key(node.pose, &inside);
    if (node.g > static_cast<double>(best_g_[key]) + 1e-4) continue;  // a better one came later
    if (++stats.expansions > params_.max_expansions || time_out(stats.expansions)) {
      failure = PlanStatus::kLimitReached;
      break;
    }
    // Dubins analytic expansion, more often as the goal comes nearer.
    const double h = heuristic(node.pose, goal);
    if (--countdown <= 0) {
      ++stats.analytic_attempts;
      if (analytic_expansion(node.pose, goal, params_.start_escape_m - node.travel, &tail)) {
        last = idx;
        break;
      }
      countdown = std::max(1, static_cast<int>(h / (4.0 * step_m_)));
    }
    for (int turn = -1; turn <= 1; ++turn) {
      const Segment seg = turn == 0
                              ? Segment::line(node.pose.position(), node.pose.heading, step_m_)
                              : Segment::arc_from(node.pose, r, turn * step_m_ / r);
      Pose2 child = seg.end_pose();
      bool child_inside = false;
      const std::size_t ckey = lattice_key(child, &child_inside);
      if (!child_inside) continue;
      double cost = 0.0;
      if (!segment_free(seg, &cost, params_.start_escape_m, node.travel)) continue;
      const double g = node.g + cost;
      if (stamp_[ckey] == generation_ && static_cast<double>(best_g_[ckey]) <= g) continue;
      const double hc = heuristic(child, goal);
      if (!std::isfinite(hc)) continue;
      stamp_[ckey] = generation_;
      best_g_[ckey] = static_cast<float>(g);
      nodes_.push_back({child, g, idx, node.travel + step_m_});
      open.push({g + weight * hc, static_cast<int32_t>(nodes_.size() - 1)});
    }
  }
  if (last < 0) return failure;

  // The chain start -> last node (one piece per primitive), then the analytic tail.
  pieces->clear();
  for (int32_t i = last; nodes_[i].parent >= 0; i = nodes_[i].parent) {
    const Node& n = nodes_[i];
    const Node& p = nodes_[n.parent];
    pieces->push_back(primitive_piece(p.pose, n.pose, n.g - p.g));
  }
  std::reverse(pieces->begin(), pieces->end());
  if (!tail.segments.empty()) pieces->push_back(tail);
  return PlanStatus::kOk;
}

// The same lattice searched from the goal: a node is a pose from which the goal can be
// reached, g the cost of getting there from it, its predecessors the poses one primitive
// before it. Every free goal heading is a root. A node is finished by a Dubins path from the
// start to it (the start's heading is fixed, so that path is exact and its length, the
// heuristic, is the tightest obstacle-free bound).
PlanStatus Planner::search_backward(const Pose2& start, const Goal& goal, PlanStats& stats,
                                    std::vector<Piece>* pieces) {
  compute_heuristic(start.position(), goal_xy_, start.position());
  if (++generation_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0);
    generation_ = 1;
  }
  nodes_.clear();
  using Item = std::pair<double, int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  const double weight = std::max(1.0, params_.heuristic_weight);
  auto add_root = [&](double heading) {
    const Pose2 root{goal.x, goal.y, estimation::wrap_angle(heading)};
    bool inside = false;
    const std::size_t key = lattice_key(root, &inside);
    const double h = heuristic_from_start(root);
    if (!inside || !std::isfinite(h) || stamp_[key] == generation_) return;
    stamp_[key] = generation_;
    best_g_[key] = 0.0f;
    nodes_.push_back({root, 0.0, -1, 0.0});
    open.push({weight * h, static_cast<int32_t>(nodes_.size() - 1)});
  };
  if (goal.heading) {
    add_root(*goal.heading);
  } else {
    for (double h : goal_headings_) add_root(h);
  }
  const double r = params_.turning_radius_m;
  constexpr double kOctileExcess = 1.0824;  // see analytic_expansion
  Piece head;
  int32_t last = -1;
  int countdown = 0;
  PlanStatus failure = PlanStatus::kNoPath;
  while (!open.empty()) {
    const auto [f, idx] = open.top();
    open.pop();
    const Node node = nodes_[idx];
    bool inside = false;
    const std::size_t key = lattice_key(node.pose, &inside);
    if (node.g > static_cast<double>(best_g_[key]) + 1e-4) continue;
    if (++stats.expansions > params_.max_expansions || time_out(stats.expansions)) {
      failure = PlanStatus::kLimitReached;
      break;
    }
    const double h = heuristic_from_start(node.pose);
    if (--countdown <= 0) {
      ++stats.analytic_attempts;
      const double bound = obstacle_distance_bound(node.pose) / kOctileExcess - 1e-6;
      if (dubins_shortest(start, node.pose, r).length() >= bound &&
          dubins_piece(start, node.pose, params_.start_escape_m, &head)) {
        last = idx;
        break;
      }
      countdown = std::max(1, static_cast<int>(h / (4.0 * step_m_)));
    }
    for (int turn = -1; turn <= 1; ++turn) {
      // The pose one primitive before this node: drive the primitive backwards from it
      // (reversed heading, the turn mirrored), then the primitive forwards from there.
      Pose2 before;
      if (turn == 0) {
        before = {node.pose.x - step_m_ * std::cos(node.pose.heading),
                  node.pose.y - step_m_ * std::sin(node.pose.heading), node.pose.heading};
      } else {
        const Pose2 reversed{node.pose.x, node.pose.y, node.pose.heading + std::numbers::pi};
        before = Segment::arc_from(reversed, r, -turn * step_m_ / r).end_pose();
        before.heading = estimation::wrap_angle(before.heading - std::numbers::pi);
      }
      const Segment seg = turn == 0 ? Segment::line(before.position(), before.heading, step_m_)
                                    : Segment::arc_from(before, r, turn * step_m_ / r);
      bool before_inside = false;
      const std::size_t bkey = lattice_key(before, &before_inside);
      if (!before_inside) continue;
      double cost = 0.0;
      if (!segment_free(seg, &cost)) continue;
      const double g = node.g + cost;
      if (stamp_[bkey] == generation_ && static_cast<double>(best_g_[bkey]) <= g) continue;
      const double hb = heuristic_from_start(before);
      if (!std::isfinite(hb)) continue;
      stamp_[bkey] = generation_;
      best_g_[bkey] = static_cast<float>(g);
      nodes_.push_back({before, g, idx, node.travel + step_m_});
      open.push({g + weight * hb, static_cast<int32_t>(nodes_.size() - 1)});
    }
  }
  if (last < 0) return failure;

  // The Dubins head start -> last node, then one piece per primitive down to the root.
  pieces->clear();
  pieces->push_back(head);
  for (int32_t i = last; nodes_[i].parent >= 0; i = nodes_[i].parent) {
    const Node& n = nodes_[i];
    const Node& p = nodes_[n.parent];
    pieces->push_back(primitive_piece(n.pose, p.pose, n.g - p.g));
  }
  return PlanStatus::kOk;
}

PlanResult Planner::plan(const Pose2& start_in, const Goal& goal) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  PlanResult result;
  auto done = [&](PlanStatus status) {
    result.status = status;
    result.stats.time_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    return std::move(result);
  };
  Pose2 start = start_in;
  if (!finite(start) || !std::isfinite(goal.x) || !std::isfinite(goal.y) ||
      (goal.heading && !std::isfinite(*goal.heading))) {
    return done(PlanStatus::kInvalidInput);
  }
  start.heading = estimation::wrap_angle(start.heading);
  if (!grid_.contains(start.position())) return done(PlanStatus::kStartOutsideMap);
  if (footprint_excess(start, true) <= 0.0) return done(PlanStatus::kStartInObstacle);
  const Eigen::Vector2d goal_xy(goal.x, goal.y);
  if (!grid_.contains(goal_xy)) return done(PlanStatus::kGoalOutsideMap);
  goal_xy_ = goal_xy;
  goal_relaxed_ = false;
  // With the margin a first; else the body alone (goal_escape_m in the params).
  // The headings at which the body fits on the goal (the analytic expansion's candidates).
  auto goal_free = [&](bool escape) {
    if (goal.heading) return footprint_excess({goal.x, goal.y, *goal.heading}, escape) > 0.0;
    goal_headings_.clear();
    for (int k = 0; k < kGoalHeadings; ++k) {
      const double h = k * kTwoPi / kGoalHeadings;
      if (footprint_excess({goal.x, goal.y, h}, escape) > 0.0) goal_headings_.push_back(h);
    }
    return !goal_headings_.empty();
  };
  if (!goal_free(false)) {
    if (params_.goal_escape_m <= 0.0 || !goal_free(true)) {
      return done(PlanStatus::kGoalInObstacle);
    }
    goal_relaxed_ = true;
    result.stats.goal_relaxed = true;
  }

  std::vector<Piece> pieces;
  start_disc_ = params_.search_from_goal;
  start_xy_ = start.position();
  start_pose_ = start;
  t0_ = t0;
  auto search = [&] {
    return params_.search_from_goal ? search_backward(start, goal, result.stats, &pieces)
                                    : search_forward(start, goal, result.stats, &pieces);
  };
  PlanStatus searched = search();
  if (searched == PlanStatus::kNoPath && !goal_relaxed_ && params_.goal_escape_m > 0.0 &&
      goal_free(true)) {
    // Some headings keep the margin at the goal, but none of them can be reached with it
    // (a pocket the teach run ended in, or a stray map point beside its last pose): the goal
    // is then as good as one where no heading keeps it, and is approached the same way,
    // without the margin over its last goal_escape_m. The search space was exhausted, so the
    // second search is bounded by what is left of the expansion and time limits.
    goal_relaxed_ = true;
    result.stats.goal_relaxed = true;
    searched = search();
  }
  result.stats.search_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (searched != PlanStatus::kOk) {
    start_disc_ = false;
    return done(searched);
  }
  for (const Piece& p : pieces) {
    for (const Segment& s : p.segments) result.stats.search_length_m += s.length;
  }
  shorten(pieces, result.stats);
  free_final_heading(pieces, goal, result.stats);
  start_disc_ = false;

  std::vector<Segment> merged;
  for (const Piece& p : pieces) {
    for (const Segment& s : p.segments) append_merged(result.path, merged, s);
  }
  if (merged.size() > params_.max_segments) return done(PlanStatus::kTooManySegments);
  result.path.reserve(params_.max_segments);
  for (const Segment& s : merged) result.path.append(s);
  return done(PlanStatus::kOk);
}

ReplanReason replan_check(const Planner& planner, const Path& path, double s, double cross_track,
                          const ReplanParams& params) {
  if (!(std::abs(cross_track) <= params.max_deviation_m)) return ReplanReason::kDeviation;
  if (!planner.path_free(path, s, s + params.lookahead_m)) return ReplanReason::kBlocked;
  return ReplanReason::kNone;
}

}  // namespace scooter::planning
