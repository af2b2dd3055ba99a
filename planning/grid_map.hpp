// The planning grid (Kidono, Miura, Shirai 2002, section 3.1): cells touched by an object
// point's 3-sigma uncertainty ellipse are occupied; the obstacle regions are enlarged by
// w/2 + a (robot width w, motion error a). A Euclidean distance transform gives every cell
// its distance to the nearest occupied cell, so inflation is a threshold on it and the
// planner reads clearance in one look-up. Built off the loop; look-ups allocate nothing.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "estimation/object_map.hpp"

namespace scooter::planning {

struct GridParams {
  double resolution_m = 0.05;   // cell edge
  double margin_m = 1.0;        // free border around the map's points
  double sigma_scale = 3.0;     // the ellipse (x - m)^T C^-1 (x - m) <= sigma_scale^2
  double robot_width_m = 0.6;   // w
  double motion_error_m = 0.2;  // a
  std::size_t max_cells = 16'000'000;

  double inflation_m() const { return 0.5 * robot_width_m + motion_error_m; }
};

enum class GridError : uint8_t { kNone, kBadParams, kEmptyMap, kNotFinite, kTooLarge };
const char* grid_error_name(GridError error);

class GridMap {
 public:
  // An all-free grid of nx x ny cells whose lower-left corner is `origin`; mark cells with
  // mark_* and call finish() before querying distances.
  GridMap(const Eigen::Vector2d& origin, int nx, int ny, const GridParams& params);

  // The grid over the map's points plus the margin, every point's ellipse marked and the
  // distance transform computed. On failure the error names what is wrong.
  struct Build;
  // `include`: places the grid must also cover (with the margin), e.g. the corners of the
  // robot's footprint along the taught path, where the map may have seen nothing.
  static Build from_map(const estimation::ObjectMap& map, const GridParams& params,
                        std::span<const Eigen::Vector2d> include = {});

  // Marks every cell touched by the ellipse (x - mean)^T cov^-1 (x - mean) <= k^2,
  // k = params.sigma_scale: exact, by the minimum of the quadratic over each cell square.
  // False (nothing marked) for a covariance that is not positive definite or not finite.
  bool mark_ellipse(const Eigen::Vector2d& mean, const Eigen::Matrix2d& cov);
  void mark_cell(int ix, int iy);
  // Frees a cell marked before (space known to be free, e.g. where the robot's body was).
  void clear_cell(int ix, int iy);
  // Distance transform (Felzenszwalb and Huttenlocher 2012, exact squared Euclidean, two
  // passes of 1-D lower envelopes). Cells outside the grid count as occupied.
  void finish();

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  std::size_t cells() const { return static_cast<std::size_t>(nx_) * ny_; }
  double resolution() const { return res_; }
  const Eigen::Vector2d& origin() const { return origin_; }
  Eigen::Vector2d extent_max() const { return origin_ + Eigen::Vector2d(nx_, ny_) * res_; }
  const GridParams& params() const { return params_; }
  double inflation() const { return inflation_; }

  bool contains(const Eigen::Vector2d& p) const {
    return p.x() >= origin_.x() && p.y() >= origin_.y() && p.x() < origin_.x() + nx_ * res_ &&
           p.y() < origin_.y() + ny_ * res_;
  }
  // Cell of a point (may be outside the grid).
  int cell_x(double x) const { return static_cast<int>(std::floor((x - origin_.x()) / res_)); }
  int cell_y(double y) const { return static_cast<int>(std::floor((y - origin_.y()) / res_)); }
  Eigen::Vector2d cell_center(int ix, int iy) const {
    return origin_ + Eigen::Vector2d(ix + 0.5, iy + 0.5) * res_;
  }
  bool in_grid(int ix, int iy) const { return ix >= 0 && iy >= 0 && ix < nx_ && iy < ny_; }

  bool occupied(int ix, int iy) const { return !in_grid(ix, iy) || occupied_[index(ix, iy)] != 0; }
  // Distance from the cell's centre to the nearest occupied cell's centre (m); 0 outside.
  double clearance(int ix, int iy) const {
    return in_grid(ix, iy) ? static_cast<double>(distance_[index(ix, iy)]) : 0.0;
  }
  double clearance(const Eigen::Vector2d& p) const {
    return clearance(cell_x(p.x()), cell_y(p.y()));
  }
  // In an enlarged obstacle region (clearance <= w/2 + a) or outside the grid.
  bool blocked(int ix, int iy) const { return clearance(ix, iy) <= inflation_; }
  bool blocked(const Eigen::Vector2d& p) const { return clearance(p) <= inflation_; }

  std::size_t occupied_count() const;

 private:
  std::size_t index(int ix, int iy) const { return static_cast<std::size_t>(iy) * nx_ + ix; }

  GridParams params_;
  Eigen::Vector2d origin_;
  int nx_;
  int ny_;
  double res_;
  double inflation_;
  std::vector<uint8_t> occupied_;
  std::vector<float> distance_;  // m
};

struct GridMap::Build {
  std::optional<GridMap> grid;
  GridError error = GridError::kNone;
  std::string message;  // what is wrong and what was expected, empty on success
};

}  // namespace scooter::planning
