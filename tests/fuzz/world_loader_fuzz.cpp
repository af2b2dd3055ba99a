// Fuzz target: the world file loader (DESIGN.md section 9). Any TOML text becomes a World
// or a WorldError naming the source, never another exception or a crash; a World that loads
// holds only finite numbers, a non-empty route, boxes of positive size, moves that refer to
// existing boxes, and yields walls + 4 faces per box as surfaces in both phases.
#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "sim/world.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

constexpr std::string_view kSource = "fuzz_world.toml";

bool finite(const Eigen::Vector2d& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y());
}

void check_world(const scooter::sim::World& w) {
  using scooter::sim::Phase;
  FUZZ_CHECK(std::isfinite(w.wall_height_m) && w.wall_height_m > 0.0, "wall height");
  FUZZ_CHECK(std::isfinite(w.light) && std::isfinite(w.repeat_light), "light is finite");
  FUZZ_CHECK(std::isfinite(w.floor_brightness) && std::isfinite(w.ceiling_brightness),
             "floor and ceiling brightness are finite");
  for (const auto& wall : w.walls) {
    FUZZ_CHECK(finite(wall.from) && finite(wall.to), "wall end points are finite");
    FUZZ_CHECK((wall.to - wall.from).norm() > 0.0, "a wall has a length");
    FUZZ_CHECK(std::isfinite(wall.height_m), "wall height is finite");
  }
  for (const auto& box : w.boxes) {
    FUZZ_CHECK(finite(box.center) && finite(box.size) && std::isfinite(box.yaw_rad),
               "box center, size and yaw are finite");
    FUZZ_CHECK(box.size.x() > 0.0 && box.size.y() > 0.0, "box extents are positive");
  }
  FUZZ_CHECK(std::isfinite(w.start.x) && std::isfinite(w.start.y) && std::isfinite(w.start.theta),
             "the start pose is finite");
  FUZZ_CHECK(!w.route.empty(), "the route has a point");
  for (const auto& p : w.route) FUZZ_CHECK(finite(p), "route points are finite");
  FUZZ_CHECK(finite(w.goal), "the goal is finite");
  FUZZ_CHECK(std::isfinite(w.teach_speed_mps), "the teach speed is finite");
  for (const auto& move : w.moves) {
    FUZZ_CHECK(move.box >= 0 && static_cast<size_t>(move.box) < w.boxes.size(),
               "a move refers to an existing box");
    FUZZ_CHECK(finite(move.offset), "a move offset is finite");
  }
  for (const Phase phase : {Phase::kTeach, Phase::kRepeat}) {
    const auto surfaces = w.surfaces(phase);
    FUZZ_CHECK(surfaces.size() == w.walls.size() + 4 * w.boxes.size(),
               "walls first, then four faces per box");
    for (const auto& s : surfaces) {
      FUZZ_CHECK(finite(s.a) && finite(s.b) && std::isfinite(s.height_m), "surfaces are finite");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const scooter::sim::World world = scooter::sim::parse_world(text, kSource);
    FUZZ_CHECK(world.source == kSource, "the world remembers its source");
    check_world(world);
    scooter::fuzz::note("loaded '%s': %zu walls, %zu boxes, %zu route points", world.name.c_str(),
                        world.walls.size(), world.boxes.size(), world.route.size());
  } catch (const scooter::sim::WorldError& e) {
    FUZZ_CHECK(std::string_view(e.what()).starts_with(kSource), "what() starts with the source");
    scooter::fuzz::note("refused: %s", e.what());
  }
  // Any other exception escapes: libFuzzer reports it as a crash (std::terminate).
  return 0;
}
