// Shared by the landmark bench programs: the landmarks.* keys onto the estimation structs, and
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

inline estimation::LandmarkParams landmark_params(const config::Config& c) {
  estimation::LandmarkParams p;
  p.block_size = static_cast<int>(c.get_int("landmarks.dense_block_size"));
  p.sample_step = static_cast<int>(c.get_int("landmarks.sample_step_px"));
  p.min_plane_pixels = static_cast<int>(c.get_int("landmarks.min_plane_pixels"));
  p.disparity_bias_px = c.get_double("landmarks.disparity_bias_px");
  p.max_incidence_deg = c.get_double("landmarks.max_incidence_deg");
  p.min_window_px = c.get_double("landmarks.min_window_px");
  p.edge_run_px = static_cast<int>(c.get_int("landmarks.edge_run_px"));
  p.edge_min_rows = static_cast<int>(c.get_int("landmarks.edge_min_rows"));
  p.dense_tolerance_px = c.get_double("landmarks.dense_tolerance_px");
  p.min_plane_fraction = c.get_double("landmarks.min_plane_fraction");
  p.edge_margin_m = c.get_double("landmarks.edge_margin_m");
  p.min_length_similarity = c.get_double("landmarks.min_length_similarity");
  p.plane_gate_sigma = c.get_double("landmarks.plane_gate_sigma");
  p.max_candidates = static_cast<int>(c.get_int("landmarks.max_candidates"));
  p.capacity = static_cast<int>(c.get_int("landmarks.capacity"));
  p.history = static_cast<int>(c.get_int("landmarks.history"));
  p.gate_chi2 = c.get_double("landmarks.gate_chi2");
  p.stop_distance_m = c.get_double("landmarks.stop_distance_m");
  p.stop_gaze_deg = c.get_double("landmarks.stop_gaze_deg");
  return p;
}

inline estimation::ReferencePlaneParams reference_plane_params(const config::Config& c) {
  estimation::ReferencePlaneParams p;
  p.inlier_band_m = c.get_double("landmarks.plane_inlier_band_m");
  p.max_gap_m = c.get_double("landmarks.plane_max_gap_m");
  p.min_points = static_cast<int>(c.get_int("landmarks.plane_min_points"));
  p.min_width_m = c.get_double("landmarks.plane_min_width_m");
  p.pca_radius_m = c.get_double("landmarks.plane_pca_radius_m");
  p.max_candidates = static_cast<int>(c.get_int("landmarks.plane_max_candidates"));
  p.max_planes = static_cast<int>(c.get_int("landmarks.max_planes"));
  p.edge_clearance_m = c.get_double("landmarks.edge_clearance_m");
  return p;
}

inline estimation::DenseDisparityParams dense_params(const config::Config& c) {
  estimation::DenseDisparityParams p;
  p.num_disparities = static_cast<int>(c.get_int("landmarks.dense_num_disparities"));
  p.block_size = static_cast<int>(c.get_int("landmarks.dense_block_size"));
  return p;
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
