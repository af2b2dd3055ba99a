// The motion rules of Moon, Miura, Shirai sec. 5 (issue 9 item 7): new landmarks are extracted
// when (1) none of those in use is left in view, (2) the attentive boundary edge is nearer than
// d_th or (3) the gaze angle exceeds phi_th; otherwise the landmarks in use are only
// re-observed. Which edge to attend to for a new set, and the stop-and-go state of the paper's
// robot, which stops to extract. Pure computation, allocation-free.
#pragma once

#include <cstdint>
#include <span>

#include "estimation/landmarks.hpp"
#include "estimation/motion_model.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"
#include "planning/gaze/edge_gaze.hpp"

namespace scooter::planning {

struct LandmarkRuleParams {
  static constexpr double kDeg = 3.14159265358979323846 / 180.0;
  double extract_edge_distance_m = 1.5;         // d_th
  double extract_gaze_angle_rad = 25.0 * kDeg;  // phi_th
  bool stop_and_go = false;                     // stop to extract (the paper's robot)
  double stop_min_travel_m = 1.0;               // travel between two stops at least
  double stop_timeout_s = 5.0;                  // a stop ends after this even without a pair
  double settle_rad = 3.0 * kDeg;               // head this near its target before extracting
  double standstill_m_s = 0.01;                 // measured speed below this: stopped

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

enum class ExtractionTrigger : uint8_t {
  kNone,         // re-observe the landmarks in use
  kNoLandmarks,  // case 1: none in use, or none of them left in view
  kEdgeNear,     // case 2: the attentive boundary edge nearer than d_th
  kGazeAngle,    // case 3: the gaze that keeps the edge in view beyond phi_th (or out of range)
};
const char* to_string(ExtractionTrigger trigger);

// The three cases, in the paper's order. `edge` is edge_gaze() for the attentive boundary edge
// of the landmarks in use (the gaze angle is its view_pan_rad: the pan the edge rule needs).
ExtractionTrigger extraction_trigger(int landmarks_in_view, const EdgeGaze& edge,
                                     const LandmarkRuleParams& params);

// The stored landmarks of reference plane `plane` (any plane when negative) that the camera
// sees from `state` (its pan included): in front, within stereo.max_range_m, inside both images
// at a disparity the matcher searches. No allocation.
int landmarks_in_view(const estimation::LandmarkMap& store, int plane,
                      const estimation::RobotState& state, const estimation::StereoParams& stereo);

struct EdgeChoice {
  AttentiveEdge edge;  // valid = false: no edge qualifies
  EdgeGaze gaze;       // its view, from the state
  double score = 0.0;  // estimation::reference_plane_score at the edge's view pan
};

// The boundary edge to attend to for a new set of landmarks: of all usable boundary edges (not
// a corner from the viewer's side) that the head can keep in view from `state` without
// triggering the rules at once (at least d_th away, view pan within phi_th, within
// stereo.max_range_m), the one whose plane fills most of the image with the head turned to it
// (estimation::reference_plane_score); ties: the smaller pan. No allocation.
EdgeChoice choose_attentive_edge(std::span<const estimation::ReferencePlane> planes,
                                 const estimation::RobotState& state,
                                 const estimation::StereoParams& stereo,
                                 const estimation::LandmarkParams& landmarks,
                                 const EdgeGazeParams& gaze, const LandmarkRuleParams& rules);

// Sec. 5's stop-and-go: a trigger stops the scooter (zero speed commanded through the ordinary
// follower path) until a pair taken at standstill with the head on its target has gone through
// the extraction, then it drives on. Stops are spaced by stop_min_travel_m of travel (a trigger
// sooner is left to extraction on the move) and end after stop_timeout_s regardless.
class StopAndGo {
 public:
  enum class State : uint8_t { kMoving, kStopping, kStopped };

  explicit StopAndGo(const LandmarkRuleParams& params);

  void reset();  // a new run: moving, counters cleared
  // A trigger at odometry travel travel_m: starts a stop unless the last one ended less than
  // stop_min_travel_m ago. Returns whether it did.
  bool request(double travel_m, int64_t now_ns);
  // Every cycle: the measured speed and whether the head is within settle_rad of its target.
  void update(double speed_m_s, bool head_settled, double travel_m, int64_t now_ns);
  // The extraction may run on a pair taken at pair_ns as the stop's own.
  bool extraction_due(int64_t pair_ns) const {
    return state_ == State::kStopped && pair_ns >= stopped_ns_;
  }
  // The stop's extraction ran: drive on.
  void extraction_ran(double travel_m);

  bool holding() const { return state_ != State::kMoving; }  // command zero speed
  State state() const { return state_; }
  uint64_t stops() const { return stops_; }
  uint64_t timeouts() const { return timeouts_; }

 private:
  void resume(double travel_m);

  LandmarkRuleParams params_;
  State state_ = State::kMoving;
  int64_t started_ns_ = 0;
  int64_t stopped_ns_ = 0;
  bool have_stopped_before_ = false;
  double last_stop_travel_m_ = 0.0;
  uint64_t stops_ = 0;
  uint64_t timeouts_ = 0;
};

}  // namespace scooter::planning
