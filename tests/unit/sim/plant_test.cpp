// Tricycle plant: closed-form kinematics with noise off, actuator limits, odometry error
// statistics over many runs, collisions, the pan head, and determinism.
#include "sim/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace scooter::sim {
namespace {

constexpr double kDt = 0.01;

void run(Plant& plant, double seconds) {
  const int steps = static_cast<int>(std::lround(seconds / kDt));
  for (int i = 0; i < steps; ++i) plant.step(kDt);
}

TEST(Plant, StraightMotionMatchesClosedForm) {
  const PlantOptions o = PlantOptions{}.noiseless();
  const Pose2 start{1.0, 2.0, 0.3};
  Plant plant(o, start, nullptr);
  plant.command_drive(0.5, 0.0, false);
  run(plant, 10.0);
  // Accelerating at 0.5 m/s^2 to 0.5 m/s takes 1 s (0.25 m), then 9 s at 0.5 m/s.
  const double s = 0.25 + 0.5 * 9.0;
  EXPECT_NEAR(plant.travel(), s, 1e-9);
  EXPECT_NEAR(plant.pose().x, start.x + s * std::cos(start.theta), 1e-9);
  EXPECT_NEAR(plant.pose().y, start.y + s * std::sin(start.theta), 1e-9);
  EXPECT_NEAR(plant.pose().theta, start.theta, 1e-12);
  EXPECT_NEAR(plant.odometry().travel_m, s, 1e-9);  // noise off: odometry is exact
}

TEST(Plant, ConstantSteeringMatchesTheTricycleCircle) {
  const PlantOptions o = PlantOptions{}.noiseless();
  const Pose2 start{0.5, -1.0, -0.4};
  const double steer = 20.0 * kDeg;
  Plant plant(o, start, nullptr);
  plant.command_drive(0.0, steer, false);
  run(plant, 3.0);  // steering settles before the scooter moves
  ASSERT_NEAR(plant.steer(), steer, 1e-6);
  ASSERT_NEAR(plant.travel(), 0.0, 1e-12);
  plant.command_drive(0.6, steer, false);
  run(plant, 8.0);
  const double s = plant.travel();
  ASSERT_GT(s, 4.0);

  // Closed form: the body turns about the instantaneous centre on the rear axle line,
  // at L / tan(steer) from the rear wheel centre; the front wheel stays at L / sin(steer).
  const double L = o.wheelbase_m;
  const Eigen::Vector2d heading(std::cos(start.theta), std::sin(start.theta));
  const Eigen::Vector2d normal(-heading.y(), heading.x());
  const Eigen::Vector2d front(start.x, start.y);
  const Eigen::Vector2d centre = front - L * heading + (L / std::tan(steer)) * normal;
  const double angle = s * std::sin(steer) / L;
  const Eigen::Vector2d r = front - centre;
  const Eigen::Vector2d expected =
      centre + Eigen::Vector2d(std::cos(angle) * r.x() - std::sin(angle) * r.y(),
                               std::sin(angle) * r.x() + std::cos(angle) * r.y());
  EXPECT_NEAR(plant.pose().x, expected.x(), 1e-6);
  EXPECT_NEAR(plant.pose().y, expected.y(), 1e-6);
  EXPECT_NEAR(plant.pose().theta, wrap_angle(start.theta + angle), 1e-9);
  EXPECT_NEAR((Eigen::Vector2d(plant.pose().x, plant.pose().y) - centre).norm(),
              L / std::sin(steer), 1e-6);
}

TEST(Plant, ActuatorsAreRateLimitedAndLagged) {
  PlantOptions o = PlantOptions{}.noiseless();
  Plant plant(o, Pose2{}, nullptr);
  plant.command_drive(0.0, 1.0, false);  // beyond the limit: clamped
  plant.step(0.1);
  EXPECT_LE(plant.steer(), o.steer_rate_rad_s * 0.1 + 1e-12);
  run(plant, 5.0);
  EXPECT_NEAR(plant.steer(), o.max_steer_rad, 1e-6);
  // Small steps follow the first-order lag: 63 % after one time constant.
  Plant lag(o, Pose2{}, nullptr);
  lag.command_drive(0.0, 0.05, false);
  const int n = static_cast<int>(std::lround(o.steer_lag_s / kDt));
  for (int i = 0; i < n; ++i) lag.step(kDt);
  EXPECT_NEAR(lag.steer() / 0.05, 1.0 - std::exp(-1.0), 0.01);
  // Braking stops harder than coasting.
  Plant brake(o, Pose2{}, nullptr);
  brake.command_drive(1.0, 0.0, false);
  run(brake, 3.0);
  brake.command_drive(1.0, 0.0, true);
  run(brake, 0.5);
  EXPECT_NEAR(brake.speed(), 1.0 - o.brake_decel_mps2 * 0.5, 1e-9);
  run(brake, 1.0);
  EXPECT_EQ(brake.speed(), 0.0);
}

TEST(Plant, OdometryTravelErrorVarianceGrowsWithDistance) {
  // Moon et al. Eq. (3): sigma_s^2 proportional to s; default 1 % over 1 m.
  const PlantOptions o;
  const int runs = 400;
  const double distance = 4.0;
  double sum = 0.0;
  double sum2 = 0.0;
  for (int r = 0; r < runs; ++r) {
    PlantOptions ro = o;
    ro.seed = 1000 + static_cast<uint64_t>(r);
    Plant plant(ro, Pose2{}, nullptr);
    plant.command_drive(0.5, 0.0, false);
    while (plant.travel() < distance - 0.5 * 0.5 * 0.5) plant.step(kDt);
    plant.command_drive(0.0, 0.0, true);
    run(plant, 1.0);
    const double e = plant.odometry().travel_m - plant.travel();
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / runs;
  const double var = sum2 / runs - mean * mean;
  const double expected_var = o.travel_noise * o.travel_noise * distance;
  EXPECT_NEAR(std::sqrt(var / expected_var), 1.0, 0.15);
  EXPECT_NEAR(mean, 0.0, 4.0 * std::sqrt(expected_var / runs));
}

TEST(Plant, OdometryRotationErrorMatchesTheSteeringErrorModel) {
  // A turn integrated from the odometry stream as the daemon does (Moon et al. Eq. (1)):
  // its error has the spread predicted from the steering scale error (2 %, correlated
  // over steer_scale_corr_m), the travel noise and the white steering noise.
  const PlantOptions o;
  const double steer = 0.3;
  const double L = o.wheelbase_m;
  const int runs = 400;
  double sum = 0.0;
  double sum2 = 0.0;
  double distance = 0.0;
  for (int r = 0; r < runs; ++r) {
    PlantOptions ro = o;
    ro.seed = 5000 + static_cast<uint64_t>(r);
    Plant plant(ro, Pose2{}, nullptr);
    plant.command_drive(0.0, steer, false);
    run(plant, 3.0);
    plant.command_drive(0.5, steer, false);
    double theta_odo = 0.0;
    double last_travel = plant.odometry().travel_m;
    while (plant.travel() < 3.0) {
      plant.step(kDt);
      const double ds = plant.odometry().travel_m - last_travel;
      last_travel = plant.odometry().travel_m;
      theta_odo += ds * std::sin(plant.odometry().steer_rad) / L;
    }
    distance = plant.travel();
    const double theta_true = plant.travel() * std::sin(plant.steer()) / L;
    const double e = theta_odo - theta_true;
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / runs;
  const double var = sum2 / runs - mean * mean;
  // Variance of the mean of a Gauss-Markov process over D with correlation length l.
  const double D = distance;
  const double l = o.steer_scale_corr_m;
  const double g = 2.0 * (l / D) * (l / D) * (D / l - 1.0 + std::exp(-D / l));
  const double scale_part =
      std::pow(D * steer * std::cos(steer) / L, 2) * o.steer_scale_noise * o.steer_scale_noise * g;
  const double travel_part = std::pow(std::sin(steer) / L, 2) * o.travel_noise * o.travel_noise * D;
  const double white_part =
      D * 0.5 * kDt * std::pow(std::cos(steer) / L, 2) * o.steer_noise_rad * o.steer_noise_rad;
  const double expected_var = scale_part + travel_part + white_part;
  EXPECT_NEAR(std::sqrt(var / expected_var), 1.0, 0.15);
  // About 2 % of the rotation, as in Sim and Dudek 2003.
  const double rotation = D * std::sin(steer) / L;
  EXPECT_NEAR(std::sqrt(var) / rotation, 0.02, 0.008);
}

TEST(Plant, StopsAtContactAndCountsEachCollisionOnce) {
  const World w = parse_world(
      "[[wall]]\nfrom = [3.0, -5.0]\nto = [3.0, 5.0]\n[robot]\nstart = [0.0, 0.0, 0.0]\n",
      "wall.toml");
  const GroundTruth gt(w, Phase::kTeach);
  const PlantOptions o = PlantOptions{}.noiseless();
  Plant plant(o, Pose2{}, &gt);
  plant.command_drive(0.8, 0.0, false);
  run(plant, 10.0);
  EXPECT_EQ(plant.collisions(), 1u);
  EXPECT_TRUE(plant.in_contact());
  EXPECT_EQ(plant.speed(), 0.0);
  // The footprint's front edge stopped at the wall (within a fraction of one step).
  EXPECT_NEAR(plant.pose().x + o.front_overhang_m, 3.0, 0.01);
  EXPECT_LT(gt.clearance(plant.footprint()), 0.01);
  EXPECT_FALSE(gt.collides(plant.footprint()));
  // Backing off clears the contact; driving on again is a second collision.
  plant.command_drive(-0.3, 0.0, false);
  run(plant, 2.0);
  EXPECT_FALSE(plant.in_contact());
  EXPECT_LT(plant.pose().x, 2.7);
  plant.command_drive(0.5, 0.0, false);
  run(plant, 5.0);
  EXPECT_EQ(plant.collisions(), 2u);
}

TEST(Plant, PanHeadFollowsWithinRateAndRange) {
  PlantOptions o = PlantOptions{}.noiseless();
  Plant plant(o, Pose2{}, nullptr);
  plant.command_head(30.0 * kDeg, 20.0 * kDeg);
  run(plant, 1.0);
  EXPECT_NEAR(plant.pan(), 20.0 * kDeg, 1e-9);
  EXPECT_TRUE(plant.head().moving);
  EXPECT_NEAR(plant.head().rate_rad_s, 20.0 * kDeg, 1e-6);
  run(plant, 1.0);
  EXPECT_NEAR(plant.pan(), 30.0 * kDeg, 1e-9);
  EXPECT_FALSE(plant.head().moving);
  plant.command_head(170.0 * kDeg, 1000.0);  // beyond range and rate
  run(plant, 3.0);
  EXPECT_NEAR(plant.pan(), o.pan_limit_rad, 1e-9);
  EXPECT_TRUE(plant.head().at_limit);
  // Measurement noise on the reading, not on the truth.
  PlantOptions noisy;
  Plant n(noisy, Pose2{}, nullptr);
  double sum2 = 0.0;
  for (int i = 0; i < 2000; ++i) {
    n.step(kDt);
    sum2 += std::pow(n.head().pan_rad - n.pan(), 2);
  }
  EXPECT_NEAR(std::sqrt(sum2 / 2000), noisy.pan_noise_rad, 0.1 * noisy.pan_noise_rad);
}

TEST(Plant, SameSeedGivesIdenticalTrajectories) {
  const auto trace = [](uint64_t seed) {
    PlantOptions o;
    o.seed = seed;
    Plant plant(o, Pose2{}, nullptr);
    std::vector<double> out;
    for (int i = 0; i < 1000; ++i) {
      plant.command_drive(0.5, 0.2 * std::sin(i * 0.01), false);
      plant.step(kDt);
      out.push_back(plant.pose().x);
      out.push_back(plant.odometry().travel_m);
      out.push_back(plant.odometry().steer_rad);
    }
    return out;
  };
  EXPECT_EQ(trace(3), trace(3));
  EXPECT_NE(trace(3), trace(4));
}

}  // namespace
}  // namespace scooter::sim

namespace scooter::sim {
namespace {

TEST(Plant, RejectsInconsistentOptionsNamingTheOption) {
  PlantOptions o;
  o.length_m = 0.5;  // shorter than the wheelbase
  try {
    Plant plant(o, Pose2{}, nullptr);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("length_m"), std::string::npos) << e.what();
  }
  o = PlantOptions{};
  o.steer_scale_corr_m = 0.0;
  EXPECT_THROW(Plant(o, Pose2{}, nullptr), std::runtime_error);
}

}  // namespace
}  // namespace scooter::sim
