// Gaze selection, the `gaze` stage (Kidono, Miura, Shirai 2002, sec. 3.2.2): the pan angle
// psi for the next viewpoint that minimizes the predicted uncertainty |U(psi)| of the robot
// position, with the paper's nearest-point rule when entering an arc, and the baselines
// `forward` and `sweep` behind the same call. Anytime and allocation-free per call.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "estimation/object_map.hpp"
#include "estimation/pose.hpp"
#include "estimation/range_profile_localizer.hpp"
#include "estimation/stereo_params.hpp"
#include "planning/gaze/gaze_params.hpp"
#include "planning/gaze/observable_areas.hpp"
#include "planning/gaze/view_model.hpp"

namespace scooter::planning {

using estimation::SearchDeadline;

// A circular segment of the path: center + radius_m (cos a, sin a) for a from start_rad to
// start_rad + sweep_rad (signed, + = counter-clockwise), world frame.
struct ArcInfo {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius_m = 0.0;
  double start_rad = 0.0;
  double sweep_rad = 0.0;
};

struct GazeRequest {
  // The predicted front-wheel pose when the robot gets to the viewpoint, with covariance.
  estimation::PoseEstimate viewpoint;
  double current_pan_rad = 0.0;           // where the head is now
  double time_to_viewpoint_s = 0.0;       // the head may move at most max_rate times this
  double time_s = 0.0;                    // time of the viewpoint (the sweep's phase)
  const ArcInfo* entering_arc = nullptr;  // set when the viewpoint enters this arc
  // Only pans in [pan_min_rad, pan_max_rad] (e.g. those that keep the attentive boundary edge
  // in view, edge_gaze.hpp), where that meets the reachable pans; ignored where it does not.
  double pan_min_rad = -std::numeric_limits<double>::infinity();
  double pan_max_rad = std::numeric_limits<double>::infinity();
};

enum class GazeRule : uint8_t {
  kMinUncertainty,  // Eq. (16) over the reachable pans
  kNearestPoint,    // entering an arc, its nearest point is observable: look at it
  kForward,         // baseline psi = 0
  kSweep,           // baseline sweep
  kRejected,        // the request was not finite: the head stays (within its limits)
  kBoundaryEdge,    // policy landmarks: the attentive boundary edge kept in view (edge_gaze.hpp)
};
const char* to_string(GazeRule rule);

struct GazeChoice {
  double pan_rad = 0.0;
  double log_det_u = std::numeric_limits<double>::infinity();  // log|U(pan)|, +inf = nothing seen
  int points_in_view = 0;        // map points expected seen at pan_rad (x decimation)
  int candidates_evaluated = 0;  // pans at which U was evaluated
  bool cut_by_deadline = false;
  GazeRule rule = GazeRule::kMinUncertainty;
  estimation::PointId nearest_point{};  // the arc's nearest point (rule kNearestPoint)
  bool bad_arc = false;                 // entering_arc was not a finite arc: rule not applied
  double reachable_min_rad = 0.0;       // pans the head can reach before the viewpoint
  double reachable_max_rad = 0.0;
  int points_considered = 0;  // in range and observable from the viewpoint (x decimation)
  int decimation = 1;         // 1, or the subsampling stride when max_points was exceeded
};

struct GazeEvaluation {
  double log_det_u = std::numeric_limits<double>::infinity();
  int points_in_view = 0;  // (x decimation)
};

class GazeSelector {
 public:
  // Keeps references to map and areas (they must outlive the selector and stay unchanged
  // during the repeat run). Preallocates everything. Throws std::invalid_argument naming a
  // bad parameter.
  GazeSelector(const estimation::ObjectMap& map, const ObservableAreas& areas,
               const estimation::StereoParams& stereo, const GazeParams& params);

  // The pan for the viewpoint by the configured policy. Allocation-free; stops when the
  // deadline expires, keeping the best pan so far.
  GazeChoice select(const GazeRequest& request, const SearchDeadline& deadline = {});

  // log|U(psi)| at a viewpoint for any psi (within the head's range or not), whatever the
  // policy: the comparison of planned against forward per viewpoint (the paper's Table 1).
  // Allocation-free.
  GazeEvaluation evaluate(const estimation::PoseEstimate& viewpoint, double pan_rad);

  // The pans the head can reach from current_pan_rad within time_s at its rate limit,
  // inside its limits: [first, second].
  std::pair<double, double> reachable(double current_pan_rad, double time_s) const;

  const GazeParams& params() const { return params_; }
  const ViewModel& view() const { return view_; }

 private:
  // A map point in range and observable, relative to the viewpoint's stereo centre.
  struct Candidate {
    double rx, ry;         // point - camera, world, m
    double mxx, mxy, myy;  // Lambda_m, world, m^2
  };
  static constexpr int kBins = 720;  // body-frame bearing bins of 0.5 deg over (-pi, pi]

  bool prepare(const estimation::PoseEstimate& viewpoint, const SearchDeadline* deadline);
  bool evaluate_prepared(double pan_rad, const SearchDeadline* deadline, GazeEvaluation& out) const;
  bool nearest_point_pan(const ArcInfo& arc, double lo, double hi, GazeChoice& choice) const;
  int bin_of(double bearing_rad) const;

  const estimation::ObjectMap& map_;
  const ObservableAreas& areas_;
  ViewModel view_;
  GazeParams params_;

  // Per viewpoint (prepare): the candidates grouped by bearing bin (a counting sort, so
  // gathering is linear in the points in range).
  std::vector<Candidate> staging_;     // capacity max_points, in gathering order
  std::vector<uint16_t> staging_bin_;  // bin of each staged candidate
  std::vector<Candidate> candidates_;  // the same, grouped by bin
  std::vector<uint32_t> bin_start_;    // kBins + 1 offsets into candidates_
  std::size_t candidate_count_ = 0;
  int stride_ = 1;  // decimation
  Eigen::Vector2d camera_ = Eigen::Vector2d::Zero();
  double theta_ = 0.0;
  double margin_px_ = 0.0;
  Eigen::Matrix2d prior_information_ = Eigen::Matrix2d::Zero();  // world
  std::vector<double> evaluated_;  // pans tried in this select(), capacity max_candidates
};

}  // namespace scooter::planning
