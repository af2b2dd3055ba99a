// The per-cycle calls of the simulation (render, plant step, person update, ground-truth
// queries) do not allocate once set up: counted with a replaced global operator new.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>

#include "sim/ground_truth.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/renderer.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

namespace scooter::sim {
namespace {

TEST(SimRealtime, StepsRendersAndQueriesWithoutAllocating) {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  const World w = load_world(std::string(dir != nullptr ? dir : ".") + "/sim/worlds/lab.toml");
  const GroundTruth gt(w, Phase::kTeach);
  RenderOptions ro;
  ro.noise_sigma = 1.5;
  StereoRenderer renderer(w, Phase::kTeach, CameraModel{}, ro);
  Plant plant(PlantOptions{}, w.start, &gt);
  Person person(w.route, w.teach_speed_mps, w.teach_pan, plant.options().wheelbase_m,
                plant.options().max_steer_rad);
  cv::Mat left, right;
  StereoTruth truth;
  renderer.render(plant.pose(), 0.0, left, right, &truth);  // sizes the caller's buffers

  const long before = g_allocations.load();
  double sink = 0.0;
  for (int i = 0; i < 400; ++i) {
    const PersonCommand c = person.update(plant.pose(), 0.01);
    plant.command_drive(c.speed_mps, c.steer_rad, c.brake);
    plant.command_head(c.pan_target_rad, c.pan_rate_rad_s);
    plant.step(0.01);
    sink += gt.clearance(plant.footprint()) + gt.distance_to_surface(Eigen::Vector3d(5, 5, 1));
    if (i % 20 == 0) renderer.render(plant.pose(), plant.head().pan_rad, left, right, &truth);
  }
  renderer.set_phase(Phase::kRepeat);
  renderer.render(plant.pose(), 0.0, left, right, &truth);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(sink, 0.0);
  EXPECT_GT(plant.travel(), 1.0);
}

}  // namespace
}  // namespace scooter::sim
