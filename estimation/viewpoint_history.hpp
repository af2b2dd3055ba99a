// The viewpoints of a teach run: for every integrated observation the robot pose with its
// covariance, the pan angle, and which map points it saw. The repeat phase uses it to
// predict what a gaze direction will observe (Kidono, Miura, Shirai 2002, section 3.2.1).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/pose.hpp"

namespace scooter::estimation {

struct ViewpointParams {
  std::size_t capacity = 20'000;        // viewpoints (about 17 min at 20 Hz)
  std::size_t id_capacity = 4'000'000;  // point ids over all viewpoints
};

struct Viewpoint {
  int64_t timestamp_ns = 0;
  PoseEstimate pose;
  double pan_rad = 0.0;
  uint32_t first_id = 0;  // into the shared id store
  uint32_t id_count = 0;
};

// Bounded: everything is allocated at construction; when full, add() refuses and counts.
// Point ids are generation-checked (PointId), so the id of a point the map deleted never
// resolves to another point; prune() drops such ids (before saving, outside the loop).
class ViewpointHistory {
 public:
  // Throws std::invalid_argument naming the parameter if one is out of range.
  explicit ViewpointHistory(const ViewpointParams& params);

  // Allocation-free. False (and counted) when the viewpoints or the id store are full.
  bool add(int64_t timestamp_ns, const PoseEstimate& pose, double pan_rad,
           std::span<const PointId> seen);

  std::size_t size() const { return viewpoints_.size(); }
  const Viewpoint& operator[](std::size_t i) const { return viewpoints_[i]; }
  std::span<const PointId> seen(std::size_t i) const {
    return {ids_.data() + viewpoints_[i].first_id, viewpoints_[i].id_count};
  }
  std::size_t id_count() const { return ids_.size(); }
  std::size_t capacity() const { return params_.capacity; }
  std::size_t id_capacity() const { return params_.id_capacity; }
  uint64_t refused() const { return refused_; }

  // Removes the ids of points no longer in `map`, keeping order. Returns how many.
  std::size_t prune(const ObjectMap& map);
  void clear();

 private:
  ViewpointParams params_;
  std::vector<Viewpoint> viewpoints_;  // reserved to capacity
  std::vector<PointId> ids_;           // reserved to id_capacity
  uint64_t refused_ = 0;
};

}  // namespace scooter::estimation
