// The interpolated visual map and its pose EKF (see visual_map_filter.hpp).
#include "estimation/visual_map_filter.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "estimation/visual_map.hpp"

namespace scooter::estimation {
namespace {

void require(bool ok, const std::string& field, double value, const char* expected) {
  if (!ok) {
    throw std::invalid_argument("visual_map_filter: " + field + " = " + std::to_string(value) +
                                ", expected " + expected);
  }
}

bool positive(double v) {
  return v > 0.0 && std::isfinite(v);
}

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

// A face whose area is this small a fraction of its longest edge squared is a sliver (a right
// isosceles triangle has 0.25): its gradient would be mostly noise, so it is left out.
constexpr double kMinFaceShape = 0.05;
// Subdiv2D works in float and integer rectangles: positions go in as millimetres from the
// bounding box's corner, with a margin.
constexpr double kSubdivScale = 1000.0;
constexpr double kSubdivMargin = 1000.0;
// Rays further than this from the optical axis (80 deg) are behind any real lens's field.
constexpr double kMaxRayAngle = 1.4;
// cv::Subdiv2D numbers its three outer (virtual) vertices 1..3 and the inserted points from 4.
constexpr int kFirstSubdivVertex = 4;

// The pinhole image position seen by a camera turned left by delta from the one that saw uv
// (rotation about the vertical axis through the optical centre, exact), and its derivatives.
struct RotatedView {
  Eigen::Vector2d uv;
  Eigen::Matrix2d d_uv;     // d uv' / d uv
  Eigen::Vector2d d_delta;  // d uv' / d delta
};

RotatedView rotate_view(const Eigen::Vector2d& uv, double delta, double f, double cx, double cy) {
  // A ray at alpha to the right of the optical axis is at alpha + delta from one turned left.
  const double xn = (uv.x() - cx) / f;
  const double alpha = std::atan(xn);
  const double a = alpha + delta;
  const double ca = std::cos(a), sa = std::sin(a), c_alpha = std::cos(alpha);
  const double sec2 = 1.0 / (ca * ca);
  const double dv = uv.y() - cy;
  RotatedView r;
  r.uv = Eigen::Vector2d(cx + f * std::tan(a), cy + dv * c_alpha / ca);
  r.d_uv(0, 0) = sec2 / (1.0 + xn * xn);
  r.d_uv(0, 1) = 0.0;
  r.d_uv(1, 0) = dv * std::sin(delta) * sec2 / (f * (1.0 + xn * xn));
  r.d_uv(1, 1) = c_alpha / ca;
  r.d_delta = Eigen::Vector2d(f * sec2, dv * c_alpha * sa * sec2);
  return r;
}

}  // namespace

void VisualMapFilterParams::validate() const {
  attention.validate();
  require(patch_px >= 3 && patch_px % 2 == 1 && patch_px <= 101, "patch_px", patch_px,
          "an odd number of pixels in 3..101");
  require(pca_dims >= 1 && pca_dims <= 1000, "pca_dims", pca_dims, "1..1000");
  require(match_threshold > 0.0 && match_threshold <= 2.0, "match_threshold", match_threshold,
          "(0, 2] (distance of unit vectors)");
  require(positive(search_radius_px), "search_radius_px", search_radius_px,
          "a positive number of pixels");
  require(min_observations >= 3 && min_observations <= 100000, "min_observations", min_observations,
          "3..100000 (a face needs three)");
  require(max_extrapolation_m >= 0.0 && std::isfinite(max_extrapolation_m), "max_extrapolation_m",
          max_extrapolation_m, "a non-negative number of metres");
  require(positive(min_sigma_px), "min_sigma_px", min_sigma_px, "a positive number of pixels");
  require(positive(gate_base), "gate_base", gate_base, "a positive number of sigmas");
  require(observation_correlation >= 0.0 && observation_correlation <= 1.0,
          "observation_correlation", observation_correlation, "0..1");
  require(positive(new_image_distance_m), "new_image_distance_m", new_image_distance_m,
          "a positive number of metres");
  require(positive(merge_distance_m) && merge_distance_m >= 1e-3, "merge_distance_m",
          merge_distance_m, "at least 0.001 m (the triangulation's resolution)");
  require(max_landmarks >= 1 && max_landmarks <= 1000000, "max_landmarks", max_landmarks,
          "1..1000000");
  require(prune_after_images >= 1 && prune_after_images <= 1000000, "prune_after_images",
          prune_after_images, "1..1000000 images");
  require(std::isfinite(map_heading_rad), "map_heading_rad", map_heading_rad, "a finite angle");
  require(positive(focal_px), "focal_px", focal_px, "a positive number of pixels");
  require(std::isfinite(cx_px) && std::isfinite(cy_px), "cx_px", cx_px, "a finite principal point");
  require(head_offset_m.allFinite(), "head_offset_m", head_offset_m.norm(), "finite metres");
  require(attention.border_px >= patch_px / 2, "attention.border_px", attention.border_px,
          "at least patch_px / 2 (the patch stays inside)");
}

double adaptive_gate(const double* values, int count, double gate_base) {
  if (count <= 0) return gate_base;
  double sum = 0.0;
  for (int i = 0; i < count; ++i) sum += values[i];
  const double mean = sum / count;
  double var = 0.0;
  for (int i = 0; i < count; ++i) var += (values[i] - mean) * (values[i] - mean);
  const double sigma = std::sqrt(var / count);
  // Sim and Dudek 003 Eq. (4): g = max(g_base, g_bar + 2 sigma_g).
  return std::max(gate_base, mean + 2.0 * sigma);
}

void LandmarkInterpolant::rebuild(const std::vector<Eigen::Vector2d>& positions,
                                  const std::vector<Eigen::Vector2d>& uv, double min_sigma_px) {
  if (positions.size() != uv.size()) {
    throw std::invalid_argument("visual_map_filter: " + std::to_string(positions.size()) +
                                " positions with " + std::to_string(uv.size()) + " image values");
  }
  faces_.clear();
  cross_validated_ = 0;
  covariance_ = 1e6 * Eigen::Matrix2d::Identity();
  const int n = static_cast<int>(positions.size());
  if (n < 3) return;
  Eigen::Vector2d lo = positions.front(), hi = positions.front();
  for (const Eigen::Vector2d& p : positions) {
    if (!p.allFinite() || !uv[&p - positions.data()].allFinite()) {
      throw std::invalid_argument("visual_map_filter: a non-finite observation (index " +
                                  std::to_string(&p - positions.data()) + ")");
    }
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  // Delaunay triangulation by cv::Subdiv2D (incremental insertion with Lawson's edge flips on
  // Guibas and Stolfi's quad-edge structure, inside an outer triangle of virtual vertices).
  // OpenCV is a dependency already; it saves a hand-written Bowyer-Watson.
  const Eigen::Vector2d size = (hi - lo) * kSubdivScale;
  cv::Subdiv2D subdiv(cv::Rect(0, 0, static_cast<int>(std::ceil(size.x() + 2 * kSubdivMargin)),
                               static_cast<int>(std::ceil(size.y() + 2 * kSubdivMargin))));
  std::vector<int> vertex_of;  // Subdiv2D vertex id -> observation
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d q =
        (positions[i] - lo) * kSubdivScale + Eigen::Vector2d::Constant(kSubdivMargin);
    const int id = subdiv.insert(cv::Point2f(static_cast<float>(q.x()), static_cast<float>(q.y())));
    if (id >= static_cast<int>(vertex_of.size())) vertex_of.resize(id + 1, -1);
    if (vertex_of[id] < 0) vertex_of[id] = i;  // a coincident point keeps the first
  }
  std::vector<int> leading;
  subdiv.getLeadingEdgeList(leading);
  std::vector<std::array<int, 3>> seen;
  for (const int e0 : leading) {
    const int e1 = subdiv.getEdge(e0, cv::Subdiv2D::NEXT_AROUND_LEFT);
    const int e2 = subdiv.getEdge(e1, cv::Subdiv2D::NEXT_AROUND_LEFT);
    std::array<int, 3> ids{subdiv.edgeOrg(e0), subdiv.edgeOrg(e1), subdiv.edgeOrg(e2)};
    bool real = true;
    for (int& id : ids) {
      if (id < kFirstSubdivVertex || id >= static_cast<int>(vertex_of.size()) ||
          vertex_of[id] < 0) {
        real = false;
        break;
      }
      id = vertex_of[id];
    }
    if (!real || ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2]) continue;
    std::array<int, 3> key = ids;
    std::sort(key.begin(), key.end());
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) continue;
    seen.push_back(key);
    const Eigen::Vector2d& c0 = positions[ids[0]];
    Eigen::Matrix2d m;
    m.col(0) = positions[ids[1]] - c0;
    m.col(1) = positions[ids[2]] - c0;
    const double area = 0.5 * std::abs(m.determinant());
    const double longest = std::max(
        {m.col(0).norm(), m.col(1).norm(), (positions[ids[2]] - positions[ids[1]]).norm()});
    if (area < kMinFaceShape * longest * longest) continue;
    Face f;
    f.vertex = ids;
    f.origin = c0;
    f.to_barycentric = m.inverse();
    Eigen::Matrix2d du;
    du.col(0) = uv[ids[1]] - uv[ids[0]];
    du.col(1) = uv[ids[2]] - uv[ids[0]];
    // Barycentric interpolation is affine on a face: uv(c) = uv0 + dU M^-1 (c - c0).
    f.gradient = du * f.to_barycentric;
    f.offset = uv[ids[0]] - f.gradient * c0;
    faces_.push_back(f);
  }

  // The cross-validation covariance R (003 IV, after 001 VI): each observation left out and
  // predicted by the plane through its Delaunay neighbours (the local interpolant that takes
  // its place), R the second moment of those errors plus a floor. A mismatched observation is
  // badly predicted by its neighbours and spoils their predictions: R grows, and with it the
  // landmark loses weight, as 003 IV-B intends.
  std::vector<std::vector<int>> neighbours(n);
  for (const Face& f : faces_) {
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) {
        if (a == b) continue;
        std::vector<int>& nb = neighbours[f.vertex[a]];
        if (std::find(nb.begin(), nb.end(), f.vertex[b]) == nb.end()) nb.push_back(f.vertex[b]);
      }
    }
  }
  Eigen::Matrix2d second = Eigen::Matrix2d::Zero();
  for (int i = 0; i < n; ++i) {
    const std::vector<int>& nb = neighbours[i];
    if (nb.size() < 3) continue;
    Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
    Eigen::Matrix<double, 3, 2> atb = Eigen::Matrix<double, 3, 2>::Zero();
    for (const int j : nb) {
      const Eigen::Vector3d row(positions[j].x() - positions[i].x(),
                                positions[j].y() - positions[i].y(), 1.0);
      ata += row * row.transpose();
      atb += row * uv[j].transpose();
    }
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(ata);
    if (lu.rank() < 3) continue;
    // The plane's value at the left-out position (the origin of the rows above).
    const Eigen::Vector2d predicted = lu.solve(atb).row(2).transpose();
    const Eigen::Vector2d e = uv[i] - predicted;
    second += e * e.transpose();
    ++cross_validated_;
  }
  if (cross_validated_ > 0) {
    covariance_ =
        second / cross_validated_ + min_sigma_px * min_sigma_px * Eigen::Matrix2d::Identity();
  }
}

std::optional<LandmarkInterpolant::Value> LandmarkInterpolant::evaluate(
    const Eigen::Vector2d& c, double max_extrapolation_m) const {
  constexpr double kEps = 1e-9;
  int best = -1;
  double best_distance = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < faces_.size(); ++k) {
    const Face& f = faces_[k];
    const Eigen::Vector2d l = f.to_barycentric * (c - f.origin);
    if (l.x() >= -kEps && l.y() >= -kEps && l.x() + l.y() <= 1.0 + kEps) {
      best = static_cast<int>(k);
      best_distance = 0.0;
      break;
    }
  }
  if (best < 0) {
    // 003 IV: the Jacobian of the nearest face; outside the triangulation its plane extended.
    for (size_t k = 0; k < faces_.size(); ++k) {
      const Face& f = faces_[k];
      const Eigen::Vector2d a = f.origin;
      const Eigen::Vector2d b = a + f.to_barycentric.inverse().col(0);
      const Eigen::Vector2d d = a + f.to_barycentric.inverse().col(1);
      const double dist =
          std::min({point_segment_distance(c, a, b), point_segment_distance(c, b, d),
                    point_segment_distance(c, d, a)});
      if (dist < best_distance) {
        best_distance = dist;
        best = static_cast<int>(k);
      }
    }
  }
  if (best < 0 || best_distance > max_extrapolation_m) return std::nullopt;
  const Face& f = faces_[static_cast<size_t>(best)];
  Value v;
  v.uv = f.gradient * c + f.offset;
  v.gradient = f.gradient;
  v.face = best;
  v.distance_m = best_distance;
  return v;
}

VisualMapFilter::VisualMapFilter(const VisualMapFilterParams& params, const MotionParams& motion,
                                 int width, int height, const PoseEstimate& pose)
    : params_((params.validate(), params)),
      motion_(motion),
      width_(width),
      height_(height),
      attention_(params.attention, width, height) {
  if (!pose.mean.allFinite() || !pose.covariance.allFinite()) {
    throw std::invalid_argument("visual_map_filter: a non-finite initial pose");
  }
  pose_ = pose;
  const size_t l = static_cast<size_t>(params_.max_landmarks);
  const size_t c = static_cast<size_t>(params_.attention.max_candidates);
  landmarks_.reserve(l);
  matches_.reserve(l);
  gate_values_.resize(l);
  predictions_.resize(l);
  cand_px_.resize(c);
  cand_valid_.resize(c);
  best_distance_.resize(c);
  best_landmark_.resize(c);
  patch_.resize(params_.patch_px * params_.patch_px);
}

void VisualMapFilter::set_pose(const PoseEstimate& pose) {
  pose_ = pose;
}

Eigen::Vector2d VisualMapFilter::camera_position(const Eigen::Vector3d& pose) const {
  const double c = std::cos(pose.z()), s = std::sin(pose.z());
  const Eigen::Vector2d& o = params_.head_offset_m;
  return {pose.x() + c * o.x() - s * o.y(), pose.y() + s * o.x() + c * o.y()};
}

double VisualMapFilter::pan_to_map_heading() const {
  return wrap_angle(params_.map_heading_rad - pose_.mean.z());
}

int VisualMapFilter::usable_landmarks() const {
  int n = 0;
  for (const MapLandmark& l : landmarks_) n += l.usable ? 1 : 0;
  return n;
}

bool VisualMapFilter::has_image_near(const Eigen::Vector3d& pose) const {
  const Eigen::Vector2d c = camera_position(pose);
  for (const Eigen::Vector2d& p : image_positions_) {
    if ((p - c).norm() < params_.new_image_distance_m) return true;
  }
  return false;
}

void VisualMapFilter::predict(const MotionInput& odometry) {
  RobotState state;
  state.mean.head<3>() = pose_.mean;
  state.mean[3] = pan_state_;
  state.covariance.topLeftCorner<3, 3>() = pose_.covariance;
  const RobotState next = motion_.predict(state, odometry);
  pose_.mean = next.mean.head<3>();
  pose_.mean.z() = wrap_angle(pose_.mean.z());
  pose_.covariance = next.covariance.topLeftCorner<3, 3>();
  pan_state_ = next.mean[3];
}

std::optional<PredictedObservation> VisualMapFilter::predict_observation(
    int landmark, const Eigen::Vector3d& pose, double pan_rad) const {
  if (landmark < 0 || landmark >= static_cast<int>(landmarks_.size())) return std::nullopt;
  const MapLandmark& l = landmarks_[static_cast<size_t>(landmark)];
  if (!l.usable) return std::nullopt;
  const Eigen::Vector2d c = camera_position(pose);
  const auto value = l.interpolant.evaluate(c, params_.max_extrapolation_m);
  if (!value) return std::nullopt;
  // The map holds what a camera at the map heading sees; ours is turned by delta from it.
  const double delta = wrap_angle(pose.z() + pan_rad - params_.map_heading_rad);
  const RotatedView r =
      rotate_view(value->uv, delta, params_.focal_px, params_.cx_px, params_.cy_px);
  const double ct = std::cos(pose.z()), st = std::sin(pose.z());
  const Eigen::Vector2d& o = params_.head_offset_m;
  const Eigen::Vector2d dc_dtheta(-st * o.x() - ct * o.y(), ct * o.x() - st * o.y());
  // 003 Eq. (2)'s nabla h: the face's gradient through the camera position and the view's
  // rotation by the heading.
  PredictedObservation p;
  p.uv = r.uv;
  const Eigen::Matrix2d d_c = r.d_uv * value->gradient;
  p.jacobian.leftCols<2>() = d_c;
  p.jacobian.col(2) = d_c * dc_dtheta + r.d_delta;
  p.r = r.d_uv * l.interpolant.covariance() * r.d_uv.transpose();
  p.distance_m = value->distance_m;
  // A ray turned to or past the image plane (the camera far from the map heading) is no
  // observation.
  if (std::abs(std::atan((value->uv.x() - params_.cx_px) / params_.focal_px) + delta) >
          kMaxRayAngle ||
      !p.uv.allFinite() || !p.jacobian.allFinite()) {
    return std::nullopt;
  }
  return p;
}

Eigen::Vector2d VisualMapFilter::heading_shift(const Eigen::Vector2d& uv, double delta_rad) const {
  return rotate_view(uv, delta_rad, params_.focal_px, params_.cx_px, params_.cy_px).uv;
}

bool VisualMapFilter::encode(const cv::Mat& grey, int x, int y, int column) {
  const int r = params_.patch_px / 2;
  if (x - r < 0 || y - r < 0 || x + r >= grey.cols || y + r >= grey.rows) return false;
  int i = 0;
  for (int row = y - r; row <= y + r; ++row) {
    const uint8_t* p = grey.ptr<uint8_t>(row);
    for (int col = x - r; col <= x + r; ++col) patch_[i++] = p[col];
  }
  if (params_.subtract_mean) patch_.array() -= patch_.mean();
  const double norm = patch_.norm();
  if (!(norm > 1e-9)) return false;
  patch_ /= norm;
  codes_.col(column).noalias() = pca_.transpose() * patch_;
  return true;
}

int VisualMapFilter::detect_and_encode(const cv::Mat& grey) {
  const std::vector<Candidate>& cands = attention_.detect(grey);
  cand_count_ = std::min<int>(static_cast<int>(cands.size()), static_cast<int>(cand_px_.size()));
  int valid = 0;
  for (int i = 0; i < cand_count_; ++i) {
    const Candidate& c = cands[static_cast<size_t>(i)];
    cand_px_[static_cast<size_t>(i)] = Eigen::Vector2d(c.x, c.y);
    const bool ok = encode(grey, c.x, c.y, i);
    cand_valid_[static_cast<size_t>(i)] = ok ? 1 : 0;
    valid += ok ? 1 : 0;
  }
  return valid;
}

int VisualMapFilter::match(const Eigen::Vector3d& pose, double pan_rad, bool usable_only) {
  const double delta = wrap_angle(pose.z() + pan_rad - params_.map_heading_rad);
  const Eigen::Vector2d cam = camera_position(pose);
  const double r2 = params_.search_radius_px * params_.search_radius_px;
  const double t2 = params_.match_threshold * params_.match_threshold;
  // Candidates already taken (by the update's matches, when matching the rest for the map).
  for (int i = 0; i < cand_count_; ++i) {
    best_distance_[static_cast<size_t>(i)] = std::numeric_limits<double>::infinity();
    best_landmark_[static_cast<size_t>(i)] = -1;
  }
  if (!usable_only) {
    for (const FilterMatch& m : matches_) best_landmark_[static_cast<size_t>(m.candidate)] = -2;
  }
  const int first_new = static_cast<int>(matches_.size());
  for (size_t li = 0; li < landmarks_.size(); ++li) {
    const MapLandmark& l = landmarks_[li];
    if (usable_only != l.usable) continue;
    Eigen::Vector2d expected = Eigen::Vector2d::Zero();
    if (l.usable) {
      const auto p = predict_observation(static_cast<int>(li), pose, pan_rad);
      if (!p) continue;
      predictions_[li] = *p;
      expected = p->uv;
    }
    // The appearance (and, for a landmark still without a model, the image position) of the
    // observation taken nearest the camera.
    Eigen::Index nearest = 0;
    double nearest_d = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < l.positions.size(); ++k) {
      const double d = (l.positions[k] - cam).squaredNorm();
      if (d < nearest_d) {
        nearest_d = d;
        nearest = static_cast<Eigen::Index>(k);
      }
    }
    if (!l.usable) {
      const Eigen::Vector2d& seen = l.image_px[static_cast<size_t>(nearest)];
      if (std::abs(std::atan((seen.x() - params_.cx_px) / params_.focal_px) + delta) > kMaxRayAngle)
        continue;
      expected = heading_shift(seen, delta);
    }
    int best = -1;
    double best_d2 = t2;
    for (int i = 0; i < cand_count_; ++i) {
      if (!cand_valid_[static_cast<size_t>(i)] || best_landmark_[static_cast<size_t>(i)] == -2)
        continue;
      if ((cand_px_[static_cast<size_t>(i)] - expected).squaredNorm() > r2) continue;
      const double d2 = (codes_.col(i) - l.codes.col(nearest)).squaredNorm();
      if (d2 <= best_d2) {
        best_d2 = d2;
        best = i;
      }
    }
    if (best < 0) continue;
    // Each candidate goes to the landmark it resembles most.
    const size_t b = static_cast<size_t>(best);
    if (best_d2 < best_distance_[b]) {
      best_distance_[b] = best_d2;
      best_landmark_[b] = static_cast<int>(li);
    }
  }
  for (int i = 0; i < cand_count_; ++i) {
    const int li = best_landmark_[static_cast<size_t>(i)];
    if (li < 0 || matches_.size() >= matches_.capacity()) continue;
    FilterMatch m;
    m.landmark = li;
    m.candidate = i;
    m.uv = cand_px_[static_cast<size_t>(i)];
    m.code_distance = std::sqrt(best_distance_[static_cast<size_t>(i)]);
    matches_.push_back(m);
  }
  return static_cast<int>(matches_.size()) - first_new;
}

FilterUpdateStats VisualMapFilter::update(const cv::Mat& grey, double pan_rad,
                                          const rt::Deadline& deadline) {
  FilterUpdateStats stats;
  last_image_valid_ = false;
  matches_.clear();
  if (grey.empty() || grey.type() != CV_8UC1 || grey.cols != width_ || grey.rows != height_) {
    stats.status = FilterStatus::kBadImage;
    return stats;
  }
  if (pca_.size() == 0) {
    stats.status = FilterStatus::kEmptyMap;
    return stats;
  }
  if (deadline.expired()) {
    stats.status = FilterStatus::kDeadlineMissed;
    return stats;
  }
  detect_and_encode(grey);
  stats.candidates = cand_count_;
  if (deadline.expired()) {
    stats.status = FilterStatus::kDeadlineMissed;
    return stats;
  }
  match(pose_.mean, pan_rad, true);
  if (deadline.expired()) {
    stats.status = FilterStatus::kDeadlineMissed;
    return stats;
  }
  const FilterUpdateStats fused =
      update_with(matches_.data(), static_cast<int>(matches_.size()), pan_rad);
  // The map update may take this image now: its candidates and matches are the ones fused.
  last_image_valid_ = true;
  last_pan_ = pan_rad;
  stats.status = fused.status;
  stats.predicted = fused.predicted;
  stats.matched = fused.matched;
  stats.accepted = fused.accepted;
  stats.gate = fused.gate;
  stats.correction = fused.correction;
  return stats;
}

FilterUpdateStats VisualMapFilter::update_with(const FilterMatch* matches, int count,
                                               double pan_rad) {
  FilterUpdateStats stats;
  if (matches != matches_.data()) {
    // Matches from outside refer to no image's candidates here: no map update from them.
    last_image_valid_ = false;
    matches_.clear();
    for (int i = 0; i < count && matches_.size() < matches_.capacity(); ++i)
      matches_.push_back(matches[i]);
  }
  const Eigen::Vector3d prior = pose_.mean;
  const Eigen::Matrix3d p_prior = pose_.covariance;
  for (const MapLandmark& l : landmarks_) stats.predicted += l.usable ? 1 : 0;
  if (stats.predicted == 0) {
    stats.status = FilterStatus::kEmptyMap;
    return stats;
  }
  // 003 Eq. (1-2): innovation and its covariance for each match, linearized at the prior.
  int n = 0;
  for (FilterMatch& m : matches_) {
    m.accepted = false;
    m.gate_value = std::numeric_limits<double>::infinity();
    const auto p = predict_observation(m.landmark, prior, pan_rad);
    if (!p) continue;
    predictions_[static_cast<size_t>(m.landmark)] = *p;
    const Eigen::Vector2d v = m.uv - p->uv;
    const Eigen::Matrix2d s = p->jacobian * p_prior * p->jacobian.transpose() + p->r;
    m.gate_value = std::sqrt(std::max(0.0, v.dot(s.inverse() * v)));
    gate_values_[static_cast<size_t>(n++)] = m.gate_value;
  }
  stats.matched = n;
  // Eq. (3-4): the adaptive gate over this image's gating values.
  stats.gate = adaptive_gate(gate_values_.data(), n, params_.gate_base);
  // The gated innovations compounded into one observation: with independent R per landmark
  // and every Jacobian taken at the prior, applying them one after the other (each innovation
  // corrected for the state's move so far) is the stacked least-squares update exactly.
  int fused = 0;
  for (const FilterMatch& m : matches_) fused += m.gate_value <= stats.gate ? 1 : 0;
  // Observations of one image whose errors share a correlation rho: fused as independent with
  // R (1 + rho (n - 1)), their mean has the variance it should (0 = independent, the paper).
  const double inflation = 1.0 + params_.observation_correlation * std::max(0, fused - 1);
  Eigen::Vector3d x = prior;
  Eigen::Matrix3d pc = p_prior;
  for (FilterMatch& m : matches_) {
    if (!(m.gate_value <= stats.gate)) continue;
    m.accepted = true;
    ++stats.accepted;
    const PredictedObservation& p = predictions_[static_cast<size_t>(m.landmark)];
    const Eigen::Matrix2d r = inflation * p.r;
    Eigen::Vector3d dx = x - prior;
    dx.z() = wrap_angle(dx.z());
    const Eigen::Vector2d v = m.uv - p.uv - p.jacobian * dx;
    const Eigen::Matrix2d s = p.jacobian * pc * p.jacobian.transpose() + r;
    const Eigen::Matrix<double, 3, 2> k = pc * p.jacobian.transpose() * s.inverse();
    x += k * v;
    const Eigen::Matrix3d ikh = Eigen::Matrix3d::Identity() - k * p.jacobian;
    pc = ikh * pc * ikh.transpose() + k * r * k.transpose();  // Joseph form
  }
  if (stats.accepted == 0) {
    stats.status = FilterStatus::kNoMatches;
    return stats;
  }
  x.z() = wrap_angle(x.z());
  stats.correction = x - prior;
  stats.correction.z() = wrap_angle(stats.correction.z());
  pose_.mean = x;
  pose_.covariance = 0.5 * (pc + pc.transpose());
  stats.status = FilterStatus::kUpdated;
  return stats;
}

void VisualMapFilter::add_observation(MapLandmark& l, const Eigen::Vector2d& position,
                                      const Eigen::Vector2d& uv, const Eigen::VectorXd& code) {
  for (size_t k = 0; k < l.positions.size(); ++k) {
    if ((l.positions[k] - position).norm() < params_.merge_distance_m) {
      // The same place seen again: one vertex with the mean image position.
      const double w = l.merged[k];
      l.image_px[k] = (w * l.image_px[k] + uv) / (w + 1.0);
      ++l.merged[k];
      l.interpolant.rebuild(l.positions, l.image_px, params_.min_sigma_px);
      return;
    }
  }
  l.positions.push_back(position);
  l.image_px.push_back(uv);
  l.merged.push_back(1);
  l.codes.conservativeResize(pca_.cols(), l.codes.cols() + 1);
  l.codes.col(l.codes.cols() - 1) = code;
  if (l.positions.size() >= 3) {
    l.interpolant.rebuild(l.positions, l.image_px, params_.min_sigma_px);
  }
  l.usable = static_cast<int>(l.positions.size()) >= params_.min_observations &&
             !l.interpolant.faces().empty() && l.interpolant.cross_validated() >= 3;
}

MapInsertStats VisualMapFilter::insert_matched(const Eigen::Vector3d& pose, double pan_rad) {
  MapInsertStats stats;
  const int image = static_cast<int>(image_positions_.size());
  stats.image = image;
  const Eigen::Vector2d cam = camera_position(pose);
  const double delta = wrap_angle(pose.z() + pan_rad - params_.map_heading_rad);
  std::vector<uint8_t> taken(static_cast<size_t>(cand_count_), 0);
  // 003 IV-B: every matched observation, gated out or not, at the given (estimated) pose,
  // its image position turned back to the map heading.
  for (const FilterMatch& m : matches_) {
    MapLandmark& l = landmarks_[static_cast<size_t>(m.landmark)];
    add_observation(l, cam, heading_shift(m.uv, -delta), codes_.col(m.candidate));
    l.last_seen_image = image;
    taken[static_cast<size_t>(m.candidate)] = 1;
    ++stats.matched;
  }
  for (int i = 0; i < cand_count_; ++i) {
    if (taken[static_cast<size_t>(i)] || !cand_valid_[static_cast<size_t>(i)]) continue;
    if (static_cast<int>(landmarks_.size()) >= params_.max_landmarks) {
      ++stats.refused;
      continue;
    }
    MapLandmark l;
    l.last_seen_image = image;
    add_observation(l, cam, heading_shift(cand_px_[static_cast<size_t>(i)], -delta), codes_.col(i));
    landmarks_.push_back(std::move(l));
    ++stats.founded;
  }
  image_positions_.push_back(cam);
  // Landmarks that did not gather enough observations while the map grew around them.
  const size_t before = landmarks_.size();
  std::erase_if(landmarks_, [&](const MapLandmark& l) {
    return static_cast<int>(l.positions.size()) < params_.min_observations &&
           image - l.last_seen_image >= params_.prune_after_images;
  });
  stats.pruned = static_cast<int>(before - landmarks_.size());
  // Indices into the landmarks have changed: the last matches are spent.
  matches_.clear();
  last_image_valid_ = false;
  return stats;
}

std::optional<MapInsertStats> VisualMapFilter::update_map() {
  if (!last_image_valid_ || has_image_near(pose_.mean)) return std::nullopt;
  // The update matched the usable landmarks; the others may claim the remaining candidates.
  match(pose_.mean, last_pan_, false);
  return insert_matched(pose_.mean, last_pan_);
}

MapInsertStats VisualMapFilter::insert(const cv::Mat& grey, const Eigen::Vector3d& pose,
                                       double pan_rad) {
  if (grey.empty() || grey.type() != CV_8UC1 || grey.cols != width_ || grey.rows != height_) {
    throw std::invalid_argument("visual_map_filter: map image of " + std::to_string(grey.cols) +
                                "x" + std::to_string(grey.rows) + " type " +
                                std::to_string(grey.type()) + ", expected 8-bit grey " +
                                std::to_string(width_) + "x" + std::to_string(height_));
  }
  if (!pose.allFinite() || !std::isfinite(pan_rad)) {
    throw std::invalid_argument("visual_map_filter: map image at a non-finite pose or pan");
  }
  if (pca_.size() == 0) {
    // 001 V: the first image's candidates are the prototypes whose principal directions
    // encode every later one.
    const std::vector<Candidate>& cands = attention_.detect(grey);
    std::vector<Eigen::VectorXd> vectors;
    for (const Candidate& c : cands) {
      auto v = appearance_vector(grey, c.x, c.y, params_.patch_px, params_.subtract_mean);
      if (v) vectors.push_back(*v);
    }
    if (vectors.size() < 2) {
      throw std::invalid_argument("visual_map_filter: the first map image has " +
                                  std::to_string(vectors.size()) +
                                  " landmark candidates, expected at least 2 (a textureless "
                                  "view?)");
    }
    Eigen::MatrixXd protos(vectors.front().size(), static_cast<Eigen::Index>(vectors.size()));
    for (size_t i = 0; i < vectors.size(); ++i)
      protos.col(static_cast<Eigen::Index>(i)) = vectors[i];
    pca_ = principal_directions(protos, params_.pca_dims);
    codes_.resize(pca_.cols(), params_.attention.max_candidates);
  }
  matches_.clear();
  detect_and_encode(grey);
  match(pose, pan_rad, true);
  match(pose, pan_rad, false);
  return insert_matched(pose, pan_rad);
}

}  // namespace scooter::estimation
