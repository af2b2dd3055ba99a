// Reference planes from the taught map (issue 9 item 1): the planar surfaces of Moon, Miura,
// Shirai (sec. 3.1, 4.2) with their two boundary edges m1, m2, fitted to the object map's
// verified points as line segments with endpoint covariances. Set-up work (allocates); the
// landmark extractor then reads the planes in the loop.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "estimation/object_map.hpp"

namespace scooter::estimation {

struct ReferencePlaneParams {
  // A map point belongs to a line when its distance to it is at most this (the band).
  double inlier_band_m = 0.05;
  // Inliers farther apart than this along the line start a new segment (doors, gaps).
  double max_gap_m = 0.25;
  int min_points = 12;        // a segment needs this many map points
  double min_width_m = 0.5;   // and this width m1..m2
  double pca_radius_m = 0.3;  // neighbourhood of a candidate line's local direction
  int max_candidates = 400;   // candidate lines tried per extracted line
  int max_planes = 64;        // capacity of the plane list
  // A boundary edge is blocked on a side when a map point that is not the plane's lies
  // within this of the edge, on that side of the plane by more than the band (a concave
  // corner: the other wall continues where the plane ends, so there is no depth step).
  double edge_clearance_m = 0.3;

  // Throws std::invalid_argument naming the field, its value and the expected range.
  void validate() const;
};

// One boundary edge: a vertical line of the world seen as the end of a plane.
struct BoundaryEdge {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();    // world, m
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // world, m^2 (Sigma_m of Eq. 5)
  // Blocked when seen from the +normal / -normal side of the plane (a corner, see above).
  bool blocked_positive = false;
  bool blocked_negative = false;
};

struct ReferencePlane {
  BoundaryEdge m1, m2;  // ends of the segment; m1 -> m2 is the direction
  Eigen::Vector2d normal = Eigen::Vector2d::Zero();  // unit, left of m1 -> m2
  int points = 0;                                    // map points fitted
  double rms_m = 0.0;                                // perpendicular RMS of the fit

  double width_m() const { return (m2.position - m1.position).norm(); }
  // Whether an edge can be a boundary edge for a camera at `viewer` (world): the plane is
  // seen from that side and the edge is not blocked there.
  bool edge_usable(const BoundaryEdge& edge, const Eigen::Vector2d& viewer) const;
};

// Fits the reference planes: deterministic sequential line extraction on the verified map
// points (documented in reference_planes.cpp). Allocates; call at set-up or after teach.
std::vector<ReferencePlane> fit_reference_planes(const ObjectMap& map,
                                                 const ReferencePlaneParams& params);

// The same on plain points (tests, tools). Points with a covariance that is not finite and
// positive definite are skipped.
std::vector<ReferencePlane> fit_reference_planes(std::span<const MapPoint> points,
                                                 const ReferencePlaneParams& params);

}  // namespace scooter::estimation
