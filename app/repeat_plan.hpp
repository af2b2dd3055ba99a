// What a repeat run drives on: the taught map (its own copy), the planning grid built from
// it, the observable areas and the gaze selector over it, and the planner's worker thread
// (Kidono, Miura, Shirai 2002, section 3). Built by an ordinary thread (it allocates and
// takes time: grid, distance transform, areas), then handed to the loop, which only reads it
// and talks to the worker through its lock-free buffers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "estimation/map_file.hpp"
#include "estimation/object_map.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/viewpoint_history.hpp"
#include "planning/follower.hpp"
#include "planning/gaze/gaze_params.hpp"
#include "planning/gaze/gaze_selector.hpp"
#include "planning/gaze/observable_areas.hpp"
#include "planning/gaze/viewpoint_planner.hpp"
#include "planning/grid_map.hpp"
#include "planning/planner.hpp"
#include "planning/planner_worker.hpp"

namespace scooter::app {

// The planning.* and gaze.* keys as the repeat phase needs them (daemon_options.cpp).
struct RepeatOptions {
  planning::GridParams grid;
  planning::PlannerParams planner;
  planning::FollowerParams follower;
  planning::GazeParams gaze;
  planning::ObservableAreaParams areas;
  planning::ViewpointPlanParams viewpoints;
  double replan_deviation_m = 0.5;
  // Free space the planner may use: the teach run's lines of sight, and within this distance
  // of the taught path's footprint centre line. Everything else is unknown (occupied).
  double known_corridor_m = 2.0;
  // Landmarks (issue 9): the taught map's reference planes are fitted with the plan (they
  // allocate) when landmarks.enabled.
  bool reference_planes = false;
  estimation::ReferencePlaneParams planes;
};

class RepeatPlan {
 public:
  // Everything from the teach result. Throws std::runtime_error saying what is wrong (an
  // empty map, a map that does not fit, a grid that cannot be built).
  RepeatPlan(const estimation::MapContents& contents, const estimation::MapParams& map_params,
             const estimation::ViewpointParams& viewpoint_params,
             const estimation::StereoParams& stereo, const RepeatOptions& options);
  // The same, taking the contents over: their points and the viewpoints' point lists are freed
  // as soon as the map, the history and the known cells have them, before the observable
  // areas, the gaze selector and the planner's search structures are allocated (a 100k-point
  // map is then never held three times; issue 8's memory budget).
  RepeatPlan(estimation::MapContents&& contents, const estimation::MapParams& map_params,
             const estimation::ViewpointParams& viewpoint_params,
             const estimation::StereoParams& stereo, const RepeatOptions& options);
  ~RepeatPlan();
  // The selector and the worker refer to the members: neither copied nor moved.
  RepeatPlan(const RepeatPlan&) = delete;
  RepeatPlan& operator=(const RepeatPlan&) = delete;

  const estimation::ObjectMap& map() const { return map_; }
  const planning::GridMap& grid() const { return *grid_; }
  planning::PlannerWorker& planner() { return *worker_; }
  planning::GazeSelector& gaze() { return *gaze_; }
  const planning::ObservableAreas& areas() const { return *areas_; }
  // The taught map's reference planes (Moon et al. sec. 3.1; empty unless asked for).
  std::span<const estimation::ReferencePlane> reference_planes() const { return planes_; }
  // The taught path's last pose: where "repeat" goes when no goal is given.
  const Eigen::Vector3d& default_goal() const { return default_goal_; }
  // Why a goal cannot be driven to (outside the map's grid, or on an obstacle); empty when
  // it may be. Whether the footprint fits there with its margins is the planner's answer.
  // Static text, for the loop's command results.
  const char* goal_problem(double x, double y) const;
  // Map points left out of the grid because they lie where the body was during teach
  // (mapping errors: the route was driven through them).
  std::size_t points_in_swept_area() const { return points_in_swept_area_; }
  // The visual map loaded with this map (VisualRelocalizer::reserve_tag(); 0: none). Set by
  // the loader before the plan is offered to the loop.
  uint64_t visual_map_tag() const { return visual_map_tag_; }
  void set_visual_map_tag(uint64_t tag) { visual_map_tag_ = tag; }

 private:
  // `owned`: the contents to free once they are no longer needed (null: the caller's).
  void build(const estimation::MapContents& contents, estimation::MapContents* owned,
             const estimation::StereoParams& stereo, const RepeatOptions& options);

  estimation::ObjectMap map_;
  estimation::ViewpointHistory history_;
  std::shared_ptr<const planning::GridMap> grid_;
  std::vector<uint8_t> known_;  // per grid cell: seen free by the teach run
  std::unique_ptr<planning::ObservableAreas> areas_;
  std::unique_ptr<planning::GazeSelector> gaze_;
  std::unique_ptr<planning::PlannerWorker> worker_;
  Eigen::Vector3d default_goal_ = Eigen::Vector3d::Zero();
  std::size_t points_in_swept_area_ = 0;
  uint64_t visual_map_tag_ = 0;
  std::vector<estimation::ReferencePlane> planes_;
};

}  // namespace scooter::app
