// Map integration of Kidono, Miura, Shirai 2002, section 2.4: correspondence by the
// Mahalanobis gate (Eq. 6), interpolated corresponding points (Eq. 7-8), maximum-
// likelihood fusion (Eq. 9-10), and deletion of points that observations keep missing.
#include "estimation/object_map.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace scooter::estimation {
namespace {

constexpr int kMaxNeighbours = 32;

double largest_eigenvalue(const Eigen::Matrix2d& m) {
  const double mean = 0.5 * (m(0, 0) + m(1, 1));
  const double half_diff = 0.5 * (m(0, 0) - m(1, 1));
  return mean + std::sqrt(half_diff * half_diff + m(0, 1) * m(0, 1));
}

bool positive_definite(const Eigen::Matrix2d& m) {
  return m(0, 0) > 0.0 && m(1, 1) > 0.0 && m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0) > 0.0 &&
         std::abs(m(0, 1) - m(1, 0)) <= 1e-9 * (m(0, 0) + m(1, 1));
}

bool finite_point(const MapPoint& p) {
  return p.position.allFinite() && p.covariance.allFinite();
}

double mahalanobis_squared(const Eigen::Vector2d& d, const Eigen::Matrix2d& cov) {
  const double det = cov(0, 0) * cov(1, 1) - cov(0, 1) * cov(1, 0);
  if (!(det > 0.0)) return std::numeric_limits<double>::infinity();
  // d^T cov^-1 d with the closed-form 2x2 inverse.
  return (cov(1, 1) * d.x() * d.x() - (cov(0, 1) + cov(1, 0)) * d.x() * d.y() +
          cov(0, 0) * d.y() * d.y()) /
         det;
}

std::array<float, 2> to_float(const Eigen::Vector2d& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y())};
}

Eigen::Vector2d to_double(const std::array<float, 2>& v) {
  return {static_cast<double>(v[0]), static_cast<double>(v[1])};
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("object map: " + what);
}

}  // namespace

ObjectMap::ObjectMap(const MapParams& params) : params_(params) {
  require(params.capacity > 0 && params.capacity < (1u << 30),
          "capacity must be in 1..2^30, got " + std::to_string(params.capacity));
  require(params.max_points_per_observation > 0, "max_points_per_observation must be > 0");
  require(std::isfinite(params.cell_size_m) && params.cell_size_m > 0.0,
          "cell_size_m must be > 0, got " + std::to_string(params.cell_size_m));
  require(std::isfinite(params.gate_chi2) && params.gate_chi2 > 0.0,
          "gate_chi2 must be > 0, got " + std::to_string(params.gate_chi2));
  require(std::isfinite(params.max_gate_radius_m) && params.max_gate_radius_m > 0.0,
          "max_gate_radius_m must be > 0, got " + std::to_string(params.max_gate_radius_m));
  require(std::isfinite(params.interpolation_radius_m) && params.interpolation_radius_m >= 0.0,
          "interpolation_radius_m must be >= 0");
  require(std::isfinite(params.interpolation_max_gap_m) && params.interpolation_max_gap_m >= 0.0,
          "interpolation_max_gap_m must be >= 0");
  require(params.interpolation_neighbours >= 0 && params.interpolation_neighbours <= kMaxNeighbours,
          "interpolation_neighbours must be in 0..32, got " +
              std::to_string(params.interpolation_neighbours));
  require(
      params.delete_after_misses >= 1 && params.delete_after_misses < 65535,
      "delete_after_misses must be in 1..65534, got " + std::to_string(params.delete_after_misses));
  require(std::isfinite(params.visibility_margin_m) && params.visibility_margin_m >= 0.0,
          "visibility_margin_m must be >= 0");
  require(std::isfinite(params.max_range_m) && params.max_range_m > 0.0,
          "max_range_m must be > 0, got " + std::to_string(params.max_range_m));
  require(std::isfinite(params.verify_baseline_m) && params.verify_baseline_m >= 0.0,
          "verify_baseline_m must be >= 0, got " + std::to_string(params.verify_baseline_m));
  require(
      std::isfinite(params.max_integration_range_m) && params.max_integration_range_m > 0.0,
      "max_integration_range_m must be > 0, got " + std::to_string(params.max_integration_range_m));

  inv_cell_ = 1.0 / params.cell_size_m;
  slots_.resize(params.capacity);
  std::size_t buckets = 1;
  while (buckets < 2 * params.capacity) buckets <<= 1;
  buckets_.assign(buckets, -1);
  bucket_mask_ = buckets - 1;
  seen_.resize(params.max_points_per_observation);
  clear();
}

static_assert(sizeof(MapPoint) <= 64, "a map point is 64 bytes");

void ObjectMap::clear() {
  std::fill(buckets_.begin(), buckets_.end(), -1);
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    slots_[i].live = false;
    slots_[i].next = i + 1 < slots_.size() ? static_cast<int32_t>(i + 1) : -1;
  }
  free_head_ = 0;
  size_ = 0;
  max_point_variance_ = 0.0;
  seen_count_ = 0;
}

int32_t ObjectMap::cell_of(double v) const {
  const double c = std::floor(v * inv_cell_);
  // Clamp so that a far-away (but finite) coordinate cannot overflow the cell index.
  return static_cast<int32_t>(std::clamp(c, -1.0e9, 1.0e9));
}

std::size_t ObjectMap::bucket_of(int32_t cx, int32_t cy) const {
  const auto h = static_cast<uint64_t>(static_cast<uint32_t>(cx)) * 0x9E3779B97F4A7C15ull ^
                 static_cast<uint64_t>(static_cast<uint32_t>(cy)) * 0xC2B2AE3D27D4EB4Full;
  return static_cast<std::size_t>(h ^ (h >> 29)) & bucket_mask_;
}

void ObjectMap::link(int32_t s) {
  Slot& slot = slots_[s];
  slot.cell_x = cell_of(slot.point.position.x());
  slot.cell_y = cell_of(slot.point.position.y());
  int32_t& head = buckets_[bucket_of(slot.cell_x, slot.cell_y)];
  slot.prev = -1;
  slot.next = head;
  if (head >= 0) slots_[head].prev = s;
  head = s;
}

void ObjectMap::unlink(int32_t s) {
  Slot& slot = slots_[s];
  if (slot.prev >= 0) {
    slots_[slot.prev].next = slot.next;
  } else {
    buckets_[bucket_of(slot.cell_x, slot.cell_y)] = slot.next;
  }
  if (slot.next >= 0) slots_[slot.next].prev = slot.prev;
  slot.next = slot.prev = -1;
}

std::optional<PointId> ObjectMap::add(const MapPoint& point) {
  if (free_head_ < 0) return std::nullopt;
  const int32_t s = free_head_;
  Slot& slot = slots_[s];
  free_head_ = slot.next;
  slot.point = point;
  slot.live = true;
  ++slot.generation;
  if (slot.generation == 0) slot.generation = 1;
  slot.created_in = observation_;
  slot.confirmed_in = observation_;
  slot.seen_in = 0;
  slot.misses = 0;
  slot.found_from = to_float(camera_);
  slot.found_at = to_float(point.position);
  slot.found_covariance = {static_cast<float>(point.covariance(0, 0)),
                           static_cast<float>(point.covariance(0, 1)),
                           static_cast<float>(point.covariance(1, 1))};
  link(s);
  ++size_;
  max_point_variance_ =
      std::min(std::max(max_point_variance_, largest_eigenvalue(point.covariance)),
               params_.max_gate_radius_m * params_.max_gate_radius_m);
  return PointId{static_cast<uint32_t>(s), slot.generation};
}

std::optional<PointId> ObjectMap::insert(const MapPoint& point) {
  if (!finite_point(point) || !positive_definite(point.covariance)) return std::nullopt;
  return add(point);
}

bool ObjectMap::erase(PointId id) {
  if (find(id) == nullptr) return false;
  release(static_cast<int32_t>(id.slot));
  return true;
}

std::size_t ObjectMap::prune_tentative() {
  std::size_t pruned = 0;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i].live && slots_[i].point.tentative) {
      release(static_cast<int32_t>(i));
      ++pruned;
    }
  }
  return pruned;
}

void ObjectMap::release(int32_t s) {
  unlink(s);
  slots_[s].live = false;
  slots_[s].next = free_head_;
  free_head_ = s;
  --size_;
}

const MapPoint* ObjectMap::find(PointId id) const {
  if (id.slot >= slots_.size()) return nullptr;
  const Slot& slot = slots_[id.slot];
  return slot.live && slot.generation == id.generation ? &slot.point : nullptr;
}

void ObjectMap::confirm(int32_t s) {
  slots_[s].confirmed_in = observation_;
  slots_[s].misses = 0;
}

void ObjectMap::note_seen(int32_t s) {
  Slot& slot = slots_[s];
  if (slot.seen_in == observation_) return;
  slot.seen_in = observation_;
  if (seen_count_ < seen_.size()) {
    seen_[seen_count_++] = PointId{static_cast<uint32_t>(s), slot.generation};
  }
}

// Kidono Eq. (6): the map point with the smallest Mahalanobis distance within the gate,
// then Eq. (9-10): the maximum-likelihood fusion, written in the equivalent gain form
// x = x_m + K (x_o - x_m), Lambda = (I - K) Lambda_m with K = Lambda_m (Lambda_m + Lambda_o)^-1.
bool ObjectMap::try_fuse(const Eigen::Vector2d& xo, const Eigen::Matrix2d& cov_o,
                         IntegrationStats& stats) {
  const double radius =
      std::min(params_.max_gate_radius_m,
               std::sqrt(params_.gate_chi2 * (largest_eigenvalue(cov_o) + max_point_variance_)));
  const Eigen::Vector2d r(radius, radius);
  int32_t best = -1;
  double best_d2 = params_.gate_chi2;
  for_each_in_box(xo - r, xo + r, [&](PointId id, const MapPoint& m) {
    if (slots_[id.slot].created_in == observation_) return;  // same-view points are correlated
    const double d2 = mahalanobis_squared(xo - m.position, cov_o + m.covariance);
    if (d2 <= best_d2) {
      best_d2 = d2;
      best = static_cast<int32_t>(id.slot);
    }
  });
  if (best < 0) return false;

  Slot& slot = slots_[best];
  const Eigen::Matrix2d gain = slot.point.covariance * (slot.point.covariance + cov_o).inverse();
  slot.point.position += gain * (xo - slot.point.position);
  Eigen::Matrix2d fused = (Eigen::Matrix2d::Identity() - gain) * slot.point.covariance;
  slot.point.covariance = 0.5 * (fused + fused.transpose());
  ++slot.point.observations;
  // Seen again from elsewhere, and still where it was first found: a real surface point.
  if (slot.point.tentative && (camera_ - to_double(slot.found_from)).squaredNorm() >=
                                  params_.verify_baseline_m * params_.verify_baseline_m) {
    Eigen::Matrix2d first_gate;
    first_gate << slot.found_covariance[0], slot.found_covariance[1], slot.found_covariance[1],
        slot.found_covariance[2];
    if (mahalanobis_squared(slot.point.position - to_double(slot.found_at), first_gate) <=
        params_.gate_chi2) {
      slot.point.tentative = false;
      ++stats.verified;
    }
  }
  if (cell_of(slot.point.position.x()) != slot.cell_x ||
      cell_of(slot.point.position.y()) != slot.cell_y) {
    unlink(best);
    link(best);
  }
  confirm(best);
  note_seen(best);
  ++stats.fused;
  return true;
}

// Kidono Eq. (7-8): no map point corresponds, but two neighbours on either side lie on
// one smooth surface; the corresponding point is the one on the segment x1-x2 nearest to
// the observation in the Mahalanobis sense. It is fused with the observation (Eq. 9-10)
// and added as a new point.
bool ObjectMap::try_interpolate(const Eigen::Vector2d& xo, const Eigen::Matrix2d& cov_o,
                                IntegrationStats& stats) {
  if (params_.interpolation_neighbours < 2 || params_.interpolation_radius_m <= 0.0) return false;
  struct Neighbour {
    int32_t slot;
    double dist2;
  };
  std::array<Neighbour, kMaxNeighbours> near{};
  int count = 0;
  const int limit = params_.interpolation_neighbours;
  const double radius2 = params_.interpolation_radius_m * params_.interpolation_radius_m;
  const Eigen::Vector2d r(params_.interpolation_radius_m, params_.interpolation_radius_m);
  for_each_in_box(xo - r, xo + r, [&](PointId id, const MapPoint& m) {
    if (slots_[id.slot].created_in == observation_) return;
    const double d2 = (m.position - xo).squaredNorm();
    if (d2 > radius2) return;
    if (count == limit && d2 >= near[count - 1].dist2) return;
    int i = count < limit ? count++ : count - 1;  // insertion into the sorted K nearest
    while (i > 0 && near[i - 1].dist2 > d2) {
      near[i] = near[i - 1];
      --i;
    }
    near[i] = {static_cast<int32_t>(id.slot), d2};
  });
  if (count < 2) return false;

  const double max_gap2 = params_.interpolation_max_gap_m * params_.interpolation_max_gap_m;
  double best_d2 = params_.gate_chi2;
  Eigen::Vector2d best_x = Eigen::Vector2d::Zero();
  Eigen::Matrix2d best_cov = Eigen::Matrix2d::Zero();
  int32_t best_a = -1, best_b = -1;
  for (int a = 0; a < count; ++a) {
    const MapPoint& p1 = slots_[near[a].slot].point;
    for (int b = a + 1; b < count; ++b) {
      const MapPoint& p2 = slots_[near[b].slot].point;
      const Eigen::Vector2d d = p2.position - p1.position;
      if (d.squaredNorm() > max_gap2 || d.squaredNorm() < 1e-12) continue;
      // omega minimizing the Mahalanobis distance; the covariance depends on omega, so a
      // few fixed-point steps starting from the Euclidean projection.
      double omega = d.dot(xo - p1.position) / d.squaredNorm();
      for (int iter = 0; iter < 3 && omega > 0.0 && omega < 1.0; ++iter) {
        const Eigen::Matrix2d cov =
            (1 - omega) * (1 - omega) * p1.covariance + omega * omega * p2.covariance + cov_o;
        const Eigen::Matrix2d w = cov.inverse();
        omega = d.dot(w * (xo - p1.position)) / d.dot(w * d);
      }
      if (!(omega > 0.0 && omega < 1.0)) continue;  // not bracketed by the two
      const Eigen::Vector2d x = (1 - omega) * p1.position + omega * p2.position;  // Eq. (7)
      const Eigen::Matrix2d cov =
          (1 - omega) * (1 - omega) * p1.covariance + omega * omega * p2.covariance;  // Eq. (8)
      const double d2 = mahalanobis_squared(xo - x, cov + cov_o);
      if (d2 <= best_d2) {
        best_d2 = d2;
        best_x = x;
        best_cov = cov;
        best_a = near[a].slot;
        best_b = near[b].slot;
      }
    }
  }
  if (best_a < 0) return false;

  const Eigen::Matrix2d gain = best_cov * (best_cov + cov_o).inverse();
  MapPoint fused;
  fused.position = best_x + gain * (xo - best_x);
  const Eigen::Matrix2d cov = (Eigen::Matrix2d::Identity() - gain) * best_cov;
  fused.covariance = 0.5 * (cov + cov.transpose());
  fused.observations = 1;
  // On a surface two verified points already vouch for.
  fused.tentative = slots_[best_a].point.tentative || slots_[best_b].point.tentative;
  const auto id = add(fused);
  if (!id) {
    ++stats.dropped_full;
    return true;
  }
  confirm(best_a);
  confirm(best_b);
  note_seen(static_cast<int32_t>(id->slot));
  ++stats.interpolated;
  return true;
}

IntegrationStats ObjectMap::integrate(const StereoObservation& observation,
                                      const PoseEstimate& pose) {
  IntegrationStats stats;
  seen_count_ = 0;
  if (!pose.mean.allFinite() || !pose.covariance.allFinite()) {
    stats.rejected_pose = true;
    return stats;
  }
  if (++observation_ == 0) observation_ = 1;  // 0 is "never" for seen_in
  const double c = std::cos(pose.mean.z()), s = std::sin(pose.mean.z());
  Eigen::Matrix2d rot;
  rot << c, -s, s, c;
  Eigen::Matrix2d drot;  // d rot / d theta
  drot << -s, -c, c, -s;
  camera_ = pose.mean.head<2>() + rot * observation.profile.origin;

  for (const ObjectPoint& op : observation.points) {
    if (!op.position.allFinite() || !op.covariance.allFinite() ||
        !positive_definite(op.covariance)) {
      ++stats.dropped_invalid;
      continue;
    }
    if ((op.position - observation.profile.origin).squaredNorm() >
        params_.max_integration_range_m * params_.max_integration_range_m) {
      ++stats.skipped_far;
      continue;
    }
    // Kidono Eq. (5): Lambda = R Lambda_r R^T + Lambda_l, the robot's pose uncertainty
    // propagated through x_w = t + R(theta) x_r.
    const Eigen::Vector2d xo = pose.mean.head<2>() + rot * op.position;
    Eigen::Matrix<double, 2, 3> jac;
    jac.leftCols<2>().setIdentity();
    jac.col(2) = drot * op.position;
    Eigen::Matrix2d cov_o =
        rot * op.covariance * rot.transpose() + jac * pose.covariance * jac.transpose();
    cov_o = 0.5 * (cov_o + cov_o.transpose()).eval();

    if (try_fuse(xo, cov_o, stats)) continue;
    if (params_.interpolation && try_interpolate(xo, cov_o, stats)) continue;
    MapPoint fresh;
    fresh.position = xo;
    fresh.covariance = cov_o;
    fresh.tentative = params_.verify_baseline_m > 0.0;
    const auto id = add(fresh);
    if (!id) {
      ++stats.dropped_full;
      continue;
    }
    note_seen(static_cast<int32_t>(id->slot));
    ++stats.added;
  }
  delete_missed(observation, pose, stats);
  return stats;
}

// Points that this observation should have seen (inside the field of view, nearer than
// what was observed in their direction by a margin) but did not correspond to anything
// count a miss; N consecutive misses delete them (Kidono section 2.4.1, false matches).
void ObjectMap::delete_missed(const StereoObservation& observation, const PoseEstimate& pose,
                              IntegrationStats& stats) {
  const RangeProfile& profile = observation.profile;
  const std::size_t n = profile.bearing_rad.size();
  if (n < 2 || profile.range_m.size() != n) return;
  const bool have_valid = profile.valid.size() == n;
  const double theta = pose.mean.z();
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix2d rot;
  rot << c, -s, s, c;
  const Eigen::Vector2d camera = pose.mean.head<2>() + rot * profile.origin;
  const double sigma_theta = std::sqrt(std::max(pose.covariance(2, 2), 0.0));
  const double angle_margin = 3.0 * sigma_theta;
  const double b_lo = profile.bearing_rad.front() + angle_margin;
  const double b_hi = profile.bearing_rad.back() - angle_margin;
  if (!(b_lo < b_hi)) return;
  const double range = std::min(params_.max_range_m, profile.max_range_m);

  // Bounding box of the viewing sector: the apex, both edge rays and any axis direction
  // inside it.
  Eigen::Vector2d lo = camera, hi = camera;
  auto extend = [&](double world_bearing) {
    const Eigen::Vector2d p =
        camera + range * Eigen::Vector2d(std::cos(world_bearing), std::sin(world_bearing));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  extend(theta + b_lo);
  extend(theta + b_hi);
  for (int k = -8; k <= 8; ++k) {
    const double axis = k * std::numbers::pi / 2;
    if (axis > theta + b_lo && axis < theta + b_hi) extend(axis);
  }
  const Eigen::Matrix2d pose_pos_cov = pose.covariance.topLeftCorner<2, 2>();
  const auto& bearings = profile.bearing_rad;

  for_each_in_box(lo, hi, [&](PointId id, const MapPoint& m) {
    Slot& slot = slots_[id.slot];
    if (slot.created_in == observation_ || slot.confirmed_in == observation_) return;
    const Eigen::Vector2d v = rot.transpose() * (m.position - pose.mean.head<2>()) - profile.origin;
    const double r = v.norm();
    if (r > range || r < 1e-6) return;
    const double bearing = std::atan2(v.y(), v.x());
    if (bearing < b_lo || bearing > b_hi) return;
    // The nearest observed range within the bearing uncertainty: a miss needs the point
    // to be in front of everything seen around its direction.
    auto first = std::lower_bound(bearings.begin(), bearings.end(), bearing - angle_margin);
    auto last = std::upper_bound(bearings.begin(), bearings.end(), bearing + angle_margin);
    if (first == last) {
      first = std::lower_bound(bearings.begin(), bearings.end(), bearing);
      if (first == bearings.end()) --first;
      last = first + 1;
    }
    double observed = std::numeric_limits<double>::infinity();
    for (auto it = first; it != last; ++it) {
      const auto k = static_cast<std::size_t>(it - bearings.begin());
      const bool valid = !have_valid || profile.valid[k];
      if (!valid && !params_.invalid_direction_is_free) return;  // no evidence here
      observed = std::min(observed, valid ? profile.range_m[k] : range);
    }
    const Eigen::Vector2d u = rot * (v / r);
    const double sigma = std::sqrt(u.dot((m.covariance + pose_pos_cov) * u));
    if (r >= observed - params_.visibility_margin_m - 3.0 * sigma) return;
    const int limit = slot.point.tentative ? 1 : params_.delete_after_misses;
    if (++slot.misses < limit) return;
    release(static_cast<int32_t>(id.slot));
    ++stats.deleted;
  });
}

}  // namespace scooter::estimation
