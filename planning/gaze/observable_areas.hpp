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
// (start, width) float pairs in one array. Each point with an area is kept once more,
// compactly (position, map covariance, its sectors' offset), sorted by the cells of a uniform
// grid: the gaze stage gathers the points near a viewpoint from contiguous memory without
// touching the map, and a query is one atan2 and a scan of the point's few sectors. A map
// slot's row gives the point of a PointId (generation-checked). How far the position may be
// from the point is the range check of the gaze stage, not part of the area. The map is
// taken as it was at build time: build again when it changes.
//
// "Consecutive" is refined for a sweeping head: two viewpoints that saw the point with only
// viewpoints in between that did not have it in their field of view (the head looked
// elsewhere) still bound a span, up to bridge_viewpoints in between; a viewpoint that had it
// in view and did not see it (occlusion, or it was not there) breaks the span.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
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
  double cell_size_m = 0.5;    // grid of the point store (coarser when the map is sparse)
};

struct ObservableSector {
  float start_rad = 0.0f;  // [0, 2 pi), world-frame bearing from the point, counter-clockwise
  float width_rad = 0.0f;  // [0, 2 pi]
};

// A map point with an observable area, as the point store keeps it.
struct AreaPoint {
  double x = 0.0, y = 0.0;                 // world, m (the map's at build time)
  double cxx = 0.0, cxy = 0.0, cyy = 0.0;  // Lambda_m, world, m^2
  uint32_t first_sector = 0;
  uint32_t sector_count = 0;
  estimation::PointId id;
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

  // Is `point` observable from a world-frame bearing (from the point) of bearing_rad?
  bool observable_at_bearing(const AreaPoint& point, double bearing_rad) const;

  // Visits the stored points whose cells overlap the box [lo, hi] as fn(const AreaPoint&)
  // (a superset of the points inside it). Allocation-free; cost: cells + points in them.
  template <class Fn>
  void for_each_in_box(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, Fn&& fn) const {
    if (store_.empty()) return;
    const int x0 = cell_x(lo.x()), x1 = cell_x(hi.x());
    const int y0 = cell_y(lo.y()), y1 = cell_y(hi.y());
    for (int cy = y0; cy <= y1; ++cy) {
      const std::size_t row_base = static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx_);
      const uint32_t begin = cell_start_[row_base + static_cast<std::size_t>(x0)];
      const uint32_t end = cell_start_[row_base + static_cast<std::size_t>(x1) + 1];
      for (uint32_t i = begin; i < end; ++i) fn(store_[i]);  // cells of a row are adjacent
    }
  }

  // The merged sectors of a point (empty when unknown), for tests and plots.
  std::span<const ObservableSector> sectors(estimation::PointId id) const;
  // How many teach viewpoints saw the point.
  uint32_t sightings(estimation::PointId id) const;

  std::size_t points() const { return store_.size(); }  // points with a non-empty area
  std::size_t sector_count() const { return sectors_.size(); }
  std::size_t memory_bytes() const;
  const ObservableAreaParams& params() const { return params_; }

 private:
  struct Row {
    uint32_t generation = 0;  // 0 = no area
    uint32_t index = 0;       // into store_
    uint32_t sightings = 0;
  };
  const AreaPoint* find(estimation::PointId id) const;
  bool in_sectors(uint32_t first, uint32_t count, double bearing_rad) const;
  int cell_x(double x) const {
    return std::clamp(static_cast<int>(std::floor((x - origin_x_) * inv_cell_)), 0, nx_ - 1);
  }
  int cell_y(double y) const {
    return std::clamp(static_cast<int>(std::floor((y - origin_y_) * inv_cell_)), 0, ny_ - 1);
  }

  ObservableAreaParams params_;
  std::vector<Row> rows_;  // one per map slot
  std::vector<ObservableSector> sectors_;
  std::vector<AreaPoint> store_;      // sorted by cell
  std::vector<uint32_t> cell_start_;  // nx_ * ny_ + 1 offsets into store_, row-major
  double origin_x_ = 0.0, origin_y_ = 0.0, inv_cell_ = 1.0;
  int nx_ = 1, ny_ = 1;
};

}  // namespace scooter::planning
