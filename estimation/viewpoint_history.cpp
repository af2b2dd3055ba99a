// Bounded, allocation-free store of the teach viewpoints and the map points each saw.
#include "estimation/viewpoint_history.hpp"

#include <stdexcept>
#include <string>

namespace scooter::estimation {

ViewpointHistory::ViewpointHistory(const ViewpointParams& params) : params_(params) {
  if (params.capacity == 0 || params.capacity > (1u << 30)) {
    throw std::invalid_argument("viewpoint history: capacity must be in 1..2^30, got " +
                                std::to_string(params.capacity));
  }
  if (params.id_capacity == 0 || params.id_capacity > (1u << 31)) {
    throw std::invalid_argument("viewpoint history: id_capacity must be in 1..2^31, got " +
                                std::to_string(params.id_capacity));
  }
  viewpoints_.reserve(params.capacity);
  ids_.reserve(params.id_capacity);
}

bool ViewpointHistory::add(int64_t timestamp_ns, const PoseEstimate& pose, double pan_rad,
                           std::span<const PointId> seen) {
  if (viewpoints_.size() >= params_.capacity || ids_.size() + seen.size() > params_.id_capacity) {
    ++refused_;
    return false;
  }
  Viewpoint vp;
  vp.timestamp_ns = timestamp_ns;
  vp.pose = pose;
  vp.pan_rad = pan_rad;
  vp.first_id = static_cast<uint32_t>(ids_.size());
  vp.id_count = static_cast<uint32_t>(seen.size());
  ids_.insert(ids_.end(), seen.begin(), seen.end());  // within the reserved capacity
  viewpoints_.push_back(vp);
  return true;
}

std::size_t ViewpointHistory::prune(const ObjectMap& map) {
  std::size_t write = 0, removed = 0;
  for (Viewpoint& vp : viewpoints_) {
    const std::size_t begin = vp.first_id;
    vp.first_id = static_cast<uint32_t>(write);
    for (std::size_t i = begin; i < begin + vp.id_count; ++i) {
      if (map.find(ids_[i]) != nullptr) {
        ids_[write++] = ids_[i];
      } else {
        ++removed;
      }
    }
    vp.id_count = static_cast<uint32_t>(write - vp.first_id);
  }
  ids_.resize(write);
  return removed;
}

void ViewpointHistory::clear() {
  viewpoints_.clear();
  ids_.clear();
  refused_ = 0;
}

}  // namespace scooter::estimation
