// The daemon's core: the executive's stages wired to the vehicle, the mode state machine and
// the safety policy. The same core runs in scooterd (real clock, real or mock drivers) and in
// scooter-sim (virtual clock, in-process backends), so simulation runs the vehicle's code.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string_view>

#include "app/black_box.hpp"
#include "app/commands.hpp"
#include "app/daemon_options.hpp"
#include "app/explore_worker.hpp"
#include "app/health.hpp"
#include "app/mode_machine.hpp"
#include "app/pose_trust.hpp"
#include "app/repeat_plan.hpp"
#include "app/vehicle_link.hpp"
#include "app/visual_relocalizer.hpp"
#include "drivers/can_bus.hpp"
#include "drivers/gpio_lines.hpp"
#include "drivers/stereo_camera.hpp"
#include "estimation/landmark_localizer.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/object_map.hpp"
#include "estimation/observation.hpp"
#include "estimation/pose.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/stereo_pipeline.hpp"
#include "estimation/view_change_gate.hpp"
#include "estimation/viewpoint_history.hpp"
#include "planning/exploration_moves.hpp"
#include "planning/gaze/edge_gaze.hpp"
#include "planning/gaze/landmark_rules.hpp"
#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/sd_notify.hpp"
#include "rt/spsc_queue.hpp"
#include "rt/triple_buffer.hpp"

namespace scooter::app {

// Something the loop wants said in the log; handed to an ordinary thread, which writes it
// (the loop does no I/O).
struct DaemonEvent {
  enum class Kind : uint8_t {
    kHealthLost,
    kHealthRegained,
    kModeChanged,
    kEventsDropped,
    kRelocalized,   // a relocalization finished (relocalization says how)
    kExploreEnded,  // an exploration ended (explore says why)
  };
  Kind kind = Kind::kModeChanged;
  int64_t time_ns = 0;
  Health health = Health::kOdometryStale;
  Mode mode = Mode::kBoot;        // the new mode (kModeChanged) or the mode at the time
  Action action = Action::kNone;  // what the policy demands for the flag
  uint64_t count = 0;             // kEventsDropped: how many
  Relocalization relocalization;  // kRelocalized
  ExploreStatus explore;          // kExploreEnded
};

// One gaze decision of a repeat run (the report's Table 1-2 comparison).
struct GazeRecord {
  int64_t time_ns = 0;
  estimation::PoseEstimate viewpoint;  // where the decision was for
  double pan_rad = 0.0;
  double log_det_u = 0.0;          // log|U| at the chosen pan (+inf: nothing expected seen)
  double log_det_u_forward = 0.0;  // log|U| of a forward-looking camera at the same viewpoint
  int points_in_view = 0;
  planning::GazeRule rule = planning::GazeRule::kMinUncertainty;
  // The first range-profile fix once the viewpoint is due (Kidono et al. Table 2): S*, S-bar
  // and alpha of Eq. (17). fix = false when none was computed before the next decision.
  bool fix = false;
  double similarity = 0.0;
  double mean_similarity = 0.0;
  double alpha = 0.0;
};

// What other threads may read about the loop (sd_notify STATUS, scooterctl status).
struct DaemonStatus {
  Mode mode = Mode::kBoot;
  uint32_t health_bits = 0;
  Action action = Action::kNone;
  Health cause = Health::kOdometryStale;
  uint64_t cycles = 0;
  int64_t odometry_age_ns = -1;  // -1: never received
  double travel_m = 0.0;         // front wheel travel since start (odometry)
  bool manual = false;
  estimation::PoseEstimate pose;  // the loop's estimate of the front wheel's pose
  double pan_rad = 0.0;           // the head's reported pan angle
  uint64_t map_points = 0;
  bool repeat_ready = false;     // a repeat plan (map, grid) is installed
  double cross_track_m = 0.0;    // REPEAT: the follower's cross-track error
  double path_progress_m = 0.0;  // REPEAT: arc length along the path
  double path_length_m = 0.0;    // REPEAT: the planned path's length (0: none yet)
  uint64_t stereo_pairs = 0;     // pairs processed
  uint64_t fixes = 0;            // range-profile fixes computed
  uint64_t fixes_applied = 0;    // of those, used to correct the pose
  uint64_t fixes_held_back = 0;  // EKF: not searched for, the view unchanged since the last
  double last_alpha = 0.0;       // distinctiveness of the newest fix (Kidono Eq. 17)
  uint64_t deadline_misses = 0;
  // The last REPEAT's end: at the goal, or at the path's end outside planning.goal_tolerance_m
  // (back in IDLE with a fault text, missed_goal_message()); both false before the first and
  // while one runs.
  bool arrived = false;
  bool missed_goal = false;
  double goal_miss_m = 0.0;       // missed_goal: how far from the goal, by the estimate
  double goal_tolerance_m = 0.0;  // planning.goal_tolerance_m
  // The bus as the loop sees it (scooterctl stats): only the loop may ask the bus.
  drivers::BusState can_state = drivers::BusState::kOk;
  drivers::CanStats can_bus;
  drivers::CanReceiverCounts can_rx;
  uint64_t can_write_failures = 0;
  // The camera as the loop sees it (scooterctl stats); has_camera false: none configured.
  bool has_camera = false;
  drivers::CameraState camera_state = drivers::CameraState::kStopped;
  drivers::CameraStats camera;
  uint64_t stereo_failures = 0;  // pairs the stereo pipeline refused
  // Relocalization (issue 10 item 7): the last one, the images the teach run kept for its
  // visual map, and whether the loaded map has a visual map.
  Relocalization relocalization;
  int teach_images = 0;
  bool visual_map_loaded = false;
  // Exploration (issue 10 item 6): the one under way, or the last one and why it ended.
  ExploreStatus explore;
  // Where the pose came from, and why goto/repeat would be refused for lack of a trusted pose
  // (empty: they would not; static text; pose_trust.hpp).
  PoseSource pose_source = PoseSource::kUnknown;
  std::string_view pose_refusal;
};

// The backends the core drives. The bus is required; GPIO is optional (nullptr: no e-stop
// line, no LED). The caller owns them; they outlive the daemon.
struct DaemonBackends {
  drivers::CanBus* can = nullptr;
  drivers::GpioLines* gpio = nullptr;
  drivers::StereoCamera* camera = nullptr;  // nullptr: no stereo, map or localization
  rt::WatchdogPinger* watchdog = nullptr;
};

class Daemon {
 public:
  ~Daemon();
  // Builds the stages; start-up only (allocates). Throws std::invalid_argument for a missing
  // bus.
  Daemon(const DaemonOptions& options, const DaemonBackends& backends, rt::Clock& clock);

  rt::Executive& executive() { return executive_; }
  const rt::Executive& executive() const { return executive_; }

  // Runs one cycle (lockstep simulation, tests).
  void step() { executive_.run_once(); }
  // Runs until stop is set.
  uint64_t run(const std::atomic<bool>& stop) { return executive_.run(stop); }

  // Start-up is done: BOOT -> IDLE at the next cycle. Safe outputs were sent by then.
  void request_booted() { boot_requested_.store(true, std::memory_order_release); }

  // Sends zero speed and brake once, now (before READY, on SIGTERM, at exit).
  void send_safe_outputs();

  // The loop's thread (or before the first cycle): the pose the estimate starts from, e.g.
  // the teach run's origin.
  void set_pose(const estimation::PoseEstimate& pose);
  const estimation::RobotState& robot_state() const { return robot_; }
  // The loop's thread: the map built in TEACH and where it was seen from.
  const estimation::ObjectMap& map() const { return map_; }
  const estimation::ViewpointHistory& viewpoints() const { return viewpoints_; }
  const estimation::StereoObservation& last_observation() const { return observation_; }
  uint64_t stereo_pairs() const { return stereo_pairs_; }
  // The loop's thread: localization (Kidono et al. section 2.5).
  const estimation::LocalizationFix& last_fix() const { return fix_; }
  bool fix_fresh() const { return fix_fresh_; }      // a fix was computed this cycle
  bool fix_applied() const { return fix_applied_; }  // and it corrected the pose
  double fix_nis() const { return fix_nis_; }        // EKF: its normalized innovation squared
  uint64_t fixes() const { return fixes_; }
  uint64_t fixes_applied() const { return fixes_applied_; }
  // EKF: fixes not searched for because the view had not changed since the last fused one
  // (standing still: localization.fuse_min_*).
  uint64_t fixes_held_back() const { return fuse_gate_.held_back_count(); }
  // The loop's thread: the landmarks of this repeat run (nullptr: landmarks.enabled is false),
  // the measurements fused in this cycle, and the landmark runs deferred for lack of time.
  const estimation::LandmarkTracker* landmarks() const { return landmarks_.get(); }
  int landmarks_used() const { return landmarks_used_; }
  // Cycles whose landmark work stopped at (or did not start for) the stage's deadline.
  uint64_t landmark_deferrals() const { return landmark_deferrals_; }
  // Sec. 5 (issue 9 item 7): the boundary edge the landmarks in use were placed through, the
  // edge the head attends to (that one, or the next set's), the rule that asks for new
  // landmarks now (kNone: re-observe), how often each rule fired (indexed by the trigger), and
  // stop-and-go's stops (with landmarks.stop_and_go).
  const planning::AttentiveEdge& landmark_edge_in_use() const { return in_use_edge_; }
  const planning::AttentiveEdge& landmark_gaze_edge() const { return gaze_edge_; }
  planning::ExtractionTrigger landmark_trigger() const { return trigger_; }
  const std::array<uint64_t, 4>& landmark_trigger_counts() const { return trigger_counts_; }
  const planning::StopAndGo& stop_and_go() const { return stop_and_go_; }
  // Tentative points the end of the last teach run dropped from the map.
  uint64_t pruned_at_teach_end() const { return pruned_at_teach_end_; }

  // The loop's thread: mode and health.
  Mode mode() const { return modes_.mode(); }
  const HealthFlags& health() const { return health_; }
  const VehicleLink& vehicle() const { return vehicle_; }
  ModeMachine& modes() { return modes_; }

  // Any one other thread: the teach result to repeat on (built there: it allocates). The
  // loop installs it at its next cycle; false when one offered before was not taken yet.
  bool offer_repeat_plan(std::unique_ptr<RepeatPlan> plan);
  // The loop's thread (or a stopped loop): the installed plan, the path being followed.
  const RepeatPlan* repeat_plan() const { return plan_; }
  const planning::Path* repeat_path() const { return path_ready_ ? &follower_->path() : nullptr; }
  bool planning_pending() const { return plan_ != nullptr && plan_pending_; }
  // The planner's worker is still computing the requested path (lockstep waits for it).
  bool planner_busy() { return planning_pending() && plan_->planner().busy(); }
  const planning::PlanResult& last_plan() const { return plan_result_; }
  const planning::FollowerOutput& follower_output() const { return follow_; }
  std::span<const GazeRecord> gaze_records() const { return {gaze_records_.data(), gaze_count_}; }
  bool arrived() const { return arrived_; }
  // REPEAT ended at the path's end outside planning.goal_tolerance_m (the scooter does not
  // reverse): the loop is back in IDLE, and this far from the goal by its estimate.
  bool missed_goal() const { return missed_goal_; }
  double goal_miss_m() const { return goal_miss_m_; }
  // REPEAT: plans posted again because the robot deviated from the path (issue 7 item 2),
  // and how many of those found no path (the old one is then kept).
  uint64_t replans() const { return replans_; }
  uint64_t replans_failed() const { return replans_failed_; }
  // Counts the paths the follower was given; changes whenever it follows a new one.
  uint64_t path_generation() const { return path_generation_; }
  // The length of the first path of this repeat run (before any replan).
  double first_path_length_m() const { return first_path_length_m_; }

  // Any one other thread (SIGHUP): new values for the reloadable keys; the loop takes them
  // at the start of its next cycle.
  void offer_reload(const ReloadableOptions& options) { reload_.write(options); }
  const ReloadableOptions& reloadable() const { return options_.reloadable; }

  // Any one other thread: the newest status; false when nothing new since the last call.
  bool read_status(DaemonStatus& out) { return status_.try_read(out); }
  // Any one other thread: a request for the loop, handled at the start of the next cycle.
  // False when the queue is full (the caller answers "busy").
  bool submit(const DaemonCommand& command) { return commands_.try_push(command); }
  // The same thread: the loop's answers, in order.
  bool next_result(CommandResult& out) { return results_.try_pop(out); }

  // Map save (the control server): a kMapHold command the loop accepted means it writes
  // neither map() nor viewpoints() until release_map(), so the caller may read both (and
  // snapshot them) from its own thread meanwhile. Refused in TEACH and with an empty map.
  // While held, a teach run that starts waits for the release to clear the map.
  void release_map() { map_held_.store(false, std::memory_order_release); }
  bool map_held() const { return map_held_.load(std::memory_order_acquire); }

  // The black box (black_box.hpp): any one other thread writes out black_box().pending()
  // and calls done(); stage_names() label its stage times.
  BlackBox& black_box() { return black_box_; }
  const std::vector<std::string>& stage_names() const { return stage_names_; }

  // The visual map's teach images, trainer and relocalize worker (nullptr without a camera or
  // with visual_map.teach_images = 0 and no sweep; app/visual_relocalizer.hpp). Its map side
  // is for ordinary threads (map save/load); its loop side is the loop's.
  VisualRelocalizer* relocalizer() { return relocalizer_.get(); }
  // The loop's thread: the last relocalization.
  const Relocalization& relocalization() const { return relocalization_; }
  // Work posted to the relocalizer not yet done (lockstep waits for it, as for the planner).
  bool relocalizer_busy() const { return relocalizer_ && relocalizer_->busy(); }
  // The loop's thread: where the pose came from (pose_trust.hpp), and whether the installed
  // map came with its visual map (then driving waits for a trusted pose).
  PoseSource pose_source() const { return pose_source_; }
  bool map_with_visual_map() const;

  // EXPLORE (issue 10 item 6; daemon_explore.cpp). The loop's thread: the exploration under
  // way or the last one; the worker's filter is the worker's (read it only while it is idle,
  // e.g. between lockstep cycles).
  const ExploreStatus& explore_status() const { return explore_; }
  const ExploreWorker* explore_worker() const { return explorer_.get(); }
  // A job posted to the exploration worker and not answered yet (lockstep waits for it).
  bool explorer_busy() const { return explorer_ && explorer_->busy(); }

  // Any one other thread: the next event for the log.
  bool next_event(DaemonEvent& out) { return events_.try_pop(out); }

 private:
  void sense(const rt::Deadline& deadline);
  void predict(const rt::Deadline& deadline);
  void stereo(const rt::Deadline& deadline);
  void localize(const rt::Deadline& deadline);
  void localize_stage(const rt::Deadline& deadline);  // localize, then fuse_landmarks
  void fuse_landmarks(const rt::Deadline& deadline);
  void finish_landmark_pair();                 // the tracker finished a pair: its edge, stop-and-go
  void update_landmark_rules(int64_t now_ns);  // sec. 5: the trigger, the edges, the stop
  planning::EdgeGaze view_of(const planning::AttentiveEdge& edge) const;  // from the estimate
  planning::EdgeGaze view_of(const planning::AttentiveEdge& edge,
                             const estimation::PoseEstimate& pose) const;
  bool landmark_centroid(int plane, Eigen::Vector2d& out) const;  // of the stored ones
  bool head_on_edge(double pan_rad) const;  // within settle of the edge rule's pan (or no rule)
  bool head_on_edge() const;                // the head's reported pan
  void build_map(const rt::Deadline& deadline);
  void gaze(const rt::Deadline& deadline);
  void track_teach_run();  // a new teach run clears the map, its end prunes it
  void take_offered_plan();
  void start_repeat(const DaemonCommand& command);
  void follow_path(int64_t now_ns);
  void post_plan();                       // from the current estimate to goal_
  void take_plan(int64_t now_ns);         // the worker's answer, when there is one
  void note_fix_for_gaze();               // S*, S-bar, alpha of the viewpoint now due
  void relocalize_sweep(int64_t now_ns);  // the pan sweep of a relocalization, its result
  // EXPLORE (daemon_explore.cpp): the request, the loop's half of Plan-Act-Observe-Update,
  // its end with a reason.
  Transition start_explore(const DaemonCommand& command, const ArmingState& arming);
  void explore_step(int64_t now_ns);
  void end_explore(ExploreStop stop, int64_t now_ns);
  bool explore_pair_at(double pan_rad, int64_t now_ns);  // a pair taken with the head there
  double explore_map_pan() const;  // the pan that turns the camera to the map heading
  ExploreWorker::Job* explore_job(bool with_points);
  void take_explore_answer(int64_t now_ns);
  // Issue 10 item 7: starts a relocalization by itself when the map needs a pose it lacks;
  // keeps pose_source_ (TEACH: taught).
  void start_localization(int64_t now_ns);
  Transition begin_relocalization();  // the sweep of kRelocalize and of start_localization
  Transition set_given_pose(const DaemonCommand& command);  // kSetPose
  void control(const rt::Deadline& deadline);
  void actuate(const rt::Deadline& deadline);
  void update_health(int64_t now_ns);
  void handle_commands(int64_t now_ns);
  Transition handle(const DaemonCommand& command, int64_t now_ns);
  void raise(Health health, bool raised, int64_t now_ns);
  void set_mode_events(Mode before, int64_t now_ns);
  void emit(const DaemonEvent& event);
  void publish_status(int64_t now_ns);
  void add_timed_stage(const char* name, int64_t budget_ns, bool critical,
                       void (Daemon::*stage)(const rt::Deadline&));
  void close_black_box_cycle();

  DaemonOptions options_;
  DaemonBackends backends_;
  rt::Clock& clock_;
  rt::Executive executive_;
  VehicleLink vehicle_;
  ModeMachine modes_;
  HealthFlags health_;
  PolicyDecision decision_;
  estimation::MotionModel motion_;
  estimation::RobotState robot_;
  uint64_t jumps_seen_ = 0;
  std::unique_ptr<estimation::StereoPipeline> pipeline_;
  drivers::StereoFrame frame_;
  estimation::StereoObservation observation_;
  bool observation_fresh_ = false;
  int64_t last_pair_ns_ = 0;
  uint64_t stereo_pairs_ = 0;
  uint64_t stereo_failures_ = 0;
  bool teaching_ = false;  // the map stage saw TEACH last cycle
  uint64_t pruned_at_teach_end_ = 0;
  std::unique_ptr<estimation::RangeProfileLocalizer> localizer_;
  estimation::LocalizationFix fix_;
  bool fix_fresh_ = false;
  bool fix_applied_ = false;
  double fix_nis_ = 0.0;
  uint64_t fixes_ = 0;
  uint64_t fixes_applied_ = 0;
  estimation::ViewChangeGate fuse_gate_;
  // Landmarks (issue 9 items 6-7, Moon et al.).
  std::unique_ptr<estimation::LandmarkTracker> landmarks_;
  int64_t next_landmarks_ns_ = 0;
  uint64_t landmark_deferrals_ = 0;
  bool landmark_extract_ = false;    // the pair in the tracker extracts a new set
  bool landmark_stop_pair_ = false;  // and is the one stop-and-go stopped for
  int landmarks_used_ = 0;
  planning::StopAndGo stop_and_go_;
  planning::AttentiveEdge in_use_edge_;
  planning::AttentiveEdge gaze_edge_;
  planning::ExtractionTrigger trigger_ = planning::ExtractionTrigger::kNone;
  std::array<uint64_t, 4> trigger_counts_{};
  double edge_target_pan_rad_ = std::numeric_limits<double>::quiet_NaN();  // edge rule's pan
  estimation::ObjectMap map_;
  const estimation::ObjectMap& active_map() const {
    return plan_ != nullptr && is_autonomous(modes_.mode()) ? plan_->map() : map_;
  }
  // Repeat (Kidono et al. section 3).
  std::atomic<RepeatPlan*> offered_plan_{nullptr};
  std::atomic<RepeatPlan*> retired_plan_{nullptr};
  RepeatPlan* plan_ = nullptr;  // owned
  std::unique_ptr<planning::PathFollower> follower_;
  planning::PlanResult plan_result_;
  planning::Goal goal_;
  uint64_t plan_request_ = 0;
  uint64_t plan_posted_in_ = 0;  // sense_cycles_ when it was posted
  uint64_t sense_cycles_ = 0;
  bool plan_pending_ = false;
  bool path_ready_ = false;
  bool replanning_ = false;     // the pending plan replaces a path being followed
  int64_t next_replan_ns_ = 0;  // no deviation replan before this
  uint64_t replans_ = 0;
  uint64_t replans_failed_ = 0;
  uint64_t path_generation_ = 0;
  double first_path_length_m_ = 0.0;
  bool arrived_ = false;
  bool missed_goal_ = false;
  double goal_miss_m_ = 0.0;
  planning::FollowerOutput follow_;
  int64_t next_gaze_ns_ = 0;
  double gaze_pan_rad_ = 0.0;
  bool have_gaze_ = false;
  std::vector<GazeRecord> gaze_records_;  // preallocated
  std::size_t gaze_count_ = 0;
  estimation::ViewpointHistory viewpoints_;
  std::unique_ptr<VisualRelocalizer> relocalizer_;
  Relocalization relocalization_;
  PoseSource pose_source_ = PoseSource::kUnknown;
  uint64_t start_relocalized_tag_ = 0;  // the visual map start_localization relocalized on
  int sweep_index_ = 0;
  int64_t sweep_settled_ns_ = -1;  // the head has stood at the sweep's pan since
  // EXPLORE (daemon_explore.cpp).
  enum class ExplorePhase : uint8_t {
    kLookAround,
    kFirstImage,
    kAwait,
    kForwardLook,
    kDrive,
    kObserve
  };
  std::unique_ptr<ExploreWorker> explorer_;
  planning::MoveDriver explore_driver_;
  ExploreStatus explore_;
  ExplorePhase explore_phase_ = ExplorePhase::kLookAround;
  ExplorePhase explore_after_ = ExplorePhase::kLookAround;  // kAwait: next without a plan
  int explore_look_ = 0;
  int64_t explore_settled_ns_ = -1;
  double explore_pan_rad_ = 0.0;
  planning::ExplorationAction explore_action_;
  Eigen::Vector3d explore_odom_before_ = Eigen::Vector3d::Zero();
  ExploreWorker::Answer explore_answer_;
  drivers::DriveCommand drive_{};
  drivers::HeadCommand head_{};
  double travel_m_ = 0.0;
  bool manual_ = false;
  std::atomic<bool> boot_requested_{false};
  std::atomic<bool> map_held_{false};  // set by the loop (kMapHold), cleared by the holder
  int64_t boot_requested_ns_ = 0;
  rt::SpscQueue<DaemonEvent> events_;
  rt::SpscQueue<DaemonCommand> commands_;
  rt::SpscQueue<CommandResult> results_;
  DaemonCommand teleop_{};
  int64_t teleop_until_ns_ = 0;
  uint64_t events_dropped_ = 0;
  rt::TripleBuffer<DaemonStatus> status_;
  rt::TripleBuffer<ReloadableOptions> reload_;
  uint64_t deadline_misses_ = 0;
  std::array<drivers::GpioEvent, 16> gpio_events_{};
  const rt::Clock* stage_timer_;
  std::vector<std::string> stage_names_;
  std::array<int64_t, kBlackBoxStages> stage_ns_{};
  BlackBox black_box_;
  Mode black_box_mode_ = Mode::kBoot;
};

}  // namespace scooter::app
