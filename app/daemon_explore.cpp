// The EXPLORE mode in the loop (issue 10 item 6; Sim and Dudek 2003 V, Plan-Act-Observe-Update):
// the loop looks around with the pan head, takes the first map image, and then, action by
// action, drives the primitive the worker planned and checked (planning/exploration_moves.hpp:
// a straight move, or a K-turn for a rotation), stops, turns the head to the map heading,
// takes the left image at standstill and hands it to the worker (app/explore_worker.hpp),
// which updates the visual-map EKF and the map and plans the next action. Back to IDLE with a
// reason: images, unsafe, steps, stopped (operator), fault (a fault or the e-stop), steering.
// Allocation-free and non-blocking, like every stage.
#include <algorithm>
#include <cmath>

#include "app/daemon.hpp"

namespace scooter::app {
namespace {

// The look-around at the start (the paper's sonar ring reads all round): these fractions of
// the pan range, as explore_run does.
constexpr std::array<double, 4> kLookAround = {-1.0, -0.5, 0.5, 1.0};

}  // namespace

Transition Daemon::start_explore(const DaemonCommand& c, const ArmingState& arming) {
  if (modes_.mode() != Mode::kIdle) {
    return {false, "explore starts only from IDLE (stop first, or reset a fault)"};
  }
  if (!explorer_) return {false, "no camera: exploration needs the stereo camera"};
  using State = Relocalization::State;
  if (relocalization_.state == State::kSweeping || relocalization_.state == State::kEstimating)
    return {false, "a relocalization is under way"};
  if (explorer_->busy()) {
    return {false, "the exploration worker is still busy with the last exploration: try again"};
  }
  const Transition t = modes_.explore_start(arming);
  if (!t.accepted) return t;
  const uint64_t count = explore_.count;
  explore_ = ExploreStatus{};
  explore_.count = count;
  explore_.active = true;
  explore_.policy = c.policy;
  explore_.max_images = c.max_images > 0 ? c.max_images : options_.explore.max_images;
  explore_.max_steps = c.max_steps > 0 ? c.max_steps : options_.explore.max_steps;
  explorer_->begin_session();
  explore_driver_.clear();
  explore_phase_ = ExplorePhase::kLookAround;
  explore_look_ = 0;
  explore_settled_ns_ = -1;
  explore_pan_rad_ = vehicle_.state().have_head ? vehicle_.state().head.pan_rad : 0.0;
  return t;
}

double Daemon::explore_map_pan() const {
  const ExploreOptions& o = options_.explore;
  const double pan = estimation::wrap_angle(o.exploration.map_heading_rad - robot_.mean(2));
  return std::clamp(pan, o.pan_min_rad, o.pan_max_rad);
}

bool Daemon::explore_pair_at(double pan_rad, int64_t now_ns) {
  // As the relocalize sweep: a pair exposed after the head stood still at its target.
  explore_pan_rad_ = pan_rad;
  const VehicleState& v = vehicle_.state();
  const bool settled = v.have_head && !v.head.moving &&
                       std::abs(v.head.pan_rad - pan_rad) <= options_.explore.settle_rad;
  if (!settled) {
    explore_settled_ns_ = -1;
    return false;
  }
  if (explore_settled_ns_ < 0) explore_settled_ns_ = now_ns;
  if (!observation_fresh_ || frame_.timestamp_ns <= explore_settled_ns_) return false;
  explore_settled_ns_ = -1;
  return true;
}

ExploreWorker::Job* Daemon::explore_job(bool with_points) {
  ExploreWorker::Job* job = explorer_->job();
  if (job == nullptr) return nullptr;
  if (with_points) {
    // Within the slot's capacity (reserved at start-up): no allocation.
    const std::size_t n = std::min(observation_.points.size(), job->points.capacity());
    job->points.assign(observation_.points.begin(), observation_.points.begin() + n);
    job->have_points = true;
  }
  return job;
}

void Daemon::end_explore(ExploreStop stop, int64_t now_ns) {
  const Mode before = modes_.mode();
  explore_.active = false;
  explore_.stop = stop;
  ++explore_.count;
  explore_driver_.clear();
  explorer_->begin_session();  // an answer still under way is dropped
  if (before == Mode::kExplore) modes_.arrived();
  set_mode_events(before, now_ns);
  DaemonEvent event;
  event.kind = DaemonEvent::Kind::kExploreEnded;
  event.time_ns = now_ns;
  event.mode = modes_.mode();
  event.explore = explore_;
  emit(event);
}

void Daemon::take_explore_answer(int64_t now_ns) {
  ExploreWorker::Answer& a = explore_answer_;
  if (!explorer_->try_take(a)) return;
  // The filter's estimate replaces the odometry's (the scooter stands while it works).
  if (a.pose_valid) robot_.set_pose(a.pose);
  explore_.images = a.images;
  if (a.needs_look) {
    explore_phase_ = ExplorePhase::kForwardLook;
    return;
  }
  if (!a.planned) {
    explore_phase_ = explore_after_;
    return;
  }
  // The order of explore_run: the map is full, the steps are used up, the action is unsafe.
  if (a.images >= explore_.max_images) return end_explore(ExploreStop::kImages, now_ns);
  if (explore_.steps >= explore_.max_steps) return end_explore(ExploreStop::kSteps, now_ns);
  if (!a.check.safe) {
    explore_.stop_clearance_m = a.check.clearance_m;
    return end_explore(ExploreStop::kUnsafe, now_ns);
  }
  if (!a.moves_ok) return end_explore(ExploreStop::kSteering, now_ns);
  explore_action_ = a.action;
  explore_odom_before_ = robot_.mean.head<3>();
  explore_driver_.start(a.moves, planning::Pose2{robot_.mean(0), robot_.mean(1), robot_.mean(2)});
  explore_phase_ = ExplorePhase::kDrive;
}

void Daemon::explore_step(int64_t now_ns) {
  if (!explorer_) return;
  if (explore_.active && modes_.mode() != Mode::kExplore) {
    // Left by the operator's stop, a fault or the e-stop (the mode says which).
    end_explore(modes_.mode() == Mode::kIdle ? ExploreStop::kStopped : ExploreStop::kFault, now_ns);
    return;
  }
  if (!explore_.active) return;
  head_.target_pan_rad = explore_pan_rad_;
  if (decision_.action >= Action::kStop) return;  // the safe command stands
  using Request = ExploreWorker::Job::Request;
  switch (explore_phase_) {
    case ExplorePhase::kLookAround: {
      const ExploreOptions& o = options_.explore;
      const double f = kLookAround[static_cast<std::size_t>(explore_look_)];
      if (!explore_pair_at(f < 0.0 ? -f * o.pan_min_rad : f * o.pan_max_rad, now_ns)) break;
      ExploreWorker::Job* job = explore_job(true);
      if (job == nullptr) break;
      if (explore_look_ == 0) {
        job->reset = true;
        job->policy = explore_.policy;
        job->seed = explore_.count + 1;  // Random's draws: the same for the n-th run
        job->start = robot_.pose();
      }
      explorer_->post();
      ++explore_look_;
      explore_after_ = explore_look_ < static_cast<int>(kLookAround.size())
                           ? ExplorePhase::kLookAround
                           : ExplorePhase::kFirstImage;
      explore_phase_ = ExplorePhase::kAwait;
      break;
    }
    case ExplorePhase::kFirstImage: {
      if (!explore_pair_at(explore_map_pan(), now_ns)) break;
      ExploreWorker::Job* job = explore_job(true);
      if (job == nullptr) break;
      job->image = job->first_image = true;
      frame_.left.copyTo(job->grey);
      job->pan_rad = vehicle_.state().head.pan_rad;
      job->request = Request::kPlan;
      explorer_->post();
      explore_phase_ = ExplorePhase::kAwait;
      break;
    }
    case ExplorePhase::kAwait:
      take_explore_answer(now_ns);
      break;
    case ExplorePhase::kForwardLook: {
      if (!explore_pair_at(0.0, now_ns)) break;
      ExploreWorker::Job* job = explore_job(true);
      if (job == nullptr) break;
      job->request = Request::kCheck;
      explorer_->post();
      explore_phase_ = ExplorePhase::kAwait;
      break;
    }
    case ExplorePhase::kDrive: {
      explore_pan_rad_ = explore_map_pan();  // ready for the observation
      const double period_s = static_cast<double>(options_.executive.period_ns) * 1e-9;
      const VehicleState& v = vehicle_.state();
      planning::MoveDriverInput in;
      in.travel_m = v.travel_since_last_sense_m;
      in.speed_m_s = v.travel_since_last_sense_m / period_s;
      in.steer_rad = v.odometry.steering_rad;
      in.pose = planning::Pose2{robot_.mean(0), robot_.mean(1), robot_.mean(2)};
      in.dt_s = period_s;
      const planning::MoveDriverOutput out = explore_driver_.step(in);
      if (out.failed) return end_explore(ExploreStop::kSteering, now_ns);
      if (out.done) {
        ++explore_.steps;
        explore_phase_ = ExplorePhase::kObserve;
        break;
      }
      drive_.enable = true;
      drive_.brake = out.brake;
      drive_.speed_m_s = std::clamp(out.speed_m_s, -options_.reloadable.max_speed_m_s,
                                    options_.reloadable.max_speed_m_s);
      if (decision_.action == Action::kSlow) drive_.speed_m_s *= 0.5;
      drive_.steering_rad = out.steer_rad;
      break;
    }
    case ExplorePhase::kObserve: {
      // Images only after a translation (2003 V); after a rotation the prediction alone.
      const bool rotation = explore_action_.kind == planning::ExplorationAction::Kind::kRotate;
      if (!rotation && !explore_pair_at(explore_map_pan(), now_ns)) break;
      ExploreWorker::Job* job = explore_job(!rotation);
      if (job == nullptr) break;
      job->moved = true;
      job->action = explore_action_;
      job->odom_before = explore_odom_before_;
      job->odom_after = robot_.mean.head<3>();
      if (!rotation) {
        job->image = true;
        frame_.left.copyTo(job->grey);
        job->pan_rad = vehicle_.state().head.pan_rad;
      }
      job->request = Request::kPlan;
      explorer_->post();
      explore_phase_ = ExplorePhase::kAwait;
      break;
    }
  }
}

}  // namespace scooter::app
