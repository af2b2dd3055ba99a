// Ground truth for vertical segments (vertical_segments_test, segments_accuracy): the true
// vertical edges of a ray-cast scene (the ends of its vertical walls and box faces), which of
// them the right camera sees, and each matched segment against the visible edge it lies on.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

#include "estimation/vertical_segments.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation::testing {

// A vertical edge of the scene in the renderer's head frame (X right, Y down, Z forward).
struct TrueEdge {
  double x = 0.0, z = 0.0;                // floor-plan position
  double y_top = 0.0, y_bottom = 0.0;     // Y extent (down is positive)
  double inward_x = 0.0, inward_z = 0.0;  // unit vector along the wall, into it
};

inline std::vector<TrueEdge> true_edges(const Scene& scene) {
  std::vector<TrueEdge> out;
  for (const TexturedPlane& p : scene.planes) {
    if (!p.vertical) continue;
    for (int end = 0; end < 2; ++end) {
      const double u = end == 0 ? p.u_min : p.u_max;
      const Eigen::Vector3d at = p.origin + u * p.u;
      const Eigen::Vector3d in = end == 0 ? p.u : Eigen::Vector3d(-p.u);
      out.push_back({at.x(), at.z(), p.v_min, p.v_max, in.x(), in.z()});
    }
  }
  return out;
}

// True when the right camera sees the edge at height y (head frame Y): the ray to a point 1 cm
// inside the wall from the edge hits that wall first.
inline bool edge_visible(const Scene& scene, const CameraModel& cam, const TrueEdge& e, double y) {
  const Eigen::Vector3d centre(cam.baseline_m / 2.0, 0.0, 0.0);
  const Eigen::Vector3d target(e.x + 0.01 * e.inward_x, y, e.z + 0.01 * e.inward_z);
  const Eigen::Vector3d dir = target - centre;
  if (dir.z() <= 0.05) return false;
  double t = 0.0, value = 0.0;
  if (!cast(scene, centre, dir, t, value)) return false;
  return std::abs(t - 1.0) < 1e-3;
}

struct SegmentAccuracy {
  int matches = 0;         // matched segments
  int at_edges = 0;        // of which on a visible true edge
  int within_3_sigma = 0;  // of those, the true edge within Mahalanobis distance 3
  int elsewhere = 0;       // matches not at a true edge (texture edges on surfaces)
  int off_surface = 0;     // of those, no true surface within 3 sigma along their bearing
  int non_finite = 0;
  double worst_mahalanobis = 0.0;
};

// Each match is taken back into the head frame; the true edges whose right-image column lies
// within 1.5 px of the segment's, whose image rows overlap it and which the right camera sees
// there are its candidates, and the one nearest to it (Mahalanobis) is its truth.
inline SegmentAccuracy check_segments(const VerticalSegmentStereo& stereo, double pan_rad,
                                      const Scene& scene) {
  SegmentAccuracy a;
  const StereoParams& p = stereo.stereo_params();
  const CameraModel& cam = p.camera;
  const std::vector<TrueEdge> edges = true_edges(scene);
  const Eigen::Matrix2d to_head = Eigen::Rotation2Dd(-pan_rad).toRotationMatrix();
  for (const SegmentMatch& m : stereo.matches()) {
    ++a.matches;
    if (!m.position.allFinite() || !m.covariance.allFinite()) {
      ++a.non_finite;
      continue;
    }
    const VerticalSegment& s = stereo.right_segments()[static_cast<size_t>(m.right)];
    const Eigen::Vector2d head = to_head * (m.position - p.head_offset_m);  // x fwd, y left
    const Eigen::Matrix2d cov = to_head * m.covariance * to_head.transpose();
    const Eigen::Matrix2d info = cov.inverse();
    double best = std::numeric_limits<double>::infinity();
    for (const TrueEdge& e : edges) {
      const double zr = e.z, xr = e.x - cam.baseline_m / 2.0;
      if (zr < 0.3) continue;
      const double column = cam.cx_px + cam.focal_px * xr / zr;
      if (std::abs(column - static_cast<double>(s.column_px)) > 1.5) continue;
      const double row_top = cam.cy_px + cam.focal_px * e.y_top / zr;
      const double row_bottom = cam.cy_px + cam.focal_px * e.y_bottom / zr;
      const double lo = std::max<double>(row_top, s.top_row);
      const double hi = std::min<double>(row_bottom, s.bottom_row);
      if (hi < lo) continue;
      const double y_mid = (0.5 * (lo + hi) - cam.cy_px) * zr / cam.focal_px;
      if (!edge_visible(scene, cam, e, y_mid)) continue;
      const Eigen::Vector2d truth(e.z, -e.x);  // head frame: forward, left
      const Eigen::Vector2d r = head - truth;
      best = std::min(best, std::sqrt(r.dot(info * r)));
    }
    if (!std::isfinite(best)) {
      // Not at an edge: a texture edge, which must still lie on a surface along its bearing.
      ++a.elsewhere;
      const double range = head.norm();
      const Eigen::Vector2d unit = head / range;
      const double sigma = std::sqrt(unit.dot(cov * unit));
      bool on_surface = false;
      for (double r : surface_ranges(scene, Eigen::Vector2d(-unit.y(), unit.x()))) {
        on_surface = on_surface || std::abs(r - range) <= 3.0 * sigma;
      }
      a.off_surface += on_surface ? 0 : 1;
      continue;
    }
    ++a.at_edges;
    a.within_3_sigma += best <= 3.0 ? 1 : 0;
    a.worst_mahalanobis = std::max(a.worst_mahalanobis, best);
  }
  return a;
}

// A room of plain-ish surfaces with distinct brightness, so that box edges and a door frame
// are long vertical segments: a back wall with a door opening onto a darker corridor wall, a
// side wall, two or three boxes of their own brightness, a textured floor. Seeds vary the
// layout; the tests' seeds (1-3) differ from the accuracy table's unseen ones (11-20).
inline Scene box_room(uint32_t seed, double camera_height) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene s;
  s.noise_seed = seed;
  const double back = 4.5 + 1.0 * u(rng);
  const double door = -0.8 + 1.6 * u(rng), door_w = 0.8 + 0.3 * u(rng);
  auto wall = [&](double x0, double z0, double x1, double z1, double height, uint32_t tex,
                  double brightness) {
    TexturedPlane w = vertical_wall(x0, z0, x1, z1, camera_height, height, tex);
    w.brightness = brightness;
    w.contrast = 0.12;
    w.scale_m = 0.08;
    s.planes.push_back(w);
  };
  wall(-4.0, back, door, back, 2.4, seed * 10 + 1, 0.55 + 0.1 * u(rng));
  wall(door + door_w, back, 4.0, back, 2.4, seed * 10 + 2, 0.55 + 0.1 * u(rng));
  wall(-4.0, back + 1.5, 4.0, back + 1.5, 2.4, seed * 10 + 3, 0.2 + 0.1 * u(rng));
  wall(-2.2 - 0.5 * u(rng), 0.5, -2.2 - 0.5 * u(rng), back, 2.4, seed * 10 + 4, 0.45);
  const int boxes = 2 + static_cast<int>(u(rng) * 2);
  for (int b = 0; b < boxes; ++b) {
    const double z = 1.3 + 2.5 * u(rng), x = -1.6 + 3.0 * u(rng), w = 0.4 + 0.5 * u(rng);
    const double brightness = u(rng) < 0.5 ? 0.8 + 0.1 * u(rng) : 0.25 + 0.1 * u(rng);
    wall(x, z, x + w, z + 0.3 * (u(rng) - 0.5), 0.7 + 0.9 * u(rng),
         seed * 10 + 5 + static_cast<uint32_t>(b), brightness);
  }
  s.planes.push_back(floor_plane(camera_height, seed * 10 + 9));
  return s;
}

}  // namespace scooter::estimation::testing
