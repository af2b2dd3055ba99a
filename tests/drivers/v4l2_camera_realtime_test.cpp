// The V4L2 camera's steady state is real-time safe: once streaming and the caller's images
// exist, latest() and service() make no heap allocation (counted by replacing operator new)
// and no blocking call (counted by the fake), for GREY and YUYV, paired and side by side.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <functional>
#include <new>

#include "tests/drivers/v4l2_camera_test_support.hpp"

// The replacements pair malloc with free; GCC cannot see that new and delete are both ours.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<uint64_t> g_allocations{0};
}  // namespace

void* operator new(size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t size) {
  return operator new(size);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, size_t) noexcept {
  std::free(p);
}

namespace scooter::drivers::v4l2::fake {
namespace {

class RealtimeTest : public StereoFixture, public ::testing::WithParamInterface<int> {};

// Runs cycles of produce + service + latest; returns the allocations during the last ones.
uint64_t allocations_in_steady_state(V4l2StereoCamera& cam, StereoFrame& frame,
                                     const std::function<void(int64_t)>& produce) {
  int delivered = 0;
  for (int i = 0; i < 3; ++i) {  // warm-up: the caller's images get their size here
    produce(i * 50 * kMs);
    cam.service(i * 50 * kMs);
    delivered += cam.latest(frame) ? 1 : 0;
  }
  g_allocations = 0;
  for (int i = 3; i < 40; ++i) {
    const int64_t t = i * 50 * kMs;
    produce(t);  // the fake (test side) may allocate; only the driver's calls are counted
    g_counting = true;
    cam.service(t);
    delivered += cam.latest(frame) ? 1 : 0;
    g_counting = false;
  }
  EXPECT_EQ(delivered, 40);
  return g_allocations.load();
}

TEST_P(RealtimeTest, SteadyStateMakesNoAllocationNorBlockingCall) {
  const bool side_by_side = GetParam() >= 2;
  options.format = GetParam() % 2 == 0 ? CameraPixelFormat::kGrey : CameraPixelFormat::kYuyv;
  if (side_by_side) use_side_by_side();
  auto& cam = start();
  const auto produce = [&](int64_t t) {
    if (side_by_side) {
      wide.produce(t);
    } else {
      produce_pair(t, 1 * kMs);
    }
  };
  EXPECT_EQ(allocations_in_steady_state(cam, frame, produce), 0u);
  EXPECT_EQ(sys.blocking_calls(), 0);
  EXPECT_EQ(cam.stats().frames, 40u);
}

std::string case_name(const ::testing::TestParamInfo<int>& param) {
  static const char* const kNames[] = {"GreyPair", "YuyvPair", "GreySideBySide", "YuyvSideBySide"};
  return kNames[param.param];
}

INSTANTIATE_TEST_SUITE_P(Formats, RealtimeTest, ::testing::Values(0, 1, 2, 3), case_name);

}  // namespace
}  // namespace scooter::drivers::v4l2::fake
