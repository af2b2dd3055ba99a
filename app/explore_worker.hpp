// The EXPLORE mode's heavy half (issue 10 item 6; Sim and Dudek 2003 V): a worker thread
// that owns the visual-map EKF (estimation/visual_map_filter.hpp), the exploration policy's
// planner and the stereo safety bumper (planning/exploration.hpp). The loop drives the
// actions and takes the pictures; after each one it hands the worker one job in a
// preallocated slot (the left image at standstill, the object points of the pair, the
// odometry's motion over the action), and the worker observes, updates the filter and the
// map, plans the next action, checks it with the bumper and hands the answer back. Loop and
// worker talk through one atomic (no locks, no allocation on the loop's side).
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <thread>
#include <vector>

#include "estimation/motion_model.hpp"
#include "estimation/observation.hpp"
#include "estimation/pose.hpp"
#include "estimation/visual_map_filter.hpp"
#include "planning/exploration.hpp"
#include "planning/exploration_moves.hpp"

namespace scooter::app {

// The explore.* keys of the daemon (daemon_options.cpp, explore_options()).
struct ExploreOptions {
  planning::ExplorationParams exploration;  // map heading and wheelbase filled in
  estimation::VisualMapFilterParams filter;
  estimation::MotionParams motion;  // the filter's (its predictions come from the loop)
  int width_px = 640, height_px = 480;
  int bumper_points = 20000;
  double safety_margin_m = 0.45, bumper_support_m = 0.1, bumper_baseline_m = 0.4;
  double bumper_min_range_m = 1.0;
  Eigen::Vector2d sensor_m = Eigen::Vector2d::Zero();      // the pan axis from the front wheel
  double translation_noise = 0.01, rotation_noise = 0.02;  // of an action (2003 VI-A)
  double kturn_arc_m = 0.3;
  double max_steer_rad = 0.6981317007977318;
  int max_images = 200, max_steps = 3000;
  double pan_min_rad = -1.5707963267948966, pan_max_rad = 1.5707963267948966;
  double settle_rad = 0.5 * 0.017453292519943295;  // the head stands at its target
  planning::MoveDriverParams driver;
};

// Why an exploration ended (status, events).
enum class ExploreStop : uint8_t {
  kNone,      // under way, or none yet
  kImages,    // the map holds max_images images
  kUnsafe,    // the next action was unsafe (the bumper)
  kSteps,     // max_steps actions
  kStopped,   // the operator's stop
  kFault,     // a fault or the e-stop ended it (the mode says which)
  kSteering,  // the steering did not reach a move's angle
};
const char* to_string(ExploreStop stop);
// What it means, for the operator: "the visual map holds explore.max_images images", ...
const char* explore_stop_message(ExploreStop stop);

// What the loop knows of the exploration (status). Plain values: it crosses the status.
struct ExploreStatus {
  bool active = false;
  planning::ExplorationPolicy policy = planning::ExplorationPolicy::kSeedSpreader;
  ExploreStop stop = ExploreStop::kNone;  // of the last one
  int images = 0;                         // in the visual map
  int steps = 0;                          // actions driven
  int max_images = 0, max_steps = 0;
  double stop_clearance_m = 0.0;  // kUnsafe: the bumper's clearance of the refused action
  uint64_t count = 0;             // explorations ended since start
};

class ExploreWorker {
 public:
  struct Job {
    uint64_t session = 0;
    bool reset = false;  // a new exploration: the fields below the line
    planning::ExplorationPolicy policy = planning::ExplorationPolicy::kSeedSpreader;
    uint64_t seed = 1;
    estimation::PoseEstimate start;
    // ---
    bool moved = false;  // an action was driven: the odometry's poses before and after
    planning::ExplorationAction action;
    Eigen::Vector3d odom_before = Eigen::Vector3d::Zero(), odom_after = Eigen::Vector3d::Zero();
    bool image = false;        // grey (the left image at standstill) at pan_rad
    bool first_image = false;  // inserted at the start pose (2003 V: the first map image)
    cv::Mat grey;
    double pan_rad = 0.0;
    bool have_points = false;  // the pair's object points (robot frame)
    std::vector<estimation::ObjectPoint> points;
    enum class Request : uint8_t { kNone, kPlan, kCheck } request = Request::kNone;
  };
  struct Answer {
    uint64_t session = 0;
    bool planned = false;     // an action was planned (kPlan) or checked (kCheck)
    bool needs_look = false;  // a forward translation: look ahead (head at 0) and kCheck
    planning::ExplorationAction action;
    planning::ExplorationMoves moves;
    bool moves_ok = true;  // false: the rotation needs more K-turn arcs than fit
    planning::SafetyCheck check;
    int images = 0;
    estimation::PoseEstimate pose;  // the filter's
    bool pose_valid = false;
    double pan_to_map_heading_rad = 0.0;
  };

  explicit ExploreWorker(const ExploreOptions& options);  // allocates the slot
  ~ExploreWorker();
  ExploreWorker(const ExploreWorker&) = delete;
  ExploreWorker& operator=(const ExploreWorker&) = delete;

  const ExploreOptions& options() const { return options_; }

  // --- The loop's side: non-blocking, allocation-free. ---
  // A new session (an exploration starts); answers of older sessions are dropped.
  uint64_t begin_session() { return ++session_; }
  // The slot to fill, or nullptr while the worker holds it.
  Job* job();
  // Hands the filled slot to the worker.
  void post();
  // The answer to the last job, once: true and *out filled (false: not yet, or stale).
  bool try_take(Answer& out);
  bool busy() const { return state_.load(std::memory_order_acquire) == kWorker; }

 private:
  enum : int { kLoop = 0, kWorker = 1, kAnswered = 2 };
  void run();
  void process();

  ExploreOptions options_;
  Job job_;
  Answer answer_;
  std::atomic<int> state_{kLoop};
  uint64_t session_ = 0;  // the loop's
  // The worker's exploration.
  std::unique_ptr<estimation::VisualMapFilter> filter_;
  std::unique_ptr<planning::ExplorationPlanner> planner_;
  std::unique_ptr<planning::SafetyBumper> bumper_;
  planning::ExplorationAction pending_;
  bool have_pending_ = false;
  std::atomic<uint64_t> work_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace scooter::app
