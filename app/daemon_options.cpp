// Maps configuration keys onto the daemon's option structs (see daemon_options.hpp).
#include "app/daemon_options.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "config/config_error.hpp"

namespace scooter::app {
namespace {

int64_t ms_to_ns(double ms) {
  return static_cast<int64_t>(std::llround(ms * 1e6));
}

// The attention operator and the appearance encoding (001 sections IV-V) are the same for the
// relocalization map and the interpolated visual map: one set of visual_map.* keys for both.
void read_visual_encoding(const config::Config& c, estimation::AttentionParams* attention,
                          int* patch_px, bool* subtract_mean, int* pca_dims) {
  attention->window_px = static_cast<int>(c.get_int("visual_map.window_px"));
  attention->suppression_px = static_cast<int>(c.get_int("visual_map.suppression_px"));
  attention->max_candidates = static_cast<int>(c.get_int("visual_map.max_candidates"));
  attention->min_density_fraction = c.get_double("visual_map.min_density_fraction");
  *patch_px = static_cast<int>(c.get_int("visual_map.patch_px"));
  *subtract_mean = c.get_bool("visual_map.subtract_mean");
  *pca_dims = static_cast<int>(c.get_int("visual_map.pca_dims"));
}

}  // namespace

const char* to_string(LocalizationMethod method) {
  switch (method) {
    case LocalizationMethod::kEkf:
      return "ekf";
    case LocalizationMethod::kReset:
      return "reset";
    case LocalizationMethod::kOff:
      return "off";
  }
  return "unknown";
}

DaemonOptions daemon_options(const config::Config& c) {
  DaemonOptions o;
  o.log_level = c.get_string("log.level");
  o.executive.period_ns = ms_to_ns(c.get_double("rt.period_ms"));
  o.rt.priority = static_cast<int>(c.get_int("rt.priority"));
  o.rt.cpu = static_cast<int>(c.get_int("rt.cpu"));
  o.rt.lock_memory = c.get_bool("rt.mlockall");
  o.rt.lock_on_fault = c.get_bool("rt.mlockall_onfault");
  o.rt.prefault_stack_kb = static_cast<int>(c.get_int("rt.prefault_stack_kb"));
  o.rt.require = c.get_bool("rt.require");

  o.budgets.sense_ns = ms_to_ns(c.get_double("stages.sense_ms"));
  o.budgets.predict_ns = ms_to_ns(c.get_double("stages.predict_ms"));
  o.budgets.stereo_ns = ms_to_ns(c.get_double("stages.stereo_ms"));
  o.budgets.localize_ns = ms_to_ns(c.get_double("stages.localize_ms"));
  o.budgets.map_ns = ms_to_ns(c.get_double("stages.map_ms"));
  o.budgets.gaze_ns = ms_to_ns(c.get_double("stages.gaze_ms"));
  o.budgets.control_ns = ms_to_ns(c.get_double("stages.control_ms"));
  o.budgets.actuate_ns = ms_to_ns(c.get_double("stages.actuate_ms"));

  o.can_uri = c.get_string("can.uri");
  o.camera_uri = c.get_string("camera.uri");
  o.gpio.backend = c.get_string("gpio.backend");
  o.gpio.lines[drivers::index_of(drivers::GpioLine::kEstop)] = c.get_string("gpio.estop");
  o.gpio.lines[drivers::index_of(drivers::GpioLine::kTeachButton)] =
      c.get_string("gpio.teach_button");
  o.gpio.lines[drivers::index_of(drivers::GpioLine::kStatusLed)] = c.get_string("gpio.status_led");
  o.gpio.lines[drivers::index_of(drivers::GpioLine::kCameraTrigger)] =
      c.get_string("gpio.camera_trigger");
  o.gpio.debounce_ns = ms_to_ns(c.get_double("gpio.debounce_ms"));
  o.vehicle.ids.odometry = static_cast<uint32_t>(c.get_int("can.id_odometry"));
  o.vehicle.ids.head_state = static_cast<uint32_t>(c.get_int("can.id_head_state"));
  o.vehicle.ids.drive_command = static_cast<uint32_t>(c.get_int("can.id_drive_command"));
  o.vehicle.ids.head_command = static_cast<uint32_t>(c.get_int("can.id_head_command"));
  o.vehicle.ids.heartbeat = static_cast<uint32_t>(c.get_int("can.id_heartbeat"));
  o.vehicle.max_frames_per_cycle = static_cast<size_t>(c.get_int("can.max_frames_per_cycle"));
  o.vehicle.heartbeat_period_ns =
      static_cast<int64_t>(std::llround(1e9 / c.get_double("can.heartbeat_hz")));
  constexpr double kRad = std::numbers::pi / 180.0;
  o.motion.wheelbase_m = c.get_double("robot.wheelbase_m");
  o.motion.travel_variance_per_m = c.get_double("motion.travel_variance");
  o.motion.steering_stddev_rad = c.get_double("motion.steering_stddev_deg") * kRad;
  o.motion.steering_scale_stddev = c.get_double("motion.steering_scale_stddev");
  o.motion.steering_scale_corr_m = c.get_double("motion.steering_scale_corr_m");
  o.motion.pan_stddev_rad = c.get_double("motion.pan_stddev_deg") * kRad;
  o.vehicle.max_step_m = c.get_double("motion.max_step_m");
  estimation::StereoParams& st = o.stereo;
  st.camera.focal_px = c.get_double("stereo.focal_px");
  st.camera.cx_px = c.get_double("stereo.cx_px");
  st.camera.cy_px = c.get_double("stereo.cy_px");
  st.camera.width = static_cast<int>(c.get_int("camera.width_px"));
  st.camera.height = static_cast<int>(c.get_int("camera.height_px"));
  st.camera.baseline_m = c.get_double("stereo.baseline_m");
  st.head_offset_m = Eigen::Vector2d(c.get_double("stereo.head_offset_x_m"),
                                     c.get_double("stereo.head_offset_y_m"));
  st.camera_height_m = c.get_double("stereo.camera_height_m");
  st.sigma_disparity_px = c.get_double("stereo.sigma_disparity_px");
  st.max_disparity_px = static_cast<int>(c.get_int("stereo.max_disparity_px"));
  estimation::VerticalSegmentParams& seg = o.segments;
  seg.min_length_px = static_cast<int>(c.get_int("stereo.segment_min_length_px"));
  seg.link_gradient = static_cast<int>(c.get_int("stereo.segment_link_gradient"));
  seg.min_mean_gradient = static_cast<int>(c.get_int("stereo.segment_min_mean_gradient"));
  seg.max_lean = c.get_double("stereo.segment_max_lean");
  seg.max_count = static_cast<int>(c.get_int("stereo.segment_max_count"));
  seg.intensity_tolerance = c.get_double("stereo.segment_intensity_tolerance");
  seg.max_match_cost = c.get_double("stereo.segment_max_match_cost");
  seg.min_length_similarity = c.get_double("stereo.segment_min_length_similarity");
  seg.pan_sigma_rad = c.get_double("motion.pan_stddev_deg") * std::numbers::pi / 180.0;
  if (const std::string file = c.get_string("stereo.calibration_file"); !file.empty()) {
    // The camera model of a calibration file replaces the keys above: the stereo stage
    // rectifies the raw images once per pair with remap tables computed here.
    try {
      o.calibration = estimation::load_stereo_calibration(file);
      const estimation::Rectifier rectifier(
          *o.calibration, cv::Size(o.stereo.camera.width, o.stereo.camera.height));
      o.stereo.camera = rectifier.camera();
    } catch (const config::ConfigError&) {
      throw;
    } catch (const std::exception& e) {
      throw config::ConfigError("stereo.calibration_file", 0, "stereo.calibration_file", e.what());
    }
  }
  st.max_range_m = c.get_double("stereo.max_range_m");
  st.feature_row_step = static_cast<int>(c.get_int("stereo.feature_row_step"));
  st.distinct_margin = static_cast<int>(c.get_int("stereo.match_distinct_margin"));
  st.range_vote_margin_px = c.get_double("stereo.range_vote_margin_px");
  st.histogram_votes_per_px = c.get_double("stereo.histogram_threshold_slope");
  o.map.max_range_m = st.max_range_m;
  o.map.capacity = static_cast<std::size_t>(c.get_int("map.capacity"));
  o.map.gate_chi2 = c.get_double("map.gate_chi2");
  o.map.max_gate_radius_m = c.get_double("map.max_gate_radius_m");
  o.map.interpolation = c.get_bool("map.interpolation");
  o.map.delete_after_misses = static_cast<int>(c.get_int("map.delete_after_misses"));
  o.map.verify_baseline_m = c.get_double("map.verify_baseline_m");
  o.map.max_integration_range_m = c.get_double("map.max_integration_range_m");
  o.viewpoints.capacity = static_cast<std::size_t>(c.get_int("map.history_viewpoints"));
  {
    // Point ids over all viewpoints: map.capacity x the sightings per point, and never more
    // than every viewpoint listing as many points as an observation may.
    const auto per_point = static_cast<std::size_t>(c.get_int("map.history_ids_per_point"));
    const std::size_t ids = std::min(o.map.capacity * per_point,
                                     o.viewpoints.capacity * o.map.max_points_per_observation);
    constexpr std::size_t kMaxIds = std::size_t{1} << 31;
    if (ids > kMaxIds) {
      throw config::ConfigError(
          "map.history_ids_per_point", 0, "map.history_ids_per_point",
          fmt::format("the viewpoint history would store {} point ids (map.capacity {} x {} per "
                      "point): expected at most {}",
                      ids, o.map.capacity, per_point, kMaxIds));
    }
    o.viewpoints.id_capacity = ids;
  }
  const std::string method = c.get_string("localization.method");
  o.localization = method == "reset" ? LocalizationMethod::kReset
                   : method == "off" ? LocalizationMethod::kOff
                                     : LocalizationMethod::kEkf;
  o.localizer.subdivisions = static_cast<int>(c.get_int("localization.subdivisions"));
  o.localizer.max_levels = static_cast<int>(c.get_int("localization.max_levels"));
  o.localizer.min_alpha = c.get_double("localization.min_alpha");
  o.localizer.measurement_inflation = c.get_double("localization.measurement_inflation");
  o.localizer.max_range_m = c.get_double("localization.max_range_m");
  o.localizer.min_fix_sigma_m = c.get_double("localization.min_fix_sigma_m");
  o.localizer.min_fix_sigma_rad = c.get_double("localization.min_fix_sigma_deg") * kRad;
  o.localizer.max_residual_m = c.get_double("localization.max_residual_m");
  o.localizer.bin_merge_m = c.get_double("localization.bin_merge_m");
  o.localizer.unknown_at_mean = c.get_bool("localization.unknown_at_mean");
  o.localizer.reset_to_first_level = c.get_bool("localization.reset_to_first_level");
  o.localizer.fix_covariance = c.get_string("localization.fix_covariance") == "curvature"
                                   ? estimation::FixCovariance::kCurvature
                                   : estimation::FixCovariance::kSpread;
  o.localizer.similarity = c.get_string("localization.similarity") == "normalized"
                               ? estimation::Similarity::kNormalized
                               : estimation::Similarity::kRange;
  o.localizer.max_normalized_residual = c.get_double("localization.max_normalized_residual");
  o.localizer.map_range_sigma_m = c.get_double("localization.map_range_sigma_m");
  o.localizer.focal_baseline_px_m = st.camera.focal_px * st.camera.baseline_m;
  o.localizer.sigma_disparity_px = st.sigma_disparity_px;
  o.localization_gate_chi2 = c.get_double("localization.gate_chi2");
  o.teach_measurement_inflation = c.get_double("localization.teach_measurement_inflation");
  o.fuse_gate.min_travel_m = c.get_double("localization.fuse_min_travel_m");
  o.fuse_gate.min_pan_rad = c.get_double("localization.fuse_min_pan_deg") * kRad;
  o.fuse_gate.min_heading_rad = c.get_double("localization.fuse_min_heading_deg") * kRad;
  RepeatOptions& rp = o.repeat;
  rp.grid.resolution_m = c.get_double("planning.grid_resolution_m");
  rp.grid.margin_m = c.get_double("planning.grid_margin_m");
  rp.grid.robot_width_m = c.get_double("robot.width_m");
  rp.grid.motion_error_m = c.get_double("planning.motion_error_m");
  const double wheelbase = c.get_double("robot.wheelbase_m");
  const double max_steer = c.get_double("robot.max_steer_deg") * kRad;
  rp.planner.footprint.wheelbase_m = wheelbase;
  rp.planner.footprint.length_m = c.get_double("planning.body_length_m");
  rp.planner.footprint.front_overhang_m = c.get_double("planning.front_overhang_m");
  rp.planner.turning_radius_m = c.get_double("planning.turn_radius_scale") *
                                planning::min_turning_radius(wheelbase, max_steer);
  rp.planner.heading_bins = static_cast<int>(c.get_int("planning.heading_bins"));
  rp.planner.lattice_resolution_m = c.get_double("planning.lattice_resolution_m");
  rp.planner.collision_step_m = c.get_double("planning.collision_step_m");
  rp.planner.clearance_cost_weight = c.get_double("planning.clearance_cost_weight");
  rp.planner.clearance_cost_range_m = c.get_double("planning.clearance_cost_range_m");
  rp.planner.heuristic_weight = c.get_double("planning.heuristic_weight");
  rp.planner.search_from_goal = c.get_string("planning.search_from") == "goal";
  rp.planner.max_expansions = static_cast<std::size_t>(c.get_int("planning.max_expansions"));
  rp.planner.time_limit_ms = c.get_double("planning.time_limit_ms");
  rp.planner.goal_escape_m = c.get_double("planning.goal_escape_m");
  rp.planner.max_segments = static_cast<std::size_t>(c.get_int("planning.max_segments"));
  planning::FollowerParams& f = rp.follower;
  f.wheelbase_m = wheelbase;
  f.max_steer_rad = max_steer;
  f.steer_rate_rad_s = c.get_double("robot.steer_rate_deg_s") * kRad;
  f.max_speed_m_s = c.get_double("robot.max_speed_m_s");
  f.accel_m_s2 = c.get_double("robot.accel_m_s2");
  f.lateral_accel_m_s2 = c.get_double("planning.lateral_accel_m_s2");
  f.stanley_gain = c.get_double("planning.stanley_gain");
  f.softening_m_s = c.get_double("planning.stanley_softening_m_s");
  f.preview_s = c.get_double("planning.feedforward_preview_s");
  f.steer_error_slowdown_rad = c.get_double("planning.steer_error_slowdown_deg") * kRad;
  f.min_speed_m_s = c.get_double("planning.min_speed_m_s");
  f.goal_tolerance_m = c.get_double("planning.goal_tolerance_m");
  rp.replan_deviation_m = c.get_double("planning.replan_deviation_m");
  rp.known_corridor_m = c.get_double("planning.known_corridor_m");
  planning::GazeParams& g = rp.gaze;
  g.policy = planning::gaze_policy_from_string(c.get_string("gaze.policy"));
  g.pan_min_rad = c.get_double("head.pan_min_deg") * kRad;
  g.pan_max_rad = c.get_double("head.pan_max_deg") * kRad;
  g.max_rate_rad_s = c.get_double("head.max_rate_deg_s") * kRad;
  g.coarse_step_rad = c.get_double("gaze.coarse_step_deg") * kRad;
  g.fine_step_rad = c.get_double("gaze.fine_step_deg") * kRad;
  g.max_candidates = static_cast<int>(c.get_int("gaze.max_candidates"));
  g.max_points = static_cast<std::size_t>(c.get_int("gaze.max_points"));
  g.fov_margin_sigma = c.get_double("gaze.fov_margin_sigma");
  g.fuse_prior = c.get_bool("gaze.fuse_prior");
  g.arc_nearby_m = c.get_double("gaze.arc_nearby_m");
  g.sweep_period_s = c.get_double("gaze.sweep_period_s");
  g.sweep_amplitude_rad = c.get_double("gaze.sweep_amplitude_deg") * kRad;
  rp.areas.tolerance_rad = c.get_double("gaze.observable_tolerance_deg") * kRad;
  rp.areas.bridge_viewpoints = static_cast<int>(c.get_int("gaze.bridge_viewpoints"));
  rp.viewpoints.observation_interval_s = c.get_double("gaze.observation_interval_s");
  rp.viewpoints.covariance_step_m = c.get_double("gaze.covariance_step_m");
  rp.viewpoints.accumulate_covariance = c.get_bool("gaze.accumulate_covariance");
  rp.viewpoints.speed_m_s = c.get_double("robot.max_speed_m_s");
  o.cross_track_limit_m = c.get_double("safety.cross_track_limit_m");
  o.reset_when_due = c.get_bool("localization.reset_when_due");
  o.camera_fps = c.get_double("camera.fps");
  ReloadableOptions& r = o.reloadable;
  r.odometry_stale_ns = ms_to_ns(c.get_double("safety.odometry_stale_ms"));
  r.head_stale_ns = ms_to_ns(c.get_double("safety.head_stale_ms"));
  r.camera_stale_ns = ms_to_ns(c.get_double("safety.camera_stale_ms"));
  r.deadline_miss_limit = static_cast<uint32_t>(c.get_int("safety.deadline_miss_limit"));
  r.head_max_rate_rad_s = c.get_double("head.max_rate_deg_s") * std::numbers::pi / 180.0;
  r.max_speed_m_s = c.get_double("robot.max_speed_m_s");
  r.accel_m_s2 = c.get_double("robot.accel_m_s2");
  o.vehicle.odometry_stale_ns = r.odometry_stale_ns;
  o.vehicle.head_stale_ns = r.head_stale_ns;
  o.control_socket = c.get_string("control.socket");
  o.state_dir = c.get_string("paths.state_dir");
  o.black_box_records = static_cast<std::size_t>(std::ceil(
      c.get_double("blackbox.seconds") * 1e9 / static_cast<double>(o.executive.period_ns)));
  o.black_box_keep = static_cast<std::size_t>(c.get_int("blackbox.keep"));
  o.landmarks = landmark_options(c);
  if (o.repeat.gaze.policy == planning::GazePolicy::kLandmarks && !o.landmarks.enabled) {
    const config::Origin& origin = c.origin("gaze.policy");
    throw config::ConfigError(origin.file, origin.line, "gaze.policy",
                              "'landmarks' keeps the landmarks' boundary edge in view: expected "
                              "landmarks.enabled = true with it (or another policy)");
  }
  o.repeat.reference_planes = o.landmarks.enabled;
  o.repeat.planes = reference_plane_params(c);
  o.visual_map = visual_map_options(c);
  o.explore = explore_options(c, o.stereo);
  o.explore.motion = o.motion;
  o.given_pose_sigma_m = c.get_double("localization.given_pose_sigma_m");
  o.given_pose_heading_sigma_rad =
      c.get_double("localization.given_pose_sigma_deg") * std::numbers::pi / 180.0;
  return o;
}

estimation::LandmarkParams landmark_params(const config::Config& c) {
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
  return p;
}

estimation::ReferencePlaneParams reference_plane_params(const config::Config& c) {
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

estimation::DenseDisparityParams landmark_dense_params(const config::Config& c) {
  estimation::DenseDisparityParams p;
  p.num_disparities = static_cast<int>(c.get_int("landmarks.dense_num_disparities"));
  p.block_size = static_cast<int>(c.get_int("landmarks.dense_block_size"));
  return p;
}

LandmarkOptions landmark_options(const config::Config& c) {
  LandmarkOptions o;
  o.enabled = c.get_bool("landmarks.enabled");
  o.tracker.landmarks = landmark_params(c);
  o.tracker.dense = landmark_dense_params(c);
  o.tracker.fuse_gate_chi2 = c.get_double("landmarks.fuse_gate_chi2");
  o.tracker.max_fused_per_pair = static_cast<int>(c.get_int("landmarks.max_fused_per_pair"));
  o.update_interval_s = c.get_double("landmarks.update_interval_s");
  o.min_remaining_ns = ms_to_ns(c.get_double("landmarks.min_remaining_ms"));
  constexpr double kRad = std::numbers::pi / 180.0;
  planning::LandmarkRuleParams& r = o.rules;
  r.extract_edge_distance_m = c.get_double("landmarks.extract_edge_distance_m");
  r.extract_gaze_angle_rad = c.get_double("landmarks.extract_gaze_angle_deg") * kRad;
  r.stop_and_go = c.get_bool("landmarks.stop_and_go");
  r.stop_min_travel_m = c.get_double("landmarks.stop_min_travel_m");
  r.stop_timeout_s = c.get_double("landmarks.stop_timeout_s");
  r.settle_rad = c.get_double("landmarks.gaze_settle_deg") * kRad;
  planning::EdgeGazeParams& g = o.edge_gaze;
  g.pan_min_rad = c.get_double("head.pan_min_deg") * kRad;
  g.pan_max_rad = c.get_double("head.pan_max_deg") * kRad;
  g.max_rate_rad_s = c.get_double("head.max_rate_deg_s") * kRad;
  g.margin_px = c.get_double("landmarks.gaze_margin_px");
  g.margin_sigma = c.get_double("gaze.fov_margin_sigma");
  return o;
}

estimation::VisualMapFilterParams visual_map_filter_params(const config::Config& c,
                                                           const estimation::StereoParams& stereo) {
  estimation::VisualMapFilterParams p;
  read_visual_encoding(c, &p.attention, &p.patch_px, &p.subtract_mean, &p.pca_dims);
  p.attention.border_px = p.patch_px / 2 + 1;
  p.match_threshold = c.get_double("visual_map.match_threshold");
  p.search_radius_px = c.get_double("visual_map.filter_search_radius_px");
  p.min_observations = static_cast<int>(c.get_int("visual_map.filter_min_observations"));
  p.max_extrapolation_m = c.get_double("visual_map.filter_max_extrapolation_m");
  p.min_sigma_px = c.get_double("visual_map.filter_min_sigma_px");
  p.gate_base = c.get_double("visual_map.filter_gate_base");
  p.observation_correlation = c.get_double("visual_map.filter_observation_correlation");
  p.new_image_distance_m = c.get_double("visual_map.filter_new_image_distance_m");
  p.merge_distance_m = c.get_double("visual_map.filter_merge_distance_m");
  p.max_landmarks = static_cast<int>(c.get_int("visual_map.filter_max_landmarks"));
  p.prune_after_images = static_cast<int>(c.get_int("visual_map.filter_prune_after_images"));
  p.map_heading_rad = c.get_double("visual_map.filter_map_heading_deg") * std::numbers::pi / 180.0;
  p.focal_px = stereo.camera.focal_px;
  p.cx_px = stereo.camera.cx_px;
  p.cy_px = stereo.camera.cy_px;
  p.head_offset_m = stereo.head_offset_m;
  p.validate();
  return p;
}

ExploreOptions explore_options(const config::Config& c, const estimation::StereoParams& stereo) {
  constexpr double kRad = std::numbers::pi / 180.0;
  ExploreOptions o;
  o.filter = visual_map_filter_params(c, stereo);
  o.width_px = stereo.camera.width;
  o.height_px = stereo.camera.height;
  o.pan_min_rad = c.get_double("head.pan_min_deg") * kRad;
  o.pan_max_rad = c.get_double("head.pan_max_deg") * kRad;
  planning::ExplorationParams& ep = o.exploration;
  ep.step_m = c.get_double("explore.step_m");
  ep.seed_width_m = c.get_double("explore.seed_width_m");
  ep.min_ring_points = static_cast<int>(c.get_int("explore.min_ring_points"));
  ep.random_step_min_m = c.get_double("explore.random_step_min_m");
  ep.random_step_max_m = c.get_double("explore.random_step_max_m");
  ep.heading_tolerance_rad = c.get_double("explore.heading_tolerance_deg") * kRad;
  // The camera reaches the map heading with the pan head from either side.
  ep.max_heading_offset_rad = std::min(-o.pan_min_rad, o.pan_max_rad);
  ep.map_heading_rad = o.filter.map_heading_rad;
  ep.wheelbase_m = c.get_double("robot.wheelbase_m");
  o.bumper_points = static_cast<int>(c.get_int("explore.bumper_points"));
  o.safety_margin_m = c.get_double("explore.safety_margin_m");
  o.bumper_support_m = c.get_double("explore.bumper_support_m");
  o.bumper_baseline_m = c.get_double("explore.bumper_baseline_m");
  o.bumper_min_range_m = c.get_double("explore.bumper_min_range_m");
  o.sensor_m = stereo.head_offset_m;
  o.translation_noise = c.get_double("explore.translation_noise");
  o.rotation_noise = c.get_double("explore.rotation_noise");
  o.kturn_arc_m = c.get_double("explore.kturn_arc_m");
  o.max_steer_rad = c.get_double("robot.max_steer_deg") * kRad;
  o.max_images = static_cast<int>(c.get_int("explore.max_images"));
  o.max_steps = static_cast<int>(c.get_int("explore.max_steps"));
  o.settle_rad = c.get_double("explore.settle_deg") * kRad;
  planning::MoveDriverParams& d = o.driver;
  d.speed_m_s = c.get_double("explore.speed_m_s");
  d.accel_m_s2 = c.get_double("explore.accel_m_s2");
  d.max_steer_rad = o.max_steer_rad;
  d.steer_timeout_s = c.get_double("explore.steer_timeout_s");
  return o;
}

bool camera_disabled(std::string_view camera_uri) {
  return camera_uri.empty() || camera_uri == "none";
}

drivers::CameraOptions camera_options(const config::Config& c) {
  drivers::CameraOptions o;
  o.devices.push_back(c.get_string("camera.left_device"));
  const std::string right = c.get_string("camera.right_device");
  o.side_by_side = right.empty();
  if (!o.side_by_side) o.devices.push_back(right);
  // The schema admits only GREY, YUYV and MJPG, so parsing cannot fail here.
  drivers::parse_camera_pixel_format(c.get_string("camera.format"), &o.format);
  o.width = static_cast<int>(c.get_int("camera.width_px"));
  o.height = static_cast<int>(c.get_int("camera.height_px"));
  o.fps = c.get_double("camera.fps");
  o.buffers = static_cast<int>(c.get_int("camera.buffers"));
  o.pair_tolerance_ms = c.get_double("camera.pair_tolerance_ms");
  o.stall_timeout_ms = c.get_double("camera.stall_timeout_ms");
  o.reopen_backoff_ms = c.get_double("camera.reopen_backoff_ms");
  return o;
}

// --- The visual map and relocalization (issue 10 item 7) ---

estimation::VisualMapParams visual_map_params(const config::Config& c) {
  estimation::VisualMapParams p;
  read_visual_encoding(c, &p.attention, &p.patch_px, &p.subtract_mean, &p.pca_dims);
  p.search_px = static_cast<int>(c.get_int("visual_map.search_px"));
  p.attention.border_px = p.patch_px / 2 + p.search_px;
  p.match_threshold = c.get_double("visual_map.match_threshold");
  p.min_observations = static_cast<int>(c.get_int("visual_map.min_observations"));
  p.landmark_rank = static_cast<int>(c.get_int("visual_map.landmark_rank"));
  p.image_weight_per_px = c.get_double("visual_map.image_weight");
  p.pose_weight_per_m = c.get_double("visual_map.pose_weight");
  p.max_iterations = static_cast<int>(c.get_int("visual_map.max_iterations"));
  p.convergence_m = c.get_double("visual_map.convergence_m");
  p.outlier_scale = c.get_double("visual_map.outlier_scale");
  p.consistency_sigma = c.get_double("visual_map.consistency_sigma");
  p.min_sigma_m = c.get_double("visual_map.min_sigma_m");
  p.min_spread_m = c.get_double("visual_map.min_spread_m");
  p.unresolved_sigma_m = c.get_double("visual_map.unresolved_sigma_m");
  p.refine_radius_m = c.get_double("visual_map.refine_radius_m");
  p.refine_min_sigma_px = c.get_double("visual_map.refine_min_sigma_px");
  p.refine_gate_sigma = c.get_double("visual_map.refine_gate_sigma");
  return p;
}

VisualMapOptions visual_map_options(const config::Config& c) {
  constexpr double kRad = std::numbers::pi / 180.0;
  VisualMapOptions v;
  v.params = visual_map_params(c);
  v.width_px = static_cast<int>(c.get_int("camera.width_px"));
  v.height_px = static_cast<int>(c.get_int("camera.height_px"));
  v.teach_spacing_m = c.get_double("visual_map.teach_spacing_m");
  v.teach_images = static_cast<int>(c.get_int("visual_map.teach_images"));
  v.teach_heading_tolerance_rad = c.get_double("visual_map.teach_heading_tolerance_deg") * kRad;
  v.min_training_images = static_cast<int>(c.get_int("visual_map.min_training_images"));
  v.sweep_step_rad = c.get_double("visual_map.relocalize_sweep_step_deg") * kRad;
  v.sweep_settle_rad = c.get_double("visual_map.relocalize_settle_deg") * kRad;
  v.pan_min_rad = c.get_double("head.pan_min_deg") * kRad;
  v.pan_max_rad = c.get_double("head.pan_max_deg") * kRad;
  v.head_offset_m = Eigen::Vector2d(c.get_double("stereo.head_offset_x_m"),
                                    c.get_double("stereo.head_offset_y_m"));
  v.trust_sigma_m = c.get_double("visual_map.relocalize_trust_sigma_m");
  v.relocalize_at_start = c.get_bool("visual_map.relocalize_at_start");
  return v;
}

}  // namespace scooter::app
