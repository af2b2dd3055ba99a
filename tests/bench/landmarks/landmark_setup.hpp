// Shared by the landmark bench programs: the landmarks.* keys (mapped in app/daemon_options), and
// a taught map of a simulator world built by the daemon's own stereo stage and map from pairs
// rendered along the world's teach route at exact poses.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "app/daemon_options.hpp"
#include "config/config.hpp"
#include "estimation/dense_disparity.hpp"
#include "estimation/landmarks.hpp"
#include "estimation/object_map.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "sim/renderer.hpp"
#include "sim/world.hpp"

namespace scooter::bench {

// The landmarks.* keys: app/daemon_options.hpp maps them, as for every other stage.
inline estimation::LandmarkParams landmark_params(const config::Config& c) {
  return app::landmark_params(c);
}
inline estimation::ReferencePlaneParams reference_plane_params(const config::Config& c) {
  return app::reference_plane_params(c);
}
inline estimation::DenseDisparityParams dense_params(const config::Config& c) {
  return app::landmark_dense_params(c);
}

// The taught map: every route pose, pans -60..60 deg, integrated at the exact pose with a
// small pose covariance; tentative points pruned as a teach run ends.
inline void teach_map(const sim::World& world, const app::DaemonOptions& options,
                      sim::StereoRenderer& renderer, estimation::ObjectMap& map) {
  estimation::StereoPipeline pipeline(options.stereo);
  estimation::StereoObservation obs;
  pipeline.prepare(obs);
  cv::Mat left, right;
  for (const sim::Pose2& pose : sim::route_poses(world, 0.25)) {
    for (double pan_deg : {-60.0, -30.0, 0.0, 30.0, 60.0}) {
      const double pan = pan_deg * std::numbers::pi / 180.0;
      renderer.render(pose, pan, left, right);
      if (pipeline.process(left, right, pan, 0, obs) != estimation::StereoStatus::kOk) continue;
      estimation::PoseEstimate estimate;
      estimate.mean = {pose.x, pose.y, pose.theta};
      estimate.covariance = Eigen::Vector3d(1e-4, 1e-4, 1e-5).asDiagonal();
      map.integrate(obs, estimate);
    }
  }
  map.prune_tentative();
}

}  // namespace scooter::bench
