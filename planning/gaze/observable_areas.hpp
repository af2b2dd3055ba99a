// Observable areas of the map points (Kidono, Miura, Shirai 2002, sec. 3.2.1, Fig. 9): from
// where in the repeat run each object point can be expected to be seen again, built once
// from the teach run's viewpoint history, off the loop.
//
// Representation. The paper assumes a point is observable (a) on the line from the point
// to each past viewpoint that saw it and (b) anywhere between two consecutive viewpoints
// that both saw it. Both are directions as seen from the point, so a point's observable
// area is a set of angular sectors around the point in the world frame: a ray of (a) is a
// sector of width 2 * tolerance about the bearing to that viewpoint's stereo centre, a span
// of (b) the shorter arc between the bearings to the two viewpoints, widened by the same
// tolerance. The sectors of a point are merged (overlaps and the wrap at 2 pi) and stored as
// (start, width) float pairs in one array, indexed per map slot (compressed rows): a query
// is a generation check, one atan2 from the stored point position and a scan of that point's few
// sectors. How far the position may be from the point is the range check of the gaze stage, not
// part of the area.
//
// "Consecutive" is refined for a sweeping head: two viewpoints that saw the point with only
// viewpoints in between that did not have it in their field of view (the head looked
// elsewhere) still bound a span, up to bridge_viewpoints in between; a viewpoint that had it
// in view and did not see it (occlusion, or it was not there) breaks the span.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/viewpoint_history.hpp"
#include "planning/gaze/view_model.hpp"

namespace scooter::planning {

struct ObservableAreaParams {
  double tolerance_rad = 3.0 * std::numbers::pi / 180.0;  // half-width added to rays and spans
  int bridge_viewpoints = 40;  // most viewpoints between two sightings that bound a span
};

struct ObservableSector {
  float start_rad = 0.0f;  // [0, 2 pi), world-frame bearing from the point, counter-clockwise
  float width_rad = 0.0f;  // [0, 2 pi]
};

class ObservableAreas {
 public:
  // Builds the areas of every point of `map` from `history` (ids of deleted points are
  // ignored). The stereo model says which viewpoints had a point in view (bridging).
  // Allocates; throws std::invalid_argument naming a bad parameter.
  ObservableAreas(const estimation::ObjectMap& map, const estimation::ViewpointHistory& history,
                  const ViewModel& view, const ObservableAreaParams& params);

  // Is point `id` expected observable from world position `from` (the stereo centre)?
  // False for an id the areas do not know (deleted, reused slot, never seen). Allocation-free.
  bool observable(estimation::PointId id, const Eigen::Vector2d& from) const;
  // The same for a world-frame bearing from the point (saves the atan2 when the caller has
  // the bearing from the other end: bearing from the point = bearing to it + pi).
  bool observable_at_bearing(estimation::PointId id, double bearing_rad) const;

  // The merged sectors of a point (empty when unknown), for tests and plots.
  std::span<const ObservableSector> sectors(estimation::PointId id) const;
  // How many teach viewpoints saw the point.
  uint32_t sightings(estimation::PointId id) const;

  std::size_t points() const { return points_; }  // points with a non-empty area
  std::size_t sector_count() const { return sectors_.size(); }
  std::size_t memory_bytes() const;
  const ObservableAreaParams& params() const { return params_; }

 private:
  struct Row {
    uint32_t generation = 0;  // 0 = no area
    uint32_t first = 0;       // into sectors_
    uint32_t count = 0;
    uint32_t sightings = 0;
    double x = 0.0, y = 0.0;  // the point's position when the areas were built
  };
  const Row* row(estimation::PointId id) const;
  bool in_sectors(const Row& r, double bearing_rad) const;

  ObservableAreaParams params_;
  std::vector<Row> rows_;  // one per map slot
  std::vector<ObservableSector> sectors_;
  std::size_t points_ = 0;
};

}  // namespace scooter::planning
