// How the scooter executes an exploration primitive (Sim and Dudek 2003 V, "Act"): a
// translation is one straight move, forward or in reverse; a rotation is a K-turn of
// full-lock arcs, forward then reverse with the opposite lock, each turning the body the same
// way, so the rear axle (the pivot of planning/exploration.hpp) stays about in place. The
// follower (planning/follower.hpp) drives forward paths only; these moves need reverse, so
// MoveDriver drives them from the odometry's travel and steering. Allocation-free.
#pragma once

#include <array>
#include <cstdint>

#include "estimation/pose.hpp"
#include "planning/exploration.hpp"
#include "planning/path.hpp"

namespace scooter::planning {

// One move: signed front-wheel travel (+ = forward) at a fixed steering angle (+ = left).
struct ExplorationMove {
  double travel_m = 0.0;
  double steer_rad = 0.0;
};

struct ExplorationMoves {
  static constexpr int kCapacity = 64;
  std::array<ExplorationMove, kCapacity> moves{};
  int count = 0;
};

// The moves of an action: a translation is one straight move; a rotation is a K-turn of
// full-lock (max_steer_rad) arcs of at most kturn_arc_m of travel each, forward first, the
// last one shortened to the rotation left. False when a rotation needs more than kCapacity
// arcs (or an argument is not positive); out is then empty.
bool action_moves(const ExplorationAction& action, double wheelbase_m, double max_steer_rad,
                  double kturn_arc_m, ExplorationMoves& out);

// The odometry covariance of one action added to the predicted pose (2003 VI-A: a standard
// deviation of translation_noise times the translation, of rotation_noise times the rotation;
// a rotation moves the front wheel about the pivot).
estimation::PoseEstimate add_action_noise(const estimation::PoseEstimate& predicted,
                                          const ExplorationAction& action, double translation_noise,
                                          double rotation_noise, double wheelbase_m);

struct MoveDriverParams {
  double speed_m_s = 0.3;  // cruise speed of a move
  double accel_m_s2 = 0.3;
  double min_speed_m_s = 0.05;                // creep speed short of the move's end
  double steer_tolerance_rad = 0.035;         // steering reached before the wheel turns
  double travel_tolerance_m = 0.005;          // a move ends this short of its travel
  double standstill_m_s = 0.01;               // below this speed the scooter stands
  double line_gain = 1.0;                     // Stanley gain on a forward straight move, 1/s
  double softening_m_s = 0.3;                 // Stanley's eps
  double max_steer_rad = 0.6981317007977318;  // 40 deg
  double steer_timeout_s = 3.0;               // steering not reached by then: the move fails
};

struct MoveDriverInput {
  double travel_m = 0.0;  // front-wheel travel since the last step (signed, odometry)
  double speed_m_s = 0.0;
  double steer_rad = 0.0;  // measured
  Pose2 pose;              // the estimate (the straight forward moves hold their line)
  double dt_s = 0.05;
};

struct MoveDriverOutput {
  double speed_m_s = 0.0;
  double steer_rad = 0.0;
  bool brake = true;
  bool done = false;    // all moves driven and the scooter stands
  bool failed = false;  // the steering did not reach a move's angle in time
  int move = 0;         // the move under way
};

class MoveDriver {
 public:
  MoveDriver() = default;
  explicit MoveDriver(const MoveDriverParams& params) : params_(params) {}

  // Starts the moves from the pose (the straight moves' line starts there).
  void start(const ExplorationMoves& moves, const Pose2& pose);
  void clear() { active_ = false; }
  bool active() const { return active_; }
  MoveDriverOutput step(const MoveDriverInput& in);
  const MoveDriverParams& params() const { return params_; }

 private:
  enum class Phase : uint8_t { kSteer, kDrive, kStop };
  MoveDriverParams params_;
  ExplorationMoves moves_;
  int index_ = 0;
  Phase phase_ = Phase::kSteer;
  double progress_m_ = 0.0;
  double speed_m_s_ = 0.0;  // commanded last step
  double steer_wait_s_ = 0.0;
  Pose2 line_start_;
  bool active_ = false;
};

}  // namespace scooter::planning
