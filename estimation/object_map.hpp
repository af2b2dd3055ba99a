// The teach map: object points in world coordinates with 2x2 covariance, built by
// integrating stereo observations (Kidono, Miura, Shirai 2002, section 2.4, Eq. 5-10).
// Fixed capacity, everything allocated at construction; a uniform-grid hash makes the
// cost of integration and look-up depend on the points near the robot, not the map size.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "estimation/observation.hpp"
#include "estimation/pose.hpp"

namespace scooter::estimation {

struct MapParams {
  std::size_t capacity = 100'000;                 // object points, allocated at construction
  std::size_t max_points_per_observation = 2048;  // ids of points seen per observation
  double cell_size_m = 0.25;                      // grid-hash cell edge
  double gate_chi2 = 9.0;                         // Eq. (6): Mahalanobis gate, 3 sigma
  double max_gate_radius_m = 0.5;                 // never search farther for a correspondence
  double interpolation_radius_m = 0.3;            // neighbourhood for bracketing points, Eq. (7-8)
  double interpolation_max_gap_m = 0.4;           // two points farther apart are not one surface
  int interpolation_neighbours = 12;              // nearest neighbours tried in pairs (<= 32)
  int delete_after_misses = 5;                    // N consecutive observations that missed a point
  double visibility_margin_m = 0.1;               // a point is missed only this much (+3 sigma) in
                                                  // front of what was observed in its direction
  bool invalid_direction_is_free = false;  // count a direction with no object as seen-through
  double max_range_m = 6.0;                // points farther than this are not expected seen
  bool interpolation = true;               // Eq. (7-8) on (off: unmatched points are added)
  double verify_baseline_m = 0.5;          // a new point is tentative until an observation
                                           // from a camera this far from the one that found
                                           // it corresponds to it, still within its first gate
  double max_integration_range_m = 6.0;    // observed points farther from the camera are skipped
};

// Stable handle of a map point. The generation changes when a slot is reused, so the id
// of a deleted point never resolves to a later point (the viewpoint history relies on it).
struct PointId {
  uint32_t slot = 0;
  uint32_t generation = 0;  // 0 = no point
  friend bool operator==(const PointId&, const PointId&) = default;
};

struct MapPoint {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();    // world, m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // world, m^2
  uint32_t observations = 1;                             // observations fused into it
  // Not yet seen again from another viewpoint (MapParams::verify_baseline_m). Stereo false
  // matches on repetitive texture are consistent from one place but move with the camera,
  // so they stay tentative: one miss deletes a tentative point, and a finished teach run
  // drops the rest (prune_tentative). Localization uses verified points only.
  bool tentative = false;
};

struct IntegrationStats {
  uint32_t fused = 0;            // corresponded to a map point (Eq. 6) and fused (Eq. 9-10)
  uint32_t interpolated = 0;     // fused with an interpolated point (Eq. 7-8), added
  uint32_t added = 0;            // new object points
  uint32_t deleted = 0;          // missed by N consecutive observations
  uint32_t dropped_invalid = 0;  // NaN/inf or a covariance that is not positive definite
  uint32_t dropped_full = 0;     // map at capacity
  uint32_t skipped_far = 0;      // beyond max_integration_range_m from the camera
  uint32_t verified = 0;         // tentative points seen again from another viewpoint
  bool rejected_pose = false;    // the pose was not finite: nothing integrated
};

class ObjectMap {
 public:
  // Throws std::invalid_argument naming the parameter if one is out of range.
  explicit ObjectMap(const MapParams& params);

  // Integrates one observation made at `pose` (front-wheel pose, robot-frame points).
  // Allocation-free. last_seen() then lists the map points this observation saw.
  IntegrationStats integrate(const StereoObservation& observation, const PoseEstimate& pose);
  std::span<const PointId> last_seen() const { return {seen_.data(), seen_count_}; }

  // Adds a point as it is (map loading); nullopt when full or not finite / not PD.
  std::optional<PointId> insert(const MapPoint& point);
  bool erase(PointId id);
  void clear();
  // Deletes the tentative points: what a teach run leaves when it ends, before the map is
  // saved. Returns how many.
  std::size_t prune_tentative();

  const MapPoint* find(PointId id) const;
  std::size_t size() const { return size_; }
  std::size_t capacity() const { return slots_.size(); }
  const MapParams& params() const { return params_; }
  // What the map allocated at construction (slots, grid hash, seen ids), in bytes.
  std::size_t memory_bytes() const {
    return slots_.capacity() * sizeof(Slot) + buckets_.capacity() * sizeof(int32_t) +
           seen_.capacity() * sizeof(PointId);
  }

  // Visits every point (in slot order) as fn(PointId, const MapPoint&).
  template <class Fn>
  void for_each(Fn&& fn) const {
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      if (slots_[i].live)
        fn(PointId{static_cast<uint32_t>(i), slots_[i].generation}, slots_[i].point);
    }
  }
  // Visits the points whose cells overlap the box [lo, hi] (a superset of the points
  // inside it; callers test what they need). Cost: cells in the box + points in them.
  template <class Fn>
  void for_each_in_box(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, Fn&& fn) const {
    const int32_t x0 = cell_of(lo.x()), x1 = cell_of(hi.x());
    const int32_t y0 = cell_of(lo.y()), y1 = cell_of(hi.y());
    for (int32_t cx = x0; cx <= x1; ++cx) {
      for (int32_t cy = y0; cy <= y1; ++cy) {
        for (int32_t s = buckets_[bucket_of(cx, cy)]; s >= 0;) {
          const Slot& slot = slots_[s];
          const int32_t next = slot.next;  // fn may delete this point
          if (slot.cell_x == cx && slot.cell_y == cy) {
            fn(PointId{static_cast<uint32_t>(s), slot.generation}, slot.point);
          }
          s = next;
        }
      }
    }
  }

 private:
  // 128 bytes a point (issue 8's memory budget): the point itself in double, since the
  // fusion (Eq. 9-10) and the gates work on it; observation numbers in 32 bits (wrapping after
  // 2^32 observations, over six years at 20 Hz, only makes one observation treat a point as
  // its own); the first-gate data of a tentative point in float, since it is only compared
  // against the verification thresholds.
  struct Slot {
    MapPoint point;
    int32_t cell_x = 0, cell_y = 0;
    int32_t next = -1, prev = -1;  // bucket list, or free list (next only)
    uint32_t generation = 0;
    uint32_t created_in = 0;    // observation that created it
    uint32_t confirmed_in = 0;  // last observation that corresponded to it
    uint32_t seen_in = 0;       // last observation that listed it in last_seen()
    uint16_t misses = 0;
    bool live = false;
    // Where a tentative point was found from, and where it was then (its first gate):
    // x, y of each, and the covariance's xx, xy, yy.
    std::array<float, 2> found_from{};
    std::array<float, 2> found_at{};
    std::array<float, 3> found_covariance{};
  };
  static_assert(sizeof(Slot) <= 128, "a map slot is 128 bytes (issue 8's memory budget)");

  int32_t cell_of(double v) const;
  std::size_t bucket_of(int32_t cx, int32_t cy) const;
  std::optional<PointId> add(const MapPoint& point);
  void link(int32_t s);
  void unlink(int32_t s);
  void release(int32_t s);
  void confirm(int32_t s);
  void note_seen(int32_t s);
  bool try_fuse(const Eigen::Vector2d& xo, const Eigen::Matrix2d& cov_o, IntegrationStats& stats);
  bool try_interpolate(const Eigen::Vector2d& xo, const Eigen::Matrix2d& cov_o,
                       IntegrationStats& stats);
  void delete_missed(const StereoObservation& observation, const PoseEstimate& pose,
                     IntegrationStats& stats);

  MapParams params_;
  double inv_cell_;
  std::vector<Slot> slots_;
  std::vector<int32_t> buckets_;
  std::size_t bucket_mask_;
  int32_t free_head_ = -1;
  std::size_t size_ = 0;
  uint32_t observation_ = 0;         // never 0 once one was integrated (0: never seen)
  double max_point_variance_ = 0.0;  // largest eigenvalue of any point ever inserted
  Eigen::Vector2d camera_ = Eigen::Vector2d::Zero();  // this observation's camera, world
  std::vector<PointId> seen_;
  std::size_t seen_count_ = 0;
};

}  // namespace scooter::estimation
