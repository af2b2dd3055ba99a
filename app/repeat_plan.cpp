// The repeat phase's prepared state (see repeat_plan.hpp).
#include "app/repeat_plan.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace scooter::app {
namespace {

// The repeat map is only read (localization, gaze, planning): it needs room for what the
// file holds, not the teach run's capacity (a second full-size map and history would
// double the daemon's memory; issue 8's budget).
estimation::MapParams sized_for(estimation::MapParams params,
                                const estimation::MapContents& contents) {
  // A file over the configured capacity is still refused (by restore, with the numbers).
  params.capacity = std::clamp<std::size_t>(contents.points.size(), 1, params.capacity);
  return params;
}

estimation::ViewpointParams sized_for(estimation::ViewpointParams params,
                                      const estimation::MapContents& contents) {
  std::size_t ids = 0;
  for (const estimation::StoredViewpoint& v : contents.viewpoints) ids += v.seen.size();
  params.capacity = std::clamp<std::size_t>(contents.viewpoints.size(), 1, params.capacity);
  params.id_capacity = std::clamp<std::size_t>(ids, 1, params.id_capacity);
  return params;
}

}  // namespace

RepeatPlan::RepeatPlan(const estimation::MapContents& contents,
                       const estimation::MapParams& map_params,
                       const estimation::ViewpointParams& viewpoint_params,
                       const estimation::StereoParams& stereo, const RepeatOptions& options)
    : map_(sized_for(map_params, contents)), history_(sized_for(viewpoint_params, contents)) {
  build(contents, nullptr, stereo, options);
}

RepeatPlan::RepeatPlan(estimation::MapContents&& contents, const estimation::MapParams& map_params,
                       const estimation::ViewpointParams& viewpoint_params,
                       const estimation::StereoParams& stereo, const RepeatOptions& options)
    : map_(sized_for(map_params, contents)), history_(sized_for(viewpoint_params, contents)) {
  build(contents, &contents, stereo, options);
}

void RepeatPlan::build(const estimation::MapContents& contents, estimation::MapContents* owned,
                       const estimation::StereoParams& stereo, const RepeatOptions& options) {
  if (contents.points.empty()) throw std::runtime_error("the map has no object points");
  estimation::restore(contents, map_, history_);
  if (options.reference_planes) planes_ = estimation::fit_reference_planes(map_, options.planes);
  // The grid covers the map and the footprint along the taught path: behind the robot the
  // camera may never have looked (no points), and outside the grid counts as occupied.
  std::vector<Eigen::Vector2d> include;
  const planning::FootprintParams& fp = options.planner.footprint;
  const double half_w = 0.5 * options.grid.robot_width_m;
  auto add_footprint = [&](const Eigen::Vector3d& pose) {
    const Eigen::Vector2d dir(std::cos(pose.z()), std::sin(pose.z()));
    const Eigen::Vector2d nrm(-dir.y(), dir.x());
    const Eigen::Vector2d front = pose.head<2>() + fp.front_overhang_m * dir;
    const Eigen::Vector2d rear = pose.head<2>() - (fp.length_m - fp.front_overhang_m) * dir;
    for (const Eigen::Vector2d& end : {front, rear}) {
      include.push_back(end + half_w * nrm);
      include.push_back(end - half_w * nrm);
    }
  };
  for (const estimation::TaughtPathPose& p : contents.path) add_footprint(p.pose);
  for (const estimation::StoredViewpoint& v : contents.viewpoints) add_footprint(v.pose.mean);
  planning::GridMap::Build build = planning::GridMap::from_map(map_, options.grid, include);
  if (!build.grid) throw std::runtime_error("cannot build the planning grid: " + build.message);
  // Only what the teach run saw is free: the lines of sight from each viewpoint to the
  // points it saw, and a corridor along the taught path. The rest is unknown and counts as
  // occupied (an obstacle never seen, like a thin partition, must not be driven through).
  const planning::GridMap& geometry = *build.grid;
  planning::GridMap grid(geometry.origin(), geometry.nx(), geometry.ny(), options.grid);
  const double res = grid.resolution();
  // Where the body was during teach is free: the person drove there without touching
  // anything. A map point inside that swept area is a mapping error (a mismatch placed on
  // the floor ahead), and the teach route itself must stay drivable, so such points mark
  // nothing and the swept cells are freed after everything else is marked.
  std::vector<uint8_t> swept(grid.cells(), 0);
  const auto cell_index = [&](const Eigen::Vector2d& q) -> std::ptrdiff_t {
    const int ix = grid.cell_x(q.x()), iy = grid.cell_y(q.y());
    if (ix < 0 || iy < 0 || ix >= grid.nx() || iy >= grid.ny()) return -1;
    return static_cast<std::ptrdiff_t>(iy) * grid.nx() + ix;
  };
  for (const estimation::TaughtPathPose& tp : contents.path) {
    const Eigen::Vector2d dir(std::cos(tp.pose.z()), std::sin(tp.pose.z()));
    const Eigen::Vector2d nrm(-dir.y(), dir.x());
    const Eigen::Vector2d rear = tp.pose.head<2>() - (fp.length_m - fp.front_overhang_m) * dir;
    const int nu = static_cast<int>(std::ceil(fp.length_m / (0.5 * res)));
    const int nv = static_cast<int>(std::ceil(2.0 * half_w / (0.5 * res)));
    for (int i = 0; i <= nu; ++i) {
      for (int j = 0; j <= nv; ++j) {
        const Eigen::Vector2d q =
            rear + (fp.length_m * i / nu) * dir + (-half_w + 2.0 * half_w * j / nv) * nrm;
        const std::ptrdiff_t k = cell_index(q);
        if (k >= 0) swept[static_cast<std::size_t>(k)] = 1;
      }
    }
  }
  map_.for_each([&](estimation::PointId, const estimation::MapPoint& p) {
    const std::ptrdiff_t k = cell_index(p.position);
    if (k >= 0 && swept[static_cast<std::size_t>(k)]) {
      ++points_in_swept_area_;
      return;
    }
    grid.mark_ellipse(p.position, p.covariance);
  });
  std::vector<uint8_t>& known = known_;
  known.assign(grid.cells(), 0);
  const auto set_known = [&](const Eigen::Vector2d& q) {
    const int ix = grid.cell_x(q.x()), iy = grid.cell_y(q.y());
    if (ix < 0 || iy < 0 || ix >= grid.nx() || iy >= grid.ny()) return;
    known[static_cast<std::size_t>(iy) * grid.nx() + ix] = 1;
  };
  for (const estimation::StoredViewpoint& v : contents.viewpoints) {
    const double c = std::cos(v.pose.mean.z()), sn = std::sin(v.pose.mean.z());
    const Eigen::Vector2d camera =
        v.pose.mean.head<2>() +
        Eigen::Vector2d(c * stereo.head_offset_m.x() - sn * stereo.head_offset_m.y(),
                        sn * stereo.head_offset_m.x() + c * stereo.head_offset_m.y());
    for (const uint32_t index : v.seen) {
      if (index >= contents.points.size()) continue;
      const Eigen::Vector2d d = contents.points[index].position - camera;
      const double length = d.norm() - 0.1;  // stop short of the surface
      for (double u = 0.0; u < length; u += 0.5 * res) set_known(camera + d * (u / d.norm()));
    }
  }
  // The points and what each viewpoint saw are in map_ and history_ now.
  if (owned != nullptr) {
    std::vector<estimation::MapPoint>().swap(owned->points);
    for (estimation::StoredViewpoint& v : owned->viewpoints) std::vector<uint32_t>().swap(v.seen);
  }
  // The corridor: a disc around every point of the footprint's centre line along the taught
  // path, each grid cell the centre line passes carved once (poses come every cycle).
  const double corridor = options.known_corridor_m;
  std::vector<Eigen::Vector2d> offsets;  // cells of the disc, relative to its centre
  for (double dx = -corridor; dx <= corridor; dx += res) {
    for (double dy = -corridor; dy <= corridor; dy += res) {
      if (dx * dx + dy * dy <= corridor * corridor) offsets.emplace_back(dx, dy);
    }
  }
  std::vector<uint8_t> centre_done(grid.cells(), 0);
  const auto carve_corridor = [&](const Eigen::Vector3d& pose) {
    const Eigen::Vector2d dir(std::cos(pose.z()), std::sin(pose.z()));
    const Eigen::Vector2d rear = pose.head<2>() - (fp.length_m - fp.front_overhang_m) * dir;
    for (double u = 0.0; u <= fp.length_m; u += res) {
      const Eigen::Vector2d centre = rear + u * dir;
      const int ix = grid.cell_x(centre.x()), iy = grid.cell_y(centre.y());
      if (ix < 0 || iy < 0 || ix >= grid.nx() || iy >= grid.ny()) continue;
      uint8_t& done = centre_done[static_cast<std::size_t>(iy) * grid.nx() + ix];
      if (done) continue;
      done = 1;
      for (const Eigen::Vector2d& d : offsets) set_known(centre + d);
    }
  };
  for (const estimation::TaughtPathPose& p : contents.path) carve_corridor(p.pose);
  for (int iy = 0; iy < grid.ny(); ++iy) {
    for (int ix = 0; ix < grid.nx(); ++ix) {
      const std::size_t k = static_cast<std::size_t>(iy) * grid.nx() + ix;
      if (swept[k]) {
        grid.clear_cell(ix, iy);
      } else if (!known[k]) {
        grid.mark_cell(ix, iy);
      }
    }
  }
  grid.finish();
  grid_ = std::make_shared<const planning::GridMap>(std::move(grid));
  const planning::ViewModel view(stereo);
  areas_ = std::make_unique<planning::ObservableAreas>(map_, history_, view, options.areas);
  gaze_ = std::make_unique<planning::GazeSelector>(map_, *areas_, stereo, options.gaze);
  worker_ = std::make_unique<planning::PlannerWorker>(grid_, options.planner);
  if (!contents.path.empty()) {
    default_goal_ = contents.path.back().pose;
  } else if (!contents.viewpoints.empty()) {
    default_goal_ = contents.viewpoints.back().pose.mean;
  }
}

RepeatPlan::~RepeatPlan() = default;

const char* RepeatPlan::goal_problem(double x, double y) const {
  const Eigen::Vector2d goal(x, y);
  if (!std::isfinite(x) || !std::isfinite(y)) return "goal is not finite";
  if (!grid_->contains(goal)) return "goal is outside the map";
  // On an object point's 3-sigma ellipse: on an obstacle the map knows.
  bool on_point = false;
  const Eigen::Vector2d r(0.5, 0.5);
  map_.for_each_in_box(goal - r, goal + r, [&](estimation::PointId, const estimation::MapPoint& p) {
    const Eigen::Vector2d d = goal - p.position;
    on_point = on_point || d.dot(p.covariance.inverse() * d) <= 9.0 ||
               d.norm() < 0.5 * grid_->resolution();
  });
  if (on_point) return "goal is inside an obstacle";
  const int ix = grid_->cell_x(x), iy = grid_->cell_y(y);
  if (known_[static_cast<std::size_t>(iy) * grid_->nx() + ix] == 0)
    return "goal is where the teach run saw nothing (unknown space counts as an obstacle)";
  return "";
}

}  // namespace scooter::app
