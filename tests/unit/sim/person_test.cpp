// The simulated person: drives the shipped teach routes to their end without touching
// anything, within the steering limit, slower in corners, with the world's head behaviour.
#include "sim/person.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "sim/ground_truth.hpp"

namespace scooter::sim {
namespace {

std::string world_path(const char* name) {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return std::string(dir != nullptr ? dir : ".") + "/sim/worlds/" + name + ".toml";
}

double route_distance(const std::vector<Eigen::Vector2d>& route, const Eigen::Vector2d& p) {
  double d = 1e18;
  for (size_t i = 0; i + 1 < route.size(); ++i) {
    d = std::min(d, point_segment_distance(p, route[i], route[i + 1]));
  }
  return d;
}

struct Drive {
  double duration_s = 0.0;
  double max_steer = 0.0;
  double max_route_distance = 0.0;
  double min_speed_moving = 1e9;  // lowest speed while cruising between start and end
  double min_pan = 0.0;
  double max_pan = 0.0;
  double min_clearance = 1e9;
  Pose2 final_pose;
  uint64_t collisions = 0;
  bool finished = false;
  std::vector<double> xs;
};

Drive drive(const World& w, uint64_t seed) {
  const GroundTruth gt(w, Phase::kTeach);
  PlantOptions po;
  po.seed = seed;
  Plant plant(po, w.start, &gt);
  PersonOptions opt;
  opt.seed = seed;
  Person person(w.route, w.teach_speed_mps, w.teach_pan, po.wheelbase_m, po.max_steer_rad, opt);
  Drive d;
  constexpr double kDt = 0.01;
  for (int i = 0; i < 40000 && !person.finished(); ++i) {
    const PersonCommand c = person.update(plant.pose(), kDt);
    plant.command_drive(c.speed_mps, c.steer_rad, c.brake);
    plant.command_head(c.pan_target_rad, c.pan_rate_rad_s);
    plant.step(kDt);
    d.duration_s += kDt;
    d.max_steer = std::max(d.max_steer, std::abs(c.steer_rad));
    const Eigen::Vector2d p(plant.pose().x, plant.pose().y);
    d.max_route_distance = std::max(d.max_route_distance, route_distance(w.route, p));
    const double progress = person.progress_m();
    if (progress > 2.0 && progress < person.route_length_m() - 2.0) {
      d.min_speed_moving = std::min(d.min_speed_moving, plant.speed());
    }
    d.min_pan = std::min(d.min_pan, plant.pan());
    d.max_pan = std::max(d.max_pan, plant.pan());
    d.min_clearance = std::min(d.min_clearance, gt.clearance(plant.footprint()));
    d.xs.push_back(plant.pose().x);
  }
  d.finished = person.finished();
  d.final_pose = plant.pose();
  d.collisions = plant.collisions();
  return d;
}

TEST(Person, DrivesEveryShippedRouteToItsEndWithoutCollision) {
  for (const char* name : {"lab", "corridor", "partition", "exploration_room"}) {
    SCOPED_TRACE(name);
    const World w = load_world(world_path(name));
    const Drive d = drive(w, 1);
    EXPECT_TRUE(d.finished);
    EXPECT_EQ(d.collisions, 0u);
    EXPECT_GT(d.min_clearance, 0.05);
    EXPECT_LT((Eigen::Vector2d(d.final_pose.x, d.final_pose.y) - w.route.back()).norm(), 0.2);
    EXPECT_LE(d.max_steer, PlantOptions{}.max_steer_rad + 1e-12);
    // Close to the route but cutting corners like a person does.
    EXPECT_LT(d.max_route_distance, 0.9);
    EXPECT_GT(d.max_route_distance, 0.05);
  }
}

TEST(Person, SlowsDownForCornersAndSweepsTheHead) {
  const World w = load_world(world_path("lab"));  // pan = "sweep", two corners
  const Drive d = drive(w, 2);
  EXPECT_LT(d.min_speed_moving, 0.75 * w.teach_speed_mps);
  EXPECT_GT(d.min_speed_moving, 0.05);
  const double limit = PersonOptions{}.sweep_limit_rad;
  EXPECT_GT(d.max_pan, limit - 5.0 * kDeg);
  EXPECT_LT(d.min_pan, -limit + 5.0 * kDeg);
  EXPECT_LE(d.max_pan, limit + 1e-9);
}

TEST(Person, ForwardGazeKeepsTheHeadStraight) {
  const World w = load_world(world_path("partition"));  // pan = "forward"
  const Drive d = drive(w, 3);
  EXPECT_EQ(d.min_pan, 0.0);
  EXPECT_EQ(d.max_pan, 0.0);
}

TEST(Person, SameSeedGivesTheSameDrive) {
  const World w = load_world(world_path("lab"));
  EXPECT_EQ(drive(w, 5).xs, drive(w, 5).xs);
  EXPECT_NE(drive(w, 5).xs, drive(w, 6).xs);
}

}  // namespace
}  // namespace scooter::sim

namespace scooter::sim {
namespace {

TEST(Person, RejectsBadOptionsNamingThem) {
  PersonOptions o;
  o.lookahead_m = 0.0;
  try {
    Person p({{0.0, 0.0}, {1.0, 0.0}}, 0.5, PanMode::kForward, 0.9, 0.6, o);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("lookahead_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Person({}, 0.5, PanMode::kForward, 0.9, 0.6), std::runtime_error);
}

}  // namespace
}  // namespace scooter::sim
