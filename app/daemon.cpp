// The daemon's core stages (see daemon.hpp). Everything called from a stage is
// allocation-free and non-blocking; events go to the log through a lock-free queue.
#include "app/daemon.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace scooter::app {
namespace {

constexpr size_t kEventQueueCapacity = 256;
constexpr size_t kCommandQueueCapacity = 64;
constexpr int64_t kBootGraceNs = 1'000'000'000;
constexpr std::size_t kGazeRecordCapacity = 8192;
// Deviation replans at most this often, so a scooter that stays off the path (or a planner
// that keeps answering with a path it cannot hold) does not flood the worker.
constexpr int64_t kMinReplanIntervalNs = 1'000'000'000;

// The HEARTBEAT mode byte (DESIGN.md section 4) carries Mode's numbering; keep them in step.
static_assert(static_cast<uint8_t>(Mode::kBoot) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kBoot));
static_assert(static_cast<uint8_t>(Mode::kIdle) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kIdle));
static_assert(static_cast<uint8_t>(Mode::kTeach) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kTeach));
static_assert(static_cast<uint8_t>(Mode::kRepeat) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kRepeat));
static_assert(static_cast<uint8_t>(Mode::kExplore) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kExplore));
static_assert(static_cast<uint8_t>(Mode::kFault) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kFault));
static_assert(static_cast<uint8_t>(Mode::kEstop) ==
              static_cast<uint8_t>(drivers::HeartbeatMode::kEstop));

// For the anytime searches' deadlines (estimation::SearchDeadline).
int64_t clock_now(const void* clock) {
  return static_cast<const rt::Clock*>(clock)->now_ns();
}

drivers::HeartbeatMode heartbeat_mode(Mode mode) {
  return static_cast<drivers::HeartbeatMode>(static_cast<uint8_t>(mode));
}

// One blink pattern per mode, from the time alone (no state to keep).
bool led_on(Mode mode, int64_t now_ns) {
  const int64_t ms = now_ns / 1'000'000;
  switch (mode) {
    case Mode::kBoot:
      return true;
    case Mode::kIdle:
      return ms % 2000 < 100;  // short flash every 2 s
    case Mode::kTeach:
      return ms % 1000 < 500;  // 1 Hz
    case Mode::kRepeat:
    case Mode::kExplore:
      return true;  // steady
    case Mode::kFault:
      return ms % 250 < 125;  // 4 Hz
    case Mode::kEstop:
      return ms % 1000 < 100 || (ms % 1000 >= 200 && ms % 1000 < 300);
  }
  return false;
}

}  // namespace

Daemon::Daemon(const DaemonOptions& options, const DaemonBackends& backends, rt::Clock& clock)
    : options_(options),
      backends_(backends),
      clock_(clock),
      executive_(clock, options.executive),
      vehicle_(backends.can != nullptr ? *backends.can
                                       : throw std::invalid_argument("daemon needs a CAN bus"),
               options.vehicle),
      motion_(options.motion),
      fuse_gate_(options.fuse_gate),
      stop_and_go_(options.landmarks.rules),
      map_(options.map),
      viewpoints_(options.viewpoints),
      events_(kEventQueueCapacity),
      commands_(kCommandQueueCapacity),
      results_(kCommandQueueCapacity),
      status_(DaemonStatus{}),
      reload_(options.reloadable),
      stage_timer_(options.executive.stage_timer != nullptr ? options.executive.stage_timer
                                                            : &clock),
      black_box_(options.black_box_records) {
  if (options.repeat.gaze.policy == planning::GazePolicy::kLandmarks && !options.landmarks.enabled)
    throw std::invalid_argument(
        "gaze policy 'landmarks' keeps the landmarks' boundary edge in view: it needs "
        "landmarks.enabled = true");
  follower_ = std::make_unique<planning::PathFollower>(options.repeat.follower,
                                                       options.repeat.planner.max_segments);
  plan_result_.path.reserve(options.repeat.planner.max_segments);
  gaze_records_.resize(kGazeRecordCapacity);
  add_timed_stage("sense", options.budgets.sense_ns, false, &Daemon::sense);
  add_timed_stage("predict", options.budgets.predict_ns, false, &Daemon::predict);
  if (backends.camera != nullptr) {
    pipeline_ = options.calibration ? std::make_unique<estimation::StereoPipeline>(
                                          options.stereo, *options.calibration)
                                    : std::make_unique<estimation::StereoPipeline>(options.stereo);
    pipeline_->prepare(observation_);
    frame_.left.create(options.stereo.camera.height, options.stereo.camera.width, CV_8UC1);
    frame_.right.create(options.stereo.camera.height, options.stereo.camera.width, CV_8UC1);
    add_timed_stage("stereo", options.budgets.stereo_ns, false, &Daemon::stereo);
    if (options.localization != LocalizationMethod::kOff) {
      localizer_ = std::make_unique<estimation::RangeProfileLocalizer>(options.localizer);
      if (options.landmarks.enabled) {
        landmarks_ = std::make_unique<estimation::LandmarkTracker>(
            pipeline_->params(), options.segments, options.landmarks.tracker);
        options.landmarks.edge_gaze.validate();
      }
      add_timed_stage("localize", options.budgets.localize_ns, false, &Daemon::localize_stage);
    }
    VisualMapOptions visual = options.visual_map;
    visual.width_px = options.stereo.camera.width;
    visual.height_px = options.stereo.camera.height;
    relocalizer_ = std::make_unique<VisualRelocalizer>(visual);
    explorer_ = std::make_unique<ExploreWorker>(options.explore);
    planning::MoveDriverParams driver = options.explore.driver;
    driver.speed_m_s = std::min(driver.speed_m_s, options.reloadable.max_speed_m_s);
    explore_driver_ = planning::MoveDriver(driver);
    add_timed_stage("map", options.budgets.map_ns, false, &Daemon::build_map);
    add_timed_stage("gaze", options.budgets.gaze_ns, false, &Daemon::gaze);
  }
  add_timed_stage("control", options.budgets.control_ns, false, &Daemon::control);
  add_timed_stage("actuate", options.budgets.actuate_ns, true, &Daemon::actuate);
}

void Daemon::add_timed_stage(const char* name, int64_t budget_ns, bool critical,
                             void (Daemon::*stage)(const rt::Deadline&)) {
  const std::size_t slot = stage_names_.size();
  stage_names_.emplace_back(name);
  executive_.add_stage({name, budget_ns, critical}, [this, slot, stage](const rt::Deadline& d) {
    const int64_t t0 = stage_timer_->now_ns();
    (this->*stage)(d);
    if (slot < stage_ns_.size()) stage_ns_[slot] = stage_timer_->now_ns() - t0;
  });
}

// The cycle before this one ended with its last stage: into the black box; entering FAULT or
// ESTOP freezes the ring for the writer thread (allocation-free; DESIGN.md section 10).
void Daemon::close_black_box_cycle() {
  const rt::CycleInfo& cycle = executive_.last_cycle();
  BlackBoxRecord r;
  r.cycle = cycle.index;
  r.time_ns = cycle.wake_ns;
  r.mode = modes_.mode();
  r.health_bits = health_.bits();
  r.action = decision_.action;
  r.cause = decision_.cause;
  r.x_m = robot_.mean(0);
  r.y_m = robot_.mean(1);
  r.theta_rad = robot_.mean(2);
  r.covariance_trace = robot_.pose().covariance.trace();
  r.pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  r.travel_m = travel_m_;
  r.odometry_age_ns =
      vehicle_.state().have_odometry ? cycle.end_ns - vehicle_.state().odometry_ns : -1;
  r.speed_m_s = drive_.speed_m_s;
  r.steering_rad = drive_.steering_rad;
  r.enable = drive_.enable;
  r.brake = drive_.brake;
  r.target_pan_rad = head_.target_pan_rad;
  r.cross_track_m = follow_.cross_track_m;
  r.map_points = map_.size();
  r.deadline_missed = cycle.deadline_missed;
  r.stage_ns = stage_ns_;
  black_box_.record(r);
  const Mode mode = modes_.mode();
  if ((mode == Mode::kFault || mode == Mode::kEstop) && mode != black_box_mode_) {
    BlackBoxDump header;
    header.cycle = cycle.index;
    header.time_ns = cycle.wake_ns;
    header.mode = mode;
    header.cause = decision_.cause;
    header.health_bits = health_.bits();
    header.period_ns = options_.executive.period_ns;
    black_box_.trigger(header);
  }
  black_box_mode_ = mode;
}

Daemon::~Daemon() {
  delete plan_;
  delete offered_plan_.exchange(nullptr);
  delete retired_plan_.exchange(nullptr);
}

bool Daemon::offer_repeat_plan(std::unique_ptr<RepeatPlan> plan) {
  delete retired_plan_.exchange(nullptr, std::memory_order_acq_rel);  // freed off the loop
  RepeatPlan* expected = nullptr;
  if (!offered_plan_.compare_exchange_strong(expected, plan.get(), std::memory_order_acq_rel))
    return false;
  plan.release();
  return true;
}

void Daemon::take_offered_plan() {
  RepeatPlan* offered = offered_plan_.load(std::memory_order_acquire);
  if (offered == nullptr || is_autonomous(modes_.mode())) return;  // not while driving on one
  // The old plan goes back to an ordinary thread to be freed (the loop frees nothing); while
  // the previous one has not been freed yet, the new plan waits.
  if (plan_ != nullptr) {
    if (retired_plan_.load(std::memory_order_acquire) != nullptr) return;
    retired_plan_.store(plan_, std::memory_order_release);
  }
  offered_plan_.store(nullptr, std::memory_order_release);
  plan_ = offered;
  path_ready_ = false;
  plan_pending_ = false;
}

void Daemon::emit(const DaemonEvent& event) {
  if (events_dropped_ > 0) {
    DaemonEvent dropped;
    dropped.kind = DaemonEvent::Kind::kEventsDropped;
    dropped.time_ns = event.time_ns;
    dropped.count = events_dropped_;
    if (!events_.try_push(dropped)) {
      ++events_dropped_;
      return;
    }
    events_dropped_ = 0;
  }
  if (!events_.try_push(event)) ++events_dropped_;
}

void Daemon::raise(Health health, bool raised, int64_t now_ns) {
  if (!health_.set(health, raised)) return;
  DaemonEvent event;
  event.kind = raised ? DaemonEvent::Kind::kHealthLost : DaemonEvent::Kind::kHealthRegained;
  event.time_ns = now_ns;
  event.health = health;
  event.mode = modes_.mode();
  event.action = action_for(health, modes_.mode());
  emit(event);
}

void Daemon::set_mode_events(Mode before, int64_t now_ns) {
  if (modes_.mode() == before) return;
  DaemonEvent event;
  event.kind = DaemonEvent::Kind::kModeChanged;
  event.time_ns = now_ns;
  event.mode = modes_.mode();
  event.health = decision_.cause;
  event.action = decision_.action;
  emit(event);
}

void Daemon::update_health(int64_t now_ns) {
  raise(Health::kOdometryStale, vehicle_.odometry_stale(now_ns), now_ns);
  raise(Health::kHeadStale, vehicle_.head_stale(now_ns), now_ns);
  raise(Health::kCanFault, vehicle_.bus_fault(), now_ns);
  raise(Health::kEcuFault, vehicle_.state().have_odometry && vehicle_.state().odometry.ecu_fault,
        now_ns);
  raise(Health::kEncoderJump, vehicle_.state().jumps != jumps_seen_, now_ns);
  jumps_seen_ = vehicle_.state().jumps;
  if (backends_.camera != nullptr && is_autonomous(modes_.mode())) {
    raise(Health::kCameraStale, now_ns - last_pair_ns_ > options_.reloadable.camera_stale_ns,
          now_ns);
  } else {
    raise(Health::kCameraStale, false, now_ns);
  }
  raise(Health::kDeadlineMisses,
        executive_.consecutive_deadline_misses() >= options_.reloadable.deadline_miss_limit,
        now_ns);
}

void Daemon::sense(const rt::Deadline&) {
  const int64_t now = clock_.now_ns();
  const Mode before = modes_.mode();
  if (reload_.update()) {
    options_.reloadable = reload_.read();
    vehicle_.set_stale_limits(options_.reloadable.odometry_stale_ns,
                              options_.reloadable.head_stale_ns);
  }
  if (sense_cycles_ > 0) close_black_box_cycle();
  stage_ns_.fill(-1);
  if (executive_.last_cycle().deadline_missed) ++deadline_misses_;
  ++sense_cycles_;
  take_offered_plan();
  vehicle_.sense(now);
  travel_m_ += vehicle_.state().travel_since_last_sense_m;
  fuse_gate_.advance(vehicle_.state().travel_since_last_sense_m);
  if (backends_.camera != nullptr) backends_.camera->service(now);  // watchdog, reopen

  if (backends_.gpio != nullptr) {
    const size_t n = backends_.gpio->poll_events(gpio_events_, now);
    for (size_t i = 0; i < n; ++i) {
      const drivers::GpioEvent& e = gpio_events_[i];
      if (e.line == drivers::GpioLine::kEstop) {
        modes_.estop(e.active);
      } else if (e.line == drivers::GpioLine::kTeachButton && e.active) {
        if (modes_.mode() == Mode::kTeach) {
          modes_.teach_stop();
        } else {
          modes_.teach_start();
        }
      }
    }
  }

  // BOOT ends when start-up is done and the ECU has been heard (or it stayed silent for the
  // boot grace time, which the odometry check then reports as a fault).
  if (boot_requested_.load(std::memory_order_acquire) && modes_.mode() == Mode::kBoot) {
    if (boot_requested_ns_ == 0) boot_requested_ns_ = now;
    if (vehicle_.state().have_odometry || now - boot_requested_ns_ >= kBootGraceNs) {
      modes_.booted();
    }
  }

  // A person taking the handlebar (ODOMETRY manual bit) starts a teach run; letting go ends it.
  if (vehicle_.state().have_odometry) {
    const bool manual = vehicle_.state().odometry.manual;
    if (manual && !manual_ && modes_.mode() == Mode::kIdle) modes_.teach_start();
    if (!manual && manual_ && modes_.mode() == Mode::kTeach) modes_.teach_stop();
    manual_ = manual;
  }

  update_health(now);
  handle_commands(now);
  set_mode_events(before, now);
}

Transition Daemon::handle(const DaemonCommand& c, int64_t now_ns) {
  using Kind = DaemonCommand::Kind;
  ArmingState arming;
  arming.sensors_healthy = !health_.any();
  arming.map_valid = plan_ != nullptr;
  switch (c.kind) {
    case Kind::kTeachStart:
      return modes_.teach_start();
    case Kind::kTeachStop:
      return modes_.teach_stop();
    case Kind::kRepeat:
    case Kind::kGoto: {
      if (plan_ == nullptr) return modes_.repeat_start(arming);  // refused: no valid map
      // Issue 10 item 7: on a map with its visual map, not before the pose is trusted.
      const std::string_view no_pose =
          pose_refusal(pose_source_, map_with_visual_map(), relocalization_.state);
      if (!no_pose.empty() && modes_.mode() == Mode::kIdle) return {false, no_pose};
      if (c.kind == Kind::kGoto) {
        const char* problem = plan_->goal_problem(c.x_m, c.y_m);
        if (problem[0] != '\0') return {false, problem};
      }
      const Transition t = modes_.repeat_start(arming);
      if (t.accepted) start_repeat(c);
      return t;
    }
    case Kind::kStop:
      return modes_.stop();
    case Kind::kReset: {
      const bool estop =
          backends_.gpio != nullptr && backends_.gpio->active(drivers::GpioLine::kEstop);
      return modes_.reset(health_, estop);
    }
    case Kind::kMapHold:
      // The map stage writes the map only in TEACH (and at its start and end).
      if (modes_.mode() == Mode::kTeach) {
        return {false, "not while teaching: end the teach run first (teach stop)"};
      }
      if (map_held_.load(std::memory_order_acquire)) return {false, "a map save is under way"};
      if (map_.size() == 0) return {false, "no map to save: teach one first"};
      map_held_.store(true, std::memory_order_release);
      return {true, {}};
    case Kind::kRelocalize: {
      using State = Relocalization::State;
      if (modes_.mode() != Mode::kIdle) return {false, "relocalize only in IDLE"};
      if (!relocalizer_) return {false, "no camera: relocalization needs the stereo camera"};
      if (plan_ == nullptr) {
        return {false, "no map loaded: load a map saved with its visual map first (map load PATH)"};
      }
      if (!relocalizer_->has_map()) {
        return {false,
                "the loaded map has no visual map (PATH.visual): teach again with the camera "
                "along one heading, save the map, load it"};
      }
      if (relocalization_.state == State::kSweeping || relocalization_.state == State::kEstimating)
        return {false, "a relocalization is under way"};
      return begin_relocalization();
    }
    case Kind::kExplore:
      return start_explore(c, arming);
    case Kind::kSetPose:
      return set_given_pose(c);
    case Kind::kTeleop:
      if (modes_.mode() != Mode::kIdle) return {false, "teleop only in IDLE"};
      if (!modes_.estop_released_since_stop()) return {false, "e-stop not released"};
      teleop_ = c;
      teleop_until_ns_ = now_ns + c.timeout_ns;
      return {true, {}};
  }
  return {false, "unknown command"};
}

void Daemon::handle_commands(int64_t now_ns) {
  DaemonCommand command;
  // Bounded: at most the queue's capacity per cycle.
  for (size_t i = 0; i < kCommandQueueCapacity && commands_.try_pop(command); ++i) {
    const Transition t = handle(command, now_ns);
    results_.try_push(CommandResult{command.id, t.accepted, t.reason});
  }
}

void Daemon::start_repeat(const DaemonCommand& c) {
  goal_ = planning::Goal{};
  if (c.kind == DaemonCommand::Kind::kGoto) {
    goal_.x = c.x_m;
    goal_.y = c.y_m;
    if (c.has_heading) goal_.heading = c.heading_rad;
  } else {
    goal_.x = plan_->default_goal().x();
    goal_.y = plan_->default_goal().y();
  }
  post_plan();
  replanning_ = false;
  replans_ = 0;
  replans_failed_ = 0;
  next_replan_ns_ = 0;
  first_path_length_m_ = 0.0;
  path_ready_ = false;
  arrived_ = false;
  missed_goal_ = false;
  goal_miss_m_ = 0.0;
  follower_->clear();
  follow_ = planning::FollowerOutput{};
  gaze_count_ = 0;
  next_gaze_ns_ = 0;
  if (landmarks_) landmarks_->reset();
  next_landmarks_ns_ = 0;
  landmark_deferrals_ = 0;
  stop_and_go_.reset();
  in_use_edge_ = gaze_edge_ = planning::AttentiveEdge{};
  trigger_ = planning::ExtractionTrigger::kNone;
  trigger_counts_.fill(0);
  edge_target_pan_rad_ = std::numeric_limits<double>::quiet_NaN();
  have_gaze_ = false;
  raise(Health::kNoPath, false, clock_.now_ns());
  raise(Health::kCrossTrack, false, clock_.now_ns());
}

void Daemon::post_plan() {
  const estimation::MotionState& x = robot_.mean;
  plan_request_ = plan_->planner().post(planning::Pose2{x(0), x(1), x(2)}, goal_);
  plan_posted_in_ = sense_cycles_;
  plan_pending_ = true;
}

void Daemon::take_plan(int64_t now_ns) {
  // The plan comes from the worker thread (non-blocking hand-over), at the earliest in the
  // cycle after the request: the cycle it arrives in then never depends on how fast the
  // worker was within one cycle (lockstep waits for the worker between cycles).
  if (!plan_pending_ || sense_cycles_ <= plan_posted_in_) return;
  uint64_t id = 0;
  if (!plan_->planner().try_take(plan_result_, &id) || id != plan_request_) return;
  plan_pending_ = false;
  if (plan_result_.ok() && follower_->set_path(plan_result_.path)) {
    if (!replanning_) first_path_length_m_ = plan_result_.path.length();
    path_ready_ = true;
    ++path_generation_;
  } else if (replanning_) {
    // No way from here: keep following the old path (the follower steers back to it, and
    // the cross-track limit stops the scooter if it cannot).
    ++replans_failed_;
  } else {
    raise(Health::kNoPath, true, now_ns);
  }
  replanning_ = false;
}

void Daemon::follow_path(int64_t now_ns) {
  take_plan(now_ns);
  if (!path_ready_) return;  // the safe command stands: zero speed, brake
  const double period_s = static_cast<double>(options_.executive.period_ns) * 1e-9;
  planning::FollowerInput in;
  in.pose = planning::Pose2{robot_.mean(0), robot_.mean(1), robot_.mean(2)};
  in.speed_m_s = vehicle_.state().travel_since_last_sense_m / period_s;
  in.steer_rad = vehicle_.state().odometry.steering_rad;
  in.dt_s = period_s;
  in.hold = stop_and_go_.holding();  // Moon et al. sec. 5: stopped to extract landmarks
  follow_ = follower_->step(in);
  raise(Health::kCrossTrack, std::abs(follow_.cross_track_m) > options_.cross_track_limit_m,
        now_ns);
  if (!plan_pending_ && now_ns >= next_replan_ns_ &&
      std::abs(follow_.cross_track_m) > options_.repeat.replan_deviation_m) {
    // Kidono et al. follow the planned path; off it by more than the limit, a path from
    // where the scooter is now is shorter and safer than steering back. The old path is
    // followed until the new one arrives.
    post_plan();
    replanning_ = true;
    ++replans_;
    next_replan_ns_ = now_ns + kMinReplanIntervalNs;
  }
  if (follow_.arrived) {
    modes_.arrived();
    arrived_ = true;
    path_ready_ = false;
    return;
  }
  if (follow_.status == planning::FollowStatus::kMissedGoal) {
    // Past the path's end outside the tolerance: the follower brakes for good (the scooter
    // does not reverse), so the run is over; staying in REPEAT held the brake forever while
    // the estimate wandered, and the run never ended (issue 7, lab seed 3).
    modes_.missed_goal();
    missed_goal_ = true;
    goal_miss_m_ = follow_.goal_distance_m;
    path_ready_ = false;
    return;
  }
  drive_.enable = !follow_.brake;
  drive_.brake = follow_.brake;
  drive_.speed_m_s = std::min(follow_.speed_m_s, options_.reloadable.max_speed_m_s);
  if (decision_.action == Action::kSlow) drive_.speed_m_s *= 0.5;
  drive_.steering_rad = follow_.steer_rad;
}

void Daemon::gaze(const rt::Deadline& deadline) {
  // Kidono et al. section 3.2.2: at each viewpoint along the path, the pan that minimizes the
  // predicted position uncertainty |U| (or a baseline policy), chosen one observation
  // interval ahead so the head can get there.
  if (modes_.mode() != Mode::kRepeat || !path_ready_ || plan_ == nullptr) return;
  const int64_t now = clock_.now_ns();
  // Policy landmarks (Moon et al. sec. 5): every cycle, the pan that keeps the attentive
  // boundary edge in view from the current estimate; the planned gaze where there is none.
  // Policy landmarks (Moon et al. sec. 5): turning to a plane for a new set (a rule fired, or
  // stopped for one), the edge rule's pan every cycle; else see below.
  const bool landmarks_policy = options_.repeat.gaze.policy == planning::GazePolicy::kLandmarks;
  const bool edge_rule = landmarks_policy && std::isfinite(edge_target_pan_rad_) &&
                         (trigger_ != planning::ExtractionTrigger::kNone || stop_and_go_.holding());
  if (edge_rule) {
    gaze_pan_rad_ = edge_target_pan_rad_;
    have_gaze_ = true;
  }
  if (now < next_gaze_ns_) return;
  const double interval_s = options_.repeat.viewpoints.observation_interval_s;
  next_gaze_ns_ = now + static_cast<int64_t>(interval_s * 1e9);
  const planning::Path& path = follower_->path();
  const double speed = std::max(std::abs(follow_.speed_m_s), 0.1);
  const double s = std::min(follow_.progress_m + speed * interval_s, path.length());
  const planning::Pose2 ahead = path.pose_at(s);
  planning::GazeRequest request;
  request.viewpoint.mean = Eigen::Vector3d(ahead.x, ahead.y, ahead.heading);
  request.viewpoint.covariance = robot_.pose().covariance;
  request.current_pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  request.time_to_viewpoint_s = interval_s;
  request.time_s = static_cast<double>(now) * 1e-9;
  if (landmarks_policy && !edge_rule && in_use_edge_.valid) {
    // Re-observing the landmarks in use: the planned |U| (Kidono et al.) over the pans that
    // keep their attentive boundary edge and their centroid in view at the viewpoint.
    const planning::EdgeGaze edge = view_of(in_use_edge_, request.viewpoint);
    planning::AttentiveEdge centroid = in_use_edge_;
    if (edge.in_view && landmark_centroid(in_use_edge_.plane, centroid.position)) {
      const planning::EdgeGaze lm = view_of(centroid, request.viewpoint);
      const double lo = std::max(edge.window_lo_rad, lm.window_lo_rad);
      const double hi = std::min(edge.window_hi_rad, lm.window_hi_rad);
      if (lm.in_view && lo <= hi) {
        request.pan_min_rad = lo;
        request.pan_max_rad = hi;
      }
    }
  }
  const estimation::SearchDeadline search{deadline.at_ns(), &clock_now, &clock_};
  planning::GazeChoice choice;
  if (edge_rule) {
    const planning::GazeEvaluation e = plan_->gaze().evaluate(request.viewpoint, gaze_pan_rad_);
    choice.pan_rad = gaze_pan_rad_;
    choice.log_det_u = e.log_det_u;
    choice.points_in_view = e.points_in_view;
    choice.rule = planning::GazeRule::kBoundaryEdge;
  } else {
    choice = plan_->gaze().select(request, search);
  }
  gaze_pan_rad_ = choice.pan_rad;
  have_gaze_ = true;
  if (gaze_count_ < gaze_records_.size()) {
    GazeRecord& r = gaze_records_[gaze_count_++];
    r.time_ns = now;
    r.viewpoint = request.viewpoint;
    r.pan_rad = choice.pan_rad;
    r.log_det_u = choice.log_det_u;
    r.log_det_u_forward = plan_->gaze().evaluate(request.viewpoint, 0.0).log_det_u;
    r.points_in_view = choice.points_in_view;
    r.rule = choice.rule;
    r.fix = false;
  }
}

void Daemon::note_fix_for_gaze() {
  // The decision at time t is for the viewpoint one observation interval ahead: the first fix
  // from then on is the one that viewpoint's gaze was chosen for.
  if (gaze_count_ == 0 || modes_.mode() != Mode::kRepeat) return;
  GazeRecord& r = gaze_records_[gaze_count_ - 1];
  const int64_t due =
      r.time_ns + static_cast<int64_t>(options_.repeat.viewpoints.observation_interval_s * 1e9) -
      options_.executive.period_ns;
  if (r.fix || clock_.now_ns() < due) return;
  r.fix = true;
  r.similarity = fix_.similarity;
  r.mean_similarity = fix_.mean_similarity;
  r.alpha = fix_.alpha;
}

void Daemon::set_pose(const estimation::PoseEstimate& pose) {
  robot_.set_pose(pose);
  fuse_gate_.reset();  // a new prior: the next fix is due wherever the scooter is
  pose_source_ = PoseSource::kGiven;
}

void Daemon::predict(const rt::Deadline&) {
  // Moon et al. Eq. (1)-(2): one prediction per ODOMETRY frame, with the pan the head reports.
  const VehicleState& v = vehicle_.state();
  const double pan = v.have_head ? v.head.pan_rad : 0.0;
  for (size_t i = 0; i < v.step_count; ++i) {
    const estimation::MotionInput u(v.steps[i].travel_m, v.steps[i].steering_rad, pan);
    robot_ = motion_.predict(robot_, u);
  }
  robot_.mean(3) = pan;
}

void Daemon::stereo(const rt::Deadline&) {
  observation_fresh_ = false;
  if (!backends_.camera->latest(frame_)) return;
  const double pan = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  const estimation::StereoStatus status =
      pipeline_->process(frame_.left, frame_.right, pan, frame_.timestamp_ns, observation_);
  if (status != estimation::StereoStatus::kOk) {
    ++stereo_failures_;
    return;
  }
  ++stereo_pairs_;
  last_pair_ns_ = frame_.timestamp_ns;
  observation_fresh_ = true;
}

void Daemon::localize(const rt::Deadline& deadline) {
  // Kidono et al. section 2.5: the observed range profile against the one the map predicts
  // around the predicted pose; the fix corrects the pose (EKF update or region reset).
  fix_fresh_ = false;
  fix_applied_ = false;
  fix_nis_ = 0.0;
  track_teach_run();
  const estimation::ObjectMap& map = active_map();
  if (!observation_fresh_ || map.size() == 0 || !is_localizing(modes_.mode())) return;
  // EXPLORE is localized by the visual-map EKF of its worker (daemon_explore.cpp).
  if (modes_.mode() == Mode::kExplore) return;
  const estimation::SearchDeadline search{deadline.at_ns(), &clock_now, &clock_};
  const estimation::PoseEstimate predicted = robot_.pose();
  const bool ekf = options_.localization == LocalizationMethod::kEkf;
  if (ekf && !fuse_gate_.due(observation_.pan_rad, predicted.mean(2))) {
    // The same view as the last fused fix (standing still): its fix would be the same
    // measurement again, with the same map bias, and fusing it each cycle collapses the
    // covariance onto that bias (docs/results.md, teach). No search either.
    fuse_gate_.held_back();
    return;
  }
  // In TEACH the map is built at the estimate itself: its fixes are more correlated.
  localizer_->set_measurement_inflation(modes_.mode() == Mode::kTeach
                                            ? options_.teach_measurement_inflation
                                            : options_.localizer.measurement_inflation);
  fix_ = localizer_->localize(map, observation_.profile, predicted, search);
  if (!fix_.valid) return;
  fix_fresh_ = true;
  ++fixes_;
  note_fix_for_gaze();
  if (options_.localization == LocalizationMethod::kReset) {
    if (!fix_.accepted) return;
    if (options_.reset_when_due && !estimation::region_reset_due(predicted, fix_)) return;
    robot_.set_pose(estimation::apply_fix_region_reset(predicted, fix_));
    fix_applied_ = true;
    ++fixes_applied_;
  } else {
    const estimation::EkfUpdate update =
        estimation::apply_fix_ekf(predicted, fix_, options_.localization_gate_chi2);
    fix_nis_ = update.nis;
    if (!update.applied) return;
    robot_.set_pose(update.pose);
    fuse_gate_.fused(observation_.pan_rad, update.pose.mean(2));
    fix_applied_ = true;
    ++fixes_applied_;
  }
}

void Daemon::localize_stage(const rt::Deadline& deadline) {
  localize(deadline);
  fuse_landmarks(deadline);
}

void Daemon::fuse_landmarks(const rt::Deadline& deadline) {
  // Moon, Miura, Shirai sec. 4-5: stable landmarks on the taught map's reference planes,
  // extracted on-line when the rules of sec. 5 ask for a new set and otherwise re-observed;
  // each one re-observed in a later pair corrects the pose after the range-profile fix
  // (estimation/landmark_localizer.hpp, planning/gaze/landmark_rules.hpp).
  landmarks_used_ = 0;
  if (!landmarks_ || modes_.mode() != Mode::kRepeat || plan_ == nullptr) return;
  const std::span<const estimation::ReferencePlane> planes = plan_->reference_planes();
  const int64_t now = clock_.now_ns();
  update_landmark_rules(now);
  const estimation::SearchDeadline budget{deadline.at_ns(), &clock_now, &clock_};
  // The work of a pair runs in pieces up to the stage's deadline (LandmarkTracker): what is
  // left of an earlier pair goes on first, before a new one begins, and whatever does not fit
  // waits for a later cycle, so the stages after this one and the critical actuate stage keep
  // their time.
  if (landmarks_->pending()) {
    if (deadline.remaining_ns() < options_.landmarks.min_remaining_ns) {
      ++landmark_deferrals_;
      return;
    }
    if (landmarks_->resume(planes, robot_, budget) == estimation::LandmarkProgress::kDeferred) {
      ++landmark_deferrals_;
      return;
    }
    finish_landmark_pair();
    return;
  }
  if (!observation_fresh_ || planes.empty() || now < next_landmarks_ns_) return;
  if (deadline.remaining_ns() < options_.landmarks.min_remaining_ns) {
    ++landmark_deferrals_;
    return;
  }
  // A new set when a rule fired and the head is on the edge to attend to; stopped for one, on
  // the first pair taken at standstill (whatever the rules say by then); else the landmarks in
  // use are only re-observed.
  landmark_stop_pair_ = stop_and_go_.extraction_due(observation_.timestamp_ns);
  landmark_extract_ = stop_and_go_.holding() ? landmark_stop_pair_
                                             : trigger_ != planning::ExtractionTrigger::kNone &&
                                                   head_on_edge(observation_.pan_rad);
  const int preferred = landmark_extract_ ? gaze_edge_.plane : in_use_edge_.plane;
  next_landmarks_ns_ =
      now + static_cast<int64_t>(std::llround(options_.landmarks.update_interval_s * 1e9));
  const estimation::LandmarkProgress progress = landmarks_->update(
      pipeline_->left_grey(), pipeline_->right_grey(), observation_.pan_rad,
      observation_.timestamp_ns, planes, robot_, landmark_extract_, preferred, budget);
  if (progress == estimation::LandmarkProgress::kDeferred) {
    ++landmark_deferrals_;
    return;
  }
  if (progress == estimation::LandmarkProgress::kDone) {
    finish_landmark_pair();
    return;
  }
  if (landmark_stop_pair_) stop_and_go_.extraction_ran(travel_m_);  // no plane in view
}

void Daemon::finish_landmark_pair() {
  landmarks_used_ = landmarks_->last_used();
  if (landmark_extract_ && landmarks_->last_extracted() > 0) {
    // The new set's attentive boundary edge: the one its landmarks were placed through.
    const planning::AttentiveEdge edge = planning::attentive_edge(
        plan_->reference_planes(), landmarks_->last_plane(), landmarks_->last_attentive_edge());
    if (edge.valid) in_use_edge_ = edge;
  }
  // Stopped for a new set: the scooter drives on once the stop's pair is done.
  if (landmark_stop_pair_) stop_and_go_.extraction_ran(travel_m_);
}

bool Daemon::landmark_centroid(int plane, Eigen::Vector2d& out) const {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int n = 0;
  for (const estimation::Landmark& lm : landmarks_->store().slots()) {
    if (lm.id == 0 || lm.plane_index != plane || !lm.world.allFinite()) continue;
    sum += lm.world;
    ++n;
  }
  if (n == 0) return false;
  out = sum / n;
  return true;
}

planning::EdgeGaze Daemon::view_of(const planning::AttentiveEdge& edge) const {
  return view_of(edge, robot_.pose());
}

planning::EdgeGaze Daemon::view_of(const planning::AttentiveEdge& edge,
                                   const estimation::PoseEstimate& pose) const {
  // Aim at the plane's middle: the pan nearest it that keeps the edge in view shows most of
  // the plane, where its landmarks are.
  planning::EdgeGazeRequest request;
  request.pose = pose;
  request.edge = edge.position;
  request.edge_covariance = edge.covariance;
  request.aim = 0.5 * (edge.position + edge.other);
  request.current_pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  request.time_s = static_cast<double>(options_.executive.period_ns) * 1e-9;
  return planning::edge_gaze(request, pipeline_->params(), options_.landmarks.edge_gaze);
}

bool Daemon::head_on_edge(double pan_rad) const {
  // Only the landmarks policy turns the head to the edge; the others extract where it looks.
  if (options_.repeat.gaze.policy != planning::GazePolicy::kLandmarks ||
      !std::isfinite(edge_target_pan_rad_))
    return true;
  return std::abs(pan_rad - edge_target_pan_rad_) <= options_.landmarks.rules.settle_rad;
}

bool Daemon::head_on_edge() const {
  return head_on_edge(vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0);
}

void Daemon::update_landmark_rules(int64_t now_ns) {
  // Moon, Miura, Shirai sec. 5: new landmarks when (1) none of those in use is in view, (2) the
  // attentive boundary edge is nearer than d_th or (3) the gaze angle exceeds phi_th.
  const std::span<const estimation::ReferencePlane> planes = plan_->reference_planes();
  const planning::LandmarkRuleParams& rules = options_.landmarks.rules;
  const estimation::StereoParams& stereo = pipeline_->params();
  planning::ExtractionTrigger trigger = planning::ExtractionTrigger::kNoLandmarks;
  if (in_use_edge_.valid) {
    const int in_view =
        planning::landmarks_in_view(landmarks_->store(), in_use_edge_.plane, robot_, stereo);
    trigger = planning::extraction_trigger(in_view, view_of(in_use_edge_), rules);
  }
  if (trigger != planning::ExtractionTrigger::kNone && trigger != trigger_)
    ++trigger_counts_[static_cast<size_t>(trigger)];
  trigger_ = trigger;
  if (trigger == planning::ExtractionTrigger::kNone) {
    gaze_edge_ = in_use_edge_;
  } else {
    // The edge for the next set; while none qualifies, the head stays on the one in use as
    // long as it can keep it in view (the planned gaze takes over otherwise).
    const planning::EdgeChoice choice = planning::choose_attentive_edge(
        planes, robot_, stereo, options_.landmarks.tracker.landmarks, options_.landmarks.edge_gaze,
        rules);
    if (choice.edge.valid) {
      gaze_edge_ = choice.edge;
    } else if (in_use_edge_.valid && view_of(in_use_edge_).in_view) {
      gaze_edge_ = in_use_edge_;
    } else {
      gaze_edge_ = planning::AttentiveEdge{};
    }
    // Stop-and-go: stop to extract when there is an edge for a new set (or the set in use has
    // left the view while its edge has not: extracting on the same plane again helps).
    if (choice.edge.valid ||
        (gaze_edge_.valid && trigger == planning::ExtractionTrigger::kNoLandmarks))
      stop_and_go_.request(travel_m_, now_ns);
  }
  // Where the edge rule points the head (NaN: nowhere, the planned gaze).
  edge_target_pan_rad_ = std::numeric_limits<double>::quiet_NaN();
  if (gaze_edge_.valid) {
    const planning::EdgeGaze view = view_of(gaze_edge_);
    if (view.in_view) edge_target_pan_rad_ = view.view_pan_rad;
  }
  const double period_s = static_cast<double>(options_.executive.period_ns) * 1e-9;
  const double speed = vehicle_.state().travel_since_last_sense_m / period_s;
  stop_and_go_.update(speed, head_on_edge(), travel_m_, now_ns);
}

void Daemon::track_teach_run() {
  // A map save reads the map from another thread: the start (clear) and end (prune) of a
  // teach run wait for it.
  if (map_held_.load(std::memory_order_acquire)) return;
  const bool teaching = modes_.mode() == Mode::kTeach;
  if (teaching && !teaching_) {
    // A new teach run builds a new map.
    map_.clear();
    viewpoints_.clear();
    if (relocalizer_) relocalizer_->teach_begin();
  }
  if (teaching_ && !teaching) {
    // The run is over: what was never seen from a second viewpoint is not kept. Both walk
    // preallocated storage in place (no allocation); once per teach run.
    pruned_at_teach_end_ = map_.prune_tentative();
    viewpoints_.prune(map_);
    if (relocalizer_) relocalizer_->teach_end();  // the worker trains the visual map
  }
  teaching_ = teaching;
}

void Daemon::build_map(const rt::Deadline&) {
  // Kidono et al. section 2.4: in TEACH every observation is integrated at the current pose
  // estimate, and the viewpoint is recorded with the points it saw (section 3.2.1).
  track_teach_run();
  const bool teaching = modes_.mode() == Mode::kTeach;
  if (!observation_fresh_ || !teaching || !teaching_) return;  // !teaching_: a save holds it
  const estimation::PoseEstimate pose = robot_.pose();
  map_.integrate(observation_, pose);
  viewpoints_.add(observation_.timestamp_ns, pose, observation_.pan_rad, map_.last_seen());
  if (relocalizer_) relocalizer_->teach_capture(frame_.left, pose, observation_.pan_rad, travel_m_);
}

void Daemon::relocalize_sweep(int64_t now_ns) {
  // Sim and Dudek 001 VI-A turn the robot on the spot; the scooter turns its pan head: one
  // image at each pan of the sweep, taken once the head stands there, to the worker.
  using State = Relocalization::State;
  if (!relocalizer_) return;
  const bool active =
      relocalization_.state == State::kSweeping || relocalization_.state == State::kEstimating;
  if (!active) return;
  if (modes_.mode() != Mode::kIdle) {
    relocalizer_->cancel_sweep();
    relocalization_.state = State::kCancelled;
    DaemonEvent event;
    event.kind = DaemonEvent::Kind::kRelocalized;
    event.time_ns = now_ns;
    event.mode = modes_.mode();
    event.relocalization = relocalization_;
    emit(event);
    return;
  }
  if (relocalization_.state == State::kEstimating) {
    Relocalization r;
    if (!relocalizer_->try_take_result(r)) return;
    relocalization_ = r;
    // Trusted: the range-profile localization and the EKF carry on from it.
    if (r.state == State::kTrusted) {
      robot_.set_pose(r.pose);
      fuse_gate_.reset();
      pose_source_ = PoseSource::kRelocalized;
    }
    DaemonEvent event;
    event.kind = DaemonEvent::Kind::kRelocalized;
    event.time_ns = now_ns;
    event.mode = modes_.mode();
    event.relocalization = r;
    emit(event);
    return;
  }
  const double target = relocalizer_->sweep_pan(sweep_index_);
  head_.target_pan_rad = target;
  const VehicleState& v = vehicle_.state();
  const bool settled =
      v.have_head && !v.head.moving &&
      std::abs(v.head.pan_rad - target) <= relocalizer_->options().sweep_settle_rad;
  if (!settled) {
    sweep_settled_ns_ = -1;
    return;
  }
  if (sweep_settled_ns_ < 0) sweep_settled_ns_ = now_ns;
  // A pair exposed after the head stood still, at the pan it reports.
  if (!observation_fresh_ || frame_.timestamp_ns <= sweep_settled_ns_) return;
  if (!relocalizer_->offer_sweep_image(frame_.left, v.head.pan_rad)) return;
  sweep_settled_ns_ = -1;
  if (++sweep_index_ >= relocalizer_->sweep_size()) {
    relocalizer_->finish_sweep();
    relocalization_.state = State::kEstimating;
  } else {
    head_.target_pan_rad = relocalizer_->sweep_pan(sweep_index_);
  }
}

bool Daemon::map_with_visual_map() const {
  // The visual map installed is the one loaded with the plan the loop has taken.
  return plan_ != nullptr && relocalizer_ && plan_->visual_map_tag() != 0 &&
         relocalizer_->installed_tag() == plan_->visual_map_tag();
}

Transition Daemon::begin_relocalization() {
  if (!relocalizer_->start_sweep()) {
    return {false, "the relocalization worker is still busy (training?): try again"};
  }
  relocalization_.state = Relocalization::State::kSweeping;
  sweep_index_ = 0;
  sweep_settled_ns_ = -1;
  return {true, {}};
}

Transition Daemon::set_given_pose(const DaemonCommand& c) {
  using State = Relocalization::State;
  if (modes_.mode() != Mode::kIdle) return {false, "pose only in IDLE"};
  if (relocalization_.state == State::kSweeping || relocalization_.state == State::kEstimating)
    return {false, "a relocalization is under way: wait for it"};
  if (!std::isfinite(c.x_m) || !std::isfinite(c.y_m) || !std::isfinite(c.heading_rad) ||
      !c.has_heading) {
    return {false, "pose needs finite x, y and heading"};
  }
  if (plan_ != nullptr) {
    // The goal check's reasons, said of a pose.
    if (!plan_->grid().contains(Eigen::Vector2d(c.x_m, c.y_m))) {
      return {false, "pose is outside the loaded map"};
    }
    if (plan_->goal_problem(c.x_m, c.y_m)[0] != '\0') {
      return {false,
              "pose is on an obstacle of the loaded map or where its teach run saw no free floor"};
    }
  }
  estimation::PoseEstimate pose;
  pose.mean << c.x_m, c.y_m, estimation::wrap_angle(c.heading_rad);
  const double s = options_.given_pose_sigma_m, h = options_.given_pose_heading_sigma_rad;
  pose.covariance = Eigen::Vector3d(s * s, s * s, h * h).asDiagonal();
  robot_.set_pose(pose);
  pose_source_ = PoseSource::kGiven;
  return {true, {}};
}

void Daemon::start_localization(int64_t) {
  // Issue 10 item 7: a teach run's poses are the frame of its map.
  if (modes_.mode() == Mode::kTeach) pose_source_ = PoseSource::kTaught;
  if (!relocalizer_ || plan_ == nullptr) return;
  StartRelocalizeInput in;
  in.enabled = relocalizer_->options().relocalize_at_start;
  in.mode = modes_.mode();
  in.pose = pose_source_;
  in.map_with_visual_map = map_with_visual_map();
  in.attempted = start_relocalized_tag_ == plan_->visual_map_tag();
  in.relocalization = relocalization_.state;
  if (!should_relocalize_at_start(in)) return;
  // Once per loaded map: an uncertain answer waits for the operator (pose, or relocalize).
  if (begin_relocalization().accepted) start_relocalized_tag_ = plan_->visual_map_tag();
}

void Daemon::control(const rt::Deadline&) {
  const int64_t now = clock_.now_ns();
  const Mode before = modes_.mode();
  decision_ = decide(health_, modes_.mode());
  if (decision_.action == Action::kBrakeAndLatch) modes_.latch_fault(decision_.cause);
  set_mode_events(before, now);

  // Until a path follower drives (REPEAT/EXPLORE), the safe command: zero speed, brake.
  drive_ = drivers::DriveCommand{};
  drive_.brake = true;
  drive_.enable = false;
  // Teleop (IDLE only): the operator's request until it expires (dead man).
  if (modes_.mode() == Mode::kIdle && now < teleop_until_ns_ && decision_.action < Action::kStop) {
    drive_.enable = true;
    drive_.brake = false;
    drive_.speed_m_s = std::clamp(teleop_.speed_m_s, -options_.reloadable.max_speed_m_s,
                                  options_.reloadable.max_speed_m_s);
    if (decision_.action == Action::kSlow) drive_.speed_m_s *= 0.5;
    drive_.steering_rad = teleop_.steering_rad;
  }
  if (modes_.mode() == Mode::kRepeat && plan_ != nullptr && decision_.action < Action::kStop) {
    follow_path(now);
  }
  head_.target_pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  if (modes_.mode() == Mode::kRepeat && have_gaze_) head_.target_pan_rad = gaze_pan_rad_;
  explore_step(now);
  start_localization(now);
  relocalize_sweep(now);
  head_.max_rate_rad_s = options_.reloadable.head_max_rate_rad_s;
}

void Daemon::actuate(const rt::Deadline&) {
  const int64_t now = clock_.now_ns();
  const Mode mode = modes_.mode();
  if (mode == Mode::kFault || mode == Mode::kEstop || mode == Mode::kBoot) {
    drive_ = drivers::DriveCommand{};
    drive_.brake = true;
  }
  drivers::Heartbeat heartbeat;
  heartbeat.mode = heartbeat_mode(mode);
  heartbeat.fault_bits = health_.heartbeat_bits();
  heartbeat.deadline_misses = static_cast<uint32_t>(std::min<uint64_t>(deadline_misses_, 0xffff));
  vehicle_.actuate(now, drive_, head_, heartbeat);
  if (backends_.gpio != nullptr)
    backends_.gpio->set(drivers::GpioLine::kStatusLed, led_on(mode, now));
  if (backends_.watchdog != nullptr) {
    const bool healthy = mode != Mode::kFault || decision_.action < Action::kBrakeAndLatch;
    backends_.watchdog->on_cycle(now, healthy);
  }
  publish_status(now);
}

void Daemon::publish_status(int64_t now_ns) {
  DaemonStatus& s = status_.write_buffer();
  s.mode = modes_.mode();
  s.health_bits = health_.bits();
  s.action = decision_.action;
  s.cause = decision_.cause;
  s.cycles = executive_.last_cycle().index + 1;
  s.odometry_age_ns = vehicle_.state().have_odometry ? now_ns - vehicle_.state().odometry_ns : -1;
  s.travel_m = travel_m_;
  s.manual = manual_;
  s.pose = robot_.pose();
  s.pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  s.map_points = map_.size();
  s.repeat_ready = plan_ != nullptr;
  s.cross_track_m = follow_.cross_track_m;
  s.path_progress_m = follow_.progress_m;
  s.path_length_m = path_ready_ ? follower_->path().length() : 0.0;
  s.stereo_pairs = stereo_pairs_;
  s.fixes = fixes_;
  s.fixes_applied = fixes_applied_;
  s.fixes_held_back = fuse_gate_.held_back_count();
  s.last_alpha = fix_.alpha;
  s.deadline_misses = deadline_misses_;
  s.arrived = arrived_;
  s.missed_goal = missed_goal_;
  s.goal_miss_m = goal_miss_m_;
  s.goal_tolerance_m = options_.repeat.follower.goal_tolerance_m;
  s.can_state = vehicle_.bus_state();
  s.can_bus = vehicle_.bus_stats();
  s.can_rx = vehicle_.counts();
  s.can_write_failures = vehicle_.write_failures();
  s.has_camera = backends_.camera != nullptr;
  if (s.has_camera) {
    s.camera_state = backends_.camera->state();
    s.camera = backends_.camera->stats();
    s.stereo_failures = stereo_failures_;
  }
  s.relocalization = relocalization_;
  s.teach_images = relocalizer_ ? relocalizer_->teach_kept() : 0;
  s.visual_map_loaded = relocalizer_ && relocalizer_->has_map();
  s.explore = explore_;
  s.pose_source = pose_source_;
  s.pose_refusal = plan_ != nullptr
                       ? pose_refusal(pose_source_, map_with_visual_map(), relocalization_.state)
                       : std::string_view{};
  status_.publish();
}

void Daemon::send_safe_outputs() {
  drivers::DriveCommand stop;
  stop.brake = true;
  drivers::HeadCommand hold;
  hold.target_pan_rad = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  hold.max_rate_rad_s = options_.reloadable.head_max_rate_rad_s;
  drivers::Heartbeat heartbeat;
  heartbeat.mode = heartbeat_mode(modes_.mode());
  heartbeat.fault_bits = health_.heartbeat_bits();
  vehicle_.actuate(clock_.now_ns(), stop, hold, heartbeat);
}

std::string_view to_string(DaemonCommand::Kind kind) {
  using Kind = DaemonCommand::Kind;
  switch (kind) {
    case Kind::kTeachStart:
      return "teach start";
    case Kind::kTeachStop:
      return "teach stop";
    case Kind::kRepeat:
      return "repeat";
    case Kind::kGoto:
      return "goto";
    case Kind::kStop:
      return "stop";
    case Kind::kReset:
      return "reset";
    case Kind::kTeleop:
      return "teleop";
    case Kind::kMapHold:
      return "map save";
    case Kind::kRelocalize:
      return "relocalize";
    case Kind::kExplore:
      return "explore";
    case Kind::kSetPose:
      return "pose";
  }
  return "unknown";
}

}  // namespace scooter::app
