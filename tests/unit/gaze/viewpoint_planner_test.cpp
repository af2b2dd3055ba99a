// Viewpoints along a sampled path with the motion model's covariance (Kidono et al. 2002,
// sec. 3.2; Moon, Miura, Shirai Eq. 1-3).
#include "planning/gaze/viewpoint_planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace scooter::planning {
namespace {

namespace est = scooter::estimation;

est::MotionModel model() {
  est::MotionParams p;
  p.wheelbase_m = 1.0;
  p.travel_variance_per_m = 1e-3;
  p.steering_stddev_rad = 0.01;
  return est::MotionModel(p);
}

Eigen::Vector3d straight(double s) {
  return {s, 0.0, 0.0};
}

TEST(ViewpointPlanner, ViewpointsEverySpeedTimesIntervalAndAtTheEnd) {
  ViewpointPlanParams params;
  params.speed_m_s = 0.5;
  params.observation_interval_s = 1.0;
  const auto vps = plan_viewpoints(straight, 5.2, Eigen::Matrix3d::Zero(), model(), params);
  ASSERT_EQ(vps.size(), 11u);
  for (std::size_t k = 0; k < 10; ++k) {
    EXPECT_NEAR(vps[k].s_m, 0.5 * static_cast<double>(k + 1), 1e-9);
    EXPECT_NEAR(vps[k].time_s, static_cast<double>(k + 1), 1e-9);
    EXPECT_NEAR(vps[k].pose.mean.x(), vps[k].s_m, 1e-9);
  }
  EXPECT_NEAR(vps.back().s_m, 5.2, 1e-9);
  EXPECT_TRUE(plan_viewpoints(straight, 0.0, Eigen::Matrix3d::Zero(), model(), params).empty());
}

TEST(ViewpointPlanner, StraightTravelGrowsTheAlongTrackVarianceByKPerMetre) {
  ViewpointPlanParams params;
  params.speed_m_s = 1.0;
  params.observation_interval_s = 1.0;
  params.accumulate_covariance = true;
  const Eigen::Matrix3d start = Eigen::Vector3d(1e-4, 1e-4, 1e-5).asDiagonal();
  const auto vps = plan_viewpoints(straight, 4.0, start, model(), params);
  ASSERT_EQ(vps.size(), 4u);
  for (std::size_t k = 0; k < vps.size(); ++k) {
    // Moon Eq. (3): sigma_s^2 = k |s| along the heading; across it the heading error grows.
    EXPECT_NEAR(vps[k].pose.covariance(0, 0), 1e-4 + 1e-3 * vps[k].s_m, 1e-9);
    if (k > 0) {
      EXPECT_GT(vps[k].pose.covariance(1, 1), vps[k - 1].pose.covariance(1, 1));
      EXPECT_GT(vps[k].pose.covariance(2, 2), vps[k - 1].pose.covariance(2, 2));
    }
  }
  // Per interval: every viewpoint is one interval's growth from the start covariance.
  params.accumulate_covariance = false;
  const auto reset = plan_viewpoints(straight, 4.0, start, model(), params);
  for (const auto& v : reset) {
    EXPECT_NEAR(v.pose.covariance(0, 0), 1e-4 + 1e-3, 1e-9);
    EXPECT_NEAR(v.pose.covariance(1, 1), reset[0].pose.covariance(1, 1), 1e-12);
  }
}

TEST(ViewpointPlanner, CovarianceMatchesTheMotionModelOnACircle) {
  // The front wheel on a circle of radius R at steady steering: lambda = asin(L / R), body
  // heading = tangent - lambda. The planner must recover that input from the poses.
  const double radius = 3.0, wheelbase = 1.0;
  const double lambda = std::asin(wheelbase / radius);
  auto circle = [&](double s) {
    const double a = s / radius;
    return Eigen::Vector3d(radius * std::sin(a), radius * (1.0 - std::cos(a)), a - lambda);
  };
  ViewpointPlanParams params;
  params.speed_m_s = 1.0;
  params.observation_interval_s = 2.0;
  params.covariance_step_m = 0.05;
  params.accumulate_covariance = true;
  const auto m = model();
  const auto vps = plan_viewpoints(circle, 4.0, Eigen::Matrix3d::Zero(), m, params);
  ASSERT_EQ(vps.size(), 2u);
  // By hand: the same steps through MotionModel::predict with the known input.
  est::RobotState state;
  state.mean.head<3>() = circle(0.0);
  for (int i = 0; i < 80; ++i) {
    state = m.predict(state, est::MotionInput(0.05, lambda, 0.0));
    EXPECT_NEAR((state.mean.head<2>() - circle(0.05 * (i + 1)).head<2>()).norm(), 0.0, 1e-9);
  }
  EXPECT_TRUE(vps[1].pose.covariance.isApprox(state.covariance.topLeftCorner<3, 3>(), 1e-6))
      << vps[1].pose.covariance << "\n---\n"
      << state.covariance.topLeftCorner<3, 3>();
}

void expect_message(const std::function<void()>& fn, const std::string& text) {
  try {
    fn();
    ADD_FAILURE() << "no error for " << text;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

TEST(ViewpointPlanner, BadInputIsNamed) {
  const auto m = model();
  ViewpointPlanParams p;
  p.speed_m_s = 0.0;
  expect_message([&] { plan_viewpoints(straight, 1.0, Eigen::Matrix3d::Zero(), m, p); },
                 "speed_m_s = 0");
  p = {};
  p.observation_interval_s = -1.0;
  expect_message([&] { plan_viewpoints(straight, 1.0, Eigen::Matrix3d::Zero(), m, p); },
                 "observation_interval_s = -1");
  p = {};
  p.covariance_step_m = std::nan("");
  expect_message([&] { plan_viewpoints(straight, 1.0, Eigen::Matrix3d::Zero(), m, p); },
                 "covariance_step_m = nan");
  expect_message([&] { plan_viewpoints(straight, -2.0, Eigen::Matrix3d::Zero(), m, {}); },
                 "path length -2 m");
  auto broken = [](double s) { return Eigen::Vector3d(s, s > 0.5 ? std::nan("") : 0.0, 0.0); };
  expect_message([&] { plan_viewpoints(broken, 2.0, Eigen::Matrix3d::Zero(), m, {}); },
                 "pose_at(0.55) is not finite");
  Eigen::Matrix3d bad = Eigen::Matrix3d::Zero();
  bad(0, 0) = std::nan("");
  expect_message([&] { plan_viewpoints(straight, 1.0, bad, m, {}); },
                 "start covariance is not finite");
}

}  // namespace
}  // namespace scooter::planning
