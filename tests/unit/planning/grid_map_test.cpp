// The planning grid: ellipse occupancy, the distance transform and the inflation geometry.
#include "planning/grid_map.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "test_worlds.hpp"

namespace scooter::planning {
namespace {

TEST(GridMap, MarksExactlyTheCellsTheThreeSigmaEllipseTouches) {
  GridParams params;
  params.resolution_m = 0.05;
  GridMap grid({0, 0}, 100, 100, params);
  // Elongated along x: sigma 0.1 m in x, 0.02 m in y; 3-sigma half axes 0.3 and 0.06 m.
  Eigen::Matrix2d cov = Eigen::Vector2d(0.01, 0.0004).asDiagonal();
  const Eigen::Vector2d mean(2.513, 2.487);  // off the cell lattice: no exact tangency
  ASSERT_TRUE(grid.mark_ellipse(mean, cov));
  int marked = 0;
  for (int iy = 0; iy < 100; ++iy) {
    for (int ix = 0; ix < 100; ++ix) {
      // Brute force: the cell square sampled densely against the ellipse.
      bool touches = false;
      for (int a = 0; a <= 20 && !touches; ++a) {
        for (int b = 0; b <= 20 && !touches; ++b) {
          const Eigen::Vector2d p = Eigen::Vector2d(ix + a / 20.0, iy + b / 20.0) * 0.05;
          const Eigen::Vector2d d = p - mean;
          touches = d.dot(cov.inverse() * d) <= 9.0 + 1e-9;
        }
      }
      EXPECT_EQ(grid.occupied(ix, iy), touches) << ix << "," << iy;
      marked += grid.occupied(ix, iy);
    }
  }
  // 0.6 m x 0.12 m of ellipse: about 12 x 3 cells, more where the boundary cuts cells.
  EXPECT_GE(marked, 20);
  EXPECT_LE(marked, 60);
  EXPECT_FALSE(grid.mark_ellipse({1, 1}, Eigen::Matrix2d::Zero()));
  EXPECT_FALSE(grid.mark_ellipse({std::nan(""), 1}, cov));
}

TEST(GridMap, DistanceTransformIsEuclideanAndInflationIsHalfWidthPlusMotionError) {
  GridParams params;
  params.resolution_m = 0.05;
  params.robot_width_m = 0.6;
  params.motion_error_m = 0.2;
  GridMap grid({0, 0}, 200, 200, params);
  grid.mark_cell(100, 100);
  grid.mark_cell(40, 150);
  grid.finish();
  EXPECT_DOUBLE_EQ(grid.inflation(), 0.5);
  for (int iy = 0; iy < 200; iy += 7) {
    for (int ix = 0; ix < 200; ix += 5) {
      const double d1 = std::hypot(ix - 100, iy - 100), d2 = std::hypot(ix - 40, iy - 150);
      const double border = std::min({ix + 1, 200 - ix, iy + 1, 200 - iy});
      const double expect = std::min({d1, d2, border}) * 0.05;
      EXPECT_NEAR(grid.clearance(ix, iy), expect, 1e-5) << ix << "," << iy;
    }
  }
  // The enlarged region of a lone cell is the disc of radius w/2 + a about its centre.
  const Eigen::Vector2d c = grid.cell_center(100, 100);
  EXPECT_TRUE(grid.blocked(c + Eigen::Vector2d(0.49, 0.0)));
  EXPECT_FALSE(grid.blocked(c + Eigen::Vector2d(0.56, 0.0)));
  EXPECT_TRUE(grid.blocked(c + Eigen::Vector2d(0.34, 0.34)));   // 0.48 m diagonally
  EXPECT_FALSE(grid.blocked(c + Eigen::Vector2d(0.38, 0.38)));  // 0.54 m
  // Outside the grid counts as occupied.
  EXPECT_TRUE(grid.blocked(Eigen::Vector2d(-1.0, 5.0)));
  EXPECT_EQ(grid.clearance(-1, 5), 0.0);
}

TEST(GridMap, FromMapCoversThePointsWithTheMargin) {
  estimation::ObjectMap map(test::map_params());
  test::add_wall(map, {0, 0}, {4, 0});
  test::add_wall(map, {0, 3}, {4, 3});
  GridParams params;
  params.margin_m = 1.0;
  const GridMap grid = test::build_grid(map, params);
  EXPECT_LE(grid.origin().x(), -1.0);
  EXPECT_LE(grid.origin().y(), -1.0);
  EXPECT_GE(grid.extent_max().x(), 5.0);
  EXPECT_GE(grid.extent_max().y(), 4.0);
  EXPECT_TRUE(grid.occupied(grid.cell_x(2.0), grid.cell_y(0.0)));
  // Mid-corridor: 1.5 m from both walls; 0.45 m from a wall is inside the inflation.
  EXPECT_NEAR(grid.clearance(Eigen::Vector2d(2.0, 1.5)), 1.5, 0.06);
  EXPECT_TRUE(grid.blocked(Eigen::Vector2d(2.0, 0.45)));
  EXPECT_FALSE(grid.blocked(Eigen::Vector2d(2.0, 0.6)));
}

TEST(GridMap, RefusesAnEmptyMapBadParamsAndTooManyCellsWithAMessage) {
  estimation::ObjectMap empty(test::map_params());
  GridMap::Build b = GridMap::from_map(empty, {});
  EXPECT_FALSE(b.grid);
  EXPECT_EQ(b.error, GridError::kEmptyMap);
  EXPECT_NE(b.message.find("no object points"), std::string::npos) << b.message;

  estimation::ObjectMap map(test::map_params());
  test::add_wall(map, {0, 0}, {1, 0});
  GridParams bad;
  bad.resolution_m = 0.0;
  b = GridMap::from_map(map, bad);
  EXPECT_EQ(b.error, GridError::kBadParams);
  EXPECT_NE(b.message.find("resolution_m"), std::string::npos) << b.message;

  GridParams small;
  small.max_cells = 100;
  b = GridMap::from_map(map, small);
  EXPECT_EQ(b.error, GridError::kTooLarge);
  EXPECT_NE(b.message.find("at most 100 cells"), std::string::npos) << b.message;
  EXPECT_STREQ(grid_error_name(b.error), "too_large");
}

}  // namespace
}  // namespace scooter::planning
