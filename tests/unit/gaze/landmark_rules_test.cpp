// The rules of Moon, Miura, Shirai sec. 5: each of the three triggers of a new extraction, the
// landmarks in view, the choice of the next attentive boundary edge, and stop-and-go.
#include "planning/gaze/landmark_rules.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "tests/unit/gaze/gaze_scene.hpp"

namespace scooter::planning {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

estimation::StereoParams stereo() {
  return testing::landmark_head();
}

estimation::RobotState state(double x, double y, double theta, double pan) {
  estimation::RobotState s;
  s.mean = estimation::MotionState(x, y, theta, pan);
  s.covariance = Eigen::Vector4d(1e-4, 1e-4, 1e-4, 1e-6).asDiagonal();
  return s;
}

// A wall from m1 to m2 seen from the right of m1 -> m2 (normal on the left).
estimation::ReferencePlane wall(Eigen::Vector2d m1, Eigen::Vector2d m2) {
  estimation::ReferencePlane p;
  p.m1.position = m1;
  p.m2.position = m2;
  p.m1.covariance = p.m2.covariance = 1e-4 * Eigen::Matrix2d::Identity();
  const Eigen::Vector2d d = (m2 - m1).normalized();
  p.normal = {-d.y(), d.x()};
  p.points = 50;
  return p;
}

EdgeGaze view(double distance_m, double view_pan_rad, bool in_view = true) {
  EdgeGaze g;
  g.in_view = in_view;
  g.distance_m = distance_m;
  g.view_pan_rad = view_pan_rad;
  return g;
}

TEST(ExtractionTrigger, EachOfThePapersThreeCasesInItsOrder) {
  const LandmarkRuleParams p;  // d_th 1.5 m, phi_th 25 deg
  EXPECT_EQ(extraction_trigger(3, view(3.0, 10.0 * kDeg), p), ExtractionTrigger::kNone);
  // 1. No landmarks left in view (whatever the edge).
  EXPECT_EQ(extraction_trigger(0, view(3.0, 10.0 * kDeg), p), ExtractionTrigger::kNoLandmarks);
  EXPECT_EQ(extraction_trigger(0, view(1.0, 40.0 * kDeg), p), ExtractionTrigger::kNoLandmarks);
  // 2. The attentive boundary edge nearer than d_th.
  EXPECT_EQ(extraction_trigger(3, view(1.49, 10.0 * kDeg), p), ExtractionTrigger::kEdgeNear);
  EXPECT_EQ(extraction_trigger(3, view(1.49, 40.0 * kDeg), p), ExtractionTrigger::kEdgeNear);
  EXPECT_EQ(extraction_trigger(3, view(1.51, 10.0 * kDeg), p), ExtractionTrigger::kNone);
  // 3. The gaze angle beyond phi_th, either side, or the edge out of the head's reach.
  EXPECT_EQ(extraction_trigger(3, view(3.0, 25.5 * kDeg), p), ExtractionTrigger::kGazeAngle);
  EXPECT_EQ(extraction_trigger(3, view(3.0, -25.5 * kDeg), p), ExtractionTrigger::kGazeAngle);
  EXPECT_EQ(extraction_trigger(3, view(3.0, 24.5 * kDeg), p), ExtractionTrigger::kNone);
  EXPECT_EQ(extraction_trigger(3, view(3.0, 0.0, false), p), ExtractionTrigger::kGazeAngle);
  // The thresholds are the parameters.
  LandmarkRuleParams q;
  q.extract_edge_distance_m = 2.0;
  q.extract_gaze_angle_rad = 5.0 * kDeg;
  EXPECT_EQ(extraction_trigger(3, view(1.9, 0.0), q), ExtractionTrigger::kEdgeNear);
  EXPECT_EQ(extraction_trigger(3, view(2.1, 6.0 * kDeg), q), ExtractionTrigger::kGazeAngle);
  EXPECT_STREQ(to_string(ExtractionTrigger::kEdgeNear), "boundary edge nearer than d_th");
}

TEST(LandmarksInView, CountsTheStoredLandmarksOfThePlaneTheCameraSees) {
  estimation::LandmarkParams lp;
  estimation::LandmarkMap store(lp);
  const auto add = [&](int plane, double x, double y) {
    estimation::ExtractedLandmark lm;
    lm.plane_index = plane;
    lm.world = {x, y};
    lm.world_covariance = 1e-4 * Eigen::Matrix2d::Identity();
    ASSERT_NE(store.observe(lm, 1), 0u);
  };
  add(0, 4.0, 0.5);   // ahead
  add(0, 4.0, -0.5);  // ahead
  add(0, 4.0, 3.5);   // 40 deg left: outside the 31 deg half field of view
  add(0, -3.0, 0.0);  // behind
  add(0, 9.0, 0.0);   // beyond max_range_m
  add(1, 4.0, 0.0);   // another plane
  const estimation::StereoParams s = stereo();
  EXPECT_EQ(landmarks_in_view(store, 0, state(0, 0, 0, 0), s), 2);
  EXPECT_EQ(landmarks_in_view(store, 1, state(0, 0, 0, 0), s), 1);
  EXPECT_EQ(landmarks_in_view(store, -1, state(0, 0, 0, 0), s), 3);
  // The head turned left by 40 deg sees the third one instead (the pan counts, not the body).
  EXPECT_EQ(landmarks_in_view(store, 0, state(0, 0, 0, 40.0 * kDeg), s), 1);
  EXPECT_EQ(landmarks_in_view(store, 0, state(0, 0, 180.0 * kDeg, 0), s), 1);
  EXPECT_EQ(landmarks_in_view(store, 2, state(0, 0, 0, 0), s), 0);
}

TEST(ChooseAttentiveEdge, TakesTheBestPlaneWhoseEdgeKeepsTheRulesQuiet) {
  const estimation::StereoParams s = stereo();
  const estimation::LandmarkParams lp;
  const EdgeGazeParams gp;
  const LandmarkRuleParams rules;
  std::vector<estimation::ReferencePlane> planes;
  planes.push_back(wall({1.2, 1.0}, {1.2, -1.0}));  // near: its edges within d_th
  planes.push_back(wall({5.0, 2.5}, {5.0, -0.5}));  // ahead, 5 m
  planes.push_back(wall({1.0, 3.0}, {4.0, 3.0}));   // to the left: the gaze beyond phi_th
  planes[2].normal = -planes[2].normal;             // facing the robot
  const estimation::RobotState x = state(0, 0, 0, 0);
  const EdgeChoice c = choose_attentive_edge(planes, x, s, lp, gp, rules);
  ASSERT_TRUE(c.edge.valid);
  EXPECT_EQ(c.edge.plane, 1);
  EXPECT_TRUE(c.gaze.in_view);
  EXPECT_GE(c.gaze.distance_m, rules.extract_edge_distance_m);
  EXPECT_LE(std::abs(c.gaze.view_pan_rad), rules.extract_gaze_angle_rad);
  EXPECT_GT(c.score, 0.0);
  // The near plane fills more of the image: with a smaller d_th it is the one.
  LandmarkRuleParams near = rules;
  near.extract_edge_distance_m = 1.0;
  EXPECT_EQ(choose_attentive_edge(planes, x, s, lp, gp, near).edge.plane, 0);
  // A corner is no boundary edge: with both edges of plane 1 blocked from the robot's side,
  // nothing qualifies; with a wider phi_th the plane on the left (54 deg) does.
  for (estimation::BoundaryEdge* e : {&planes[1].m1, &planes[1].m2})
    e->blocked_positive = e->blocked_negative = true;
  EXPECT_FALSE(choose_attentive_edge(planes, x, s, lp, gp, rules).edge.valid);
  LandmarkRuleParams wide = rules;
  wide.extract_gaze_angle_rad = 80.0 * kDeg;
  const EdgeChoice left = choose_attentive_edge(planes, x, s, lp, gp, wide);
  ASSERT_TRUE(left.edge.valid);
  EXPECT_EQ(left.edge.plane, 2);
  EXPECT_GT(left.gaze.view_pan_rad, rules.extract_gaze_angle_rad);
  EXPECT_FALSE(choose_attentive_edge({}, x, s, lp, gp, rules).edge.valid);
  estimation::RobotState bad = x;
  bad.mean(0) = NAN;
  EXPECT_FALSE(choose_attentive_edge(planes, bad, s, lp, gp, wide).edge.valid);
}

TEST(StopAndGo, StopsUntilAPairTakenAtStandstillWasExtractedThenDrivesOn) {
  LandmarkRuleParams p;
  p.stop_and_go = true;
  p.stop_min_travel_m = 1.0;
  p.stop_timeout_s = 5.0;
  StopAndGo s(p);
  const int64_t ms = 1'000'000;
  EXPECT_FALSE(s.holding());
  ASSERT_TRUE(s.request(0.0, 0));
  EXPECT_TRUE(s.holding());
  EXPECT_EQ(s.stops(), 1u);
  EXPECT_FALSE(s.request(0.0, 0));  // one stop at a time
  // Still rolling, or the head not yet on the edge: not stopped, no pair counts.
  s.update(0.3, true, 0.05, 100 * ms);
  s.update(0.0, false, 0.1, 200 * ms);
  EXPECT_EQ(s.state(), StopAndGo::State::kStopping);
  EXPECT_FALSE(s.extraction_due(200 * ms));
  s.update(0.0, true, 0.1, 300 * ms);
  EXPECT_EQ(s.state(), StopAndGo::State::kStopped);
  EXPECT_FALSE(s.extraction_due(250 * ms));  // taken before the standstill
  EXPECT_TRUE(s.extraction_due(300 * ms));
  s.extraction_ran(0.1);
  EXPECT_FALSE(s.holding());
  // The next trigger within stop_min_travel_m is left to extraction on the move.
  EXPECT_FALSE(s.request(0.9, 400 * ms));
  EXPECT_TRUE(s.request(1.2, 500 * ms));
  EXPECT_EQ(s.stops(), 2u);
  // A stop that never gets its pair ends after the timeout, counted.
  s.update(0.0, false, 1.2, 5'400 * ms);
  EXPECT_TRUE(s.holding());
  s.update(0.0, false, 1.2, 5'600 * ms);
  EXPECT_FALSE(s.holding());
  EXPECT_EQ(s.timeouts(), 1u);
  s.reset();
  EXPECT_EQ(s.stops(), 0u);
  EXPECT_TRUE(s.request(0.0, 0));  // no spacing to keep after a reset
}

TEST(StopAndGo, NeverStopsWhenTheConfigDoesNotAskForIt) {
  StopAndGo s(LandmarkRuleParams{});  // stop_and_go false
  EXPECT_FALSE(s.request(10.0, 0));
  s.update(0.0, true, 10.0, 1);
  EXPECT_FALSE(s.holding());
  EXPECT_FALSE(s.extraction_due(1));
  EXPECT_EQ(s.stops(), 0u);
}

TEST(LandmarkRuleParams, NameTheBadField) {
  LandmarkRuleParams p;
  p.extract_edge_distance_m = -1.0;
  try {
    p.validate();
    ADD_FAILURE() << "accepted a negative d_th";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "landmark rule parameter extract_edge_distance_m = -1: expected 0..100 m");
  }
  p = LandmarkRuleParams{};
  p.stop_timeout_s = 0.0;
  EXPECT_THROW(StopAndGo{p}, std::invalid_argument);
  p = LandmarkRuleParams{};
  p.settle_rad = NAN;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  EXPECT_NO_THROW(LandmarkRuleParams{}.validate());
}

}  // namespace
}  // namespace scooter::planning
