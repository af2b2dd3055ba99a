// Small planning grids for the tests: free rooms with boxes and walls drawn as object points.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "estimation/object_map.hpp"
#include "planning/grid_map.hpp"

namespace scooter::planning::test {

// Object points every `step` metres along a-b with an isotropic sigma.
inline void add_wall(estimation::ObjectMap& map, Eigen::Vector2d a, Eigen::Vector2d b,
                     double sigma = 0.01, double step = 0.05) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  for (int i = 0; i <= n; ++i) {
    estimation::MapPoint p;
    p.position = a + (b - a) * (static_cast<double>(i) / n);
    p.covariance = Eigen::Matrix2d::Identity() * sigma * sigma;
    map.insert(p);
  }
}

inline void add_box(estimation::ObjectMap& map, Eigen::Vector2d lo, Eigen::Vector2d hi) {
  add_wall(map, lo, {hi.x(), lo.y()});
  add_wall(map, {hi.x(), lo.y()}, hi);
  add_wall(map, hi, {lo.x(), hi.y()});
  add_wall(map, {lo.x(), hi.y()}, lo);
}

inline estimation::MapParams map_params() {
  estimation::MapParams p;
  p.capacity = 20000;
  return p;
}

inline GridMap build_grid(const estimation::ObjectMap& map, const GridParams& params = {}) {
  GridMap::Build b = GridMap::from_map(map, params);
  if (!b.grid) throw std::runtime_error(b.message);
  return std::move(*b.grid);
}

}  // namespace scooter::planning::test
