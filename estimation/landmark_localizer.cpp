// Landmark measurements of the robot state and the tracker that runs the landmark chain on one
// pair (see landmark_localizer.hpp).
#include "estimation/landmark_localizer.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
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
      held_left_(stereo.camera.height, stereo.camera.width, CV_8UC1),
      held_right_(stereo.camera.height, stereo.camera.width, CV_8UC1),
      computed_lo_(static_cast<size_t>(stereo.camera.width), 0),
      computed_hi_(static_cast<size_t>(stereo.camera.width), -1) {}

bool LandmarkTracker::dense_band(const DisparityRoi& q) {
  // With a deadline: a band is computed only when the time left covers its expected cost (the
  // recent cost per pixel of its rectangle, the window's margin included) and what the piece
  // that asked has still to do (reserve_ns_), else that piece is stopped and done again in a
  // later call, where what was computed is kept.
  const SearchDeadline& t = *timer_;
  const double area = double(q.x1 - q.x0 + 1 + params_.dense.block_size) *
                      double(q.y1 - q.y0 + 1 + params_.dense.block_size) /
                      double(std::max(1, q.step));
  const int64_t t0 = t.now_ns(t.context);
  if (double(t.at_ns - t0 - reserve_ns_) < dense_ns_per_px_ * area) {
    aborted_ = true;
    return false;
  }
  dense_.extend(*left_, *right_, std::span(&q, 1));
  const double rate = double(t.now_ns(t.context) - t0) / area;
  dense_ns_per_px_ += (rate - dense_ns_per_px_) / (rate > dense_ns_per_px_ ? 2.0 : 8.0);
  return true;
}

bool LandmarkTracker::need(std::span<const DisparityRoi> regions) {
  if (left_ == nullptr || right_ == nullptr) return true;
  if (aborted_) return false;
  const bool timed = timer_ != nullptr && timer_->now_ns != nullptr;
  const int64_t t0 = timed ? timer_->now_ns(timer_->context) : 0;
  if (timed && timer_->at_ns != std::numeric_limits<int64_t>::max()) {
    need_in_bands(regions);
  } else {
    need_at_once(regions);
  }
  if (timed) last_dense_ns_ += timer_->now_ns(timer_->context) - t0;
  return !aborted_;
}

void LandmarkTracker::need_at_once(std::span<const DisparityRoi> regions) {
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

void LandmarkTracker::need_in_bands(std::span<const DisparityRoi> regions) {
  // As need_at_once, in bands of kBandRows rows, each marked computed once it is: a column's
  // interval grows band by band away from what it had (above it upwards, below it downwards),
  // so it stays one interval when the deadline stops the work between two bands; a lattice
  // remembers the rows done (lattices_), for the same lattice asked again.
  constexpr int kBandRows = 64;
  for (const DisparityRoi& q : regions) {
    if (q.x1 < q.x0 || q.y1 < q.y0) continue;
    if (q.step > 1) {
      LatticeDone* done = nullptr;
      for (LatticeDone& l : lattices_) {
        if (l.roi.x0 == q.x0 && l.roi.x1 == q.x1 && l.roi.y0 == q.y0 && l.roi.y1 == q.y1 &&
            l.roi.step == q.step)
          done = &l;
      }
      if (done == nullptr) {
        done = &lattices_[lattice_next_++ % std::size(lattices_)];
        *done = LatticeDone{q, q.y0};
      }
      const int rows = std::max(1, kBandRows / q.step) * q.step;  // stays on the lattice
      while (done->next_row <= q.y1) {
        const int end = std::min(q.y1, done->next_row + rows - 1);
        if (!dense_band(DisparityRoi{q.x0, done->next_row, q.x1, end, q.step})) return;
        done->next_row += rows;
      }
      continue;
    }
    for (int a = q.x0; a <= q.x1;) {
      int lo = computed_lo_[static_cast<size_t>(a)], hi = computed_hi_[static_cast<size_t>(a)];
      int b = a;
      while (b < q.x1 && computed_lo_[static_cast<size_t>(b + 1)] == lo &&
             computed_hi_[static_cast<size_t>(b + 1)] == hi)
        ++b;
      const auto mark = [&](int new_lo, int new_hi) {
        lo = new_lo;
        hi = new_hi;
        std::fill(computed_lo_.begin() + a, computed_lo_.begin() + b + 1, lo);
        std::fill(computed_hi_.begin() + a, computed_hi_.begin() + b + 1, hi);
      };
      if (lo > hi) {  // nothing yet: downwards from the top
        const int end = std::min(q.y1, q.y0 + kBandRows - 1);
        if (!dense_band(DisparityRoi{a, q.y0, b, end})) return;
        mark(q.y0, end);
      }
      while (q.y0 < lo) {
        const int start = std::max(q.y0, lo - kBandRows);
        if (!dense_band(DisparityRoi{a, start, b, lo - 1})) return;
        mark(start, hi);
      }
      while (q.y1 > hi) {
        const int end = std::min(q.y1, hi + kBandRows);
        if (!dense_band(DisparityRoi{a, hi + 1, b, end})) return;
        mark(lo, end);
      }
      a = b + 1;
    }
  }
}

void LandmarkTracker::reset() {
  store_.clear();
  stats_ = LandmarkTrackerStats{};
  last_plane_ = -1;
  last_extracted_ = 0;
  last_used_ = 0;
  job_ = Job{};
  left_ = right_ = nullptr;
}

const char* to_string(LandmarkPiece piece) {
  switch (piece) {
    case LandmarkPiece::kSegments:
      return "segments";
    case LandmarkPiece::kFit:
      return "fit";
    case LandmarkPiece::kEdges:
      return "edges";
    case LandmarkPiece::kExtract:
      return "extract";
    case LandmarkPiece::kFuse:
      return "fuse";
  }
  return "?";
}

int LandmarkTracker::update(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                            int64_t timestamp_ns, std::span<const ReferencePlane> planes,
                            RobotState& state, bool extract_new, int preferred_plane) {
  update(left, right, pan_rad, timestamp_ns, planes, state, extract_new, preferred_plane,
         SearchDeadline{});
  return last_used_;
}

LandmarkProgress LandmarkTracker::update(const cv::Mat& left, const cv::Mat& right, double pan_rad,
                                         int64_t timestamp_ns,
                                         std::span<const ReferencePlane> planes, RobotState& state,
                                         bool extract_new, int preferred_plane,
                                         const SearchDeadline& deadline) {
  if (job_.active) ++stats_.abandoned;
  job_ = Job{};
  left_ = right_ = nullptr;
  last_plane_ = -1;
  last_extracted_ = 0;
  last_used_ = 0;
  std::fill(std::begin(last_piece_ns_), std::end(last_piece_ns_), int64_t{0});
  last_dense_ns_ = 0;
  if (planes.empty()) return LandmarkProgress::kIdle;
  int ranked_order[8];
  const int ranked = rank_reference_planes(planes, state, stereo_, params_.landmarks, ranked_order);
  // The plane of the landmarks in use first, when it is in view at all, then the best ranked.
  int tried = 0;
  if (preferred_plane >= 0 && static_cast<size_t>(preferred_plane) < planes.size() &&
      reference_plane_score(planes[static_cast<size_t>(preferred_plane)], state, stereo_,
                            params_.landmarks) > 0.0) {
    job_.order[tried++] = preferred_plane;
  }
  for (int r = 0; r < ranked && tried < params_.max_planes_tried; ++r) {
    if (ranked_order[r] != preferred_plane) job_.order[tried++] = ranked_order[r];
  }
  if (tried == 0) return LandmarkProgress::kIdle;
  ++stats_.pairs;
  job_.active = true;
  job_.tried = tried;
  job_.pan_rad = pan_rad;
  job_.timestamp_ns = timestamp_ns;
  job_.extract_new = extract_new;
  job_.state = state;
  left_ = &left;
  right_ = &right;
  return run(planes, state, deadline);
}

LandmarkProgress LandmarkTracker::resume(std::span<const ReferencePlane> planes, RobotState& state,
                                         const SearchDeadline& deadline) {
  std::fill(std::begin(last_piece_ns_), std::end(last_piece_ns_), int64_t{0});
  last_dense_ns_ = 0;
  if (!job_.active) return LandmarkProgress::kIdle;
  for (int r = 0; r < job_.tried; ++r) {
    if (static_cast<size_t>(job_.order[r]) >= planes.size()) {  // not the pair's planes
      ++stats_.abandoned;
      job_ = Job{};
      return LandmarkProgress::kIdle;
    }
  }
  left_ = &held_left_;
  right_ = &held_right_;
  return run(planes, state, deadline);
}

LandmarkProgress LandmarkTracker::run(std::span<const ReferencePlane> planes, RobotState& state,
                                      const SearchDeadline& deadline) {
  const cv::Mat& disparity = dense_.disparity();
  timer_ = &deadline;
  aborted_ = false;
  const auto defer = [&] {
    ++stats_.deferred;
    job_.deferred = true;
    if (!job_.held) {
      // The caller's images are the next pair's buffers by the next call: kept here.
      left_->copyTo(held_left_);
      right_->copyTo(held_right_);
      job_.held = true;
    }
    left_ = right_ = nullptr;
    timer_ = nullptr;
    return LandmarkProgress::kDeferred;
  };
  // Moon et al.'s chain in pieces; before each, whether the time left covers what that kind of
  // piece costs besides its dense disparity (which need() computes band by band, as time
  // allows).
  for (;;) {
    const LandmarkPiece piece = job_.step;
    const auto k = static_cast<size_t>(piece);
    int64_t t0 = 0;
    const int64_t dense0 = last_dense_ns_;
    if (deadline.now_ns != nullptr) {
      t0 = deadline.now_ns(deadline.context);
      if (deadline.at_ns - t0 < std::max<int64_t>(1, piece_cost_ns_[k])) {
        piece_cost_ns_[k] -= piece_cost_ns_[k] / 8;
        return defer();
      }
    }
    reserve_ns_ = piece_cost_ns_[k];
    bool done = false;
    switch (piece) {
      case LandmarkPiece::kSegments:
        if (segments_.process(*left_, *right_, job_.pan_rad) != StereoStatus::kOk) {
          done = true;
          break;
        }
        if (params_.dense_roi) {
          dense_.compute(*left_, *right_, std::span<const DisparityRoi>{});  // invalid until asked
          std::fill(computed_lo_.begin(), computed_lo_.end(), 0);
          std::fill(computed_hi_.begin(), computed_hi_.end(), -1);
          for (LatticeDone& l : lattices_) l = LatticeDone{};
        } else {
          const int64_t d0 = deadline.now_ns != nullptr ? deadline.now_ns(deadline.context) : 0;
          dense_.compute(*left_, *right_);
          if (deadline.now_ns != nullptr) last_dense_ns_ += deadline.now_ns(deadline.context) - d0;
        }
        job_.step = LandmarkPiece::kFit;
        break;
      case LandmarkPiece::kFit: {
        const int index = job_.order[job_.next++];
        const bool fitted =
            extractor_.fit_plane(disparity, job_.state, planes[static_cast<size_t>(index)], index,
                                 params_.dense_roi ? this : nullptr);
        if (aborted_) {
          --job_.next;  // this plane's fit again, with the disparity computed so far
        } else if (fitted) {
          job_.step = LandmarkPiece::kEdges;
        } else if (job_.next >= job_.tried) {
          done = true;
        }
        break;
      }
      case LandmarkPiece::kEdges: {
        const int index = job_.order[job_.next - 1];
        const PlaneDetection& d =
            extractor_.find_edges(disparity, job_.state, planes[static_cast<size_t>(index)],
                                  params_.dense_roi ? this : nullptr);
        if (aborted_) {
          job_.step = LandmarkPiece::kFit;  // the detection again from its fit (cheap by then)
          --job_.next;
        } else if (d.status == PlaneStatus::kOk) {
          job_.detected = index;
          job_.step = LandmarkPiece::kExtract;
        } else if (job_.next < job_.tried) {
          job_.step = LandmarkPiece::kFit;
        } else {
          done = true;
        }
        break;
      }
      case LandmarkPiece::kExtract: {
        const ReferencePlane& plane = planes[static_cast<size_t>(job_.detected)];
        job_.extracted = params_.dense_roi ? extractor_.extract(disparity, segments_, plane, *this)
                                           : extractor_.extract(disparity, segments_, plane);
        if (!aborted_) job_.step = LandmarkPiece::kFuse;
        break;
      }
      case LandmarkPiece::kFuse:
        fuse(state);
        done = true;
        break;
    }
    if (deadline.now_ns != nullptr) {
      const int64_t took = deadline.now_ns(deadline.context) - t0;
      last_piece_ns_[k] += took;
      if (!aborted_) {
        const int64_t own = took - (last_dense_ns_ - dense0);
        int64_t& cost = piece_cost_ns_[k];
        cost = own >= cost ? own : cost - (cost - own) / 8;
      }
    }
    if (aborted_) return defer();
    if (!done) continue;
    // The pair is finished.
    left_ = right_ = nullptr;
    timer_ = nullptr;
    if (job_.step != LandmarkPiece::kSegments)  // else no dense disparity of this pair
      stats_.dense_pixels += static_cast<uint64_t>(dense_.pixels_matched());
    job_.active = false;
    return LandmarkProgress::kDone;
  }
}

void LandmarkTracker::fuse(RobotState& state) {
  const int k = job_.detected;
  const int n = job_.extracted;
  ++stats_.planes;
  last_plane_ = k;
  stats_.extracted += static_cast<uint64_t>(n);
  last_extracted_ = n;
  // Association in the world, where Eq. (14) puts a landmark through the observed boundary
  // edge without the robot pose: one to one with the landmarks of the same plane stored from
  // earlier pairs, nearest first, within the store's gate (LandmarkMap::associate).
  const std::span<const ExtractedLandmark> found(extractor_.landmarks());
  store_.associate(found, job_.timestamp_ns);
  const std::span<const int> slot_of = store_.associated();
  int used = 0, stale = 0;
  for (size_t i = 0; i < slot_of.size() && used + stale < params_.max_fused_per_pair; ++i) {
    if (slot_of[i] < 0) continue;
    const ExtractedLandmark& lm = found[i];
    const Landmark& best = store_.slots()[static_cast<size_t>(slot_of[i])];
    ++stats_.reobserved;
    if (job_.deferred) {
      // Seen from where the robot was at the pair, not where it is now.
      ++stale;
      ++stats_.stale;
      continue;
    }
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
  if (job_.extract_new && n > 0) ++stats_.extractions;
  // Re-observing only (sec. 5): the paired landmarks are fused into theirs, none is added.
  store_.commit(found, job_.timestamp_ns, {}, job_.extract_new);
  last_used_ = used;
}

}  // namespace scooter::estimation
