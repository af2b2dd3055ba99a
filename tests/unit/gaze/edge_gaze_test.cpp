// Gaze on the attentive boundary edge (Moon, Miura, Shirai sec. 5): the edge as a world point
// with covariance, and the pan that keeps it inside both images with the margin, checked by
// projecting the edge with the landmarks' own camera model (estimation::project_point).
#include "planning/gaze/edge_gaze.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "estimation/landmarks.hpp"
#include "tests/unit/gaze/gaze_scene.hpp"

namespace scooter::planning {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

estimation::StereoParams stereo() {
  return testing::landmark_head();
}

estimation::PoseEstimate pose(double x, double y, double theta, double sigma_xy = 0.01,
                              double sigma_theta = 0.5 * kDeg) {
  estimation::PoseEstimate p;
  p.mean = Eigen::Vector3d(x, y, theta);
  p.covariance =
      Eigen::Vector3d(sigma_xy * sigma_xy, sigma_xy * sigma_xy, sigma_theta * sigma_theta)
          .asDiagonal();
  return p;
}

// Left- and right-image columns (absolute) of a world point seen from `p` at pan `pan`.
Eigen::Vector2d columns(const estimation::PoseEstimate& p, double pan, const Eigen::Vector2d& m) {
  const estimation::StereoParams s = stereo();
  const estimation::MotionState x(p.mean(0), p.mean(1), p.mean(2), pan);
  return estimation::project_point(x, m, s.camera, s.head_offset_m) +
         Eigen::Vector2d::Constant(s.camera.cx_px);
}

EdgeGazeRequest request_for(const estimation::PoseEstimate& p, const Eigen::Vector2d& edge,
                            const Eigen::Vector2d& aim) {
  EdgeGazeRequest r;
  r.pose = p;
  r.edge = edge;
  r.edge_covariance = 1e-4 * Eigen::Matrix2d::Identity();
  r.aim = aim;
  r.current_pan_rad = 0.0;
  r.time_s = 10.0;  // time enough to get anywhere
  return r;
}

TEST(AttentiveEdge, IsTheChosenBoundaryEdgeOfThePlaneWithItsCovariance) {
  std::vector<estimation::ReferencePlane> planes(2);
  planes[1].m1.position = {4.0, 1.0};
  planes[1].m1.covariance = 2e-4 * Eigen::Matrix2d::Identity();
  planes[1].m2.position = {4.0, -1.0};
  planes[1].m2.covariance = 3e-4 * Eigen::Matrix2d::Identity();
  const AttentiveEdge e = attentive_edge(planes, 1, 1);
  ASSERT_TRUE(e.valid);
  EXPECT_EQ(e.plane, 1);
  EXPECT_EQ(e.edge, 1);
  EXPECT_EQ(e.position, Eigen::Vector2d(4.0, -1.0));
  EXPECT_EQ(e.covariance, planes[1].m2.covariance);
  EXPECT_EQ(e.other, Eigen::Vector2d(4.0, 1.0));
  EXPECT_EQ(attentive_edge(planes, 1, 0).position, Eigen::Vector2d(4.0, 1.0));
  EXPECT_FALSE(attentive_edge(planes, 2, 0).valid);
  EXPECT_FALSE(attentive_edge(planes, -1, 0).valid);
  EXPECT_FALSE(attentive_edge(planes, 0, 2).valid);
  planes[0].m1.position = {NAN, 0.0};
  EXPECT_FALSE(attentive_edge(planes, 0, 0).valid);
}

TEST(EdgeGaze, ThePanKeepsTheEdgeInsideBothImagesWithTheMargin) {
  const EdgeGazeParams params;  // 20 px, 2 sigma
  // A wall ahead on the left from (4, 1) to (4, 6); its near edge at (4, 1), aim at the far one.
  const estimation::PoseEstimate p = pose(0.0, 0.0, 0.0);
  const Eigen::Vector2d edge(4.0, 1.0), aim(4.0, 6.0);
  const EdgeGaze g = edge_gaze(request_for(p, edge, aim), stereo(), params);
  ASSERT_TRUE(g.in_view);
  EXPECT_TRUE(g.reachable);
  EXPECT_NEAR(g.bearing_rad, std::atan2(1.0, 3.7), 1e-9);  // from the stereo centre at x 0.3
  EXPECT_NEAR(g.distance_m, std::hypot(3.7, 1.0), 1e-9);
  // The aim is more to the left than the window allows: the head turns left until the edge
  // sits at the right-hand margin, so the plane fills the image.
  const double aim_pan = std::atan2(6.0, 3.7);
  EXPECT_LT(g.view_pan_rad, aim_pan);
  EXPECT_GT(g.view_pan_rad, g.bearing_rad);
  EXPECT_DOUBLE_EQ(g.view_pan_rad, g.window_hi_rad);
  EXPECT_DOUBLE_EQ(g.pan_rad, g.view_pan_rad);
  const Eigen::Vector2d u = columns(p, g.pan_rad, edge);
  for (int i = 0; i < 2; ++i) {
    EXPECT_GE(u(i), params.margin_px) << i;
    EXPECT_LE(u(i), 639.0 - params.margin_px) << i;
  }
  // Within 2 sigma + a few pixels of the margin: not far inside.
  EXPECT_GT(std::max(u(0), u(1)), 639.0 - params.margin_px - 30.0);
  // A pan a little farther left puts it outside the margin.
  const Eigen::Vector2d beyond = columns(p, g.window_hi_rad + 3.0 * kDeg, edge);
  EXPECT_GT(std::max(beyond(0), beyond(1)), 639.0 - params.margin_px);
}

TEST(EdgeGaze, AnAimInsideTheWindowIsLookedAtDirectly) {
  // The aim just beside the edge: no need to clamp.
  const estimation::PoseEstimate p = pose(1.0, 2.0, 90.0 * kDeg);
  const Eigen::Vector2d edge(1.5, 6.0), aim(1.2, 6.0);
  const EdgeGaze g = edge_gaze(request_for(p, edge, aim), stereo(), EdgeGazeParams{});
  ASSERT_TRUE(g.in_view);
  const Eigen::Vector2d centre = p.mean.head<2>() + Eigen::Vector2d(0.0, 0.3);
  const Eigen::Vector2d a = aim - centre;
  EXPECT_NEAR(g.view_pan_rad, std::atan2(a.y(), a.x()) - 90.0 * kDeg, 1e-9);
  EXPECT_GT(g.view_pan_rad, g.window_lo_rad);
  EXPECT_LT(g.view_pan_rad, g.window_hi_rad);
}

TEST(EdgeGaze, MoreUncertaintyNarrowsTheWindow) {
  const Eigen::Vector2d edge(4.0, 1.0), aim(4.0, 2.5);
  const EdgeGaze sure = edge_gaze(request_for(pose(0, 0, 0), edge, aim), stereo(), {});
  const EdgeGaze unsure =
      edge_gaze(request_for(pose(0, 0, 0, 0.2, 5.0 * kDeg), edge, aim), stereo(), {});
  ASSERT_TRUE(sure.in_view);
  ASSERT_TRUE(unsure.in_view);
  EXPECT_GT(unsure.sigma_rad, 4.0 * kDeg);  // 5 deg of heading, and the position
  EXPECT_LT(sure.sigma_rad, 1.0 * kDeg);
  EXPECT_LT(unsure.window_hi_rad - unsure.window_lo_rad,
            sure.window_hi_rad - sure.window_lo_rad - 2.0 * 2.0 * 3.0 * kDeg);
}

TEST(EdgeGaze, AnEdgeBeyondTheHeadsRangeIsNotInView) {
  EdgeGazeParams params;
  params.pan_min_rad = -60.0 * kDeg;
  params.pan_max_rad = 60.0 * kDeg;
  // Behind the robot on the left: at 150 deg.
  const EdgeGaze g =
      edge_gaze(request_for(pose(0, 0, 0), {-3.0, 2.0}, {-3.0, 3.0}), stereo(), params);
  EXPECT_FALSE(g.in_view);
  EXPECT_FALSE(g.reachable);
  EXPECT_GT(g.window_lo_rad, g.window_hi_rad);
  EXPECT_GT(g.bearing_rad, 140.0 * kDeg);
}

TEST(EdgeGaze, TheHeadsRateLimitsTheStep) {
  EdgeGazeParams params;
  params.max_rate_rad_s = 30.0 * kDeg;
  EdgeGazeRequest r = request_for(pose(0, 0, 0), {2.0, 3.0}, {0.0, 3.0});  // far left
  r.current_pan_rad = -20.0 * kDeg;
  r.time_s = 0.5;
  const EdgeGaze g = edge_gaze(r, stereo(), params);
  ASSERT_TRUE(g.in_view);
  EXPECT_FALSE(g.reachable);
  EXPECT_NEAR(g.pan_rad, -5.0 * kDeg, 1e-12);  // 15 deg in half a second
  EXPECT_GT(g.view_pan_rad, 30.0 * kDeg);
}

TEST(EdgeGaze, ANonFiniteRequestKeepsTheHeadWhereItIs) {
  EdgeGazeRequest r = request_for(pose(0, 0, 0), {4.0, 1.0}, {4.0, 2.0});
  r.current_pan_rad = 0.2;
  r.pose.mean(2) = NAN;
  const EdgeGaze g = edge_gaze(r, stereo(), EdgeGazeParams{});
  EXPECT_FALSE(g.in_view);
  EXPECT_DOUBLE_EQ(g.pan_rad, 0.2);
  r = request_for(pose(0, 0, 0), {4.0, 1.0}, {4.0, 2.0});
  r.edge_covariance(0, 1) = INFINITY;
  EXPECT_FALSE(edge_gaze(r, stereo(), EdgeGazeParams{}).in_view);
}

TEST(EdgeGazeParams, NameTheBadField) {
  EdgeGazeParams p;
  p.margin_px = -1.0;
  try {
    p.validate();
    ADD_FAILURE() << "accepted a negative margin";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "edge gaze parameter margin_px = -1: expected 0..1000 px");
  }
  p = EdgeGazeParams{};
  p.pan_max_rad = p.pan_min_rad;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = EdgeGazeParams{};
  p.max_rate_rad_s = 0.0;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  EXPECT_NO_THROW(EdgeGazeParams{}.validate());
}

}  // namespace
}  // namespace scooter::planning
