// The exploration worker (see explore_worker.hpp): the Observe-Update-Plan half of
// Sim and Dudek 2003 V, as sim/scooter_sim/explore_run.cpp runs it in its kinematic loop.
#include "app/explore_worker.hpp"

#include <cmath>

#include "rt/clock.hpp"

namespace scooter::app {
namespace {

// The pose after the odometry's motion from `before` to `after`, started from `from`
// instead, and the Jacobian of that composition with respect to `from`.
Eigen::Vector3d compose_delta(const Eigen::Vector3d& from, const Eigen::Vector3d& before,
                              const Eigen::Vector3d& after, Eigen::Matrix3d& jacobian) {
  const double c0 = std::cos(before.z()), s0 = std::sin(before.z());
  const Eigen::Vector2d d = after.head<2>() - before.head<2>();
  const double dx = c0 * d.x() + s0 * d.y(), dy = -s0 * d.x() + c0 * d.y();  // start's frame
  const double dth = estimation::wrap_angle(after.z() - before.z());
  const double c = std::cos(from.z()), s = std::sin(from.z());
  jacobian.setIdentity();
  jacobian(0, 2) = -s * dx - c * dy;
  jacobian(1, 2) = c * dx - s * dy;
  return {from.x() + c * dx - s * dy, from.y() + s * dx + c * dy,
          estimation::wrap_angle(from.z() + dth)};
}

}  // namespace

const char* to_string(ExploreStop stop) {
  switch (stop) {
    case ExploreStop::kNone:
      return "none";
    case ExploreStop::kImages:
      return "images";
    case ExploreStop::kUnsafe:
      return "unsafe";
    case ExploreStop::kSteps:
      return "steps";
    case ExploreStop::kStopped:
      return "stopped";
    case ExploreStop::kFault:
      return "fault";
    case ExploreStop::kSteering:
      return "steering";
  }
  return "none";
}

const char* explore_stop_message(ExploreStop stop) {
  switch (stop) {
    case ExploreStop::kNone:
      return "under way or not run";
    case ExploreStop::kImages:
      return "the visual map holds the images asked for";
    case ExploreStop::kUnsafe:
      return "the next action would come too near an obstacle (the stereo bumper)";
    case ExploreStop::kSteps:
      return "the actions asked for are driven";
    case ExploreStop::kStopped:
      return "stopped by the operator";
    case ExploreStop::kFault:
      return "a fault or the e-stop ended it";
    case ExploreStop::kSteering:
      return "the steering did not reach a move's angle";
  }
  return "under way or not run";
}

ExploreWorker::ExploreWorker(const ExploreOptions& options) : options_(options) {
  options_.exploration.validate();
  options_.filter.validate();
  job_.grey.create(options.height_px, options.width_px, CV_8UC1);
  job_.points.reserve(static_cast<size_t>(options.width_px) * 4);
  thread_ = std::thread([this] { run(); });
}

ExploreWorker::~ExploreWorker() {
  stop_.store(true, std::memory_order_release);
  work_.fetch_add(1, std::memory_order_acq_rel);
  work_.notify_one();
  if (thread_.joinable()) thread_.join();
}

ExploreWorker::Job* ExploreWorker::job() {
  const int state = state_.load(std::memory_order_acquire);
  if (state == kWorker) return nullptr;
  // An answer not taken (a stale one) is overwritten.
  if (state == kAnswered) state_.store(kLoop, std::memory_order_release);
  job_.session = session_;
  job_.reset = job_.moved = job_.image = job_.first_image = job_.have_points = false;
  job_.request = Job::Request::kNone;
  return &job_;
}

void ExploreWorker::post() {
  state_.store(kWorker, std::memory_order_release);
  work_.fetch_add(1, std::memory_order_acq_rel);
  work_.notify_one();
}

bool ExploreWorker::try_take(Answer& out) {
  if (state_.load(std::memory_order_acquire) != kAnswered) return false;
  const bool current = answer_.session == session_;
  if (current) out = answer_;
  state_.store(kLoop, std::memory_order_release);
  return current;
}

void ExploreWorker::run() {
  uint64_t seen = 0;
  for (;;) {
    work_.wait(seen, std::memory_order_acquire);
    seen = work_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    if (state_.load(std::memory_order_acquire) == kWorker) process();
  }
}

void ExploreWorker::process() {
  Job& j = job_;
  Answer& a = answer_;
  a = Answer{};
  a.session = j.session;
  if (j.reset) {
    const planning::ExplorationParams& ep = options_.exploration;
    filter_ = std::make_unique<estimation::VisualMapFilter>(
        options_.filter, options_.motion, options_.width_px, options_.height_px, j.start);
    planner_ = std::make_unique<planning::ExplorationPlanner>(
        j.policy, ep, planning::pivot_of(j.start.mean, ep.wheelbase_m), j.seed);
    bumper_ = std::make_unique<planning::SafetyBumper>(
        options_.bumper_points, options_.safety_margin_m, ep.wheelbase_m, options_.bumper_support_m,
        options_.bumper_baseline_m);
    have_pending_ = false;
  }
  if (!filter_) {
    state_.store(kAnswered, std::memory_order_release);
    return;
  }
  estimation::VisualMapFilter& filter = *filter_;
  if (j.moved) {
    // Predict: the odometry's motion over the action from the filter's pose, with the
    // action's own noise (2003 VI-A), as explore_run does.
    Eigen::Matrix3d jac;
    estimation::PoseEstimate predicted = filter.pose();
    predicted.mean = compose_delta(predicted.mean, j.odom_before, j.odom_after, jac);
    predicted.covariance = jac * predicted.covariance * jac.transpose();
    predicted =
        planning::add_action_noise(predicted, j.action, options_.translation_noise,
                                   options_.rotation_noise, options_.exploration.wheelbase_m);
    filter.set_pose(predicted);
  }
  if (j.image) {
    if (j.first_image) {
      filter.insert(j.grey, filter.pose().mean, j.pan_rad);
    } else {
      // Observe and update (2003 IV-V); the worker has no deadline.
      static const rt::VirtualClock clock;
      const rt::Deadline never(clock, INT64_MAX);
      filter.update(j.grey, j.pan_rad, never);
      filter.update_map();
    }
  }
  const Eigen::Vector3d estimate = filter.pose().mean;
  if (j.have_points) {
    bumper_->add(j.points, estimate, options_.sensor_m, options_.bumper_min_range_m);
  }
  if (j.request == Job::Request::kPlan) {
    pending_ = planner_->next_action(estimate);
    have_pending_ = true;
    // A forward translation is looked at first, head straight ahead; a reverse one and a
    // rotation rely on the points remembered (the head cannot look behind).
    a.needs_look = pending_.kind == planning::ExplorationAction::Kind::kTranslate &&
                   pending_.translate_m > 0.0;
  }
  if (have_pending_ &&
      (j.request == Job::Request::kCheck || (j.request == Job::Request::kPlan && !a.needs_look))) {
    a.planned = true;
    a.action = pending_;
    a.check = bumper_->check(pending_, estimate);
    a.moves_ok = planning::action_moves(pending_, options_.exploration.wheelbase_m,
                                        options_.max_steer_rad, options_.kturn_arc_m, a.moves);
    have_pending_ = false;
  }
  a.images = filter.images();
  a.pose = filter.pose();
  a.pose_valid = true;
  a.pan_to_map_heading_rad = filter.pan_to_map_heading();
  state_.store(kAnswered, std::memory_order_release);
}

}  // namespace scooter::app
