// Gaze on the attentive boundary edge (Moon, Miura, Shirai, sec. 5; issue 9 item 7): the edge
// of the landmarks' reference plane that the landmarks are placed through (Eq. 14), as a world
// point with covariance, and the pan that keeps it inside both images with a margin, within the
// head's range and rate. A gaze decision from the pose estimate and the head's limits, so it
// lives with the other gaze rules in planning/; pure computation, allocation-free.
#pragma once

#include <Eigen/Core>
#include <span>

#include "estimation/pose.hpp"
#include "estimation/reference_planes.hpp"
#include "estimation/stereo_params.hpp"

namespace scooter::planning {

// One boundary edge of one reference plane, in the world.
struct AttentiveEdge {
  bool valid = false;
  int plane = -1;                                        // index into the reference planes
  int edge = -1;                                         // 0 = m1, 1 = m2
  Eigen::Vector2d position = Eigen::Vector2d::Zero();    // world, m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // world, m^2 (the map's Sigma_m)
  Eigen::Vector2d other = Eigen::Vector2d::Zero();       // the plane's other edge, world
};

// Edge `edge` (0: m1, 1: m2) of planes[plane]; invalid (valid = false) for an index out of
// range or a non-finite edge.
AttentiveEdge attentive_edge(std::span<const estimation::ReferencePlane> planes, int plane,
                             int edge);

struct EdgeGazeParams {
  static constexpr double kDeg = 3.14159265358979323846 / 180.0;
  // The head (head.*): pan limits relative to the body, + = left, and its rate limit.
  double pan_min_rad = -90.0 * kDeg;
  double pan_max_rad = 90.0 * kDeg;
  double max_rate_rad_s = 90.0 * kDeg;
  // The edge is kept this many pixels inside each image border, plus margin_sigma standard
  // deviations of its bearing (the pose's and the map's uncertainty).
  double margin_px = 20.0;
  double margin_sigma = 2.0;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

struct EdgeGazeRequest {
  estimation::PoseEstimate pose;  // the front wheel's pose estimate, with covariance
  Eigen::Vector2d edge = Eigen::Vector2d::Zero();
  Eigen::Matrix2d edge_covariance = Eigen::Matrix2d::Zero();
  // Where the head would rather look (e.g. the landmarks in use or the plane's middle): the
  // pan is the one nearest to pointing at it that still keeps the edge in view.
  Eigen::Vector2d aim = Eigen::Vector2d::Zero();
  double current_pan_rad = 0.0;
  double time_s = 0.0;  // the head may move at most max_rate_rad_s times this
};

struct EdgeGaze {
  // A pan within the head's range keeps the edge inside both images with the margin.
  bool in_view = false;
  // The head reaches such a pan within time_s (else pan_rad is the step towards it).
  bool reachable = false;
  double pan_rad = 0.0;        // the pan to command
  double view_pan_rad = 0.0;   // the pan that keeps the edge in view (reachable or not)
  double bearing_rad = 0.0;    // body-frame bearing of the edge from the stereo centre
  double distance_m = 0.0;     // from the stereo centre
  double sigma_rad = 0.0;      // standard deviation of bearing_rad
  double window_lo_rad = 0.0;  // the pans that keep the edge in view (may be empty: lo > hi)
  double window_hi_rad = 0.0;
};

// The pan that keeps the edge in view (see EdgeGaze). Never throws; does not allocate. A
// request that is not finite gives in_view = false and the current pan.
EdgeGaze edge_gaze(const EdgeGazeRequest& request, const estimation::StereoParams& stereo,
                   const EdgeGazeParams& params);

}  // namespace scooter::planning
