// Stable vertical-line landmarks on reference planes (Moon, Miura, Shirai, sec. 2.3-4.2).
#include "estimation/landmarks.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "estimation/object_points.hpp"

namespace scooter::estimation {
namespace {

constexpr double kNearM = 0.1;         // points nearer than this in front of the head are not seen
constexpr double kSearchSigmas = 3.0;  // Eq. (6): the 3-sigma area is the valid region
constexpr double kDeg = 3.14159265358979323846 / 180.0;

template <typename T>
void require(bool ok, const char* field, T value, const char* expected) {
  if (ok) return;
  std::ostringstream message;
  message << "landmark parameter " << field << " = " << value << ": expected " << expected;
  throw std::invalid_argument(message.str());
}

Eigen::Matrix2d rotation(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}
// d R(a)^T / da; its transpose is d R(a) / da.
Eigen::Matrix2d rotation_transpose_derivative(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix2d r;
  r << -s, c, -c, -s;
  return r;
}

Eigen::Vector2d head_axis(const MotionState& x, const Eigen::Vector2d& head_offset_m) {
  return x.head<2>() + rotation(x(2)) * head_offset_m;
}

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

bool finite_psd(const Eigen::Matrix2d& c) {
  return c.allFinite() && c(0, 0) >= 0.0 && c(1, 1) >= 0.0 &&
         c(0, 0) * c(1, 1) - c(0, 1) * c(1, 0) >= -1e-18;
}

bool plane_valid(const ReferencePlane& p) {
  return p.m1.position.allFinite() && p.m2.position.allFinite() && finite_psd(p.m1.covariance) &&
         finite_psd(p.m2.covariance) && p.width_m() > 1e-3 && p.normal.allFinite();
}

// dI/dq of x_l = f (B - L) / F, x_r = f (-B - L) / F at head point q = (F, L), B half baseline.
Eigen::Matrix2d image_head_jacobian(const Eigen::Vector2d& q, const CameraModel& camera) {
  const double f = camera.focal_px, hb = 0.5 * camera.baseline_m;
  const double F = q.x(), L = q.y();
  Eigen::Matrix2d j;
  j << -f * (hb - L) / (F * F), -f / F, -f * (-hb - L) / (F * F), -f / F;
  return j;
}

}  // namespace

void LandmarkParams::validate() const {
  require(block_size >= 5 && block_size <= 255 && block_size % 2 == 1, "block_size", block_size,
          "an odd value in 5..255 (StereoBM's block)");
  require(std::isfinite(disparity_bias_px) && disparity_bias_px >= 0.0 && disparity_bias_px <= 10.0,
          "disparity_bias_px", disparity_bias_px, "0..10 px");
  require(sample_step >= 1 && sample_step <= 64, "sample_step", sample_step, "1..64 px");
  require(min_plane_pixels >= 3 && min_plane_pixels <= 10000000, "min_plane_pixels",
          min_plane_pixels, "3..10000000");
  require(std::isfinite(max_incidence_deg) && max_incidence_deg > 0.0 && max_incidence_deg < 90.0,
          "max_incidence_deg", max_incidence_deg, "(0, 90) deg");
  require(std::isfinite(min_window_px) && min_window_px >= 0.0 && min_window_px <= 1000.0,
          "min_window_px", min_window_px, "0..1000 px");
  require(edge_run_px >= 1 && edge_run_px <= 100, "edge_run_px", edge_run_px, "1..100 px");
  require(edge_min_rows >= 1 && edge_min_rows <= 10000, "edge_min_rows", edge_min_rows,
          "1..10000 rows");
  require(
      std::isfinite(dense_tolerance_px) && dense_tolerance_px > 0.0 && dense_tolerance_px <= 64.0,
      "dense_tolerance_px", dense_tolerance_px, "(0, 64] px");
  require(
      std::isfinite(min_plane_fraction) && min_plane_fraction >= 0.0 && min_plane_fraction <= 1.0,
      "min_plane_fraction", min_plane_fraction, "0..1");
  require(std::isfinite(edge_margin_m) && edge_margin_m >= 0.0 && edge_margin_m <= 10.0,
          "edge_margin_m", edge_margin_m, "0..10 m");
  require(std::isfinite(min_length_similarity) && min_length_similarity >= 0.0 &&
              min_length_similarity <= 1.0,
          "min_length_similarity", min_length_similarity, "0..1 (Eq. 11)");
  require(std::isfinite(plane_gate_sigma) && plane_gate_sigma > 0.0 && plane_gate_sigma <= 100.0,
          "plane_gate_sigma", plane_gate_sigma, "(0, 100]");
  require(max_candidates >= 1 && max_candidates <= 100000, "max_candidates", max_candidates,
          "1..100000");
  require(capacity >= 1 && capacity <= 1000000, "capacity", capacity, "1..1000000");
  require(history >= 1 && history <= 10000, "history", history, "1..10000");
  require(std::isfinite(gate_chi2) && gate_chi2 > 0.0 && gate_chi2 <= 1000.0, "gate_chi2",
          gate_chi2, "(0, 1000]");
}

// --- Equations ------------------------------------------------------------------------------

Eigen::Vector2d world_to_head(const MotionState& x, const Eigen::Vector2d& m,
                              const Eigen::Vector2d& head_offset_m) {
  return rotation(x(2) + x(3)).transpose() * (m - head_axis(x, head_offset_m));
}

Eigen::Vector2d head_to_world(const MotionState& x, const Eigen::Vector2d& p,
                              const Eigen::Vector2d& head_offset_m) {
  return head_axis(x, head_offset_m) + rotation(x(2) + x(3)) * p;
}

Eigen::Matrix<double, 2, 4> head_to_world_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& p,
                                                         const Eigen::Vector2d& head_offset_m) {
  const Eigen::Matrix2d r_psi_prime = rotation_transpose_derivative(x(2) + x(3)).transpose();
  const Eigen::Matrix2d r_theta_prime = rotation_transpose_derivative(x(2)).transpose();
  Eigen::Matrix<double, 2, 4> j;
  j.leftCols<2>().setIdentity();
  j.col(2) = r_theta_prime * head_offset_m + r_psi_prime * p;
  j.col(3) = r_psi_prime * p;
  return j;
}

Eigen::Vector2d project_point(const MotionState& x, const Eigen::Vector2d& m,
                              const CameraModel& camera, const Eigen::Vector2d& head_offset_m) {
  // Eq. (4) by inverting Eq. (10): x_l = f (B - L) / F, x_r = f (-B - L) / F.
  const Eigen::Vector2d q = world_to_head(x, m, head_offset_m);
  const double f = camera.focal_px, hb = 0.5 * camera.baseline_m;
  return {f * (hb - q.y()) / q.x(), f * (-hb - q.y()) / q.x()};
}

Eigen::Matrix<double, 2, 4> project_point_state_jacobian(const MotionState& x,
                                                         const Eigen::Vector2d& m,
                                                         const CameraModel& camera,
                                                         const Eigen::Vector2d& head_offset_m) {
  const double psi = x(2) + x(3);
  const Eigen::Vector2d rel = m - head_axis(x, head_offset_m);
  const Eigen::Vector2d q = rotation(psi).transpose() * rel;
  Eigen::Matrix<double, 2, 4> dq;
  dq.leftCols<2>() = -rotation(psi).transpose();
  const Eigen::Vector2d d_psi = rotation_transpose_derivative(psi) * rel;
  // The head axis turns with theta: d axis / d theta = R'(theta) h.
  const Eigen::Matrix2d r_theta_prime = rotation_transpose_derivative(x(2)).transpose();
  dq.col(2) = d_psi - rotation(psi).transpose() * (r_theta_prime * head_offset_m);
  dq.col(3) = d_psi;
  return image_head_jacobian(q, camera) * dq;
}

Eigen::Matrix2d project_point_map_jacobian(const MotionState& x, const Eigen::Vector2d& m,
                                           const CameraModel& camera,
                                           const Eigen::Vector2d& head_offset_m) {
  const Eigen::Vector2d q = world_to_head(x, m, head_offset_m);
  return image_head_jacobian(q, camera) * rotation(x(2) + x(3)).transpose();
}

Eigen::Matrix2d projection_covariance(const MotionState& x, const Eigen::Matrix4d& state_cov,
                                      const Eigen::Vector2d& m, const Eigen::Matrix2d& map_cov,
                                      const CameraModel& camera,
                                      const Eigen::Vector2d& head_offset_m) {
  // Eq. (5).
  const auto jx = project_point_state_jacobian(x, m, camera, head_offset_m);
  const Eigen::Matrix2d jm = project_point_map_jacobian(x, m, camera, head_offset_m);
  return jx * state_cov * jx.transpose() + jm * map_cov * jm.transpose();
}

double predicted_disparity(const MotionState& x, const Eigen::Vector2d& m,
                           const CameraModel& camera, const Eigen::Vector2d& head_offset_m) {
  // Eq. (8) without nu: D = x_l - x_r = 2 B f / F.
  const Eigen::Vector2d i = project_point(x, m, camera, head_offset_m);
  return i(0) - i(1);
}

double disparity_variance(const MotionState& x, const Eigen::Matrix4d& state_cov,
                          const Eigen::Vector2d& m, const Eigen::Matrix2d& map_cov,
                          const CameraModel& camera, const Eigen::Vector2d& head_offset_m,
                          double sigma_pixel) {
  // Eq. (9): dD = dx_l - dx_r, sigma_nu^2 = 2 sigma_pixel^2 (Eq. 7).
  const Eigen::RowVector2d diff(1.0, -1.0);
  const Eigen::Matrix<double, 1, 4> dx =
      diff * project_point_state_jacobian(x, m, camera, head_offset_m);
  const Eigen::RowVector2d dm = diff * project_point_map_jacobian(x, m, camera, head_offset_m);
  return (dx * state_cov * dx.transpose())(0, 0) + (dm * map_cov * dm.transpose())(0, 0) +
         2.0 * sigma_pixel * sigma_pixel;
}

Eigen::Vector2d plane_point_at_column(double xl_px, const Eigen::Vector2d& line,
                                      const CameraModel& camera) {
  // Left camera at (0, B) in the head frame; its ray L = B - x_l F / f met with F = a + b L.
  const double f = camera.focal_px, hb = 0.5 * camera.baseline_m;
  const double g = 1.0 + line(1) * xl_px / f;
  const double F = (line(0) + line(1) * hb) / g;
  return {F, hb - xl_px * F / f};
}

Eigen::Matrix<double, 2, 3> plane_point_at_column_jacobian(double xl_px,
                                                           const Eigen::Vector2d& line,
                                                           const CameraModel& camera) {
  const double f = camera.focal_px, hb = 0.5 * camera.baseline_m;
  const double a = line(0), b = line(1);
  const double g = 1.0 + b * xl_px / f;
  const double n = a + b * hb;
  const double F = n / g;
  const Eigen::RowVector3d dF(-n * (b / f) / (g * g), 1.0 / g, hb / g - n * (xl_px / f) / (g * g));
  Eigen::Matrix<double, 2, 3> j;
  j.row(0) = dF;
  j.row(1) = -(xl_px / f) * dF;
  j(1, 0) -= F / f;
  return j;
}

double plane_residual(const Eigen::Vector2d& p, const Eigen::Vector2d& line) {
  // Eq. (12): y_c - (a + b x_c) with y_c = forward, x_c = left.
  return p.x() - (line(0) + line(1) * p.y());
}

Eigen::RowVector2d plane_residual_point_jacobian(const Eigen::Vector2d&,
                                                 const Eigen::Vector2d& line) {
  return {1.0, -line(1)};
}

Eigen::RowVector2d plane_residual_line_jacobian(const Eigen::Vector2d& p, const Eigen::Vector2d&) {
  return {-1.0, -p.y()};
}

bool constrain_to_plane(const Eigen::Vector2d& p_mean, const Eigen::Matrix2d& p_cov,
                        const Eigen::Vector2d& line, const Eigen::Matrix2d& line_cov,
                        PlaneConstrainedEstimate& out) {
  if (!p_mean.allFinite() || !finite_psd(p_cov) || !line.allFinite() || !finite_psd(line_cov))
    return false;
  // Eq. (13): y_t = H p_t + v_t with H = dQ/dp, y_t = -Q(p~, l~) + H p~, and the plane's
  // uncertainty as the observation noise v_t = dQ/dl (l - l~).
  const Eigen::RowVector2d h = plane_residual_point_jacobian(p_mean, line);
  const Eigen::RowVector2d jl = plane_residual_line_jacobian(p_mean, line);
  const double r = (jl * line_cov * jl.transpose())(0, 0);
  const double s = (h * p_cov * h.transpose())(0, 0) + r;
  if (!(s > 0.0) || !std::isfinite(s)) return false;
  const double y = -plane_residual(p_mean, line) + h.dot(p_mean);
  const Eigen::Vector2d k = p_cov * h.transpose() / s;
  const double innovation = y - h.dot(p_mean);
  const Eigen::Matrix2d ikh = Eigen::Matrix2d::Identity() - k * h;
  out.mean = p_mean + k * innovation;
  out.covariance = ikh * p_cov * ikh.transpose() + r * k * k.transpose();  // Joseph form
  out.innovation = innovation;
  out.innovation_variance = s;
  return out.mean.allFinite() && out.covariance.allFinite();
}

Eigen::Vector2d landmark_world_position(const Eigen::Vector2d& m_e, const Eigen::Vector2d& m_o,
                                        const Eigen::Vector2d& p_b, const Eigen::Vector2d& p_f) {
  // Eq. (14): the distance d_p from the boundary edge is the same in the head frame and in the
  // world; the landmark lies d_p along the map's plane from its edge m_e towards m_o.
  const double d_p = (p_f - p_b).norm();
  const Eigen::Vector2d w = m_o - m_e;
  return m_e + (d_p / w.norm()) * w;
}

LandmarkPositionJacobians landmark_world_position_jacobians(const Eigen::Vector2d& m_e,
                                                            const Eigen::Vector2d& m_o,
                                                            const Eigen::Vector2d& p_b,
                                                            const Eigen::Vector2d& p_f) {
  const Eigen::Vector2d e = p_f - p_b;
  const double d_p = e.norm();
  const Eigen::Vector2d w = m_o - m_e;
  const double d_m = w.norm();
  const Eigen::Vector2d w_hat = w / d_m;
  const Eigen::RowVector2d u =
      d_p > 0.0 ? Eigen::RowVector2d(e.transpose() / d_p) : Eigen::RowVector2d::Zero();
  const Eigen::Matrix2d perp = (Eigen::Matrix2d::Identity() - w_hat * w_hat.transpose()) / d_m;
  LandmarkPositionJacobians j;
  j.d_pf = w_hat * u;
  j.d_pb = -j.d_pf;
  j.d_mo = d_p * perp;
  j.d_me = Eigen::Matrix2d::Identity() - d_p * perp;
  return j;
}

const char* to_string(PlaneStatus status) {
  switch (status) {
    case PlaneStatus::kOk:
      return "ok";
    case PlaneStatus::kBadInput:
      return "bad input (disparity image empty, of the wrong size or type, or state not finite)";
    case PlaneStatus::kBadPlane:
      return "bad reference plane (zero width or non-finite edges or covariances)";
    case PlaneStatus::kNotInView:
      return "reference plane not in view (or seen too obliquely)";
    case PlaneStatus::kTooFewPixels:
      return "too few valid disparities on the reference plane";
    case PlaneStatus::kFitFailed:
      return "reference plane line fit degenerate";
    case PlaneStatus::kNoBoundaryEdge:
      return "no boundary edge found in its search window";
    case PlaneStatus::kInterrupted:
      return "stopped at the deadline before the detection was done";
  }
  return "unknown";
}

// --- Extractor ------------------------------------------------------------------------------

LandmarkExtractor::LandmarkExtractor(const StereoParams& stereo, const LandmarkParams& params)
    : stereo_(stereo), params_(params) {
  stereo_.validate();
  params_.validate();
  const auto w = static_cast<size_t>(stereo_.camera.width);
  expected_d_.assign(w, 0.0);
  tolerance_d_.assign(w, 0.0);
  boundary_.assign(static_cast<size_t>(stereo_.camera.height), 0.0);
  mask_ = cv::Mat::zeros(stereo_.camera.height, stereo_.camera.width, CV_8UC1);
  candidates_.reserve(static_cast<size_t>(params_.max_candidates));
  landmarks_.reserve(static_cast<size_t>(params_.max_candidates));
  segment_rois_.reserve(static_cast<size_t>(params_.max_candidates));
}

bool LandmarkExtractor::predict_columns(const RobotState& state, const ReferencePlane& plane) {
  const CameraModel& cam = stereo_.camera;
  const MotionState& x = state.mean;
  const Eigen::Vector2d& h = stereo_.head_offset_m;
  const Eigen::Vector2d viewer = head_axis(x, h);
  // Incidence: the plane's normal against the optical axis.
  const double psi = x(2) + x(3);
  const Eigen::Vector2d axis(std::cos(psi), std::sin(psi));
  if (std::abs(axis.dot(plane.normal)) < std::cos(params_.max_incidence_deg * kDeg)) return false;

  // Eq. (4)-(6) at both boundary edges.
  const BoundaryEdge* edges[2] = {&plane.m1, &plane.m2};
  for (int k = 0; k < 2; ++k) {
    EdgeDetection& e = detection_.edge[k];
    e = EdgeDetection{};
    const BoundaryEdge& m = *edges[k];
    const Eigen::Vector2d q = world_to_head(x, m.position, h);
    if (q.x() < kNearM) continue;
    const Eigen::Vector2d i = project_point(x, m.position, cam, h);
    const Eigen::Matrix2d cov =
        projection_covariance(x, state.covariance, m.position, m.covariance, cam, h);
    e.predicted_px = cam.cx_px + i(0);
    e.predicted_sigma_px = std::sqrt(std::max(0.0, cov(0, 0)));
    const double half = std::max(kSearchSigmas * e.predicted_sigma_px, params_.min_window_px);
    e.window_lo_px = std::max(0.0, e.predicted_px - half);
    e.window_hi_px = std::min(cam.width - 1.0, e.predicted_px + half);
    e.in_view = std::isfinite(e.predicted_px) && e.window_lo_px < e.window_hi_px &&
                plane.edge_usable(m, viewer);
  }

  // Eq. (8)-(9) per column: the plane's disparity where the left camera's ray meets the
  // segment m1-m2, with the map's uncertainty across the plane interpolated between its ends.
  const Eigen::Vector2d q1 = world_to_head(x, plane.m1.position, h);
  const Eigen::Vector2d q2 = world_to_head(x, plane.m2.position, h);
  const Eigen::Vector2d e = q2 - q1;
  const Eigen::Vector2d origin(0.0, 0.5 * cam.baseline_m);
  const Eigen::Vector2d& n = plane.normal;
  const double s1 = std::sqrt(std::max(0.0, n.dot(plane.m1.covariance * n)));
  const double s2 = std::sqrt(std::max(0.0, n.dot(plane.m2.covariance * n)));
  const double sigma = stereo_.sigma_disparity_px;
  detection_.column_lo = cam.width;
  detection_.column_hi = -1;
  for (int u = 0; u < cam.width; ++u) {
    const auto iu = static_cast<size_t>(u);
    expected_d_[iu] = 0.0;
    tolerance_d_[iu] = 0.0;
    const Eigen::Vector2d ray(1.0, -(u - cam.cx_px) / cam.focal_px);
    const double denom = cross(ray, e);
    if (std::abs(denom) < 1e-12) continue;
    const double t = cross(q1 - origin, e) / denom;
    const double s = cross(q1 - origin, ray) / denom;
    if (!(t >= kNearM) || s < 0.0 || s > 1.0) continue;
    const Eigen::Vector2d m = plane.m1.position + s * (plane.m2.position - plane.m1.position);
    const double across = (1.0 - s) * s1 + s * s2;
    const Eigen::Matrix2d map_cov = across * across * n * n.transpose();
    expected_d_[iu] = cam.focal_px * cam.baseline_m / t;
    tolerance_d_[iu] = kSearchSigmas * std::sqrt(disparity_variance(x, state.covariance, m, map_cov,
                                                                    cam, h, sigma));
    detection_.column_lo = std::min(detection_.column_lo, u);
    detection_.column_hi = std::max(detection_.column_hi, u);
  }
  return detection_.column_hi >= detection_.column_lo;
}

void LandmarkExtractor::build_mask(const cv::Mat& disparity) {
  // Not cv::Mat::setTo, which allocates a scalar buffer per call.
  std::fill(mask_.data, mask_.data + mask_.total(), uint8_t{0});
  build_mask_columns(disparity, detection_.column_lo, detection_.column_hi);
}

void LandmarkExtractor::build_mask_columns(const cv::Mat& disparity, int first, int last) {
  const CameraModel& cam = stereo_.camera;
  const int lo = std::max({0, first, detection_.column_lo}),
            hi = std::min({cam.width - 1, last, detection_.column_hi});
  for (int v = 0; v < cam.height; ++v) {
    const int16_t* d16 = disparity.ptr<int16_t>(v);
    uint8_t* m = mask_.ptr<uint8_t>(v);
    for (int u = lo; u <= hi; ++u) {
      const auto iu = static_cast<size_t>(u);
      m[u] = 0;
      if (d16[u] <= 0 || expected_d_[iu] <= 0.0) continue;
      const double d = d16[u] / 16.0;
      if (std::abs(d - expected_d_[iu]) > tolerance_d_[iu]) continue;
      // Floor and ceiling are not the plane (heights as for object points).
      const double height = stereo_.camera_height_m - (v - cam.cy_px) * cam.baseline_m / d;
      if (height < stereo_.floor_limit_m || height > stereo_.ceiling_limit_m) continue;
      m[u] = 1;
    }
  }
}

bool LandmarkExtractor::fit_line(const cv::Mat& disparity, int pass) {
  // Eq. (10) then least squares of forward = a + b left, weighted by the disparity noise
  // (sigma_F = F^2 / (2 B f) sigma_nu); pass 1 drops the pass-0 residuals beyond 3 sigma.
  const CameraModel& cam = stereo_.camera;
  const double fb = cam.focal_px * cam.baseline_m;
  const double sigma_nu2 = 2.0 * stereo_.sigma_disparity_px * stereo_.sigma_disparity_px;
  const Eigen::Vector2d previous = detection_.line;
  const double previous_scale = fit_scale_;  // sqrt(chi^2 / (n - 2)) of pass 0
  double s = 0, sl = 0, sll = 0, sf = 0, slf = 0, sff = 0;
  double g0 = 0, g1 = 0;  // A^T W dr/dbeta: a bias common to all disparities (below)
  int n = 0;
  const int step = params_.sample_step;
  for (int v = 0; v < cam.height; v += step) {
    const int16_t* d16 = disparity.ptr<int16_t>(v);
    const uint8_t* m = mask_.ptr<uint8_t>(v);
    for (int u = std::max(0, detection_.column_lo); u <= detection_.column_hi; u += step) {
      if (!m[u]) continue;
      const double d = d16[u] / 16.0;
      const double xl = u - cam.cx_px;
      const Eigen::Vector2d q = stereo_position(xl, xl - d, cam.focal_px, cam.baseline_m);
      const double var_f = q.x() * q.x() * q.x() * q.x() / (fb * fb) * sigma_nu2;
      const double w = 1.0 / var_f;
      if (pass == 1) {
        const double r = plane_residual(q, previous);
        if (r * r * w > 9.0 * previous_scale * previous_scale) continue;
      }
      s += w;
      sl += w * q.y();
      sll += w * q.y() * q.y();
      sf += w * q.x();
      slf += w * q.y() * q.x();
      sff += w * q.x() * q.x();
      // d(F - b L)/dd of this point: F = 2 B f / d, L = B - 2 B x_l / d.
      const double dr = -q.x() / d - previous(1) * (cam.baseline_m * xl / (d * d));
      g0 += w * dr;
      g1 += w * q.y() * dr;
      ++n;
    }
  }
  detection_.pixels = n;
  if (n < params_.min_plane_pixels) return false;
  Eigen::Matrix2d normal;
  normal << s, sl, sl, sll;
  const double det = normal.determinant();
  if (!(det > 1e-12 * s * sll)) return false;
  const Eigen::Matrix2d inv = normal.inverse();
  const Eigen::Vector2d line = inv * Eigen::Vector2d(sf, slf);
  const double a = line(0), b = line(1);
  const double chi2 = std::max(
      0.0, sff - 2.0 * a * sf - 2.0 * b * slf + a * a * s + 2.0 * a * b * sl + b * b * sll);
  const double scale2 = chi2 / std::max(1, n - 2);
  // Neighbouring disparities share their block: about (block / step)^2 samples per
  // independent measurement.
  const double per_block = std::max(1.0, std::pow(double(params_.block_size) / step, 2.0));
  detection_.line = line;
  // A disparity bias common to the whole plane (StereoBM's sub-pixel interpolation, the
  // calibration) does not average out over its pixels: its part of Sigma_l is g g^T sigma^2
  // with g = (A^T W A)^-1 A^T W dr/dbeta.
  const Eigen::Vector2d g = inv * Eigen::Vector2d(g0, g1);
  detection_.line_covariance = inv * scale2 * per_block + params_.disparity_bias_px *
                                                              params_.disparity_bias_px * g *
                                                              g.transpose();
  detection_.rms_m = std::sqrt(chi2 / s);  // weighted RMS of the forward residuals
  fit_scale_ = std::sqrt(scale2);
  return line.allFinite() && detection_.line_covariance.allFinite();
}

void LandmarkExtractor::detect_edge(int k, const cv::Mat& disparity, const ReferencePlane& plane,
                                    const RobotState& state) {
  EdgeDetection& e = detection_.edge[k];
  if (!e.in_view) return;
  const CameraModel& cam = stereo_.camera;
  const BoundaryEdge& m = k == 0 ? plane.m1 : plane.m2;
  const BoundaryEdge& other = k == 0 ? plane.m2 : plane.m1;
  // The plane lies on the side of a point a little inside it.
  const Eigen::Vector2d dir = (other.position - m.position).normalized();
  const Eigen::Vector2d inside = m.position + std::min(0.2, 0.5 * plane.width_m()) * dir;
  const Eigen::Vector2d q_in = world_to_head(state.mean, inside, stereo_.head_offset_m);
  if (q_in.x() < kNearM) return;
  const double u_in = cam.cx_px + project_point(state.mean, inside, cam, stereo_.head_offset_m)(0);
  const int side = u_in > e.predicted_px ? 1 : -1;
  const int lo = static_cast<int>(std::ceil(e.window_lo_px));
  const int hi = static_cast<int>(std::floor(e.window_hi_px));
  if (hi <= lo) return;
  const int outer = side > 0 ? lo : hi;
  const int run = params_.edge_run_px;

  // Sec. 3.2: per row, the boundary pixel of the planar region in the window. A boundary edge
  // is where the plane ends in front of something farther: a row whose pixels just outside
  // hold a disparity as near as the plane's or nearer (a concave corner, where the next
  // surface continues; or an occluder), or only a little farther (a crease), has no boundary
  // pixel. Outside pixels without a
  // disparity are accepted, but at least half the rows must show the step.
  // StereoBM's foreground fattening: the nearer surface's disparity reaches up to half a
  // block into the farther one, so the edge is taken a quarter block inwards of the plane's
  // first pixel, with the variance of a uniform spread over half a block.
  const double fattening_px = 0.25 * params_.block_size;
  int rows = 0, steps = 0;
  double sum = 0.0, sum_sq = 0.0;
  for (int v = 0; v < cam.height; ++v) {
    const uint8_t* mk = mask_.ptr<uint8_t>(v);
    const int16_t* d16 = disparity.ptr<int16_t>(v);
    if (mk[outer]) {
      // The plane reaches past the window's outer end: no boundary seen in this row.
      ++stats_.edge_rows_ambiguous;
      continue;
    }
    for (int c = outer; c != (side > 0 ? hi + 1 : lo - 1); c += side) {
      bool all = true;
      for (int r = 0; r < run && all; ++r) {
        const int cc = c + side * r;
        all = cc >= 0 && cc < cam.width && mk[cc];
      }
      if (!all) continue;
      const double expected = expected_d_[static_cast<size_t>(c)];
      const double tolerance = tolerance_d_[static_cast<size_t>(c)];
      bool farther = false, not_farther = false;
      for (int r = 1; r <= run; ++r) {
        const int cc = c - side * r;
        if (cc < 0 || cc >= cam.width || d16[cc] <= 0) continue;
        const double d = d16[cc] / 16.0;
        // A step, not a crease: a convex corner whose next face recedes in view leaves the
        // band gradually, so the step must clear it by a tenth of the disparity (1 px at least).
        if (d < expected - tolerance - std::max(1.0, 0.1 * expected)) {
          farther = true;
        } else {
          not_farther = true;
        }
      }
      if (not_farther) break;
      steps += farther;
      // The edge lies half a pixel outwards of the first plane pixel, less the fattening.
      const double b = c - 0.5 * side + side * fattening_px;
      boundary_[static_cast<size_t>(rows)] = b;
      sum += b;
      sum_sq += b * b;
      ++rows;
      break;
    }
  }
  e.rows = rows;
  if (rows < params_.edge_min_rows || 2 * steps < rows) return;
  // The virtual mean position of least variance over the window (Eq. 6); the variance of the
  // boundary pixels about a candidate c is E[(b - c)^2] = E[b^2] - 2 c E[b] + c^2.
  const double mean = sum / rows, mean_sq = sum_sq / rows;
  double best_c = e.window_lo_px, best_var = INFINITY;
  for (double c = e.window_lo_px; c <= e.window_hi_px; c += 0.25) {
    const double var = mean_sq - 2.0 * c * mean + c * c;
    if (var < best_var) best_var = var, best_c = c;
  }
  best_var = std::max(0.0, best_var);
  // Rows within one block share their disparities: rows / block independent boundary pixels.
  const double independent = std::max(1.0, double(rows) / params_.block_size);
  const double sigma_px2 = best_var / independent +
                           stereo_.sigma_disparity_px * stereo_.sigma_disparity_px +
                           4.0 * fattening_px * fattening_px / 12.0;
  e.found = true;
  e.column_px = best_c;
  e.variance_px2 = best_var;
  e.sigma_px = std::sqrt(sigma_px2);
  const double xl = best_c - cam.cx_px;
  e.head = plane_point_at_column(xl, detection_.line, cam);
  const Eigen::Matrix<double, 2, 3> j = plane_point_at_column_jacobian(xl, detection_.line, cam);
  Eigen::Matrix3d input = Eigen::Matrix3d::Zero();
  input(0, 0) = sigma_px2;
  input.bottomRightCorner<2, 2>() = detection_.line_covariance;
  e.head_covariance = j * input * j.transpose();
  // Sec. 4.2 matches the observed boundary edge with the map's: through the pose estimate, the
  // detected edge must lie where the map has it (chi^2 gate), else it is some other edge.
  const MotionState& x = state.mean;
  const double psi = x(2) + x(3);
  const Eigen::Vector2d world = head_to_world(x, e.head, stereo_.head_offset_m);
  const Eigen::Matrix<double, 2, 4> jx =
      head_to_world_state_jacobian(x, e.head, stereo_.head_offset_m);
  const Eigen::Matrix2d s = jx * state.covariance * jx.transpose() +
                            rotation(psi) * e.head_covariance * rotation(psi).transpose() +
                            m.covariance;
  const Eigen::Vector2d innovation = world - m.position;
  e.map_chi2 = s.determinant() > 0.0 ? innovation.dot(s.inverse() * innovation)
                                     : std::numeric_limits<double>::infinity();
  if (!(e.map_chi2 <= params_.gate_chi2)) {
    e.found = false;
    ++stats_.edges_off_map;
  }
}

bool LandmarkExtractor::mask_rows(int lo, int hi, int& top, int& bottom) const {
  // build_mask keeps d in [expected - tol, expected + tol], d > 0, with the height
  // h = camera_height - (v - cy) B / d between the limits: v - cy in
  // [(camera_height - ceiling) d / B, (camera_height - floor) d / B], linear in d, so its ends
  // are at the ends of the disparity interval. A row of margin for the rounding.
  const CameraModel& cam = stereo_.camera;
  double v_lo = INFINITY, v_hi = -INFINITY;
  const double above = stereo_.camera_height_m - stereo_.ceiling_limit_m;
  const double below = stereo_.camera_height_m - stereo_.floor_limit_m;
  for (int u = std::max(0, lo); u <= std::min(cam.width - 1, hi); ++u) {
    const auto iu = static_cast<size_t>(u);
    if (expected_d_[iu] <= 0.0) continue;
    const double d_max = expected_d_[iu] + tolerance_d_[iu];
    const double d_min = std::max(0.0, expected_d_[iu] - tolerance_d_[iu]);
    for (const double d : {d_min, d_max}) {
      v_lo = std::min({v_lo, above * d / cam.baseline_m, below * d / cam.baseline_m});
      v_hi = std::max({v_hi, above * d / cam.baseline_m, below * d / cam.baseline_m});
    }
  }
  if (!(v_lo <= v_hi)) return false;
  top = static_cast<int>(std::max(0.0, std::floor(cam.cy_px + v_lo) - 1.0));
  bottom = static_cast<int>(std::min(cam.height - 1.0, std::ceil(cam.cy_px + v_hi) + 1.0));
  return top <= bottom;
}

const PlaneDetection& LandmarkExtractor::detect_plane(const cv::Mat& disparity,
                                                      const RobotState& state,
                                                      const ReferencePlane& plane,
                                                      int plane_index) {
  return detect(disparity, state, plane, plane_index, nullptr);
}

const PlaneDetection& LandmarkExtractor::detect_plane(const cv::Mat& disparity,
                                                      const RobotState& state,
                                                      const ReferencePlane& plane, int plane_index,
                                                      DisparityRegions& regions) {
  return detect(disparity, state, plane, plane_index, &regions);
}

const PlaneDetection& LandmarkExtractor::detect(const cv::Mat& disparity, const RobotState& state,
                                                const ReferencePlane& plane, int plane_index,
                                                DisparityRegions* regions) {
  if (fit_plane(disparity, state, plane, plane_index, regions))
    find_edges(disparity, state, plane, regions);
  return detection_;
}

bool LandmarkExtractor::fit_plane(const cv::Mat& disparity, const RobotState& state,
                                  const ReferencePlane& plane, int plane_index,
                                  DisparityRegions* regions) {
  detection_ = PlaneDetection{};
  detection_.plane_index = plane_index;
  stats_.edge_rows_ambiguous = 0;
  stats_.edges_off_map = 0;
  const CameraModel& cam = stereo_.camera;
  if (disparity.empty() || disparity.type() != CV_16SC1 || disparity.cols != cam.width ||
      disparity.rows != cam.height || !state.mean.allFinite() || !state.covariance.allFinite()) {
    detection_.status = PlaneStatus::kBadInput;
    return false;
  }
  if (!plane_valid(plane)) {
    detection_.status = PlaneStatus::kBadPlane;
    return false;
  }
  if (!predict_columns(state, plane)) {
    detection_.status = PlaneStatus::kNotInView;
    return false;
  }
  int top = 0, bottom = -1;
  if (regions != nullptr && mask_rows(detection_.column_lo, detection_.column_hi, top, bottom)) {
    // The line fit reads the mask on its sample lattice only (rows 0, n, 2n, ..., columns
    // from column_lo): that lattice of the band; the mask is built again after the fit.
    const int step = params_.sample_step;
    const DisparityRoi roi{std::max(0, detection_.column_lo), (top + step - 1) / step * step,
                           std::min(cam.width - 1, detection_.column_hi), bottom, step};
    if (!regions->need(std::span(&roi, 1))) {
      detection_.status = PlaneStatus::kInterrupted;
      return false;
    }
  }
  build_mask(disparity);
  if (!fit_line(disparity, 0)) {
    detection_.status = detection_.pixels < params_.min_plane_pixels ? PlaneStatus::kTooFewPixels
                                                                     : PlaneStatus::kFitFailed;
    return false;
  }
  if (!fit_line(disparity, 1)) {
    detection_.status = PlaneStatus::kFitFailed;
    return false;
  }
  return true;
}

const PlaneDetection& LandmarkExtractor::find_edges(const cv::Mat& disparity,
                                                    const RobotState& state,
                                                    const ReferencePlane& plane,
                                                    DisparityRegions* regions) {
  const CameraModel& cam = stereo_.camera;
  int top = 0, bottom = -1;
  // The plane's valid disparities again from the fitted line, over the predicted columns and
  // the edges' windows: what the boundary edges are found in.
  for (const EdgeDetection& e : detection_.edge) {
    if (!e.in_view) continue;
    detection_.column_lo = std::min(detection_.column_lo, static_cast<int>(e.window_lo_px));
    detection_.column_hi = std::max(detection_.column_hi, static_cast<int>(e.window_hi_px) + 1);
  }
  detection_.column_lo = std::max(0, detection_.column_lo);
  detection_.column_hi = std::min(cam.width - 1, detection_.column_hi);
  const double sigma_nu2 = 2.0 * stereo_.sigma_disparity_px * stereo_.sigma_disparity_px;
  for (int u = detection_.column_lo; u <= detection_.column_hi; ++u) {
    const auto iu = static_cast<size_t>(u);
    const double xl = u - cam.cx_px;
    const Eigen::Vector2d q = plane_point_at_column(xl, detection_.line, cam);
    if (!(q.x() >= kNearM)) {
      expected_d_[iu] = 0.0;
      continue;
    }
    const Eigen::Matrix<double, 2, 3> j = plane_point_at_column_jacobian(xl, detection_.line, cam);
    const double dd_dF = -cam.focal_px * cam.baseline_m / (q.x() * q.x());
    const Eigen::RowVector2d dd_dl = dd_dF * j.row(0).tail<2>();
    expected_d_[iu] = cam.focal_px * cam.baseline_m / q.x();
    tolerance_d_[iu] =
        kSearchSigmas *
        std::sqrt(sigma_nu2 + (dd_dl * detection_.line_covariance * dd_dl.transpose())(0, 0));
  }
  if (regions != nullptr && mask_rows(detection_.column_lo, detection_.column_hi, top, bottom)) {
    // detect_edge reads the mask and the disparity in the edges' windows and edge_run_px
    // beside them, in rows with plane pixels; extract computes its segments' columns itself.
    DisparityRoi rois[2];
    size_t n = 0;
    for (const EdgeDetection& e : detection_.edge) {
      if (!e.in_view) continue;
      const int lo = static_cast<int>(std::ceil(e.window_lo_px)) - params_.edge_run_px;
      const int hi = static_cast<int>(std::floor(e.window_hi_px)) + params_.edge_run_px;
      rois[n++] = DisparityRoi{std::max(0, lo), top, std::min(cam.width - 1, hi), bottom};
    }
    if (!regions->need(std::span(rois, n))) {
      detection_.status = PlaneStatus::kInterrupted;
      return detection_;
    }
  }
  build_mask(disparity);
  detect_edge(0, disparity, plane, state);
  detect_edge(1, disparity, plane, state);
  int attentive = -1;
  for (int k = 0; k < 2; ++k) {
    if (!detection_.edge[k].found) continue;
    if (attentive < 0 || detection_.edge[k].sigma_px < detection_.edge[attentive].sigma_px)
      attentive = k;
  }
  detection_.attentive = attentive;
  detection_.status = attentive >= 0 ? PlaneStatus::kOk : PlaneStatus::kNoBoundaryEdge;
  return detection_;
}

int LandmarkExtractor::extract(const cv::Mat& disparity, const VerticalSegmentStereo& segments,
                               const ReferencePlane& plane) {
  return extract_candidates(disparity, segments, plane, nullptr);
}

int LandmarkExtractor::extract(const cv::Mat& disparity, const VerticalSegmentStereo& segments,
                               const ReferencePlane& plane, DisparityRegions& regions) {
  return extract_candidates(disparity, segments, plane, &regions);
}

int LandmarkExtractor::extract_candidates(const cv::Mat& disparity,
                                          const VerticalSegmentStereo& segments,
                                          const ReferencePlane& plane, DisparityRegions* regions) {
  candidates_.clear();
  landmarks_.clear();
  const int ambiguous = stats_.edge_rows_ambiguous, off_map = stats_.edges_off_map;
  stats_ = LandmarkStats{};
  stats_.edge_rows_ambiguous = ambiguous;
  stats_.edges_off_map = off_map;
  if (detection_.status != PlaneStatus::kOk || detection_.attentive < 0) return 0;
  const CameraModel& cam = stereo_.camera;
  if (disparity.empty() || disparity.type() != CV_16SC1 || disparity.cols != cam.width ||
      disparity.rows != cam.height)
    return 0;
  const auto& matches = segments.matches();
  const auto& left = segments.left_segments();
  const auto& right = segments.right_segments();
  const double sigma = stereo_.sigma_disparity_px;
  if (regions != nullptr) {
    // The disparity along every segment the loop below examines (the same tests, the same
    // capacity), one column each; segments within a block of each other share one region.
    segment_rois_.clear();
    for (size_t i = 0; i < matches.size(); ++i) {
      const SegmentMatch& match = matches[i];
      if (match.left < 0 || match.right < 0 || static_cast<size_t>(match.left) >= left.size() ||
          static_cast<size_t>(match.right) >= right.size())
        continue;
      const VerticalSegment& ls = left[static_cast<size_t>(match.left)];
      const int u = static_cast<int>(std::lround(ls.column_px));
      if (u < detection_.column_lo || u > detection_.column_hi) continue;
      if (segment_rois_.size() >= static_cast<size_t>(params_.max_candidates)) break;
      const int top = std::max(0, static_cast<int>(ls.top_row));
      const int bottom = std::min(cam.height - 1, static_cast<int>(ls.bottom_row));
      if (bottom < top) continue;
      segment_rois_.push_back(DisparityRoi{u, top, u, bottom});
    }
    std::sort(segment_rois_.begin(), segment_rois_.end(),
              [](const DisparityRoi& a, const DisparityRoi& b) { return a.x0 < b.x0; });
    size_t joined = 0;
    for (const DisparityRoi& q : segment_rois_) {
      DisparityRoi& last = segment_rois_[joined > 0 ? joined - 1 : 0];
      if (joined > 0 && q.x0 - last.x1 <= params_.block_size) {
        last.x1 = std::max(last.x1, q.x1);
        last.y0 = std::min(last.y0, q.y0);
        last.y1 = std::max(last.y1, q.y1);
      } else {
        segment_rois_[joined++] = q;
      }
    }
    if (!regions->need(std::span(segment_rois_).first(joined))) return 0;
    // The mask of detect_plane along them, now from their disparities.
    for (size_t q = 0; q < joined; ++q)
      build_mask_columns(disparity, segment_rois_[q].x0, segment_rois_[q].x1);
  }
  for (size_t i = 0; i < matches.size(); ++i) {
    const SegmentMatch& match = matches[i];
    if (match.left < 0 || match.right < 0 || static_cast<size_t>(match.left) >= left.size() ||
        static_cast<size_t>(match.right) >= right.size())
      continue;
    const VerticalSegment& ls = left[static_cast<size_t>(match.left)];
    const VerticalSegment& rs = right[static_cast<size_t>(match.right)];
    const int u = static_cast<int>(std::lround(ls.column_px));
    if (u < detection_.column_lo || u > detection_.column_hi) continue;
    if (static_cast<int>(candidates_.size()) >= params_.max_candidates) {
      ++stats_.dropped_capacity;
      continue;
    }
    LandmarkCandidate c;
    c.match = static_cast<int>(i);
    c.column_px = ls.column_px;
    c.disparity_px = match.disparity_px;
    c.length_similarity = length_similarity(ls.length(), rs.length());
    ++stats_.candidates;

    // Sec. 3.3: the dense disparity along the segment against the segment's; and how much of
    // it lies on the plane's valid disparities.
    int dense_n = 0, on_plane = 0, rows = 0;
    double dense_sum = 0.0;
    const int top = std::max(0, static_cast<int>(ls.top_row));
    const int bottom = std::min(cam.height - 1, static_cast<int>(ls.bottom_row));
    for (int v = top; v <= bottom; ++v) {
      ++rows;
      const int16_t d16 = disparity.ptr<int16_t>(v)[u];
      if (d16 > 0) {
        dense_sum += d16 / 16.0;
        ++dense_n;
      }
      on_plane += mask_.ptr<uint8_t>(v)[u] != 0;
    }
    c.dense_disparity_px = dense_n > 0 ? dense_sum / dense_n : 0.0;
    auto reject = [&](CandidateFate fate, int& counter) {
      c.fate = fate;
      ++counter;
      candidates_.push_back(c);
    };
    if (dense_n * 2 < rows ||
        std::abs(c.dense_disparity_px - c.disparity_px) > params_.dense_tolerance_px) {
      reject(CandidateFate::kFalseMatch, stats_.false_match);
      continue;
    }
    if (on_plane < params_.min_plane_fraction * rows) {
      reject(CandidateFate::kOffPlane, stats_.off_plane);
      continue;
    }
    // Sec. 3.4: not near a boundary edge (detected, or predicted where it was not found).
    const double xl = c.column_px - cam.cx_px;
    const double xr = double{rs.column_px} - cam.cx_px;
    const Eigen::Vector2d p = stereo_position(xl, xr, cam.focal_px, cam.baseline_m);
    const double margin_px = cam.focal_px * params_.edge_margin_m / std::max(kNearM, p.x());
    bool near_edge = false;
    for (const EdgeDetection& e : detection_.edge) {
      if (!e.in_view && !e.found) continue;
      const double at = e.found ? e.column_px : e.predicted_px;
      const double s = e.found ? e.sigma_px : e.predicted_sigma_px;
      near_edge = near_edge || std::abs(c.column_px - at) <= kSearchSigmas * s + margin_px;
    }
    if (near_edge) {
      reject(CandidateFate::kNearEdge, stats_.near_edge);
      continue;
    }
    if (c.length_similarity < params_.min_length_similarity) {
      reject(CandidateFate::kDissimilar, stats_.dissimilar);
      continue;
    }
    // Sec. 4.1: the feature on its plane.
    const Eigen::Matrix2d p_cov = stereo_covariance(xl, xr, cam.focal_px, cam.baseline_m, sigma);
    PlaneConstrainedEstimate est;
    if (!constrain_to_plane(p, p_cov, detection_.line, detection_.line_covariance, est)) {
      reject(CandidateFate::kFilterFailed, stats_.filter_failed);
      continue;
    }
    if (est.innovation * est.innovation >
        params_.plane_gate_sigma * params_.plane_gate_sigma * est.innovation_variance) {
      reject(CandidateFate::kOffPlane, stats_.off_plane);
      continue;
    }
    // Sec. 4.2: in the world through the attentive boundary edge, Eq. (14)-(15).
    const EdgeDetection& edge = detection_.edge[detection_.attentive];
    const BoundaryEdge& m_e = detection_.attentive == 0 ? plane.m1 : plane.m2;
    const BoundaryEdge& m_o = detection_.attentive == 0 ? plane.m2 : plane.m1;
    ExtractedLandmark lm;
    lm.match = static_cast<int>(i);
    lm.plane_index = detection_.plane_index;
    lm.head_observed = p;
    lm.head_observed_covariance = p_cov;
    lm.head = est.mean;
    lm.head_covariance = est.covariance;
    lm.world = landmark_world_position(m_e.position, m_o.position, edge.head, est.mean);
    const LandmarkPositionJacobians j =
        landmark_world_position_jacobians(m_e.position, m_o.position, edge.head, est.mean);
    lm.world_covariance_rank1 = j.d_pb * edge.head_covariance * j.d_pb.transpose() +
                                j.d_pf * est.covariance * j.d_pf.transpose();
    lm.world_covariance = lm.world_covariance_rank1 + j.d_me * m_e.covariance * j.d_me.transpose() +
                          j.d_mo * m_o.covariance * j.d_mo.transpose();
    lm.column_px = rs.column_px;
    lm.disparity_px = match.disparity_px;
    lm.length_px = std::min(ls.length(), rs.length());
    if (!lm.world.allFinite() || !lm.world_covariance.allFinite()) {
      reject(CandidateFate::kFilterFailed, stats_.filter_failed);
      continue;
    }
    c.fate = CandidateFate::kLandmark;
    candidates_.push_back(c);
    landmarks_.push_back(lm);
    ++stats_.landmarks;
  }
  return stats_.landmarks;
}

double reference_plane_score(const ReferencePlane& p, const RobotState& state,
                             const StereoParams& stereo, const LandmarkParams& params) {
  const CameraModel& cam = stereo.camera;
  const MotionState& x = state.mean;
  if (!x.allFinite() || !plane_valid(p)) return 0.0;
  const Eigen::Vector2d viewer = head_axis(x, stereo.head_offset_m);
  const double psi = x(2) + x(3);
  const Eigen::Vector2d axis(std::cos(psi), std::sin(psi));
  const double facing = std::abs(axis.dot(p.normal));
  if (facing < std::cos(params.max_incidence_deg * kDeg)) return 0.0;
  Eigen::Vector2d q1 = world_to_head(x, p.m1.position, stereo.head_offset_m);
  Eigen::Vector2d q2 = world_to_head(x, p.m2.position, stereo.head_offset_m);
  auto edge_in_view = [&](const Eigen::Vector2d& q, const BoundaryEdge& m) {
    if (q.x() < kNearM || !p.edge_usable(m, viewer)) return false;
    const double u = cam.cx_px - cam.focal_px * q.y() / q.x();
    return u >= 0.0 && u < cam.width;
  };
  if (!edge_in_view(q1, p.m1) && !edge_in_view(q2, p.m2)) return 0.0;
  if (0.5 * (q1.x() + q2.x()) > stereo.max_range_m) return 0.0;
  // Clip the segment to the space in front of the head, then count its columns.
  auto clip = [&](Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    if (a.x() >= kNearM) return;
    const double t = (kNearM - a.x()) / (b.x() - a.x());
    a = a + t * (b - a);
  };
  clip(q1, q2);
  clip(q2, q1);
  const double u1 = std::clamp(cam.cx_px - cam.focal_px * q1.y() / q1.x(), 0.0, cam.width - 1.0);
  const double u2 = std::clamp(cam.cx_px - cam.focal_px * q2.y() / q2.x(), 0.0, cam.width - 1.0);
  return std::abs(u2 - u1) * facing;
}

int rank_reference_planes(std::span<const ReferencePlane> planes, const RobotState& state,
                          const StereoParams& stereo, const LandmarkParams& params,
                          std::span<int> order) {
  constexpr size_t kMaxRanked = 64;
  double scores[kMaxRanked];
  size_t n = 0;
  const size_t limit = std::min(order.size(), kMaxRanked);
  for (size_t k = 0; k < planes.size(); ++k) {
    const double score = reference_plane_score(planes[k], state, stereo, params);
    if (!(score > 0.0)) continue;
    // Insertion into the descending list, the lowest falls off when full.
    size_t i = 0;
    if (n < limit) {
      i = n++;
    } else {
      if (limit == 0 || score <= scores[limit - 1]) continue;
      i = limit - 1;
    }
    while (i > 0 && scores[i - 1] < score) {
      scores[i] = scores[i - 1];
      order[i] = order[i - 1];
      --i;
    }
    scores[i] = score;
    order[i] = static_cast<int>(k);
  }
  return static_cast<int>(n);
}

int choose_reference_plane(std::span<const ReferencePlane> planes, const RobotState& state,
                           const StereoParams& stereo, const LandmarkParams& params) {
  int best = -1;
  const std::span<int> one(&best, 1);
  return rank_reference_planes(planes, state, stereo, params, one) > 0 ? best : -1;
}

// --- Store ----------------------------------------------------------------------------------

LandmarkMap::LandmarkMap(const LandmarkParams& params) : params_(params) {
  params_.validate();
  const auto capacity = static_cast<size_t>(params_.capacity);
  const auto history = static_cast<size_t>(params_.history);
  slots_.assign(capacity, Landmark{});
  ring_.assign(capacity * history, LandmarkObservation{});
  scratch_.assign(2 * history, LandmarkObservation{});
  // A pair brings at most max_candidates landmarks (LandmarkExtractor).
  association_.assign(static_cast<size_t>(params_.max_candidates), -1);
  chi2_.assign(static_cast<size_t>(params_.max_candidates), 0.0);
  claimed_.assign(capacity, uint8_t{0});
}

double LandmarkMap::gate(const Landmark& s, const Eigen::Vector2d& world,
                         const Eigen::Matrix2d& cov) const {
  const Eigen::Matrix2d c = s.world_covariance + cov;
  if (!(c.determinant() > 0.0)) return std::numeric_limits<double>::infinity();
  const Eigen::Vector2d e = world - s.world;
  return e.dot(c.inverse() * e);
}

int LandmarkMap::associate(std::span<const ExtractedLandmark> pair, int64_t timestamp_ns) {
  const size_t n = std::min(pair.size(), association_.size());
  associated_count_ = static_cast<int>(n);
  std::fill(claimed_.begin(), claimed_.end(), uint8_t{0});
  // The best unclaimed stored landmark of landmark i: its slot and chi^2 (infinite: none).
  const auto best_for = [&](size_t i) {
    const ExtractedLandmark& lm = pair[i];
    association_[i] = -1;
    chi2_[i] = std::numeric_limits<double>::infinity();
    if (!lm.world.allFinite() || !finite_psd(lm.world_covariance)) return;
    double best = params_.gate_chi2;
    for (size_t k = 0; k < slots_.size(); ++k) {
      const Landmark& s = slots_[k];
      if (s.id == 0 || claimed_[k] != 0 || s.plane_index != lm.plane_index ||
          s.last_seen_ns >= timestamp_ns)
        continue;
      const double chi2 = gate(s, lm.world, lm.world_covariance);
      if (chi2 <= best) {
        best = chi2;
        association_[i] = static_cast<int>(k);
        chi2_[i] = chi2;
      }
    }
  };
  for (size_t i = 0; i < n; ++i) best_for(i);
  // Nearest pairs first; a landmark whose best was taken by a nearer one looks again among the
  // rest. chi2_ < 0 marks the landmarks decided.
  int paired = 0;
  for (;;) {
    size_t next = n;
    for (size_t i = 0; i < n; ++i) {
      if (chi2_[i] >= 0.0 && std::isfinite(chi2_[i]) && (next == n || chi2_[i] < chi2_[next]))
        next = i;
    }
    if (next == n) break;
    const auto k = static_cast<size_t>(association_[next]);
    if (claimed_[k] != 0) {
      best_for(next);
      continue;
    }
    claimed_[k] = 1;
    chi2_[next] = -1.0;
    ++paired;
  }
  return paired;
}

void LandmarkMap::record(size_t slot, const LandmarkObservation& o) {
  Landmark& s = slots_[slot];
  ring_[slot * static_cast<size_t>(params_.history) +
        static_cast<size_t>(s.observations % params_.history)] = o;
  ++s.observations;
}

bool LandmarkMap::seen_together(size_t a, size_t b) const {
  // Two landmarks seen in one pair are two lines (their kept histories share a timestamp).
  const auto h = static_cast<size_t>(params_.history);
  const int na = std::min(slots_[a].observations, params_.history);
  const int nb = std::min(slots_[b].observations, params_.history);
  for (int i = 0; i < na; ++i) {
    const int64_t t = ring_[a * h + static_cast<size_t>(i)].timestamp_ns;
    for (int j = 0; j < nb; ++j) {
      if (ring_[b * h + static_cast<size_t>(j)].timestamp_ns == t) return true;
    }
  }
  return false;
}

void LandmarkMap::merge_into(size_t keep, size_t gone) {
  Landmark& k = slots_[keep];
  Landmark& g = slots_[gone];
  // The two estimates fused (Kalman, as an observation of each other).
  const Eigen::Matrix2d cov = k.world_covariance + g.world_covariance;
  const Eigen::Matrix2d gain = k.world_covariance * cov.inverse();
  k.world += gain * (g.world - k.world);
  const Eigen::Matrix2d p = (Eigen::Matrix2d::Identity() - gain) * k.world_covariance;
  k.world_covariance = 0.5 * (p + p.transpose());
  // Their kept observations joined in time order, the newest `history` of them kept.
  const auto h = static_cast<size_t>(params_.history);
  const int nk = std::min(k.observations, params_.history);
  const int ng = std::min(g.observations, params_.history);
  const int sk = k.observations - nk, sg = g.observations - ng;
  int a = 0, b = 0, m = 0;
  while (a < nk || b < ng) {
    const LandmarkObservation* ok =
        a < nk ? &ring_[keep * h + static_cast<size_t>((sk + a) % params_.history)] : nullptr;
    const LandmarkObservation* og =
        b < ng ? &ring_[gone * h + static_cast<size_t>((sg + b) % params_.history)] : nullptr;
    if (og == nullptr || (ok != nullptr && ok->timestamp_ns <= og->timestamp_ns)) {
      scratch_[static_cast<size_t>(m++)] = *ok;
      ++a;
    } else {
      scratch_[static_cast<size_t>(m++)] = *og;
      ++b;
    }
  }
  const int total = k.observations + g.observations;
  const int kept = std::min(m, params_.history);
  for (int i = 0; i < kept; ++i) {
    ring_[keep * h + static_cast<size_t>((total - kept + i) % params_.history)] =
        scratch_[static_cast<size_t>(m - kept + i)];
  }
  k.observations = total;
  k.first_seen_ns = std::min(k.first_seen_ns, g.first_seen_ns);
  k.last_seen_ns = std::max(k.last_seen_ns, g.last_seen_ns);
  g = Landmark{};
  --size_;
  ++merged_;
}

int LandmarkMap::commit(std::span<const ExtractedLandmark> pair, int64_t timestamp_ns,
                        std::span<uint32_t> ids, bool add_new) {
  const size_t n = std::min(pair.size(), static_cast<size_t>(associated_count_));
  int stored = 0;
  for (size_t i = 0; i < pair.size(); ++i) {
    if (i < ids.size()) ids[i] = 0;
    const ExtractedLandmark& lm = pair[i];
    if (i >= n || !lm.world.allFinite() || !finite_psd(lm.world_covariance)) continue;
    size_t slot = 0;
    if (association_[i] >= 0) {
      // Kalman fusion of the stored estimate with this observation.
      slot = static_cast<size_t>(association_[i]);
      Landmark& s = slots_[slot];
      const Eigen::Matrix2d cov = s.world_covariance + lm.world_covariance;
      const Eigen::Matrix2d k = s.world_covariance * cov.inverse();
      s.world += k * (lm.world - s.world);
      const Eigen::Matrix2d p = (Eigen::Matrix2d::Identity() - k) * s.world_covariance;
      s.world_covariance = 0.5 * (p + p.transpose());
      ++fused_;
    } else {
      if (!add_new) continue;
      bool found = false;
      for (size_t k = 0; k < slots_.size() && !found; ++k) {
        if (slots_[k].id == 0) slot = k, found = true;
      }
      if (!found) {
        ++dropped_full_;
        continue;
      }
      Landmark& s = slots_[slot];
      s = Landmark{};
      s.id = next_id_++;
      if (next_id_ == 0) next_id_ = 1;
      s.plane_index = lm.plane_index;
      s.world = lm.world;
      s.world_covariance = lm.world_covariance;
      s.first_seen_ns = timestamp_ns;
      ++size_;
    }
    LandmarkObservation o;
    o.timestamp_ns = timestamp_ns;
    o.world = lm.world;
    o.world_covariance = lm.world_covariance;
    o.head = lm.head;
    o.column_px = lm.column_px;
    o.disparity_px = lm.disparity_px;
    o.length_px = lm.length_px;
    record(slot, o);
    slots_[slot].last_seen_ns = timestamp_ns;
    if (i < ids.size()) ids[i] = slots_[slot].id;
    ++stored;
  }
  // A fused landmark may now gate with another stored copy of the same line (one added when
  // the two estimates were still apart): merged, unless the two were ever seen in one pair.
  for (size_t i = 0; i < n; ++i) {
    if (association_[i] < 0) continue;
    auto slot = static_cast<size_t>(association_[i]);
    for (size_t k = 0; k < slots_.size(); ++k) {
      const Landmark& s = slots_[slot];
      const Landmark& other = slots_[k];
      if (k == slot || other.id == 0 || other.plane_index != s.plane_index ||
          gate(other, s.world, s.world_covariance) > params_.gate_chi2 || seen_together(slot, k))
        continue;
      const bool keep_other = other.observations > s.observations ||
                              (other.observations == s.observations && other.id < s.id);
      const size_t keep = keep_other ? k : slot, gone = keep_other ? slot : k;
      const uint32_t gone_id = slots_[gone].id, keep_id = slots_[keep].id;
      merge_into(keep, gone);
      for (size_t j = 0; j < n && j < ids.size(); ++j) {
        if (ids[j] == gone_id) ids[j] = keep_id;
      }
      // The association of this pair follows the survivor.
      for (size_t j = 0; j < n; ++j) {
        if (association_[j] == static_cast<int>(gone)) association_[j] = static_cast<int>(keep);
      }
      slot = keep;
    }
  }
  associated_count_ = 0;
  return stored;
}

uint32_t LandmarkMap::observe(const ExtractedLandmark& lm, int64_t timestamp_ns) {
  const std::span<const ExtractedLandmark> one(&lm, 1);
  uint32_t id = 0;
  associate(one, timestamp_ns);
  commit(one, timestamp_ns, std::span<uint32_t>(&id, 1));
  return id;
}

const Landmark* LandmarkMap::find(uint32_t id) const {
  if (id == 0) return nullptr;
  for (const Landmark& s : slots_) {
    if (s.id == id) return &s;
  }
  return nullptr;
}

int LandmarkMap::history(uint32_t id, std::span<LandmarkObservation> out) const {
  const Landmark* s = find(id);
  if (s == nullptr) return 0;
  const auto slot = static_cast<size_t>(s - slots_.data());
  const int kept = std::min({s->observations, params_.history, static_cast<int>(out.size())});
  const int start = s->observations - kept;
  for (int k = 0; k < kept; ++k) {
    out[static_cast<size_t>(k)] = ring_[slot * static_cast<size_t>(params_.history) +
                                        static_cast<size_t>((start + k) % params_.history)];
  }
  return kept;
}

void LandmarkMap::clear() {
  std::fill(slots_.begin(), slots_.end(), Landmark{});
  size_ = 0;
  associated_count_ = 0;
  fused_ = merged_ = dropped_full_ = 0;
}

}  // namespace scooter::estimation
