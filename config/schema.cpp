// The schema table: every configuration key in one place (like PX4's parameter
// definitions). To add a key, add one entry to kSchema in its section; the loader, the
// docs (docs/configuration.md) and the shipped config/scooterd.toml follow from it.
#include "config/schema.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "config/value.hpp"

namespace scooter::config {
namespace {

constexpr Reload kRestart = Reload::kRestart;
constexpr Reload kHup = Reload::kSighup;
constexpr std::string_view kGpioForm = R"("CHIP:OFFSET" (e.g. "gpiochip0:17") or "none")";

// clang-format off
constexpr KeySpec kSchema[] = {
  // key, default, [min, max,] unit / allowed forms, reload, description
  text("log.level", "info", "trace|debug|info|warn|error|critical|off", kHup, "Lowest severity that is logged (stderr, or the journal under systemd)"),

  real("rt.period_ms", 50.0, 0.1, 1000.0, "ms", kRestart, "Period of the fixed-rate loop (50 ms = 20 Hz)"),
  integer("rt.priority", 80, 0, 99, "", kRestart, "SCHED_FIFO priority of the loop thread; 0 = normal scheduling"),
  integer("rt.cpu", -1, -1, 1023, "", kRestart, "CPU the loop thread is pinned to; -1 = no affinity"),
  boolean("rt.mlockall", true, kRestart, "Lock all current and future memory pages (mlockall) so the loop never page-faults"),
  boolean("rt.mlockall_onfault", true, kRestart, "With rt.mlockall: lock each page when it is first touched (MCL_ONFAULT), not every mapped library page and reserve at once; warm-up touches what the loop uses"),
  integer("rt.prefault_stack_kb", 256, 0, 65536, "KiB", kRestart, "Stack touched at start-up so the loop thread never faults on it"),
  boolean("rt.require", false, kRestart, "Fail at start-up instead of warning once when an RT setting is not permitted"),

  real("stages.sense_ms", 1.0, 0.01, 1000.0, "ms", kRestart, "Budget of the sense stage: drain CAN, read GPIO, take the newest stereo pair"),
  real("stages.predict_ms", 0.2, 0.01, 1000.0, "ms", kRestart, "Budget of the predict stage: motion-model prediction from odometry"),
  real("stages.stereo_ms", 15.0, 0.01, 1000.0, "ms", kRestart, "Budget of the stereo stage: rectify, match, object points, range profile"),
  real("stages.localize_ms", 5.0, 0.01, 1000.0, "ms", kRestart, "Budget of the localize stage: range-profile search and EKF update"),
  real("stages.map_ms", 5.0, 0.01, 1000.0, "ms", kRestart, "Budget of the map stage: integrate the observation (teach)"),
  real("stages.gaze_ms", 3.0, 0.01, 1000.0, "ms", kRestart, "Budget of the gaze stage: choose the next pan direction (anytime)"),
  real("stages.control_ms", 0.5, 0.01, 1000.0, "ms", kRestart, "Budget of the control stage: path following, speed and steering, safety checks"),
  real("stages.actuate_ms", 1.0, 0.01, 1000.0, "ms", kRestart, "Budget of the actuate stage (critical: always runs): commands, heartbeat, LED"),

  text("can.uri", "socketcan:can0", "socketcan:IF|unix:PATH|sim|replay:DIR", kRestart, "CAN backend: SocketCAN interface, mock bus socket, in-process simulation or a recording"),
  integer("can.max_frames_per_cycle", 64, 1, 4096, "frames", kRestart, "Most frames the sense stage drains from the bus in one cycle"),
  integer("can.id_odometry", 0x110, 0, 0x7FF, "", kRestart, "CAN ID of ODOMETRY (ECU -> daemon)").as_hex(),
  integer("can.id_head_state", 0x111, 0, 0x7FF, "", kRestart, "CAN ID of HEAD_STATE (head -> daemon)").as_hex(),
  integer("can.id_drive_command", 0x210, 0, 0x7FF, "", kRestart, "CAN ID of DRIVE_COMMAND (daemon -> ECU)").as_hex(),
  integer("can.id_head_command", 0x211, 0, 0x7FF, "", kRestart, "CAN ID of HEAD_COMMAND (daemon -> head)").as_hex(),
  integer("can.id_heartbeat", 0x700, 0, 0x7FF, "", kRestart, "CAN ID of HEARTBEAT (daemon -> all)").as_hex(),
  real("can.heartbeat_hz", 10.0, 0.1, 100.0, "Hz", kRestart, "Rate of the HEARTBEAT frame"),

  text("camera.uri", "v4l2", "none|v4l2|v4l2:DEVICES|shm:NAME|sim|replay:DIR", kRestart, "Camera backend: V4L2 devices (camera.left_device/right_device, or v4l2:LEFT,RIGHT), simulator shared memory, in-process renderer or a recording; none = no camera (no stereo, map or localization)"),
  text("camera.left_device", "/dev/video0", "", kRestart, "V4L2 device of the left camera (ideally /dev/v4l/by-path/...)"),
  text("camera.right_device", "/dev/video1", "", kRestart, "V4L2 device of the right camera; empty = left_device is one side-by-side stereo device"),
  text("camera.format", "GREY", "GREY|YUYV|MJPG", kRestart, "Pixel format asked of the cameras (YUYV: the Y plane is used; MJPG is decoded)"),
  integer("camera.width_px", 640, 16, 8192, "px", kRestart, "Width of one camera image"),
  integer("camera.height_px", 480, 16, 8192, "px", kRestart, "Height of one camera image"),
  real("camera.fps", 20.0, 1.0, 240.0, "Hz", kRestart, "Frame rate asked of the cameras"),
  integer("camera.buffers", 4, 2, 32, "", kRestart, "mmap streaming buffers per device"),
  real("camera.pair_tolerance_ms", 10.0, 0.0, 1000.0, "ms", kRestart, "Largest difference of left and right buffer time stamps for a stereo pair"),
  real("camera.stall_timeout_ms", 500.0, 10.0, 60000.0, "ms", kRestart, "No frame for this long means the camera has stalled"),
  real("camera.reopen_backoff_ms", 1000.0, 10.0, 60000.0, "ms", kRestart, "Wait between attempts to reopen a lost camera (ENODEV)"),

  real("stereo.focal_px", 400.0, 1.0, 100000.0, "px", kRestart, "Focal length of the rectified images"),
  real("stereo.cx_px", 320.0, 0.0, 8192.0, "px", kRestart, "Principal point x of the rectified images"),
  real("stereo.cy_px", 240.0, 0.0, 8192.0, "px", kRestart, "Principal point y of the rectified images"),
  real("stereo.baseline_m", 0.12, 0.01, 2.0, "m", kRestart, "Distance between the left and right optical centres"),
  text("stereo.calibration_file", "", "", kRestart, "OpenCV stereo calibration (YAML/XML); empty = the images are rectified and the keys above are the intrinsics"),
  real("stereo.head_offset_x_m", -0.2, -5.0, 5.0, "m", kRestart, "Pan axis ahead of the front wheel's contact point (negative = behind)"),
  real("stereo.head_offset_y_m", 0.0, -2.0, 2.0, "m", kRestart, "Pan axis to the left of the front wheel's contact point"),
  real("stereo.camera_height_m", 1.0, 0.05, 3.0, "m", kRestart, "Height of the optical centres above the floor"),
  real("stereo.sigma_disparity_px", 0.5, 0.01, 10.0, "px", kRestart, "Standard deviation of a disparity measurement"),
  integer("stereo.max_disparity_px", 64, 1, 1024, "px", kRestart, "Largest disparity searched"),
  real("stereo.max_range_m", 6.0, 0.1, 100.0, "m", kRestart, "Object points farther than this are not used"),
  // Vertical line segments (Moon, Miura, Shirai sec. 3.3-3.4; estimation/vertical_segments.hpp).
  integer("stereo.segment_min_length_px", 20, 3, 8192, "px", kRestart, "Vertical segments shorter than this many image rows are dropped"),
  integer("stereo.segment_link_gradient", 40, 1, 1020, "", kRestart, "|Sobel x| an edge pixel needs to be linked into a vertical segment (a local maximum along its row)"),
  integer("stereo.segment_min_mean_gradient", 80, 1, 1020, "", kRestart, "Mean |Sobel x| over its edge pixels a vertical segment needs to be kept"),
  real("stereo.segment_max_lean", 0.05, 0.0, 1.0, "px/px", kRestart, "A vertical segment may drift by at most 1 + this x its length columns (edge pixels link within +-1 column from row to row)"),
  integer("stereo.segment_max_count", 512, 1, 100000, "segments", kRestart, "Vertical segments kept per image (preallocated; more are dropped and counted)"),
  real("stereo.segment_intensity_tolerance", 20.0, 0.1, 255.0, "grey levels", kRestart, "Segment matching: the grey-level differences beside a pair of segments (the smaller side plus half the larger) cost their sum divided by twice this"),
  real("stereo.segment_max_match_cost", 1.0, 0.0, 100.0, "", kRestart, "Segment matching: pairs costing more (length, endpoints, side intensities) are not matched"),
  real("stereo.segment_min_length_similarity", 0.7, 0.0, 1.0, "", kRestart, "Matched segments whose length similarity min/max (Moon et al. Eq. 11) is below this are dropped"),

  // Rejection of ambiguous matches (periodic texture; estimation/edge_stereo.hpp).
  integer("stereo.match_distinct_margin", 60, 0, 6375, "SAD", kRestart, "A match is kept only when every cost more than 1 px from the best exceeds the best by 15 % plus this many SAD units (5x5 window): rejects period-shifted matches on repetitive texture; 0 = the ratio alone"),

  integer("stereo.feature_row_step", 2, 1, 8, "rows", kRestart, "Edge features are taken from every n-th image row only (1 = every row); 2 halves the matching time for a few per cent fewer object points (docs/performance.md)"),

  // Object points near the range limit and the column histogram's bin rule (issue 5,
  // columns more than 20 cm off; estimation/object_points.hpp, docs/results.md).
  real("stereo.histogram_threshold_slope", 0.0, 0.0, 100.0, "votes/px", kRestart, "Range-dependent histogram threshold: a column's disparity bin at d px needs at least max(4, ceil(this x d)) votes; a near surface covers many image rows, a wrong match reaching the flat threshold there has few; 0 (default) = the flat threshold of Kidono et al. 2.2 (0.15 took lab to 0.9 % of columns over 20 cm from 1.0 % but cut the lab repeat clearance on seed 1 to 0.201 m from 0.349 m, docs/results.md)"),
  real("stereo.range_vote_margin_px", 1.0, 0.0, 16.0, "px", kRestart, "Matches up to this much disparity beyond stereo.max_range_m still vote in their column's histogram, and the range limit applies to the column's disparity (the mean of its voters); cutting every match at the limit keeps only the nearer part of a surface just beyond it, and pulls it inside the range; 0 = each match is cut at the limit"),

  text("gpio.backend", "gpiod", "gpiod|mock|mock:NAME", kRestart, "GPIO backend: libgpiod character device, the in-process mock, or a mock shared with a test process (/dev/shm/scooter-gpio-NAME)"),
  text("gpio.estop", "gpiochip0:17", "", kRestart, "E-stop input, active low, edge events, debounced").checked(&is_gpio_line, kGpioForm),
  text("gpio.teach_button", "gpiochip0:27", "", kRestart, "Teach button input: starts and stops a teach run").checked(&is_gpio_line, kGpioForm),
  text("gpio.status_led", "gpiochip0:22", "", kRestart, "Status LED output: one blink pattern per mode").checked(&is_gpio_line, kGpioForm),
  text("gpio.camera_trigger", "none", "", kRestart, "Camera trigger output: one pulse per frame for hardware-synchronized stereo").checked(&is_gpio_line, kGpioForm),
  real("gpio.debounce_ms", 20.0, 0.0, 1000.0, "ms", kRestart, "An input must hold its new level this long to count"),

  real("robot.wheelbase_m", 1.0, 0.1, 5.0, "m", kRestart, "Distance from the front wheel's contact point to the rear axle"),
  real("robot.width_m", 0.6, 0.1, 3.0, "m", kRestart, "Overall width, for obstacle inflation"),
  real("robot.max_steer_deg", 40.0, 1.0, 89.0, "deg", kRestart, "Largest steering angle either way"),
  real("robot.steer_rate_deg_s", 60.0, 1.0, 1000.0, "deg/s", kRestart, "Largest steering rate"),
  real("robot.max_speed_m_s", 1.0, 0.01, 5.0, "m/s", kHup, "Largest speed commanded in repeat and explore"),
  real("robot.accel_m_s2", 0.5, 0.01, 10.0, "m/s^2", kHup, "Largest acceleration and deceleration commanded"),

  real("motion.travel_variance", 1.0e-4, 0.0, 1.0, "m^2/m", kRestart, "Odometry travel variance per metre travelled (Moon et al. Eq. 3: sigma_s^2 = k |s|)"),
  real("motion.steering_stddev_deg", 0.5, 0.0, 10.0, "deg", kRestart, "Standard deviation of a steering-angle reading"),
  real("motion.pan_stddev_deg", 0.2, 0.0, 10.0, "deg", kRestart, "Standard deviation of a pan-angle reading"),
  real("motion.steering_scale_stddev", 0.0, 0.0, 0.5, "", kRestart, "Standard deviation of the steering reading's relative (scale) error, which varies slowly over the distance travelled; modelled as a heading random walk in the prediction (0 = white steering noise only, Moon et al. Eq. 3)"),
  real("motion.steering_scale_corr_m", 5.0, 0.01, 1000.0, "m", kRestart, "Correlation length of the steering scale error over the distance travelled"),
  real("motion.max_step_m", 0.5, 0.01, 10.0, "m", kRestart, "Largest plausible front-wheel travel between two ODOMETRY frames; more is an odometry fault"),

  integer("map.capacity", 100000, 1000, 10000000, "points", kRestart, "Object points the map holds; allocated before the loop starts"),
  real("map.gate_chi2", 9.0, 0.1, 100.0, "", kRestart, "Mahalanobis gate of a correspondence between an observed and a map point (Kidono Eq. 6)"),
  real("map.max_gate_radius_m", 0.5, 0.01, 5.0, "m", kRestart, "Never look farther than this for a corresponding map point"),
  boolean("map.interpolation", true, kRestart, "Fuse an observed point with the point interpolated between two map points that bracket it (Kidono Eq. 7-8)"),
  integer("map.delete_after_misses", 5, 1, 1000, "observations", kRestart, "A point missed by this many consecutive observations that should have seen it is deleted"),
  real("map.verify_baseline_m", 0.5, 0.0, 10.0, "m", kRestart, "A new point stays tentative until it is seen again from a camera this far away, still where it was found (stereo false matches move with the camera); one miss deletes a tentative point, and the saved map leaves tentative points out. 0 = every point is verified at once"),
  real("map.max_integration_range_m", 6.0, 0.1, 100.0, "m", kRestart, "Object points farther from the camera than this are not put into the map (they still serve localization)"),
  // The viewpoint history's size (issue 8's memory budget): its id store follows the map's
  // capacity instead of a fixed 4 M ids.
  integer("map.history_viewpoints", 20000, 100, 10000000, "viewpoints", kRestart, "Teach viewpoints the history keeps for gaze selection, one per integrated stereo pair (20000: about 17 min at 20 Hz); allocated before the loop starts"),
  integer("map.history_ids_per_point", 20, 1, 1000, "ids", kRestart, "Sightings the history stores per map point on average: its id store holds map.capacity x this ids (8 bytes each; a teach run lists each point about 60 times in the lab world), at most map.history_viewpoints x 2048; a full store refuses further viewpoints (counted)"),

  text("localization.method", "ekf", "ekf|reset|off", kRestart, "How a range-profile fix is used: an EKF measurement update, the paper's region reset (Kidono section 2.5), or not at all (odometry only)"),
  integer("localization.subdivisions", 3, 1, 15, "", kRestart, "n x n candidate subregions per search level (the paper's 3 x 3)"),
  integer("localization.max_levels", 5, 1, 12, "", kRestart, "Coarse-to-fine refinement levels while the stage budget allows (1 = the paper's single level)"),
  real("localization.min_alpha", 0.0, -100.0, 100.0, "", kRestart, "A fix less distinct than this (Kidono Eq. 17) is not used"),
  real("localization.gate_chi2", 16.27, 0.1, 1000.0, "", kRestart, "EKF: a fix whose normalized innovation squared exceeds this (3 degrees of freedom) is rejected"),
  real("localization.measurement_inflation", 4.0, 0.1, 1000.0, "", kRestart, "EKF: factor on the fix covariance from the similarity surface in REPEAT (and EXPLORE): neighbouring columns see correlated errors, and so do consecutive fixes at the frame rate (the same map points and stereo errors), so the EKF must not count each fix as independent"),
  real("localization.teach_measurement_inflation", 20.0, 0.1, 1000.0, "", kRestart, "EKF: the same factor in TEACH, where the map is built at the estimate itself: consecutive fixes against it are correlated 0.24-0.83 from frame to frame (still 0.25-0.77 ten frames apart) and partly confirm the drift (docs/results.md, teach)"),
  // Standstill (a fix from the same view is the same measurement again): gate the EKF.
  real("localization.fuse_min_travel_m", 0.004, 0.0, 10.0, "m", kRestart, "EKF: a fix is searched for and fused only when the front wheel has travelled this far (either way) since the last fused fix, or the pan or heading changed as much as the next two keys say; fixes from an unchanged view share the map points, the map's bias and most stereo errors, so standing still they would collapse the covariance and pull the estimate to that view's bias. 4 mm: the search's finest subregion, and less than one cycle's travel at the 0.1 m/s creep speed, so driving every fix counts as before (0 with the next two 0: every fix)"),
  real("localization.fuse_min_pan_deg", 1.0, 0.0, 180.0, "deg", kRestart, "EKF: or the pan has changed this much since the last fused fix (5 x motion.pan_stddev_deg, so a pan reading's noise is no new view; the teach sweep turns 1.25 deg a cycle; 0: pan changes do not count)"),
  real("localization.fuse_min_heading_deg", 1.0, 0.0, 180.0, "deg", kRestart, "EKF: or the heading has changed this much since the last fused fix (0: heading changes do not count)"),
  real("localization.min_fix_sigma_m", 0.03, 0.0, 1.0, "m", kRestart, "EKF: added to a fix's position standard deviation, since no fix is better than the map it was matched against"),
  real("localization.min_fix_sigma_deg", 0.5, 0.0, 10.0, "deg", kRestart, "EKF: added to a fix's heading standard deviation"),
  real("localization.given_pose_sigma_m", 0.1, 0.001, 10.0, "m", kRestart, "Position standard deviation of a pose the operator gives (scooterctl pose X Y HEADING_DEG); the range-profile localization and the EKF carry on from it"),
  real("localization.given_pose_sigma_deg", 5.0, 0.01, 180.0, "deg", kRestart, "Heading standard deviation of a pose the operator gives"),
  real("localization.max_residual_m", 0.5, 0.01, 10.0, "m", kRestart, "Eq. 11's per-direction difference is capped at this, so directions the map does not know yet do not drown the ones that match"),
  real("localization.max_range_m", 6.0, 0.1, 100.0, "m", kRestart, "Range of the range profiles compared (the paper's 6 m)"),
  text("localization.fix_covariance", "curvature", "spread|curvature", kRestart, "EKF: a fix's uncertainty from the likelihood-weighted spread of the first search level's candidates (a flat similarity surface, as along a corridor, carries no information) or from a quadratic fit of the surface's curvature"),
  boolean("localization.unknown_at_mean", true, kRestart, "A direction with an object where the map has no point yet costs the mean difference of the directions the map knows (false: max_residual_m, which pulls teach fixes backwards, towards where the map is known)"),
  boolean("localization.reset_to_first_level", true, kRestart, "Region reset: the uncertainty region circumscribes the subregion chosen at the first search level, as in the paper's one-level search (false: the finest level's, far smaller than a fix's real error)"),
  boolean("localization.reset_when_due", true, kRestart, "Region reset: only when the predicted position region has grown larger than the one it resets to (the paper's once per viewpoint); false: at every fix"),
  real("localization.bin_merge_m", 0.1, 0.0, 1.0, "m", kRestart, "A bin of the map's range profile takes the mean range of its map points within this of the nearest one (the nearest alone is biased towards the camera); 0 = the nearest"),
  // Localization accuracy (issue 6): the similarity's per-direction residual.
  text("localization.similarity", "range", "range|normalized", kRestart, "Per-direction difference the similarity sums: range = the paper's |D_o - D_m| in m (Kidono Eq. 11, every direction alike); normalized = the difference in standard deviations (the observed range's from stereo.sigma_disparity_px, growing with range squared, and localization.map_range_sigma_m), squared and capped, so far, noisy directions no longer dominate"),
  real("localization.max_normalized_residual", 3.0, 0.1, 100.0, "sigma", kRestart, "similarity = normalized: a direction's residual is capped at this many standard deviations (a false match or a moved object costs the same at every candidate)"),
  real("localization.map_range_sigma_m", 0.02, 0.0, 1.0, "m", kRestart, "similarity = normalized: standard deviation of the map's predicted range in a direction (map point noise, profile casting), combined with the observed range's"),

  real("planning.grid_resolution_m", 0.05, 0.01, 1.0, "m", kRestart, "Cell edge of the planning grid built from the map (Kidono et al. 2002 section 3.1)"),
  real("planning.grid_margin_m", 1.0, 0.0, 20.0, "m", kRestart, "Free border of the planning grid around the map's object points"),
  real("planning.motion_error_m", 0.20, 0.0, 2.0, "m", kRestart, "Motion error a: obstacle regions are enlarged by robot.width_m / 2 + a, and the footprint keeps a from them"),
  real("planning.body_length_m", 1.3, 0.1, 10.0, "m", kRestart, "Length of the footprint rectangle, bumper to bumper (checked against the enlarged regions)"),
  real("planning.front_overhang_m", 0.15, 0.0, 5.0, "m", kRestart, "How far the footprint reaches ahead of the front wheel's contact point"),
  real("planning.turn_radius_scale", 1.1, 1.0, 5.0, "", kRestart, "Arcs of the path have this times the minimum radius L / sin(robot.max_steer_deg), leaving steering for the follower's corrections"),
  integer("planning.heading_bins", 72, 8, 720, "", kRestart, "Heading resolution of the Hybrid-A* lattice"),
  real("planning.lattice_resolution_m", 0.1, 0.01, 2.0, "m", kRestart, "x, y resolution of the Hybrid-A* lattice"),
  real("planning.collision_step_m", 0.05, 0.005, 1.0, "m", kRestart, "Spacing of the footprint checks along every path segment"),
  real("planning.clearance_cost_weight", 0.5, 0.0, 10.0, "", kRestart, "Extra path cost per metre driven next to an enlarged region (0 = purely shortest)"),
  real("planning.clearance_cost_range_m", 0.25, 0.0, 5.0, "m", kRestart, "Clearance beyond the enlarged regions at which that extra cost falls to zero"),
  real("planning.heuristic_weight", 1.5, 1.0, 10.0, "", kRestart, "Weight of the Hybrid-A* heuristic (1 = admissible; the shortening pass recovers the length)"),
  text("planning.search_from", "goal", "goal|start", kRestart, "Where the Hybrid-A* search starts: from the goal (its free headings are the roots; a Dubins path from the start's fixed heading finishes it, so the constrained end, a goal in a pocket, is searched first) or from the start"),
  integer("planning.max_expansions", 200000, 100, 100000000, "nodes", kRestart, "A search that expands this many nodes ends with limit_reached"),
  real("planning.time_limit_ms", 10000.0, 0.0, 600000.0, "ms", kRestart, "A search that runs this long (wall clock) ends with limit_reached: a safety net far above planning.max_expansions, which is what bounds a search in lockstep simulation (config/sim.toml sets 0 so a result depends only on its inputs; 0 = no time limit)"),
  integer("planning.max_segments", 256, 4, 100000, "segments", kRestart, "Most lines and arcs in a path (preallocated for the hand-over to the loop)"),
  real("planning.stanley_gain", 2.0, 0.0, 100.0, "1/s", kHup, "Stanley gain k of atan(k e / (v + eps)) on the cross-track error e"),
  real("planning.stanley_softening_m_s", 0.3, 0.01, 10.0, "m/s", kHup, "Stanley softening speed eps, so the correction stays finite at standstill"),
  real("planning.feedforward_preview_s", 0.25, 0.0, 5.0, "s", kHup, "The arcs' steering feed-forward is taken this many seconds ahead (actuator lag)"),
  real("planning.lateral_accel_m_s2", 0.5, 0.01, 10.0, "m/s^2", kHup, "Speed on arcs is limited to sqrt(a / curvature)"),
  real("planning.steer_error_slowdown_deg", 20.0, 0.1, 90.0, "deg", kHup, "At this difference of commanded and measured steering the speed falls to planning.min_speed_m_s"),
  real("planning.min_speed_m_s", 0.1, 0.0, 1.0, "m/s", kHup, "Creep speed short of the goal"),
  real("planning.goal_tolerance_m", 0.05, 0.005, 2.0, "m", kHup, "Arrived within this distance of the path's end"),
  real("planning.replan_deviation_m", 0.5, 0.01, 10.0, "m", kHup, "Plan again when the cross-track error exceeds this"),
  real("planning.known_corridor_m", 2.0, 0.0, 1000.0, "m", kRestart, "Repeat plans only through space the teach run saw: its lines of sight, and within this distance of the taught path; the rest counts as an obstacle (a surface stereo could not see, like a plain partition, must not be driven through)"),
  real("planning.replan_lookahead_m", 5.0, 0.1, 100.0, "m", kHup, "Length of the remaining path checked for blocking"),
  // planner2 (issue 7: narrow passages, determinism)
  real("planning.goal_escape_m", 1.0, 0.0, 100.0, "m", kRestart, "A goal where the footprint fits only without the margin planning.motion_error_m (the teach run may have stopped that close to something) is approached over this distance without it, as the start is left; 0 = such a goal is refused (goal_in_obstacle)"),

  // Landmarks (issue 9; Moon, Miura, Shirai sec. 3-5; estimation/reference_planes.hpp, landmarks.hpp).
  integer("landmarks.dense_num_disparities", 64, 16, 256, "px", kRestart, "Disparities searched by the dense SAD disparity (DenseDisparity, StereoBM-compatible) the reference planes are detected in (a multiple of 16)"),
  integer("landmarks.dense_block_size", 15, 5, 255, "px", kRestart, "SAD block of the dense disparity (odd); also how many neighbouring pixels share one measurement in the plane fit and the boundary edges"),
  integer("landmarks.sample_step_px", 2, 1, 64, "px", kRestart, "Every n-th row and column of the plane's valid disparities enters its line fit (Eq. 10)"),
  integer("landmarks.min_plane_pixels", 400, 3, 10000000, "px", kRestart, "Sampled valid disparities (Eq. 8-9) a reference plane needs to be detected"),
  real("landmarks.disparity_bias_px", 0.05, 0.0, 10.0, "px", kRestart, "A disparity bias common to a whole plane (sub-pixel interpolation, calibration): it does not average out over the plane's pixels and bounds the line fit's covariance"),
  real("landmarks.max_incidence_deg", 60.0, 1.0, 89.0, "deg", kRestart, "Reference planes seen more obliquely than this (normal against the optical axis) are not used"),
  real("landmarks.min_window_px", 3.0, 0.0, 1000.0, "px", kRestart, "Smallest half-width of a boundary edge's search window (Eq. 6 gives 3 sigma)"),
  integer("landmarks.edge_run_px", 4, 1, 100, "px", kRestart, "A row's boundary pixel starts a run of this many plane pixels (sec. 3.2)"),
  integer("landmarks.edge_min_rows", 30, 1, 10000, "rows", kRestart, "Image rows with a boundary pixel a boundary edge needs"),
  real("landmarks.dense_tolerance_px", 1.0, 0.01, 64.0, "px", kRestart, "A matched vertical segment whose disparity differs more from the dense disparity along it is a false match (sec. 3.3)"),
  real("landmarks.min_plane_fraction", 0.6, 0.0, 1.0, "", kRestart, "Share of a segment's pixels that must lie on the plane's valid disparities"),
  real("landmarks.edge_margin_m", 0.10, 0.0, 10.0, "m", kRestart, "Segments within 3 sigma of a boundary edge plus this (along the plane) are no landmarks (sec. 3.4)"),
  real("landmarks.min_length_similarity", 0.8, 0.0, 1.0, "", kRestart, "Segment pairs whose length similarity min/max (Eq. 11) is below this are no landmarks"),
  real("landmarks.plane_gate_sigma", 3.0, 0.1, 100.0, "", kRestart, "A segment farther from its plane than this many sigma (Eq. 12) is not on it"),
  integer("landmarks.max_candidates", 256, 1, 100000, "segments", kRestart, "Matched segments examined per reference plane and pair (preallocated)"),
  integer("landmarks.capacity", 256, 1, 1000000, "landmarks", kRestart, "Landmarks kept in the store (preallocated; more are dropped and counted)"),
  integer("landmarks.history", 16, 1, 10000, "observations", kRestart, "Observations kept per landmark (a ring, preallocated)"),
  real("landmarks.gate_chi2", 9.21, 0.1, 1000.0, "", kRestart, "A new landmark within this chi^2 (2 dof) of a stored one on the same plane is a re-observation of it"),
  real("landmarks.plane_inlier_band_m", 0.05, 0.001, 1.0, "m", kRestart, "Reference planes from the map: a map point within this of a line belongs to it"),
  real("landmarks.plane_max_gap_m", 0.25, 0.01, 10.0, "m", kRestart, "Reference planes from the map: map points farther apart along a line start a new plane"),
  integer("landmarks.plane_min_points", 12, 3, 1000000, "points", kRestart, "Map points a reference plane needs"),
  real("landmarks.plane_min_width_m", 0.5, 0.0, 100.0, "m", kRestart, "Narrowest reference plane (boundary edge to boundary edge)"),
  real("landmarks.plane_pca_radius_m", 0.3, 0.01, 10.0, "m", kRestart, "Neighbourhood of a candidate line's local direction (reference planes from the map)"),
  integer("landmarks.plane_max_candidates", 400, 1, 1000000, "lines", kRestart, "Candidate lines tried when fitting the reference planes"),
  integer("landmarks.max_planes", 64, 1, 100000, "planes", kRestart, "Reference planes kept"),
  real("landmarks.edge_clearance_m", 0.3, 0.0, 10.0, "m", kRestart, "A boundary edge with other map points within this in front of its plane is a corner, not a boundary edge, from that side"),
  // Landmarks in the loop (issue 9 items 6-7; app/daemon.cpp fuse_landmarks, estimation/landmark_localizer.hpp).
  boolean("landmarks.enabled", false, kRestart, "REPEAT: extract stable landmarks on the taught map's reference planes and fuse every re-observed one as an EKF measurement (range from disparity, bearing from the image column) after the range-profile fix; off by default, see docs/results.md"),
  real("landmarks.fuse_gate_chi2", 13.82, 0.1, 1000.0, "", kRestart, "A landmark measurement whose normalized innovation squared (2 dof) exceeds this is not fused (13.82 = 99.9 %)"),
  integer("landmarks.max_fused_per_pair", 5, 1, 10000, "landmarks", kRestart, "Landmark measurements fused per pair: one pair's landmarks share its boundary edge and the map's edges (Eq. 14), errors that independent EKF updates would count once per landmark"),
  real("landmarks.update_interval_s", 0.2, 0.0, 60.0, "s", kRestart, "Landmarks are processed on a fresh pair at most this often (each run costs a dense disparity and the vertical segments)"),
  real("landmarks.min_remaining_ms", 0.0, 0.0, 1000.0, "ms", kRestart, "Landmark work is deferred to a later cycle when less than this is left of the localize stage's deadline; within it, the work runs in pieces (segments, each plane's fit and edges, extraction, fusion; the dense disparity in bands), each started only when what is left covers its recent cost, and a pair left unfinished is resumed in the next cycle"),
  // Gaze on the attentive boundary edge and the extraction / stop rules (issue 9 item 7; Moon, Miura, Shirai sec. 5; planning/gaze/edge_gaze.hpp, landmark_rules.hpp).
  real("landmarks.extract_edge_distance_m", 1.5, 0.0, 100.0, "m", kRestart, "d_th of sec. 5: new landmarks are extracted when the attentive boundary edge (the one the landmarks in use were placed through, Eq. 14) is nearer than this"),
  real("landmarks.extract_gaze_angle_deg", 25.0, 0.0, 180.0, "deg", kRestart, "phi_th of sec. 5: new landmarks are extracted when the pan that keeps the attentive boundary edge in view exceeds this (otherwise, and while some of the landmarks in use are in view, they are only re-observed)"),
  boolean("landmarks.stop_and_go", false, kRestart, "The paper's stop-and-go: when a rule asks for new landmarks the scooter stops (zero speed through the path follower, not a fault) until a pair taken at standstill has been through the extraction, then drives on; false: new landmarks are extracted on the move"),
  real("landmarks.stop_min_travel_m", 1.0, 0.0, 1000.0, "m", kRestart, "Stop-and-go: travel between two stops at least; a rule that fires sooner has its landmarks extracted on the move"),
  real("landmarks.stop_timeout_s", 5.0, 0.1, 600.0, "s", kRestart, "Stop-and-go: a stop ends after this even when no pair made it through the extraction (counted in the report as a stop timeout)"),
  real("landmarks.gaze_margin_px", 20.0, 0.0, 1000.0, "px", kRestart, "Gaze policy landmarks: the attentive boundary edge is kept this far inside each image border, plus gaze.fov_margin_sigma standard deviations of its bearing"),
  real("landmarks.gaze_settle_deg", 3.0, 0.1, 180.0, "deg", kRestart, "Gaze policy landmarks: new landmarks are extracted only once the head is within this of the pan that keeps the edge in view (and a stop ends only on a pair taken then)"),

  real("head.pan_min_deg", -90.0, -180.0, 180.0, "deg", kRestart, "Right-most pan angle (+ = left)"),
  real("head.pan_max_deg", 90.0, -180.0, 180.0, "deg", kRestart, "Left-most pan angle (+ = left)"),
  real("head.max_rate_deg_s", 90.0, 1.0, 1000.0, "deg/s", kHup, "Largest pan rate commanded"),

  text("gaze.policy", "planned", "planned|forward|sweep|landmarks", kRestart, "Gaze policy in repeat: planned (minimize the predicted localization uncertainty, Kidono et al. 2002 sec. 3.2.2), forward (pan 0), sweep (the teach swing) or landmarks (keep the attentive boundary edge of the landmarks' reference plane in view, Moon et al. sec. 5; needs landmarks.enabled; planned where no reference plane qualifies); scooter-sim --gaze overrides it"),
  real("gaze.coarse_step_deg", 10.0, 0.1, 90.0, "deg", kRestart, "Step of the coarse grid of pan candidates over the reachable range"),
  real("gaze.fine_step_deg", 1.0, 0.01, 90.0, "deg", kRestart, "Finest step of the coarse-to-fine refinement about the best pan so far (below gaze.coarse_step_deg)"),
  integer("gaze.max_candidates", 64, 1, 100000, "", kRestart, "Most pan candidates evaluated per viewpoint (the stage also stops at its deadline)"),
  integer("gaze.max_points", 20000, 1, 10000000, "points", kRestart, "Map points in range and observable considered per viewpoint (preallocated)"),
  real("gaze.fov_margin_sigma", 1.0, 0.0, 10.0, "", kRestart, "Image border kept free for the viewpoint's heading uncertainty, in sigmas of heading"),
  boolean("gaze.fuse_prior", false, kRestart, "Minimize the uncertainty after observing (observation fused with the predicted position covariance) instead of the paper's U(psi) of the observation alone"),
  real("gaze.arc_nearby_m", 1.0, 0.01, 20.0, "m", kRestart, "Entering an arc, map points within this distance of it are its nearby points; the nearest is looked at when observable"),
  real("gaze.observable_tolerance_deg", 3.0, 0.0, 90.0, "deg", kRestart, "Half-width of the observable ray from a map point to each teach viewpoint that saw it (observable areas, sec. 3.2.1)"),
  integer("gaze.bridge_viewpoints", 40, 0, 100000, "viewpoints", kRestart, "Two teach sightings of a point with at most this many viewpoints between them that did not have it in view (the head looked elsewhere) still bound an observable span; 0 = only consecutive viewpoints"),
  real("gaze.observation_interval_s", 0.5, 0.01, 60.0, "s", kRestart, "Time between planned viewpoints along the path (one every speed x interval metres)"),
  real("gaze.covariance_step_m", 0.05, 0.001, 10.0, "m", kRestart, "Step of the pose-covariance propagation along the path to the viewpoints"),
  boolean("gaze.accumulate_covariance", false, kRestart, "Grow the viewpoints' pose covariance along the whole path (no localization on the way) instead of over one interval from the start covariance"),
  real("gaze.sweep_period_s", 9.6, 0.1, 600.0, "s", kRestart, "Period of the sweep baseline (0 -> +amplitude -> 0 -> -amplitude -> 0)"),
  real("gaze.sweep_amplitude_deg", 60.0, 0.0, 180.0, "deg", kRestart, "Amplitude of the sweep baseline"),

  integer("visual_map.window_px", 21, 3, 201, "px", kRestart, "Edge of the edge-density window of the attention operator (odd; Sim and Dudek 2001 sec. IV: about 20 x 20)"),
  integer("visual_map.suppression_px", 10, 1, 200, "px", kRestart, "A landmark candidate is the largest edge density within this radius"),
  integer("visual_map.max_candidates", 40, 1, 10000, "", kRestart, "Strongest local maxima of the edge density kept per image"),
  real("visual_map.min_density_fraction", 0.1, 0.0, 0.99, "", kRestart, "Candidates need at least this fraction of the image's largest edge density (flat regions give none)"),
  integer("visual_map.patch_px", 21, 3, 101, "px", kRestart, "Edge of the intensity neighbourhood that encodes a candidate's appearance (odd; sec. V)"),
  boolean("visual_map.subtract_mean", true, kRestart, "Remove the neighbourhood's mean before normalizing it to unit length (robust to a change of light level; the paper normalizes only)"),
  integer("visual_map.pca_dims", 20, 1, 1000, "", kRestart, "Principal directions of the bootstrap prototypes kept for the encoding k (Eq. 1)"),
  integer("visual_map.search_px", 3, 0, 20, "px", kRestart, "Radius of the local search about a candidate for a better match to a prototype (Algorithm 1)"),
  real("visual_map.match_threshold", 0.5, 0.01, 2.0, "", kRestart, "Largest distance in the subspace between a candidate and a prototype that is a match (unit-length neighbourhoods)"),
  integer("visual_map.min_observations", 8, 3, 100000, "images", kRestart, "Tracked landmarks seen in fewer training images are dropped"),
  integer("visual_map.landmark_rank", 4, 1, 1000, "", kRestart, "Singular vectors of a tracked landmark's feature matrix F kept for the reconstruction of c (Eq. 3-5)"),
  real("visual_map.image_weight", 0.01, 1e-6, 1000.0, "1/px", kRestart, "Scale of the image position p in the feature vector f = [k p c] (k is unit-free)"),
  real("visual_map.pose_weight", 1.0, 1e-6, 1000.0, "1/m", kRestart, "Scale of the camera position c in the feature vector f = [k p c]"),
  integer("visual_map.max_iterations", 500, 1, 1000000, "", kRestart, "Most iterations of the reconstruction of the unknown c (Fig. 6)"),
  real("visual_map.convergence_m", 1e-5, 1e-12, 1.0, "m", kRestart, "The reconstruction of c has converged when it moves less than this"),
  real("visual_map.outlier_scale", 2.0, 0.1, 100.0, "sigma", kRestart, "Size of the median estimate's ellipse within which estimates are kept for merging (sec. VI)"),
  real("visual_map.consistency_sigma", 3.0, 0.0, 100.0, "sigma", kRestart, "After the median ellipse, the kept estimate least consistent with the merge of the others is dropped while it is further than this (Smith and Cheeseman; 0: off)"),
  real("visual_map.min_sigma_m", 0.02, 1e-6, 10.0, "m", kRestart, "Floor of the standard deviation of a tracked landmark's cross-validation error model"),
  // Global relocalization in the daemon (issue 10 item 7): a visual map trained from a teach run, the relocalize request.
  real("visual_map.min_spread_m", 0.05, 0.0, 10.0, "m", kRestart, "A direction in which a landmark's (or the map's) training positions spread less than this (standard deviation) is unresolved: a teach run's positions lie along a path (0: off)"),
  real("visual_map.unresolved_sigma_m", 1.0, 0.001, 100.0, "m", kRestart, "Standard deviation added to an error model along each unresolved direction of its training positions"),
  real("visual_map.refine_radius_m", 0.3, 0.0, 100.0, "m", kRestart, "After the merge the position is refined from the matched landmarks' image positions, each modelled as a plane over its training observations within this radius of the estimate (the paper's local linearity, taken locally; 0: the merge stands, as the paper)"),
  real("visual_map.refine_min_sigma_px", 1.0, 0.01, 100.0, "px", kRestart, "Floor of the standard deviation of a landmark's image position about its local plane (per axis)"),
  real("visual_map.refine_gate_sigma", 3.0, 0.1, 100.0, "sigma", kRestart, "The refinement uses the matched landmarks whose image position is within this many sigmas of their plane at the refined position (a moved object's landmarks are not)"),
  real("visual_map.teach_spacing_m", 0.15, 0.01, 10.0, "m", kRestart, "During TEACH the daemon keeps one left image per this much travel for the visual map"),
  integer("visual_map.teach_images", 64, 0, 4096, "images", kRestart, "Preallocated slots for the teach run's images (0: no visual map from a teach run); each holds one camera image"),
  real("visual_map.teach_heading_tolerance_deg", 3.0, 0.1, 45.0, "deg", kRestart, "A teach image is kept only while the camera's world heading (robot heading + pan) is within this of the run's first kept image: the map is trained at one heading"),
  integer("visual_map.min_training_images", 10, 3, 4096, "images", kRestart, "Fewest teach images a visual map is trained from (fewer: the map is saved without one)"),
  real("visual_map.relocalize_sweep_step_deg", 5.0, 0.5, 90.0, "deg", kRestart, "Pan step of the relocalize sweep over head.pan_min_deg..head.pan_max_deg (the heading of least M is recovered to this step; Sim and Dudek 2001 VI-A)"),
  real("visual_map.relocalize_settle_deg", 0.5, 0.01, 10.0, "deg", kRestart, "The head has reached a pan of the sweep when it is this near and not moving"),
  boolean("visual_map.relocalize_at_start", true, kRestart, "A map loaded with its visual map (PATH.visual) while the pose is unknown (no teach run, pose or trusted relocalization since start-up) is relocalized at once by a pan sweep; either way goto and repeat wait for a trusted pose on such a map (false: the operator relocalizes or gives the pose)"),
  real("visual_map.relocalize_trust_sigma_m", 0.3, 0.001, 100.0, "m", kRestart, "A relocalization whose position standard deviation (largest axis) is within this sets the pose; otherwise the pose is left and the operator asked"),
  // The interpolated visual map and its pose EKF (issue 10 item 5; Sim and Dudek 2003 III-IV).
  real("visual_map.filter_search_radius_px", 60.0, 1.0, 2000.0, "px", kRestart, "The EKF matches a landmark only to candidates this near its predicted image position"),
  integer("visual_map.filter_min_observations", 6, 3, 100000, "images", kRestart, "A landmark of the interpolated map takes part in the EKF once it has this many observations (and a Delaunay face)"),
  real("visual_map.filter_max_extrapolation_m", 0.3, 0.0, 100.0, "m", kRestart, "Farthest from a landmark's triangulated observation positions that its image position is extrapolated (the nearest face's plane)"),
  real("visual_map.filter_min_sigma_px", 1.0, 0.01, 100.0, "px", kRestart, "Floor of each axis of a landmark's cross-validation covariance R (2003 Eq. 2)"),
  real("visual_map.filter_gate_base", 3.0, 0.1, 100.0, "sigma", kRestart, "g_base of the adaptive gate g = max(g_base, mean + 2 sigma) of the innovations' Mahalanobis distances (2003 Eq. 3-4)"),
  real("visual_map.filter_observation_correlation", 0.1, 0.0, 1.0, "", kRestart, "Correlation assumed between the errors of the landmarks matched in one image; their R is fused as R (1 + rho (n - 1)) (0 = independent, as the paper; 0.1 brings the lab path to 93-100 % of its errors within 3 sigma)"),
  real("visual_map.filter_new_image_distance_m", 0.15, 0.001, 100.0, "m", kRestart, "An image is added to the visual map only when no map image was taken this near (2003 IV-B, V)"),
  real("visual_map.filter_merge_distance_m", 0.01, 0.001, 10.0, "m", kRestart, "Observations of one landmark nearer than this are averaged into one vertex of its triangulation"),
  integer("visual_map.filter_max_landmarks", 1500, 1, 1000000, "", kRestart, "Most landmarks of the interpolated map (the EKF's buffers are this size)"),
  integer("visual_map.filter_prune_after_images", 10, 1, 1000000, "images", kRestart, "A landmark with fewer than filter_min_observations observations that no map image matched for this long is dropped"),
  real("visual_map.filter_map_heading_deg", 0.0, -180.0, 180.0, "deg", kRestart, "World heading of the camera in every image of the interpolated map (the pan head turns to it)"),
  // Exploration for the visual map (issue 10 item 6; Sim and Dudek 2003 V; planning/exploration.hpp).
  real("explore.step_m", 0.2, 0.02, 5.0, "m", kRestart, "Translation between observations; also the growth per round of the rings, figure-eights, triangles (inradius) and star rays"),
  real("explore.seed_width_m", 2.8, 0.1, 100.0, "m", kRestart, "SeedSpreader: length of a lane (lanes 2 explore.step_m apart, zig-zag of explore.step_m); the run starts it at the south-west corner of the square this wide about the world's start"),
  integer("explore.min_ring_points", 6, 3, 1000, "", kRestart, "Fewest targets of a round (ring, loop) and fewest rays of a star round"),
  real("explore.random_step_min_m", 0.1, 0.01, 5.0, "m", kRestart, "Random: shortest step"),
  real("explore.random_step_max_m", 0.3, 0.01, 5.0, "m", kRestart, "Random: longest step"),
  real("explore.heading_tolerance_deg", 5.0, 0.0, 45.0, "deg", kRestart, "A heading error below this is not rotated away before a translation"),
  real("explore.safety_margin_m", 0.45, 0.05, 5.0, "m", kRestart, "Safety bumper: an action whose swept body line (front wheel to rear axle) comes this near a remembered stereo object point is unsafe (half of robot.width_m plus a clearance)"),
  integer("explore.bumper_points", 20000, 1, 10000000, "", kRestart, "Safety bumper: the latest object points remembered (world frame, at the estimated pose)"),
  real("explore.bumper_support_m", 0.1, 0.01, 5.0, "m", kRestart, "Safety bumper: an object point counts once a point seen from another viewpoint lies this near it (one stereo mismatch does not stop the robot)"),
  real("explore.bumper_baseline_m", 0.4, 0.01, 10.0, "m", kRestart, "Safety bumper: viewpoints at least this far apart count as another viewpoint"),
  real("explore.bumper_min_range_m", 1.0, 0.0, 10.0, "m", kRestart, "Safety bumper: object points nearer the pan axis than this are not remembered (near the top of the disparity search, periodic textures alias there; a real obstacle is remembered from farther on the way to it)"),
  integer("explore.max_images", 200, 1, 100000, "images", kRestart, "The exploration stops when the visual map holds this many images (2003 VI-A: 200)"),
  integer("explore.max_steps", 3000, 1, 10000000, "", kRestart, "The exploration stops after this many actions (ours: bounds a policy that revisits old ground, such as Star)"),
  real("explore.kturn_arc_m", 0.3, 0.01, 5.0, "m", kRestart, "A rotation is a K-turn of full-lock arcs (forward, then reverse with the opposite lock) of at most this much front-wheel travel each"),
  real("explore.translation_noise", 0.01, 0.0, 0.5, "", kRestart, "Simulated odometry error: standard deviation as a fraction of a translation (2003 VI-A: 1 %), one draw per action"),
  real("explore.rotation_noise", 0.02, 0.0, 0.5, "", kRestart, "Simulated odometry error: standard deviation as a fraction of a rotation (2003 VI-A: 2 %), one draw per action"),
  real("explore.speed_m_s", 0.3, 0.02, 2.0, "m/s", kRestart, "EXPLORE: cruise speed of a move (a translation, a K-turn arc); also limited by robot.max_speed_m_s"),
  real("explore.accel_m_s2", 0.3, 0.05, 5.0, "m/s^2", kRestart, "EXPLORE: acceleration and deceleration of a move's speed"),
  real("explore.settle_deg", 0.5, 0.05, 10.0, "deg", kRestart, "EXPLORE: the pan head stands at its target within this before an image is taken"),
  real("explore.steer_timeout_s", 3.0, 0.1, 30.0, "s", kRestart, "EXPLORE: the steering must reach a move's angle (at standstill) within this, else the exploration ends (reason steering)"),
  real("explore.pixel_noise", 2.0, 0.0, 50.0, "", kRestart, "Simulated camera: standard deviation of the grey-level noise of every image"),

  real("safety.odometry_stale_ms", 50.0, 1.0, 10000.0, "ms", kHup, "No valid ODOMETRY for this long is a fault"),
  real("safety.head_stale_ms", 100.0, 1.0, 10000.0, "ms", kHup, "No valid HEAD_STATE for this long is a fault"),
  real("safety.camera_stale_ms", 1000.0, 1.0, 60000.0, "ms", kHup, "No stereo pair for this long while driving is a fault"),
  real("safety.cross_track_limit_m", 1.0, 0.05, 100.0, "m", kRestart, "A cross-track error over this while following a path is a fault"),
  integer("safety.deadline_miss_limit", 5, 1, 10000, "cycles", kHup, "This many deadline misses in a row is a fault"),

  text("control.socket", "/run/scooterd/control.sock", "", kRestart, "UNIX socket of the control interface (JSON lines, scooterctl)").checked(&is_socket_path, "a socket path of 1 to 107 bytes"),
  text("paths.state_dir", "/var/lib/scooterd", "", kRestart, "Directory of maps and recordings").checked(&is_not_empty, "a directory path"),
  text("paths.start_map", "", "", kRestart, "A map in paths.state_dir that the daemon loads at start-up, as `map load PATH` does (empty: none). With its visual map (PATH.visual) the daemon then has a map but no pose, and relocalizes by itself (visual_map.relocalize_at_start)"),

  real("blackbox.seconds", 10.0, 0.0, 600.0, "s", kRestart, "Cycles kept in the black-box ring and written out on every entry into FAULT or ESTOP; 0 = no black box"),
  integer("blackbox.keep", 5, 1, 1000, "files", kRestart, "Newest black-box files kept in paths.state_dir; older ones are removed"),
  text("record.can_interface", "can0", "", kRestart, "Interface name written in each line of a recording's can.log (candump -L format), so canplayer can map it").checked(&is_not_empty, "an interface name"),
  integer("record.can_queue_frames", 4096, 16, 1048576, "frames", kRestart, "CAN frames (both directions) a recording holds for its writer thread; more are dropped and counted"),
  integer("record.frame_slots", 8, 1, 256, "pairs", kRestart, "Stereo pairs a recording holds for its writer thread (preallocated images); more are dropped and counted"),
  integer("record.png_compression", 1, 0, 9, "", kRestart, "zlib level of a recording's PNG frames (1: fast, 9: smallest)"),
};

constexpr SectionSpec kSections[] = {
  {"log", "Logging (stderr, or the journal when running under systemd)."},
  {"rt", "The fixed-rate executive and its real-time set-up. A setting that is not permitted (no CAP_SYS_NICE, RLIMIT_MEMLOCK) logs one warning and is skipped, unless `rt.require` is true."},
  {"stages", "Time budget of each stage of one cycle (DESIGN.md section 3). Anytime stages stop when their budget expires; when a cycle runs late, non-critical stages past the cycle budget are skipped."},
  {"can", "The CAN bus (DESIGN.md section 4). IDs are 11-bit."},
  {"camera", "The stereo cameras (DESIGN.md section 6)."},
  {"stereo", "Stereo geometry: intrinsics of the rectified pair and where it sits on the scooter (DESIGN.md section 7)."},
  {"gpio", "GPIO lines (DESIGN.md section 5), each \"CHIP:OFFSET\" or \"none\"."},
  {"robot", "The scooter's geometry and motion limits."},
  {"motion", "The motion-uncertainty model of the pose prediction (Moon et al. section 2.1)."},
  {"map", "The teach map of object points (Kidono et al. section 2.4)."},
  {"localization", "Range-profile localization against the map (Kidono et al. section 2.5)."},
  {"planning", "Path planning and following (issue 7): the planning grid and its inflation (Kidono et al. 2002 section 3.1), the Hybrid-A* planner of lines and arcs, the Stanley path follower, replanning."},
  {"landmarks", "Stable vertical-line landmarks on planar surfaces (issue 9; Moon, Miura, Shirai sec. 3-5): reference planes fitted to the map, their detection in the dense disparity, boundary edges, landmark selection and the landmark store."},
  {"head", "The pan head."},
  {"gaze", "Gaze selection in repeat (Kidono et al. 2002 sec. 3.2): observable areas of the map points, the pan candidates and their anytime search, the viewpoints along the path, the baselines."},
  {"visual_map", "The appearance-based visual map (Sim and Dudek 2001, issue 10): the edge-density attention operator, PCA appearance encoding, tracked landmarks and localization without a prior pose (scooter-sim --scenario relocalize)."},
  {"explore", "Exploration that builds the visual map on its own (Sim and Dudek 2003 sec. V, issue 10 item 6): the six policies, the stereo safety bumper, the stop conditions and the simulated noise (scooter-sim --scenario explore)."},
  {"safety", "Thresholds of the health checks that raise faults (DESIGN.md section 10)."},
  {"control", "The control interface used by scooterctl."},
  {"paths", "Where the daemon keeps its files."},
  {"blackbox", "The black box (DESIGN.md section 10): the last seconds of cycles (time, mode, pose, covariance, commands, health, stage times), written to paths.state_dir as JSON lines on every entry into FAULT or ESTOP (docs/operating.md)."},
  {"record", "Recordings for replay (`scooterd --record DIR`, docs/recording-format.md)."},
};

constexpr KeyOrder kKeyOrders[] = {
  {"head.pan_min_deg", "head.pan_max_deg"},
  {"gaze.fine_step_deg", "gaze.coarse_step_deg"},
  {"explore.random_step_min_m", "explore.random_step_max_m"},
};

constexpr std::string_view kCanIds[] = {
  "can.id_odometry", "can.id_head_state", "can.id_drive_command", "can.id_head_command",
  "can.id_heartbeat",
};
constexpr std::string_view kGpioLines[] = {
  "gpio.estop", "gpio.teach_button", "gpio.status_led", "gpio.camera_trigger",
};
constexpr DistinctKeys kDistinctKeys[] = {
  {kCanIds, ""},
  {kGpioLines, "none"},
};
// clang-format on

const std::unordered_map<std::string_view, size_t>& key_map() {
  static const auto* const map = [] {
    auto* built = new std::unordered_map<std::string_view, size_t>();
    for (size_t i = 0; i < std::size(kSchema); ++i) {
      if (!built->emplace(kSchema[i].key, i).second) {
        throw std::logic_error("config schema: key '" + std::string(kSchema[i].key) +
                               "' is defined twice");
      }
    }
    return built;
  }();
  return *map;
}

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Optimal string alignment distance (Levenshtein with adjacent transpositions).
size_t edit_distance(std::string_view a, std::string_view b) {
  const size_t n = a.size();
  const size_t m = b.size();
  std::vector<size_t> prev2(m + 1);
  std::vector<size_t> prev(m + 1);
  std::vector<size_t> cur(m + 1);
  for (size_t j = 0; j <= m; ++j) prev[j] = j;
  for (size_t i = 1; i <= n; ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= m; ++j) {
      const size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        cur[j] = std::min(cur[j], prev2[j - 2] + 1);
      }
    }
    prev2.swap(prev);
    prev.swap(cur);
  }
  return prev[m];
}

// "fmt" abbreviates "format": the same first letter, then the rest in order.
bool is_abbreviation(std::string_view typed, std::string_view name) {
  if (typed.empty() || name.empty() || typed.front() != name.front()) return false;
  size_t at = 0;
  for (const char c : typed) {
    at = name.find(c, at);
    if (at == std::string_view::npos) return false;
    ++at;
  }
  return true;
}

// "socketcan:IF" -> accepts "socketcan:" followed by anything non-empty.
bool matches_form(std::string_view form, std::string_view value) {
  const size_t colon = form.find(':');
  if (colon != std::string_view::npos) {
    const std::string_view placeholder = form.substr(colon + 1);
    const bool is_placeholder =
        !placeholder.empty() && std::all_of(placeholder.begin(), placeholder.end(), [](char c) {
          return std::isupper(static_cast<unsigned char>(c)) != 0 || c == '_';
        });
    if (is_placeholder) {
      const std::string_view prefix = form.substr(0, colon + 1);
      return value.size() > prefix.size() && value.substr(0, prefix.size()) == prefix;
    }
  }
  return form == value;
}

std::vector<std::string_view> split_forms(std::string_view allowed) {
  std::vector<std::string_view> forms;
  while (!allowed.empty()) {
    const size_t bar = allowed.find('|');
    forms.push_back(allowed.substr(0, bar));
    if (bar == std::string_view::npos) break;
    allowed.remove_prefix(bar + 1);
  }
  return forms;
}

std::string join_forms(std::string_view allowed, std::string_view separator) {
  std::string out;
  for (std::string_view form : split_forms(allowed)) {
    if (!out.empty()) out += separator;
    out += form;
  }
  return out;
}

}  // namespace

const char* to_string(ValueType type) {
  switch (type) {
    case ValueType::kBool:
      return "bool";
    case ValueType::kInt:
      return "int";
    case ValueType::kDouble:
      return "double";
    case ValueType::kString:
      return "string";
  }
  return "?";
}

std::span<const KeySpec> schema() {
  return kSchema;
}
std::span<const SectionSpec> sections() {
  return kSections;
}
std::span<const KeyOrder> key_orders() {
  return kKeyOrders;
}
std::span<const DistinctKeys> distinct_keys() {
  return kDistinctKeys;
}

std::optional<size_t> key_index(std::string_view key) {
  const auto& map = key_map();
  const auto it = map.find(key);
  if (it == map.end()) return std::nullopt;
  return it->second;
}

const KeySpec* find_key(std::string_view key) {
  const auto index = key_index(key);
  return index ? &kSchema[*index] : nullptr;
}

std::string_view suggest_key(std::string_view unknown) {
  const std::string typed = lower(unknown);
  const size_t dot = typed.find('.');
  const std::string_view typed_name =
      dot == std::string::npos ? std::string_view(typed) : std::string_view(typed).substr(dot + 1);
  // Scores are in half edits so that an abbreviation can rank between one and two edits.
  std::string_view best;
  size_t best_score = SIZE_MAX;
  for (const KeySpec& spec : kSchema) {
    // A typo anywhere in the key, or the right name in the wrong section.
    size_t score = 2 * edit_distance(typed, spec.key);
    score = std::min(score, 2 * (edit_distance(typed_name, spec.name()) + 2));
    if (typed_name.size() >= 3 && spec.key.starts_with(typed)) {
      score = std::min<size_t>(score, 2);  // "rt.prio" for "rt.priority"
    } else if (typed_name.size() >= 3 && spec.section() == typed.substr(0, dot) &&
               is_abbreviation(typed_name, spec.name())) {
      score = std::min<size_t>(score, 3);  // "camera.fmt" for "camera.format"
    }
    if (score <= 2 * std::max<size_t>(2, spec.key.size() / 4) && score < best_score) {
      best_score = score;
      best = spec.key;
    }
  }
  return best;
}

std::string_view suggest_section(std::string_view unknown) {
  const std::string typed = lower(unknown);
  std::string_view best;
  size_t best_score = SIZE_MAX;
  for (const SectionSpec& section : kSections) {
    const size_t score = edit_distance(typed, section.name);
    if (score <= std::max<size_t>(1, section.name.size() / 3) && score < best_score) {
      best_score = score;
      best = section.name;
    }
  }
  return best;
}

bool string_acceptable(const KeySpec& spec, std::string_view value) {
  if (!spec.allowed.empty()) {
    const auto forms = split_forms(spec.allowed);
    if (std::none_of(forms.begin(), forms.end(),
                     [&](std::string_view form) { return matches_form(form, value); })) {
      return false;
    }
  }
  return spec.check == nullptr || spec.check(value);
}

std::string expectation(const KeySpec& spec) {
  switch (spec.type) {
    case ValueType::kBool:
      return "true or false";
    case ValueType::kInt:
      return "an integer in " + range_text(spec);
    case ValueType::kDouble:
      return "a number in " + range_text(spec);
    case ValueType::kString:
      if (spec.check != nullptr) return std::string(spec.check_expects);
      if (!spec.allowed.empty()) return "one of " + join_forms(spec.allowed, ", ");
      return "a string";
  }
  return {};
}

std::string typed_expectation(const KeySpec& spec) {
  switch (spec.type) {
    case ValueType::kBool:
      return "a bool (true or false)";
    case ValueType::kString:
      return spec.allowed.empty() && spec.check == nullptr ? "a string"
                                                           : "a string, " + expectation(spec);
    default:
      return expectation(spec);
  }
}

std::string range_text(const KeySpec& spec) {
  switch (spec.type) {
    case ValueType::kBool:
      return "true, false";
    case ValueType::kInt:
      return "[" + format_int(spec.int_min, spec.hex) + ", " + format_int(spec.int_max, spec.hex) +
             "]";
    case ValueType::kDouble:
      return "[" + format_number(spec.double_min) + ", " + format_number(spec.double_max) + "]";
    case ValueType::kString:
      if (spec.check != nullptr) return std::string(spec.check_expects);
      if (!spec.allowed.empty()) return join_forms(spec.allowed, " | ");
      return "any";
  }
  return {};
}

std::optional<GpioLineSpec> parse_gpio_line(std::string_view value) {
  if (value == "none") return std::nullopt;
  const size_t colon = value.rfind(':');
  if (colon == std::string_view::npos || colon == 0 || colon + 1 == value.size()) {
    throw std::invalid_argument("GPIO line '" + std::string(value) + "': expected " +
                                std::string(kGpioForm));
  }
  const std::string_view chip = value.substr(0, colon);
  const std::string_view offset_text = value.substr(colon + 1);
  const bool chip_ok = std::none_of(chip.begin(), chip.end(), [](char c) {
    return c == ':' || std::isspace(static_cast<unsigned char>(c)) != 0;
  });
  unsigned offset = 0;
  const auto [end, ec] =
      std::from_chars(offset_text.data(), offset_text.data() + offset_text.size(), offset);
  if (!chip_ok || ec != std::errc() || end != offset_text.data() + offset_text.size() ||
      offset > 65535) {
    throw std::invalid_argument("GPIO line '" + std::string(value) + "': expected " +
                                std::string(kGpioForm));
  }
  return GpioLineSpec{std::string(chip), offset};
}

bool is_gpio_line(std::string_view value) {
  try {
    (void)parse_gpio_line(value);
    return true;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

bool is_socket_path(std::string_view value) {
  // sockaddr_un::sun_path holds 108 bytes including the terminating NUL.
  return !value.empty() && value.size() <= 107;
}

bool is_not_empty(std::string_view value) {
  return !value.empty();
}

}  // namespace scooter::config
