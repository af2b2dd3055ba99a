// The simulated world: the TOML world file of DESIGN.md section 9 (walls, boxes, start,
// teach route, repeat goal, light change, moved boxes), validated with errors that name
// file, line and key, and the true surfaces it yields for the teach and the repeat phase.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "sim/geometry.hpp"

namespace scooter::sim {

enum class Texture : uint8_t { kNoise, kStripes, kBricks, kChecker, kPlain, kPosters };

// "noise" -> kNoise etc.; false for an unknown name.
bool parse_texture(std::string_view name, Texture* out);
std::string_view texture_name(Texture t);

// How a surface looks: a procedural texture fixed to it.
struct SurfaceStyle {
  Texture texture = Texture::kNoise;
  uint64_t seed = 1;
  double scale_m = 0.05;    // feature size
  double brightness = 0.6;  // mean grey, 0..1
  double contrast = 0.3;    // 0..1
};

struct WallSpec {
  Eigen::Vector2d from = Eigen::Vector2d::Zero();
  Eigen::Vector2d to = Eigen::Vector2d::Zero();
  double height_m = 2.4;
  SurfaceStyle style;
};

struct BoxSpec {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  Eigen::Vector2d size = Eigen::Vector2d::Zero();  // along x and y before rotation
  double yaw_rad = 0.0;
  double height_m = 2.4;
  SurfaceStyle style;
};

struct BoxMove {
  int box = 0;  // index into World::boxes
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();
};

enum class PanMode : uint8_t { kSweep, kForward };

enum class Phase : uint8_t { kTeach, kRepeat };

// One true vertical surface: a rectangle standing on the floor over segment a-b.
// Texture coordinates: u = distance from a along a-b, v = height above the floor.
struct Surface {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  double height_m = 0.0;
  SurfaceStyle style;
  int wall = -1;  // index into World::walls, or -1
  int box = -1;   // index into World::boxes, or -1
  int face = -1;  // 0..3 for a box face
};

struct WorldOptions {
  double robot_width_m = 0.6;  // the start pose must keep half of it from every obstacle
};

// A world file could not be read or is invalid; what() names file, line and key.
class WorldError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct World {
  std::string source;  // file the world was read from (or the name given to parse_world)
  std::string name;
  double wall_height_m = 2.4;
  double light = 1.0;
  double floor_brightness = 0.35;
  double ceiling_brightness = 0.8;
  std::vector<WallSpec> walls;
  std::vector<BoxSpec> boxes;
  Pose2 start;                         // [robot] start (heading in rad here)
  std::vector<Eigen::Vector2d> route;  // [teach] route
  double teach_speed_mps = 0.5;
  PanMode teach_pan = PanMode::kSweep;
  Eigen::Vector2d goal = Eigen::Vector2d::Zero();  // [repeat] goal
  double repeat_light = 1.0;
  std::vector<BoxMove> moves;  // [[repeat.move]]

  // The box rectangle in a phase (moved for repeat).
  Rectangle box_rectangle(size_t index, Phase phase) const;
  // Every true surface: walls first (in file order), then four faces per box.
  std::vector<Surface> surfaces(Phase phase) const;
  double light_in(Phase phase) const { return phase == Phase::kTeach ? light : repeat_light; }
};

// Reads and validates a world file. Throws WorldError.
World load_world(const std::filesystem::path& file, const WorldOptions& options = {});
// The same from text; source names it in messages.
World parse_world(std::string_view toml_text, std::string_view source,
                  const WorldOptions& options = {});

// Poses every `step_m` metres along the teach route, each heading along its leg (the poses
// benches and tests render from; the person of sim/person.hpp drives the route itself).
std::vector<Pose2> route_poses(const World& world, double step_m);

}  // namespace scooter::sim
