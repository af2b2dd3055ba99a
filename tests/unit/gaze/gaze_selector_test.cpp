// Gaze selection (Kidono, Miura, Shirai 2002, sec. 3.2.2, Eq. 14-16): U(psi) against the
// formula, the choice on synthetic maps, the head's reach, the deadline, the baselines.
#include "planning/gaze/gaze_selector.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <string>

#include "estimation/object_points.hpp"
#include "tests/unit/gaze/gaze_scene.hpp"

namespace scooter::planning {
namespace {

using testing::kDeg;
using testing::map_point;
using testing::pose;
using testing::WallScene;
namespace est = scooter::estimation;

// A map of hand-placed points, every one seen in teach from the origin's neighbourhood.
struct HandMap {
  est::ObjectMap map{est::MapParams{}};
  est::ViewpointHistory history{est::ViewpointParams{}};
  ViewModel view{testing::stereo_params()};
  std::vector<est::PointId> ids;

  est::PointId add(const est::MapPoint& p) {
    ids.push_back(*map.insert(p));
    return ids.back();
  }
  ObservableAreas areas(bool seen = true) {
    // Seen from a ring of teach viewpoints about the origin: observable from near it.
    for (int k = 0; k < 36; ++k) {
      const double a = k * 10.0 * kDeg;
      history.add(0, pose(0.3 * std::cos(a), 0.3 * std::sin(a), 0.0), 0.0,
                  seen ? std::span<const est::PointId>(ids) : std::span<const est::PointId>());
    }
    return ObservableAreas(map, history, view, {});
  }
};

// Lambda_e by hand: Eq. (2) inverted for a point `forward` ahead and `left` of the stereo
// centre, Eq. (3)-(4), then rotated by the optical axis angle into the world.
Eigen::Matrix2d lambda_e(double forward, double left, double axis_rad) {
  const auto st = testing::stereo_params();
  const double f = st.camera.focal_px, b = st.camera.baseline_m;
  const double d = f * b / forward;
  const double xr = -(left / b + 0.5) * d, xl = xr + d;
  const Eigen::Vector2d back = est::stereo_position(xl, xr, f, b);
  EXPECT_NEAR(back.x(), forward, 1e-9);
  EXPECT_NEAR(back.y(), left, 1e-9);
  const Eigen::Matrix2d head = est::stereo_covariance(xl, xr, f, b, st.sigma_disparity_px);
  const Eigen::Matrix2d r = Eigen::Rotation2Dd(axis_rad).toRotationMatrix();
  return r * head * r.transpose();
}

TEST(GazeUncertainty, OnePointMatchesEquation14) {
  HandMap h;
  est::MapPoint p = map_point(3.0, 0.0);
  p.covariance << 0.01, 0.002, 0.002, 0.02;
  h.add(p);
  const auto areas = h.areas();
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  const auto e = selector.evaluate(pose(0.0, 0.0, 0.0), 0.0);
  ASSERT_EQ(e.points_in_view, 1);
  // U^-1 = (Lambda_m + Lambda_e)^-1, so |U| = |Lambda_m + Lambda_e|.
  const Eigen::Matrix2d lambda_l = p.covariance + lambda_e(3.0, 0.0, 0.0);
  EXPECT_NEAR(e.log_det_u, std::log(lambda_l.determinant()), 1e-9);
}

TEST(GazeUncertainty, TwoPointsSumTheirInformationInTheWorldFrame) {
  HandMap h;
  // The robot heads 0.3 rad and looks 0.2 rad further left: the optical axis is at 0.5 rad.
  const double axis = 0.5;
  const Eigen::Matrix2d r = Eigen::Rotation2Dd(axis).toRotationMatrix();
  const Eigen::Vector2d a = r * Eigen::Vector2d(3.0, 0.0);
  const Eigen::Vector2d b = r * Eigen::Vector2d(2.0, 0.5);
  est::MapPoint pa = map_point(a.x(), a.y(), 0.03), pb = map_point(b.x(), b.y(), 0.05);
  h.add(pa);
  h.add(pb);
  const auto areas = h.areas();
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  const auto e = selector.evaluate(pose(0.0, 0.0, 0.3), 0.2);
  ASSERT_EQ(e.points_in_view, 2);
  const Eigen::Matrix2d info = (pa.covariance + lambda_e(3.0, 0.0, axis)).inverse() +
                               (pb.covariance + lambda_e(2.0, 0.5, axis)).inverse();
  EXPECT_NEAR(e.log_det_u, -std::log(info.determinant()), 1e-9);
}

TEST(GazeUncertainty, AgreesWithTheViewModelForManyPointsAndPans) {
  // The selector's inlined head-frame kernel against ViewModel::predict and the world-frame
  // formula, for anisotropic map covariances and points across the image borders.
  HandMap h;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 300; ++i) {
    est::MapPoint p = map_point(6.0 * u(rng), 6.0 * u(rng));
    const double a = 0.01 + 0.02 * std::abs(u(rng)), b = 0.01 + 0.02 * std::abs(u(rng));
    const Eigen::Matrix2d r = Eigen::Rotation2Dd(3.0 * u(rng)).toRotationMatrix();
    p.covariance = r * Eigen::Vector2d(a * a, b * b).asDiagonal() * r.transpose();
    h.add(p);
  }
  const auto areas = h.areas();
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  const est::PoseEstimate vp = pose(0.1, -0.1, 0.4, 0.05, 0.01);
  const double margin_px = 1.0 * 400.0 * 0.01;  // fov_margin_sigma * f * sigma_theta
  for (double pan_deg = -90.0; pan_deg <= 90.0; pan_deg += 7.5) {
    const double axis = 0.4 + pan_deg * kDeg;
    const Eigen::Vector2d camera = selector.view().camera_position(vp.mean);
    Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
    int visible = 0;
    for (const est::PointId id : h.ids) {
      const est::MapPoint* p = h.map.find(id);
      Eigen::Matrix2d lambda_e;
      if (!areas.observable(id, camera) ||
          !selector.view().predict(p->position, camera, axis, margin_px, &lambda_e))
        continue;
      info += (p->covariance + lambda_e).inverse();
      ++visible;
    }
    const auto e = selector.evaluate(vp, pan_deg * kDeg);
    EXPECT_EQ(e.points_in_view, visible) << pan_deg;
    if (visible > 0) {
      EXPECT_NEAR(e.log_det_u, -std::log(info.determinant()), 1e-6) << pan_deg;
    }
  }
}

TEST(GazeUncertainty, MoreAndCloserPointsGiveSmallerU) {
  HandMap far_one, near_one, two;
  far_one.add(map_point(5.0, 0.3));
  near_one.add(map_point(2.0, 0.3));
  two.add(map_point(5.0, 0.3));
  two.add(map_point(4.0, -0.5));
  const auto a1 = far_one.areas(), a2 = near_one.areas(), a3 = two.areas();
  const auto st = testing::stereo_params();
  GazeSelector s1(far_one.map, a1, st, {}), s2(near_one.map, a2, st, {}), s3(two.map, a3, st, {});
  const auto vp = pose(0.0, 0.0, 0.0);
  const double far_u = s1.evaluate(vp, 0.0).log_det_u;
  EXPECT_LT(s2.evaluate(vp, 0.0).log_det_u, far_u);  // closer
  EXPECT_LT(s3.evaluate(vp, 0.0).log_det_u, far_u);  // more
}

TEST(GazeUncertainty, NothingInViewIsInfiniteAndUnobservablePointsDoNotCount) {
  HandMap h;
  h.add(map_point(3.0, 0.0));
  const auto unseen = h.areas(/*seen=*/false);
  GazeSelector selector(h.map, unseen, testing::stereo_params(), {});
  const auto e = selector.evaluate(pose(0.0, 0.0, 0.0), 0.0);
  EXPECT_EQ(e.points_in_view, 0);
  EXPECT_TRUE(std::isinf(e.log_det_u) && e.log_det_u > 0.0);
}

TEST(GazeUncertainty, PointsOutsideTheImageOrRangeAreNotInView) {
  HandMap h;
  h.add(map_point(2.0, 2.0));   // 45 deg left: outside the +-38.6 deg field of view
  h.add(map_point(7.0, 0.0));   // beyond max_range_m = 6 m
  h.add(map_point(-2.0, 0.0));  // behind
  const auto areas = h.areas();
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  EXPECT_EQ(selector.evaluate(pose(0.0, 0.0, 0.0), 0.0).points_in_view, 0);
  EXPECT_EQ(selector.evaluate(pose(0.0, 0.0, 0.0), 45.0 * kDeg).points_in_view, 1);
}

// The landmarks policy re-observing (Moon et al. sec. 5): the planned |U| searched only over
// the pans that keep the attentive boundary edge in view; a window out of reach is left aside.
TEST(GazeSelection, APanWindowBoundsThePlannedSearch) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  const double free_pan = selector.select(request).pan_rad;
  ASSERT_GT(free_pan, 20.0 * kDeg);  // the wall on the left
  request.pan_min_rad = -30.0 * kDeg;
  request.pan_max_rad = 5.0 * kDeg;
  const GazeChoice bounded = selector.select(request);
  EXPECT_EQ(bounded.rule, GazeRule::kMinUncertainty);
  EXPECT_GE(bounded.pan_rad, -30.0 * kDeg - 1e-12);
  EXPECT_LE(bounded.pan_rad, 5.0 * kDeg + 1e-12);
  EXPECT_GT(bounded.pan_rad, 0.0);  // as far towards the wall as the window lets it
  EXPECT_GE(bounded.log_det_u, selector.select(GazeRequest{request.viewpoint, 0.0, 2.0}).log_det_u);
  // Out of the head's reach in the time: ignored, the search is the free one.
  request.current_pan_rad = 0.0;
  request.time_to_viewpoint_s = 0.1;  // 9 deg at 90 deg/s
  request.pan_min_rad = 50.0 * kDeg;
  request.pan_max_rad = 60.0 * kDeg;
  const GazeChoice out_of_reach = selector.select(request);
  EXPECT_LE(out_of_reach.pan_rad, 9.0 * kDeg + 1e-9);
  EXPECT_DOUBLE_EQ(out_of_reach.reachable_max_rad, 9.0 * kDeg);
}

TEST(GazeSelection, WallOnTheLeftTurnsTheHeadLeftAndBeatsForward) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;  // the whole range is reachable
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.rule, GazeRule::kMinUncertainty);
  EXPECT_GT(choice.pan_rad, 20.0 * kDeg);
  EXPECT_FALSE(choice.cut_by_deadline);
  EXPECT_GT(choice.points_in_view, 0);
  EXPECT_GT(choice.candidates_evaluated, 10);
  const auto forward = selector.evaluate(request.viewpoint, 0.0);
  EXPECT_LT(choice.log_det_u, forward.log_det_u);
  EXPECT_NEAR(selector.evaluate(request.viewpoint, choice.pan_rad).log_det_u, choice.log_det_u,
              1e-9);
  // Coarse to fine finds what the exhaustive fine grid finds, within a step's worth.
  double best = std::numeric_limits<double>::infinity();
  for (double psi = -90.0; psi <= 90.0; psi += 1.0) {
    best = std::min(best, selector.evaluate(request.viewpoint, psi * kDeg).log_det_u);
  }
  EXPECT_LT(choice.log_det_u, best + 0.05);
}

TEST(GazeSelection, WallOnTheRightTurnsTheHeadRight) {
  WallScene scene(/*y0=*/-2.0);
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  EXPECT_LT(selector.select(request).pan_rad, -20.0 * kDeg);
}

TEST(GazeSelection, OnlyPansTheHeadCanReachAreChosen) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeParams params;
  params.max_rate_rad_s = 90.0 * kDeg;
  GazeSelector selector(scene.map, areas, testing::stereo_params(), params);
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.current_pan_rad = -30.0 * kDeg;
  request.time_to_viewpoint_s = 0.2;  // 18 deg of travel
  const GazeChoice choice = selector.select(request);
  EXPECT_NEAR(choice.reachable_min_rad, -48.0 * kDeg, 1e-9);
  EXPECT_NEAR(choice.reachable_max_rad, -12.0 * kDeg, 1e-9);
  EXPECT_GE(choice.pan_rad, -48.0 * kDeg - 1e-9);
  EXPECT_LE(choice.pan_rad, -12.0 * kDeg + 1e-9);
  EXPECT_NEAR(choice.pan_rad, -12.0 * kDeg, 1e-9);  // as far left as it can get
  // The head's limits bound the reach too.
  const auto [lo, hi] = selector.reachable(80.0 * kDeg, 1.0);
  EXPECT_NEAR(lo, -10.0 * kDeg, 1e-9);
  EXPECT_NEAR(hi, 90.0 * kDeg, 1e-9);
  const auto [lo0, hi0] = selector.reachable(10.0 * kDeg, 0.0);
  EXPECT_EQ(lo0, hi0);
}

// A clock that advances one tick per reading: the deadline expires after `ticks` readings.
struct TickClock {
  mutable int64_t now = 0;
  static int64_t read(const void* self) { return static_cast<const TickClock*>(self)->now++; }
};

TEST(GazeSelection, TheDeadlineCutsTheSearchAndKeepsTheBestSoFar) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  const GazeChoice full = selector.select(request);

  TickClock clock;
  const SearchDeadline deadline{6, &TickClock::read, &clock};
  const GazeChoice cut = selector.select(request, deadline);
  EXPECT_TRUE(cut.cut_by_deadline);
  EXPECT_GE(cut.candidates_evaluated, 1);
  EXPECT_LT(cut.candidates_evaluated, full.candidates_evaluated);
  // The answer is a real evaluation, no worse than staying put, no better than the full search.
  EXPECT_NEAR(selector.evaluate(request.viewpoint, cut.pan_rad).log_det_u, cut.log_det_u, 1e-9);
  EXPECT_LE(cut.log_det_u, selector.evaluate(request.viewpoint, 0.0).log_det_u);
  EXPECT_GE(cut.log_det_u, full.log_det_u - 1e-12);

  TickClock late;
  late.now = 100;
  const GazeChoice none = selector.select(request, SearchDeadline{50, &TickClock::read, &late});
  EXPECT_TRUE(none.cut_by_deadline);
  EXPECT_EQ(none.candidates_evaluated, 0);
  EXPECT_EQ(none.pan_rad, 0.0);  // the head stays where it is
}

TEST(GazeSelection, ADeadlineThatExpiresWhileGatheringKeepsTheHeadOrTheBaselinePan) {
  WallScene scene(2.0, -3.0, 8.0, /*spacing=*/0.005);  // over 1024 points in range
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.current_pan_rad = 30.0 * kDeg;
  request.time_to_viewpoint_s = 2.0;
  TickClock late;
  late.now = 100;
  const SearchDeadline expired{50, &TickClock::read, &late};
  GazeSelector planned(scene.map, areas, testing::stereo_params(), {});
  const GazeChoice p = planned.select(request, expired);
  EXPECT_TRUE(p.cut_by_deadline);
  EXPECT_EQ(p.candidates_evaluated, 0);
  EXPECT_NEAR(p.pan_rad, 30.0 * kDeg, 1e-12);
  GazeParams forward_params;
  forward_params.policy = GazePolicy::kForward;
  GazeSelector forward(scene.map, areas, testing::stereo_params(), forward_params);
  const GazeChoice f = forward.select(request, expired);
  EXPECT_TRUE(f.cut_by_deadline);
  EXPECT_EQ(f.rule, GazeRule::kForward);
  EXPECT_EQ(f.pan_rad, 0.0);
  // Without the deadline the same calls gather everything.
  EXPECT_FALSE(planned.select(request).cut_by_deadline);
  EXPECT_GT(forward.select(request).points_in_view, 100);
}

TEST(GazeSelection, MaxCandidatesBoundsTheEvaluations) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeParams params;
  params.max_candidates = 5;
  GazeSelector selector(scene.map, areas, testing::stereo_params(), params);
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.candidates_evaluated, 5);
  EXPECT_FALSE(choice.cut_by_deadline);
}

TEST(GazeSelection, MorePointsThanMaxPointsAreDecimatedUniformly) {
  WallScene scene(2.0, -3.0, 8.0, /*spacing=*/0.02);  // 551 points
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector all(scene.map, areas, testing::stereo_params(), {});
  GazeParams small;
  small.max_points = 100;
  GazeSelector some(scene.map, areas, testing::stereo_params(), small);
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  const GazeChoice full = all.select(request);
  const GazeChoice sub = some.select(request);
  EXPECT_EQ(full.decimation, 1);
  EXPECT_EQ(sub.decimation, 8);  // 483 points in range: every 8th fits in 100
  EXPECT_NEAR(sub.points_considered, full.points_considered, 0.1 * full.points_considered);
  EXPECT_NEAR(sub.points_in_view, full.points_in_view, 0.2 * full.points_in_view);
  // The subsample's information, scaled, stands for the whole: nearly the same |U| and pan.
  EXPECT_NEAR(sub.log_det_u, full.log_det_u, 0.3);
  EXPECT_NEAR(sub.pan_rad, full.pan_rad, 10.0 * kDeg);
  GazeParams one;
  one.max_points = 1;  // the smallest store still gives an answer from one point
  GazeSelector single(scene.map, areas, testing::stereo_params(), one);
  const GazeChoice tiny = single.select(request);
  EXPECT_GE(tiny.decimation, 256);
  EXPECT_LE(tiny.points_considered, 483 + tiny.decimation);
}

TEST(GazeSelection, EnteringAnArcLooksAtTheNearestPointWhenObservable) {
  HandMap h;
  // A right turn about (1, -1), radius 1, from (1, 0) to (2, -1); a point 0.72 m off the
  // arc, and farther points beside it.
  const est::PointId nearest = h.add(map_point(2.0, 0.4));
  h.add(map_point(2.5, 2.0));
  h.add(map_point(4.0, 1.0));
  const auto areas = h.areas();
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  const ArcInfo arc{{1.0, -1.0}, 1.0, 90.0 * kDeg, -90.0 * kDeg};
  GazeRequest request;
  request.viewpoint = pose(0.2, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  request.entering_arc = &arc;
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.rule, GazeRule::kNearestPoint);
  EXPECT_EQ(choice.nearest_point, nearest);
  EXPECT_NEAR(choice.pan_rad, std::atan2(0.4, 1.8), 1e-9);
  EXPECT_GE(choice.points_in_view, 1);
  EXPECT_TRUE(std::isfinite(choice.log_det_u));
}

TEST(GazeSelection, EnteringAnArcWithTheNearestPointUnobservableMinimizesU) {
  HandMap h;
  h.add(map_point(4.0, 1.0));
  h.add(map_point(3.0, 2.5));
  // The arc's nearest point was seen in teach only from (2, 3.4), straight above it: not
  // observable from the viewpoint below it.
  const est::PointId hidden = *h.map.insert(map_point(2.0, 0.4));
  const est::PointId only[] = {hidden};
  h.history.add(0, pose(2.0, 3.4, -90.0 * kDeg), 0.0, only);
  const auto areas = h.areas();
  ASSERT_EQ(areas.sightings(hidden), 1u);
  ASSERT_FALSE(areas.observable(hidden, {0.2, 0.0}));
  GazeSelector selector(h.map, areas, testing::stereo_params(), {});
  const ArcInfo arc{{1.0, -1.0}, 1.0, 90.0 * kDeg, -90.0 * kDeg};
  GazeRequest request;
  request.viewpoint = pose(0.2, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  request.entering_arc = &arc;
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.rule, GazeRule::kMinUncertainty);
  EXPECT_FALSE(choice.nearest_point == hidden);

  const ArcInfo bad{{1.0, -1.0}, -1.0, 0.0, 1.0};
  request.entering_arc = &bad;
  const GazeChoice rejected_arc = selector.select(request);
  EXPECT_TRUE(rejected_arc.bad_arc);
  EXPECT_EQ(rejected_arc.rule, GazeRule::kMinUncertainty);
}

TEST(GazeSelection, NonFiniteRequestIsRejectedAndTheHeadStays) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  GazeRequest request;
  request.viewpoint = pose(std::nan(""), 0.0, 0.0);
  request.current_pan_rad = 20.0 * kDeg;
  request.time_to_viewpoint_s = 1.0;
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.rule, GazeRule::kRejected);
  EXPECT_NEAR(choice.pan_rad, 20.0 * kDeg, 1e-12);
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = std::numeric_limits<double>::infinity();
  EXPECT_EQ(selector.select(request).rule, GazeRule::kRejected);
}

TEST(GazeBaselines, ForwardLooksAheadWithinReach) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeParams params;
  params.policy = GazePolicy::kForward;
  GazeSelector selector(scene.map, areas, testing::stereo_params(), params);
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 2.0;
  const GazeChoice choice = selector.select(request);
  EXPECT_EQ(choice.rule, GazeRule::kForward);
  EXPECT_EQ(choice.pan_rad, 0.0);
  EXPECT_NEAR(choice.log_det_u, selector.evaluate(request.viewpoint, 0.0).log_det_u, 1e-12);
  request.current_pan_rad = 60.0 * kDeg;
  request.time_to_viewpoint_s = 0.1;  // 9 deg of travel: 0 is out of reach
  EXPECT_NEAR(selector.select(request).pan_rad, 51.0 * kDeg, 1e-9);
}

TEST(GazeBaselines, SweepFollowsTheTeachTriangle) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeParams params;
  params.policy = GazePolicy::kSweep;
  params.sweep_period_s = 8.0;
  params.sweep_amplitude_rad = 60.0 * kDeg;
  GazeSelector selector(scene.map, areas, testing::stereo_params(), params);
  GazeRequest request;
  request.viewpoint = pose(1.0, 0.0, 0.0);
  request.time_to_viewpoint_s = 10.0;
  const double expected[][2] = {{0.0, 0.0},   {1.0, 30.0},  {2.0, 60.0}, {4.0, 0.0},
                                {6.0, -60.0}, {7.0, -30.0}, {10.0, 60.0}};
  for (const auto& [t, pan_deg] : expected) {
    request.time_s = t;
    const GazeChoice choice = selector.select(request);
    EXPECT_EQ(choice.rule, GazeRule::kSweep);
    EXPECT_NEAR(choice.pan_rad, pan_deg * kDeg, 1e-9) << "t = " << t;
  }
}

TEST(GazeBaselines, PlannedIsNoWorseThanEitherBaseline) {
  WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  GazeSelector selector(scene.map, areas, testing::stereo_params(), {});
  for (double x = -1.0; x <= 5.0; x += 0.5) {
    GazeRequest request;
    request.viewpoint = pose(x, 0.0, 0.1 * x);
    request.time_to_viewpoint_s = 2.0;
    const GazeChoice planned = selector.select(request);
    EXPECT_LE(planned.log_det_u, selector.evaluate(request.viewpoint, 0.0).log_det_u + 1e-12);
  }
}

void expect_message(const GazeParams& p, const std::string& text) {
  try {
    p.validate();
    ADD_FAILURE() << "no error for " << text;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

TEST(GazeParamsCheck, BadParametersAreNamed) {
  GazeParams p;
  p.coarse_step_rad = 0.001;
  expect_message(p, "coarse_step_rad = 0.001");
  p = {};
  p.fine_step_rad = 0.0;
  expect_message(p, "fine_step_rad = 0");
  p = {};
  p.pan_max_rad = p.pan_min_rad;
  expect_message(p, "pan_max_rad");
  p = {};
  p.max_rate_rad_s = -1.0;
  expect_message(p, "max_rate_rad_s = -1");
  p = {};
  p.max_candidates = 0;
  expect_message(p, "max_candidates = 0");
  p = {};
  p.max_points = 0;
  expect_message(p, "max_points = 0");
  p = {};
  p.sweep_period_s = std::nan("");
  expect_message(p, "sweep_period_s = nan");
  p = {};
  p.arc_nearby_m = 0.0;
  expect_message(p, "arc_nearby_m = 0");
  p = {};
  p.fov_margin_sigma = 11.0;
  expect_message(p, "fov_margin_sigma = 11");
  // The selector refuses them too.
  HandMap h;
  const auto areas = h.areas();
  GazeParams bad;
  bad.coarse_step_rad = -1.0;
  EXPECT_THROW(GazeSelector(h.map, areas, testing::stereo_params(), bad), std::invalid_argument);
}

TEST(GazeParamsCheck, PolicyNames) {
  EXPECT_EQ(gaze_policy_from_string("planned"), GazePolicy::kPlanned);
  EXPECT_EQ(gaze_policy_from_string("forward"), GazePolicy::kForward);
  EXPECT_EQ(gaze_policy_from_string("sweep"), GazePolicy::kSweep);
  EXPECT_EQ(gaze_policy_from_string("landmarks"), GazePolicy::kLandmarks);
  for (const auto policy :
       {GazePolicy::kPlanned, GazePolicy::kForward, GazePolicy::kSweep, GazePolicy::kLandmarks}) {
    EXPECT_EQ(parse_gaze_policy(to_string(policy)), policy);
  }
  try {
    gaze_policy_from_string("sideways");
    ADD_FAILURE() << "accepted 'sideways'";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "gaze policy 'sideways': expected planned, forward, sweep or landmarks");
  }
}

}  // namespace
}  // namespace scooter::planning
