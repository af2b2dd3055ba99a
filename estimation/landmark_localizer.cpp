// Landmark measurements of the robot state and the tracker that runs the landmark chain on one
// pair (see landmark_localizer.hpp).
#include "estimation/landmark_localizer.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace scooter::estimation {
namespace {

Eigen::Matrix2d rotation(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

double wrap_bearing(double a) {
  return std::remainder(a, 2.0 * std::numbers::pi);
}

bool positive_definite(const Eigen::Matrix2d& c) {
  return c.allFinite() && c(0, 0) > 0.0 && c.determinant() > 0.0;
}

}  // namespace

Eigen::Vector2d range_bearing(const Eigen::Vector2d& head) {
  return {head.norm(), std::atan2(head.y(), head.x())};
}

Eigen::Matrix2d range_bearing_jacobian(const Eigen::Vector2d& head) {
  const double r2 = head.squaredNorm(), r = std::sqrt(r2);
  Eigen::Matrix2d j;
  j << head.x() / r, head.y() / r, -head.y() / r2, head.x() / r2;
  return j;
}

Eigen::Matrix<double, 2, 4> world_to_head_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const Eigen::Vector2d& head_offset_m) {
  // p = R(psi)^T (m - a), psi = theta + phi, a = [x y] + R(theta) o.
  const double psi = x(2) + x(3);
  const double c = std::cos(psi), s = std::sin(psi);
  Eigen::Matrix2d d_rt;  // d R(psi)^T / d psi
  d_rt << -s, c, -c, -s;
  const double ct = std::cos(x(2)), st = std::sin(x(2));
  Eigen::Matrix2d d_r_theta;  // d R(theta) / d theta
  d_r_theta << -st, -ct, ct, -st;
  const Eigen::Vector2d a = x.head<2>() + rotation(x(2)) * head_offset_m;
  const Eigen::Matrix2d rt = rotation(psi).transpose();
  Eigen::Matrix<double, 2, 4> j;
  j.leftCols<2>() = -rt;
  j.col(2) = d_rt * (m - a) - rt * d_r_theta * head_offset_m;
  j.col(3) = d_rt * (m - a);
  return j;
}

Eigen::Matrix2d world_to_head_map_jacobian(const MotionState& x) {
  return rotation(x(2) + x(3)).transpose();
}

Eigen::Vector2d predict_range_bearing(const MotionState& x, const Eigen::Vector2d& m,
                                      const Eigen::Vector2d& head_offset_m) {
  return range_bearing(world_to_head(x, m, head_offset_m));
}

Eigen::Matrix<double, 2, 4> range_bearing_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const Eigen::Vector2d& head_offset_m) {
  return range_bearing_jacobian(world_to_head(x, m, head_offset_m)) *
         world_to_head_state_jacobian(x, m, head_offset_m);
}

Eigen::Matrix2d range_bearing_map_jacobian(const MotionState& x, const Eigen::Vector2d& m,
                                           const Eigen::Vector2d& head_offset_m) {
  return range_bearing_jacobian(world_to_head(x, m, head_offset_m)) * world_to_head_map_jacobian(x);
}

LandmarkEkfUpdate apply_landmark_ekf(RobotState& state, const Eigen::Vector2d& m,
                                     const Eigen::Matrix2d& m_cov, const Eigen::Vector2d& p,
                                     const Eigen::Matrix2d& p_cov,
                                     const Eigen::Vector2d& head_offset_m, double gate_chi2) {
  LandmarkEkfUpdate out;
  if (!m.allFinite() || !p.allFinite() || !positive_definite(p_cov) || !m_cov.allFinite() ||
      !state.mean.allFinite() || !state.covariance.allFinite() || p.norm() < 1e-3) {
    return out;
  }
  const Eigen::Vector2d predicted_head = world_to_head(state.mean, m, head_offset_m);
  if (predicted_head.norm() < 1e-3) return out;
  // Range from the disparity, bearing from the image column: the stereo point in polar form.
  const Eigen::Matrix2d jz = range_bearing_jacobian(p);
  const Eigen::Vector2d z = range_bearing(p);
  const Eigen::Matrix2d r_z = jz * p_cov * jz.transpose();
  const Eigen::Matrix<double, 2, 4> h = range_bearing_state_jacobian(state.mean, m, head_offset_m);
  const Eigen::Matrix2d h_m = range_bearing_map_jacobian(state.mean, m, head_offset_m);
  const Eigen::Matrix2d r = r_z + h_m * m_cov * h_m.transpose();
  const Eigen::Matrix2d s = h * state.covariance * h.transpose() + r;
  if (!positive_definite(s)) return out;
  Eigen::Vector2d nu = z - range_bearing(predicted_head);
  nu(1) = wrap_bearing(nu(1));
  const Eigen::Matrix2d s_inv = s.inverse();
  out.nis = nu.dot(s_inv * nu);
  if (!(out.nis <= gate_chi2)) {
    out.gated = true;
    return out;
  }
  const Eigen::Matrix<double, 4, 2> k = state.covariance * h.transpose() * s_inv;
  const Eigen::Matrix4d i_kh = Eigen::Matrix4d::Identity() - k * h;
  const MotionState mean = state.mean + k * nu;
  Eigen::Matrix4d cov = i_kh * state.covariance * i_kh.transpose() + k * r * k.transpose();
  cov = 0.5 * (cov + cov.transpose());
  if (!mean.allFinite() || !cov.allFinite()) return out;
  state.mean = mean;
  state.covariance = cov;
  out.applied = true;
  return out;
}

void LandmarkTrackerParams::validate() const {
  landmarks.validate();
  const auto fail = [](const char* field, double value, const char* expected) {
    std::ostringstream message;
    message << "landmark tracker parameter " << field << " = " << value << ": expected "
            << expected;
    throw std::invalid_argument(message.str());
  };
  if (!(std::isfinite(fuse_gate_chi2) && fuse_gate_chi2 > 0.0 && fuse_gate_chi2 <= 1000.0))
    fail("fuse_gate_chi2", fuse_gate_chi2, "(0, 1000]");
  if (max_planes_tried < 1 || max_planes_tried > 8)
    fail("max_planes_tried", max_planes_tried, "1..8");
  if (max_fused_per_pair < 1 || max_fused_per_pair > 10000)
    fail("max_fused_per_pair", max_fused_per_pair, "1..10000");
  if (dense.block_size != landmarks.block_size)
    fail("dense.block_size", dense.block_size,
         "the landmarks' block_size (the same block matcher)");
}

LandmarkTracker::LandmarkTracker(const StereoParams& stereo, const VerticalSegmentParams& segments,
                                 const LandmarkTrackerParams& params)
    : stereo_(stereo),
      params_((params.validate(), params)),
      dense_(params.dense, stereo.camera.width, stereo.camera.height),
      segments_(stereo, segments),
      extractor_(stereo, params.landmarks),
      store_(params.landmarks),
      computed_lo_(static_cast<size_t>(stereo.camera.width), 0),
      computed_hi_(static_cast<size_t>(stereo.camera.width), -1) {}

void LandmarkTracker::need(std::span<const DisparityRoi> regions) {
  if (left_ == nullptr || right_ == nullptr) return;
  // Per column one computed interval of rows (full resolution): a region's columns in runs of
  // equal intervals, each run computed above and below what it has (disjoint pieces; exact
  // values, so a pixel computed twice, as in a lattice and again in full, is the same).
  DisparityRoi pieces[16];
  size_t n = 0;
  const auto add = [&](const DisparityRoi& q) {
    if (n == std::size(pieces)) {
      dense_.extend(*left_, *right_, std::span(pieces, n));
      n = 0;
    }
    pieces[n++] = q;
  };
  for (const DisparityRoi& q : regions) {
    if (q.x1 < q.x0 || q.y1 < q.y0) continue;
    if (q.step > 1) {
      add(q);  // a lattice (the line fit's samples): computed as asked, not counted as covered
      continue;
    }
    for (int a = q.x0; a <= q.x1;) {
      const int lo = computed_lo_[static_cast<size_t>(a)],
                hi = computed_hi_[static_cast<size_t>(a)];
      int b = a;
      while (b < q.x1 && computed_lo_[static_cast<size_t>(b + 1)] == lo &&
             computed_hi_[static_cast<size_t>(b + 1)] == hi)
        ++b;
      int new_lo = q.y0, new_hi = q.y1;
      if (lo > hi) {
        add(DisparityRoi{a, q.y0, b, q.y1});
      } else {
        if (q.y0 < lo) add(DisparityRoi{a, q.y0, b, lo - 1});
        if (q.y1 > hi) add(DisparityRoi{a, hi + 1, b, q.y1});
        new_lo = std::min(lo, q.y0);
        new_hi = std::max(hi, q.y1);
      }
      std::fill(computed_lo_.begin() + a, computed_lo_.begin() + b + 1, new_lo);
      std::fill(computed_hi_.begin() + a, computed_hi_.begin() + b + 1, new_hi);
      a = b + 1;
    }
  }
  if (n > 0) dense_.extend(*left_, *right_, std::span(pieces, n));
}

void LandmarkTracker::reset() {
  store_.clear();
  stats_ = LandmarkTrackerStats{};
  last_plane_ = -1;
  last_extracted_ = 0;
}

int LandmarkTracker::update(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                            int64_t timestamp_ns, std::span<const ReferencePlane> planes,
                            RobotState& state, bool extract_new, int preferred_plane) {
  last_plane_ = -1;
  last_extracted_ = 0;
  if (planes.empty()) return 0;
  int ranked_order[8];
  const int ranked = rank_reference_planes(planes, state, stereo_, params_.landmarks, ranked_order);
  // The plane of the landmarks in use first, when it is in view at all, then the best ranked.
  int order[8];
  int tried = 0;
  if (preferred_plane >= 0 && static_cast<size_t>(preferred_plane) < planes.size() &&
      reference_plane_score(planes[static_cast<size_t>(preferred_plane)], state, stereo_,
                            params_.landmarks) > 0.0) {
    order[tried++] = preferred_plane;
  }
  for (int r = 0; r < ranked && tried < params_.max_planes_tried; ++r) {
    if (ranked_order[r] != preferred_plane) order[tried++] = ranked_order[r];
  }
  if (tried == 0) return 0;
  ++stats_.pairs;
  if (segments_.process(left, right, pan_rad) != StereoStatus::kOk) return 0;
  if (params_.dense_roi) {
    dense_.compute(left, right, std::span<const DisparityRoi>{});  // all invalid until asked
    std::fill(computed_lo_.begin(), computed_lo_.end(), 0);
    std::fill(computed_hi_.begin(), computed_hi_.end(), -1);
    left_ = &left;
    right_ = &right;
  } else {
    dense_.compute(left, right);
  }
  const cv::Mat& disparity = dense_.disparity();
  int k = -1;
  for (int r = 0; r < tried && k < 0; ++r) {
    const ReferencePlane& plane = planes[static_cast<size_t>(order[r])];
    const PlaneDetection& d =
        params_.dense_roi ? extractor_.detect_plane(disparity, state, plane, order[r], *this)
                          : extractor_.detect_plane(disparity, state, plane, order[r]);
    if (d.status == PlaneStatus::kOk) k = order[r];
  }
  int n = 0;
  if (k >= 0) {
    const ReferencePlane& plane = planes[static_cast<size_t>(k)];
    n = params_.dense_roi ? extractor_.extract(disparity, segments_, plane, *this)
                          : extractor_.extract(disparity, segments_, plane);
  }
  left_ = right_ = nullptr;
  stats_.dense_pixels += static_cast<uint64_t>(dense_.pixels_matched());
  if (k < 0) return 0;
  ++stats_.planes;
  last_plane_ = k;
  stats_.extracted += static_cast<uint64_t>(n);
  last_extracted_ = n;
  // Association in the world, where Eq. (14) puts a landmark through the observed boundary
  // edge without the robot pose: one to one with the landmarks of the same plane stored from
  // earlier pairs, nearest first, within the store's gate (LandmarkMap::associate).
  const std::span<const ExtractedLandmark> found(extractor_.landmarks());
  store_.associate(found, timestamp_ns);
  const std::span<const int> slot_of = store_.associated();
  int used = 0;
  for (size_t i = 0; i < slot_of.size() && used < params_.max_fused_per_pair; ++i) {
    if (slot_of[i] < 0) continue;
    const ExtractedLandmark& lm = found[i];
    const Landmark& best = store_.slots()[static_cast<size_t>(slot_of[i])];
    ++stats_.reobserved;
    // The stored estimate fuses observations through the same map edges, whose error does not
    // average out: their share (Eq. 15's full covariance less its rank-1 part) is added back.
    const Eigen::Matrix2d edge_cov = lm.world_covariance - lm.world_covariance_rank1;
    const LandmarkEkfUpdate u =
        apply_landmark_ekf(state, best.world, best.world_covariance + edge_cov, lm.head,
                           lm.head_covariance, stereo_.head_offset_m, params_.fuse_gate_chi2);
    if (u.gated) ++stats_.gated;
    if (!u.applied) continue;
    ++used;
    ++stats_.used;
    stats_.nis_sum += u.nis;
  }
  if (used > 0) ++stats_.fixes;
  if (extract_new && n > 0) ++stats_.extractions;
  // Re-observing only (sec. 5): the paired landmarks are fused into theirs, none is added.
  store_.commit(found, timestamp_ns, {}, extract_new);
  return used;
}

}  // namespace scooter::estimation
