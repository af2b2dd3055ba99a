// The per-cycle calls of the simulation (render, plant step, person update, ground-truth
// queries) do not allocate once set up: counted by a replaced global operator new.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "sim/ground_truth.hpp"
#include "sim/person.hpp"
#include "sim/plant.hpp"
#include "sim/renderer.hpp"

// Allocations since start (alloc_counter.cpp).
long allocation_count();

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

  const long before = allocation_count();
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
  EXPECT_EQ(allocation_count() - before, 0);
  EXPECT_GT(sink, 0.0);
  EXPECT_GT(plant.travel(), 1.0);
}

}  // namespace
}  // namespace scooter::sim
