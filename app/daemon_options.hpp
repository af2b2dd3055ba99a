// Everything the daemon's core reads from the configuration, gathered once at start-up into
// plain values (the loop never looks a key up by name).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "app/explore_worker.hpp"
#include "app/repeat_plan.hpp"
#include "app/vehicle_link.hpp"
#include "app/visual_relocalizer.hpp"
#include "config/config.hpp"
#include "drivers/gpio_backend.hpp"
#include "drivers/stereo_camera_factory.hpp"
#include "estimation/dense_disparity.hpp"
#include "estimation/landmark_localizer.hpp"
#include "estimation/landmarks.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/object_map.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/rectification.hpp"
#include "estimation/stereo_params.hpp"
#include "estimation/vertical_segments.hpp"
#include "estimation/view_change_gate.hpp"
#include "estimation/viewpoint_history.hpp"
#include "estimation/visual_map_filter.hpp"
#include "planning/gaze/edge_gaze.hpp"
#include "planning/gaze/landmark_rules.hpp"
#include "rt/executive.hpp"
#include "rt/rt_setup.hpp"

namespace scooter::app {

struct StageBudgets {
  int64_t sense_ns = 1'000'000;
  int64_t predict_ns = 200'000;
  int64_t stereo_ns = 15'000'000;
  int64_t localize_ns = 5'000'000;
  int64_t map_ns = 5'000'000;
  int64_t gaze_ns = 3'000'000;
  int64_t control_ns = 500'000;
  int64_t actuate_ns = 1'000'000;
};

// How the localize stage uses a range-profile fix (Kidono et al. section 2.5).
enum class LocalizationMethod : uint8_t {
  kEkf,    // a measurement update with the covariance of the similarity surface
  kReset,  // the paper's: the pose becomes the fix, the region circumscribes the subregion
  kOff,    // odometry only (no localize stage)
};
const char* to_string(LocalizationMethod method);

// The keys SIGHUP may change while the loop runs (schema: reloadable).
struct ReloadableOptions {
  int64_t odometry_stale_ns = 50'000'000;
  int64_t head_stale_ns = 100'000'000;
  int64_t camera_stale_ns = 1'000'000'000;
  uint32_t deadline_miss_limit = 5;
  double head_max_rate_rad_s = 1.0;
  double max_speed_m_s = 1.0;
  double accel_m_s2 = 0.5;
};

// The landmarks.* keys (issue 9; Moon, Miura, Shirai): extraction, the store, and their use as
// EKF measurements in the localize stage during REPEAT.
struct LandmarkOptions {
  bool enabled = false;  // landmarks.enabled
  estimation::LandmarkTrackerParams tracker;
  double update_interval_s = 0.2;  // landmarks.update_interval_s
  int64_t min_remaining_ns = 0;    // landmarks.min_remaining_ms: defer when less is left
  // Sec. 5: the extraction and stop rules (landmarks.extract_*, stop_*, gaze_settle_deg) and
  // the gaze on the attentive boundary edge (head.*, landmarks.gaze_margin_px,
  // gaze.fov_margin_sigma).
  planning::LandmarkRuleParams rules;
  planning::EdgeGazeParams edge_gaze;
};

struct DaemonOptions {
  rt::ExecutiveOptions executive;
  rt::RtOptions rt;
  StageBudgets budgets;
  std::string log_level = "info";
  std::string can_uri;
  std::string camera_uri;
  drivers::GpioOptions gpio;
  VehicleLinkOptions vehicle;
  estimation::MotionParams motion;
  estimation::StereoParams stereo;  // with a calibration: the rectified camera
  // stereo.calibration_file: raw cameras, rectified in the stereo stage (issue 5 item 1).
  std::optional<estimation::StereoCalibration> calibration;
  // stereo.segment_*: vertical line segments (Moon et al. section 3.3) for the landmarks.
  estimation::VerticalSegmentParams segments;
  estimation::MapParams map;
  estimation::LocalizerParams localizer;
  LocalizationMethod localization = LocalizationMethod::kEkf;
  double localization_gate_chi2 = 16.27;
  // localizer.measurement_inflation is REPEAT's (and EXPLORE's); TEACH uses this one.
  double teach_measurement_inflation = 20.0;
  // EKF: only fixes from a view that changed since the last fused one (localization.fuse_min_*).
  estimation::ViewChangeParams fuse_gate;
  RepeatOptions repeat;
  LandmarkOptions landmarks;
  double cross_track_limit_m = 1.0;  // safety.cross_track_limit_m
  bool reset_when_due = true;        // region reset only when estimation::region_reset_due()
  estimation::ViewpointParams viewpoints;
  double camera_fps = 20.0;
  ReloadableOptions reloadable;
  std::string control_socket;
  std::string state_dir;
  // The black box: cycles kept (blackbox.seconds / rt.period_ms; 0: off) and files kept.
  std::size_t black_box_records = 200;
  std::size_t black_box_keep = 5;
  VisualMapOptions visual_map;  // visual_map_options()
  ExploreOptions explore;       // explore_options()
  // The covariance of a pose the operator gives (`pose`): localization.given_pose_sigma_*.
  double given_pose_sigma_m = 0.1;
  double given_pose_heading_sigma_rad = 5.0 * 0.017453292519943295;
};

DaemonOptions daemon_options(const config::Config& config);

// The explore.* keys (and the robot, head and visual-map filter keys they need): the EXPLORE
// mode's options, shared with scooter-sim's explore scenario. The stereo parameters give the
// camera; throws std::invalid_argument naming a parameter out of range.
ExploreOptions explore_options(const config::Config& config,
                               const estimation::StereoParams& stereo);

// The visual_map.* keys: the visual map's parameters (also scooter-sim's relocalize scenario)
// and the daemon's teach images and relocalize sweep (issue 10 item 7).
estimation::VisualMapParams visual_map_params(const config::Config& config);
VisualMapOptions visual_map_options(const config::Config& config);

// The landmarks.* keys onto the estimation structs (also for the landmark bench programs).
estimation::LandmarkParams landmark_params(const config::Config& config);
estimation::ReferencePlaneParams reference_plane_params(const config::Config& config);
estimation::DenseDisparityParams landmark_dense_params(const config::Config& config);
LandmarkOptions landmark_options(const config::Config& config);

// The visual-map filter's parameters from the visual_map.* keys (the attention and appearance
// keys are shared with the relocalization map) and the rectified camera of the stereo stage.
estimation::VisualMapFilterParams visual_map_filter_params(const config::Config& config,
                                                           const estimation::StereoParams& stereo);

// camera.uri says to run without a camera ("none", or empty): no stereo, map or localization.
bool camera_disabled(std::string_view camera_uri);
// The camera.* keys as the camera backends take them (drivers/stereo_camera_factory.hpp).
drivers::CameraOptions camera_options(const config::Config& config);

}  // namespace scooter::app
