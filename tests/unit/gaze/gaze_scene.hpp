// Hand-made maps and teach histories for the gaze tests: points inserted directly, and
// viewpoints that "saw" the points the test says they saw.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/viewpoint_history.hpp"

namespace scooter::planning::testing {

namespace est = scooter::estimation;
constexpr double kDeg = std::numbers::pi / 180.0;

// The default stereo head of the config (f = 400 px, 640 px wide, 0.12 m baseline), with
// the pan axis on the front wheel so that camera = robot position in hand computations.
inline est::StereoParams stereo_params() {
  est::StereoParams p;
  p.camera.focal_px = 400.0;
  p.camera.cx_px = 319.5;
  p.camera.cy_px = 239.5;
  p.camera.width = 640;
  p.camera.height = 480;
  p.camera.baseline_m = 0.12;
  p.head_offset_m = Eigen::Vector2d::Zero();
  p.max_disparity_px = 64;
  p.max_range_m = 6.0;
  p.sigma_disparity_px = 0.5;
  return p;
}

// The head of the landmark gaze and rule tests (Moon et al. sec. 5): f = 500 px, 640 x 480,
// 0.12 m baseline, the pan axis 0.3 m ahead of the front wheel, the default disparity range.
inline est::StereoParams landmark_head() {
  est::StereoParams s;
  s.camera.width = 640;
  s.camera.height = 480;
  s.camera.focal_px = 500.0;
  s.camera.cx_px = 319.5;
  s.camera.cy_px = 239.5;
  s.camera.baseline_m = 0.12;
  s.head_offset_m = {0.3, 0.0};
  return s;
}

inline est::MapPoint map_point(double x, double y, double sigma = 0.02) {
  est::MapPoint p;
  p.position = Eigen::Vector2d(x, y);
  p.covariance = Eigen::Matrix2d::Identity() * sigma * sigma;
  return p;
}

inline est::PoseEstimate pose(double x, double y, double theta, double sigma_xy = 0.05,
                              double sigma_theta = 0.01) {
  est::PoseEstimate p;
  p.mean = Eigen::Vector3d(x, y, theta);
  p.covariance.diagonal() << sigma_xy * sigma_xy, sigma_xy * sigma_xy, sigma_theta * sigma_theta;
  return p;
}

// A wall of points along y = y0 for x in [x0, x1] (spacing m), on the robot's left when it
// drives along the x axis, and a teach history that drove along y = 0 and saw every point
// from every viewpoint within range (so all are observable from the x axis).
struct WallScene {
  est::ObjectMap map;
  est::ViewpointHistory history;
  std::vector<est::PointId> ids;

  explicit WallScene(double y0 = 2.0, double x0 = -3.0, double x1 = 8.0, double spacing = 0.1,
                     std::size_t capacity = 20'000)
      : map(make_map_params(capacity)), history(est::ViewpointParams{}) {
    for (double x = x0; x <= x1 + 1e-9; x += spacing) {
      if (auto id = map.insert(map_point(x, y0))) ids.push_back(*id);
    }
    std::vector<est::PointId> seen;
    for (double x = -2.0; x <= 6.0 + 1e-9; x += 0.25) {
      seen.clear();
      map.for_each([&](est::PointId id, const est::MapPoint& p) {
        if ((p.position - Eigen::Vector2d(x, 0.0)).norm() < 5.5) seen.push_back(id);
      });
      history.add(0, pose(x, 0.0, 0.0), 90.0 * kDeg, seen);
    }
  }
  static est::MapParams make_map_params(std::size_t capacity) {
    est::MapParams p;
    p.capacity = capacity;
    return p;
  }
};

}  // namespace scooter::planning::testing
