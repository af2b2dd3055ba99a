// The gaze stage runs in the loop: after construction select() and evaluate() must not
// allocate, for every policy and rule (this binary counts operator new, alloc_guard.hpp).
#include <gtest/gtest.h>

#include "planning/gaze/gaze_selector.hpp"
#include "tests/support/alloc_guard.hpp"
#include "tests/unit/gaze/gaze_scene.hpp"

namespace scooter::planning {
namespace {

using testing::kDeg;
using testing::pose;

TEST(GazeAllocation, SelectAndEvaluateDoNotAllocate) {
  testing::WallScene scene;
  const ObservableAreas areas(scene.map, scene.history, ViewModel(testing::stereo_params()), {});
  const ArcInfo arc{{1.0, -1.0}, 1.0, 90.0 * kDeg, -90.0 * kDeg};
  for (const auto policy : {GazePolicy::kPlanned, GazePolicy::kForward, GazePolicy::kSweep}) {
    GazeParams params;
    params.policy = policy;
    params.fuse_prior = policy == GazePolicy::kPlanned;
    GazeSelector selector(scene.map, areas, testing::stereo_params(), params);
    int64_t ticks = 0;
    const SearchDeadline deadline{
        1'000'000, [](const void* c) { return (*static_cast<int64_t*>(const_cast<void*>(c)))++; },
        &ticks};
    test::ExpectNoAllocations guard(to_string(policy));
    double pan = 0.0;
    for (int i = 0; i < 20; ++i) {
      GazeRequest request;
      request.viewpoint = pose(-1.0 + 0.3 * i, 0.1, 0.05 * i);
      request.current_pan_rad = pan;
      request.time_to_viewpoint_s = 0.5;
      request.time_s = 0.5 * i;
      request.entering_arc = i % 4 == 0 ? &arc : nullptr;
      const GazeChoice choice = selector.select(request, deadline);
      pan = choice.pan_rad;
      EXPECT_TRUE(std::isfinite(selector.evaluate(request.viewpoint, 0.0).log_det_u));
    }
    EXPECT_TRUE(std::isfinite(pan));
  }
}

}  // namespace
}  // namespace scooter::planning
