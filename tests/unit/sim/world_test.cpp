// World files: the shipped worlds load, defaults follow DESIGN.md section 9, and every
// class of invalid file is refused with a message naming file, line and key.
#include "sim/world.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "sim/ground_truth.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

// A small valid room: 6 m x 4 m, one box, a route with one turn.
const std::string kRoom = R"(
name = "room"
[[wall]]
from = [0.0, 0.0]
to = [6.0, 0.0]
[[wall]]
from = [6.0, 0.0]
to = [6.0, 4.0]
[[wall]]
from = [6.0, 4.0]
to = [0.0, 4.0]
[[wall]]
from = [0.0, 4.0]
to = [0.0, 0.0]
[[box]]
center = [3.0, 2.5]
size = [1.0, 0.6]
height = 0.8
texture = "bricks"
[robot]
start = [1.0, 1.0, 0.0]
[teach]
route = [[1.0, 1.0], [5.0, 1.0], [5.0, 3.0]]
)";

// Expects parse_world(text) to throw a WorldError whose message contains every needle.
void expect_error(const std::string& text, std::initializer_list<std::string> needles) {
  try {
    (void)parse_world(text, "test.toml");
    FAIL() << "expected a WorldError";
  } catch (const WorldError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("test.toml", 0), 0u) << what;
    for (const auto& n : needles)
      EXPECT_NE(what.find(n), std::string::npos) << "'" << n << "' not in: " << what;
  }
}

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(WorldFile, EveryShippedWorldLoads) {
  for (const char* name :
       {"lab", "corridor", "partition", "partition_changed", "exploration_room"}) {
    SCOPED_TRACE(name);
    const World w = load_world(source_dir() + "/sim/worlds/" + name + ".toml");
    EXPECT_EQ(w.name, name);
    EXPECT_GE(w.walls.size(), 4u);
    EXPECT_GE(w.route.size(), 2u);
    // Textured surfaces: no world is all plain.
    int textured = 0;
    for (const Surface& s : w.surfaces(Phase::kTeach))
      textured += s.style.texture != Texture::kPlain;
    EXPECT_GT(textured, 4);
  }
}

TEST(WorldFile, LabMatchesKidonoLayout) {
  const World w = load_world(source_dir() + "/sim/worlds/lab.toml");
  double route = 0.0;
  for (size_t i = 1; i < w.route.size(); ++i) route += (w.route[i] - w.route[i - 1]).norm();
  EXPECT_NEAR(route, 12.0, 1.5);
  EXPECT_EQ(w.route.size(), 4u);  // two turns
  EXPECT_FALSE(w.moves.empty());
}

TEST(WorldFile, AppliesDocumentedDefaults) {
  const World w = parse_world(kRoom, "room.toml");
  EXPECT_DOUBLE_EQ(w.wall_height_m, 2.4);
  EXPECT_DOUBLE_EQ(w.light, 1.0);
  EXPECT_DOUBLE_EQ(w.floor_brightness, 0.35);
  EXPECT_DOUBLE_EQ(w.ceiling_brightness, 0.8);
  EXPECT_DOUBLE_EQ(w.walls[0].height_m, 2.4);
  EXPECT_EQ(w.walls[0].style.texture, Texture::kNoise);
  EXPECT_DOUBLE_EQ(w.walls[0].style.scale_m, 0.05);
  EXPECT_DOUBLE_EQ(w.walls[0].style.brightness, 0.6);
  EXPECT_DOUBLE_EQ(w.walls[0].style.contrast, 0.3);
  EXPECT_DOUBLE_EQ(w.boxes[0].height_m, 0.8);
  EXPECT_DOUBLE_EQ(w.teach_speed_mps, 0.5);
  EXPECT_EQ(w.teach_pan, PanMode::kSweep);
  EXPECT_EQ(w.goal, w.route.back());          // goal defaults to the last route point
  EXPECT_DOUBLE_EQ(w.repeat_light, w.light);  // no lighting change unless given
}

TEST(WorldFile, StartDefaultsToFirstRoutePointFacingTheFirstLeg) {
  const World w =
      parse_world(replace(kRoom, "[robot]\nstart = [1.0, 1.0, 0.0]\n", ""), "room.toml");
  EXPECT_DOUBLE_EQ(w.start.x, 1.0);
  EXPECT_DOUBLE_EQ(w.start.y, 1.0);
  EXPECT_NEAR(w.start.theta, 0.0, 1e-12);
}

TEST(WorldFile, BoxesMoveBetweenTeachAndRepeat) {
  const World w =
      parse_world(kRoom + "[repeat]\nlight = 0.6\n[[repeat.move]]\nbox = 0\noffset = [0.5, 0.2]\n",
                  "room.toml");
  EXPECT_DOUBLE_EQ(w.repeat_light, 0.6);
  const auto teach = w.surfaces(Phase::kTeach);
  const auto repeat = w.surfaces(Phase::kRepeat);
  ASSERT_EQ(teach.size(), 4u + 4u);
  EXPECT_EQ(teach[0].a, repeat[0].a);  // walls stay
  for (size_t i = 4; i < 8; ++i) {
    EXPECT_NEAR((repeat[i].a - teach[i].a).x(), 0.5, 1e-12);
    EXPECT_NEAR((repeat[i].a - teach[i].a).y(), 0.2, 1e-12);
    EXPECT_EQ(repeat[i].box, 0);
  }
  // Ground truth follows: a point inside the box only after it moved.
  EXPECT_EQ(GroundTruth(w, Phase::kTeach).box_containing({3.65, 2.5}), -1);
  EXPECT_EQ(GroundTruth(w, Phase::kRepeat).box_containing({3.65, 2.5}), 0);
}

TEST(WorldFile, BoxYawRotatesItsFaces) {
  const World w =
      parse_world(replace(kRoom, "height = 0.8", "height = 0.8\nyaw = 90.0"), "room.toml");
  const Rectangle r = w.box_rectangle(0, Phase::kTeach);
  EXPECT_TRUE(r.contains({3.0, 2.9}));   // 1.0 m now along y
  EXPECT_FALSE(r.contains({3.4, 2.5}));  // 0.6 m along x
}

TEST(WorldErrors, UnknownKeyNamesKeyAndLine) {
  expect_error(replace(kRoom, "name = \"room\"", "name = \"room\"\nwall_heigth = 2.0"),
               {"test.toml:3:", "wall_heigth", "unknown key"});
  expect_error(replace(kRoom, "texture = \"bricks\"", "texture = \"bricks\"\ncolour = 3"),
               {"box[0].colour", "unknown key"});
}

TEST(WorldErrors, WrongTypeNamesKeyAndExpectation) {
  expect_error(replace(kRoom, "name = \"room\"", "name = \"room\"\nlight = \"bright\""),
               {"test.toml:3:", "light", "expected a number"});
  expect_error(replace(kRoom, "center = [3.0, 2.5]", "center = [3.0]"),
               {"box[0].center", "expected an array of 2 numbers"});
  expect_error(replace(kRoom, "texture = \"bricks\"", "seed = 1.5"), {"box[0].seed", "integer"});
  expect_error(replace(kRoom, "name = \"room\"", "name = \"room\"\nfloor_brightness = 1.5"),
               {"floor_brightness", "out of range"});
}

TEST(WorldErrors, BadTextureName) {
  expect_error(replace(kRoom, "\"bricks\"", "\"marble\""),
               {"box[0].texture", "marble", "noise", "posters"});
}

TEST(WorldErrors, StartInsideAnObstacle) {
  expect_error(replace(kRoom, "start = [1.0, 1.0, 0.0]", "start = [3.1, 2.6, 0.0]"),
               {"robot.start", "inside box[0]"});
}

TEST(WorldErrors, StartCloserToAnObstacleThanHalfTheRobotWidth) {
  expect_error(replace(kRoom, "start = [1.0, 1.0, 0.0]", "start = [1.0, 0.2, 0.0]"),
               {"robot.start", "wall[0]", "half the robot width"});
  // The width is an option of the loader.
  WorldOptions narrow;
  narrow.robot_width_m = 0.3;
  EXPECT_NO_THROW(parse_world(replace(kRoom, "start = [1.0, 1.0, 0.0]", "start = [1.0, 0.2, 0.0]"),
                              "test.toml", narrow));
}

TEST(WorldErrors, RouteLegCrossingAWallOrABox) {
  expect_error(replace(kRoom, "[5.0, 3.0]]", "[7.0, 3.0]]"), {"teach.route", "crosses wall[1]"});
  expect_error(replace(kRoom, "[5.0, 3.0]]", "[1.0, 3.0]]"), {"teach.route", "crosses box[0]"});
}

TEST(WorldErrors, GoalInsideAnObstacle) {
  expect_error(kRoom + "[repeat]\ngoal = [3.0, 2.5]\n", {"repeat.goal", "inside box[0]"});
  // ... also when the box is moved onto the goal for repeat.
  expect_error(
      kRoom + "[repeat]\ngoal = [3.0, 1.6]\n[[repeat.move]]\nbox = 0\noffset = [0.0, -0.8]\n",
      {"repeat.goal", "inside box[0]"});
}

TEST(WorldErrors, MoveIndexOutOfRange) {
  expect_error(kRoom + "[[repeat.move]]\nbox = 3\noffset = [0.1, 0.0]\n",
               {"repeat.move[0].box", "out of range", "1 boxes"});
}

TEST(WorldErrors, EmptyRoute) {
  expect_error(replace(kRoom, "route = [[1.0, 1.0], [5.0, 1.0], [5.0, 3.0]]", "route = []"),
               {"teach.route", "empty route"});
}

TEST(WorldErrors, MissingFileAndSyntaxError) {
  try {
    (void)load_world("/nonexistent/world.toml");
    FAIL();
  } catch (const WorldError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/world.toml"), std::string::npos);
  }
  expect_error("name = \"x\"\n[[wall]\n", {"test.toml:2:", "syntax"});
}

TEST(GroundTruth, DistancesToTrueSurfaces) {
  const World w = parse_world(kRoom, "room.toml");
  const GroundTruth gt(w, Phase::kTeach);
  EXPECT_NEAR(gt.clearance(Eigen::Vector2d(1.0, 1.0)), 1.0, 1e-12);
  EXPECT_NEAR(gt.distance_to_surface(Eigen::Vector2d(3.0, 1.5)), 0.7, 1e-12);  // box face y=2.2
  // Above a 0.8 m box the nearest surface point is its top edge.
  EXPECT_NEAR(gt.distance_to_surface(Eigen::Vector3d(3.0, 2.2, 1.8)), 1.0, 1e-12);
  EXPECT_NEAR(gt.distance_to_surface(Eigen::Vector3d(3.0, 2.2, 0.5)), 0.0, 1e-12);
  // Footprints: touching counts as contact, clearance otherwise.
  EXPECT_NEAR(gt.clearance(Rectangle::from_center({1.0, 1.0}, {1.0, 0.6}, 0.0)), 0.5, 1e-12);
  EXPECT_TRUE(gt.collides(Rectangle::from_center({3.0, 2.0}, {1.0, 0.6}, 0.0)));
  EXPECT_TRUE(gt.collides(Rectangle::from_center({3.0, 2.5}, {0.2, 0.2}, 0.0)));  // inside
}

}  // namespace
}  // namespace scooter::sim

namespace scooter::sim {
namespace {

TEST(WorldErrors, GeometricErrorsNameTheLineOfTheKey) {
  expect_error(replace(kRoom, "start = [1.0, 1.0, 0.0]", "start = [3.1, 2.6, 0.0]"),
               {"test.toml:21: robot.start"});
  expect_error(replace(kRoom, "[5.0, 3.0]]", "[7.0, 3.0]]"), {"test.toml:23: teach.route[2]"});
}

}  // namespace
}  // namespace scooter::sim
