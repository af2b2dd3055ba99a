// Synthetic scenes for the estimation tests and benchmarks: walls as line segments, ray
// casting for the true range profile, and stereo-like object points with the usual
// range-squared uncertainty, sampled with a seeded generator so every run is the same.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/observation.hpp"

namespace scooter::estimation::testing {

struct Segment {
  Eigen::Vector2d a, b;
};

struct Scene {
  std::vector<Segment> walls;
};

// An L-shaped room: a 6 m x 4 m hall with a 2 m wide corridor leaving along +x, plus a
// pillar, shifted by `offset`. Distinct enough in every direction to localize in.
inline Scene l_shaped_room(Eigen::Vector2d offset = Eigen::Vector2d::Zero()) {
  const std::vector<Eigen::Vector2d> outline = {{0.0, 0.0}, {10.0, 0.0}, {10.0, 2.0},
                                                {6.0, 2.0}, {6.0, 4.0},  {0.0, 4.0}};
  Scene scene;
  for (std::size_t i = 0; i < outline.size(); ++i) {
    scene.walls.push_back({outline[i] + offset, outline[(i + 1) % outline.size()] + offset});
  }
  const std::vector<Eigen::Vector2d> pillar = {{2.0, 2.6}, {2.6, 2.6}, {2.6, 3.0}, {2.0, 3.0}};
  for (std::size_t i = 0; i < pillar.size(); ++i) {
    scene.walls.push_back({pillar[i] + offset, pillar[(i + 1) % pillar.size()] + offset});
  }
  return scene;
}

// Distance along the ray from `origin` in `world_bearing` to the first wall, or infinity.
inline double cast_ray(const Scene& scene, const Eigen::Vector2d& origin, double world_bearing) {
  const Eigen::Vector2d dir(std::cos(world_bearing), std::sin(world_bearing));
  double best = std::numeric_limits<double>::infinity();
  for (const Segment& w : scene.walls) {
    const Eigen::Vector2d e = w.b - w.a;
    const double denom = dir.x() * e.y() - dir.y() * e.x();
    if (std::abs(denom) < 1e-12) continue;
    const Eigen::Vector2d q = w.a - origin;
    const double t = (q.x() * e.y() - q.y() * e.x()) / denom;
    const double u = (q.x() * dir.y() - q.y() * dir.x()) / denom;
    if (t > 1e-9 && u >= 0.0 && u <= 1.0) best = std::min(best, t);
  }
  return best;
}

struct CameraModel {
  Eigen::Vector2d origin = Eigen::Vector2d(-0.2, 0.0);  // camera centre, robot frame
  double fov_rad = 60.0 * std::numbers::pi / 180.0;
  int columns = 160;
  double max_range_m = 6.0;
  double range_sigma_per_m2 = 0.004;  // sigma_r = k r^2, as a disparity error gives
  double bearing_sigma_rad = 0.002;
  double pan_rad = 0.0;  // camera heading relative to the body
};

// Covariance of a point at range r along bearing b (robot frame) seen by `camera`.
inline Eigen::Matrix2d point_covariance(const CameraModel& camera, double r, double b) {
  const double sr = camera.range_sigma_per_m2 * r * r;
  const double sb = r * camera.bearing_sigma_rad;
  Eigen::Matrix2d rot;
  rot << std::cos(b), -std::sin(b), std::sin(b), std::cos(b);
  return rot * Eigen::Vector2d(sr * sr, sb * sb).asDiagonal() * rot.transpose();
}

// What the stereo stage would report at the true pose (x, y, theta): one object point per
// column where a wall is within range (noisy when rng is given) and the range profile.
inline StereoObservation observe(const Scene& scene, const Eigen::Vector3d& pose,
                                 const CameraModel& camera, std::mt19937* rng = nullptr) {
  StereoObservation obs;
  obs.pan_rad = camera.pan_rad;
  obs.profile.origin = camera.origin;
  obs.profile.max_range_m = camera.max_range_m;
  const Eigen::Vector2d cam_world =
      pose.head<2>() + Eigen::Rotation2Dd(pose.z()).toRotationMatrix() * camera.origin;
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int c = 0; c < camera.columns; ++c) {
    const double b = camera.pan_rad - camera.fov_rad / 2 +
                     camera.fov_rad * (c + 0.5) / camera.columns;  // robot frame, ascending
    double r = cast_ray(scene, cam_world, pose.z() + b);
    const bool valid = r <= camera.max_range_m;
    obs.profile.bearing_rad.push_back(b);
    if (!valid) {
      obs.profile.range_m.push_back(camera.max_range_m);
      obs.profile.valid.push_back(false);
      continue;
    }
    const Eigen::Matrix2d cov = point_covariance(camera, r, b);
    Eigen::Vector2d p = camera.origin + r * Eigen::Vector2d(std::cos(b), std::sin(b));
    if (rng != nullptr) {
      const Eigen::Matrix2d l = cov.llt().matrixL();
      p += l * Eigen::Vector2d(normal(*rng), normal(*rng));
      r = (p - camera.origin).norm();
    }
    obs.profile.range_m.push_back(std::min(r, camera.max_range_m));
    obs.profile.valid.push_back(true);
    ObjectPoint op;
    op.position = p;
    op.covariance = cov;
    op.column = c;
    obs.points.push_back(op);
  }
  return obs;
}

// Map points every `spacing_m` along every wall, with an isotropic standard deviation.
inline std::size_t fill_map(ObjectMap& map, const Scene& scene, double spacing_m, double sigma_m) {
  std::size_t added = 0;
  for (const Segment& w : scene.walls) {
    const double length = (w.b - w.a).norm();
    const int n = std::max(1, static_cast<int>(std::floor(length / spacing_m)));
    for (int i = 0; i < n; ++i) {
      MapPoint p;
      p.position = w.a + (w.b - w.a) * ((i + 0.5) / n);
      p.covariance = Eigen::Matrix2d::Identity() * sigma_m * sigma_m;
      if (map.insert(p)) ++added;
    }
  }
  return added;
}

// Distance from p to the nearest wall.
inline double distance_to_walls(const Scene& scene, const Eigen::Vector2d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Segment& w : scene.walls) {
    const Eigen::Vector2d e = w.b - w.a;
    const double t = std::clamp(e.dot(p - w.a) / e.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (w.a + t * e - p).norm());
  }
  return best;
}

}  // namespace scooter::estimation::testing
