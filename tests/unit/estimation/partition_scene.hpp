// The rendered partition the landmark tests share (issue 9; Moon, Miura, Shirai sec. 3): a
// textured partition 3 m ahead (left +0.7 .. -0.5 m) before a wall at 6 m, 320 x 240, with the
// reference plane the taught map would give for it and the landmark and dense-disparity
// parameters that suit the small image.
#pragma once

#include <Eigen/Core>

#include "estimation/dense_disparity.hpp"
#include "estimation/landmarks.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

namespace scooter::estimation::testing {

struct RenderedPartition {
  StereoParams stereo;
  RenderedPair pair;
  ReferencePlane plane;  // the partition's front face, normal towards the camera
};

inline RenderedPartition render_partition() {
  RenderedPartition r;
  r.stereo.camera = small_camera();
  r.stereo.max_disparity_px = 47;
  r.stereo.camera_height_m = 1.0;
  Scene s;
  // Scene frame: x right, z forward; our left = -x.
  s.planes.push_back(vertical_wall(-0.7, 3.0, 0.5, 3.0, 1.0, 1.8, 21));
  s.planes.push_back(vertical_wall(-4.0, 6.0, 4.0, 6.0, 1.0, 2.4, 22));
  s.planes.push_back(floor_plane(1.0, 23));
  for (auto& p : s.planes) p.scale_m = 0.06, p.contrast = 0.6;
  r.pair = render(s, r.stereo.camera);
  r.plane.m1.position = {3.0, 0.7};
  r.plane.m2.position = {3.0, -0.5};
  r.plane.m1.covariance = r.plane.m2.covariance = 1e-4 * Eigen::Matrix2d::Identity();
  r.plane.normal = {1.0, 0.0};
  return r;
}

// Fewer plane pixels and edge rows than the defaults ask of a 640 x 480 image.
inline LandmarkParams partition_landmark_params() {
  LandmarkParams p;
  p.min_plane_pixels = 100;
  p.edge_min_rows = 15;
  return p;
}

inline DenseDisparityParams partition_dense_params() {
  return DenseDisparityParams{48, 15, 10, 10};
}

}  // namespace scooter::estimation::testing
