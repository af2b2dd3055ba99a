// The stereo stage is in the real-time path: after prepare() and one warm-up pair it must
// not allocate. This binary replaces the global operator new to count allocations made
// while processing (OpenCV's own buffers go through it too: cv::AutoBuffer uses new[]).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <functional>
#include <new>
#include <opencv2/imgproc.hpp>

#include "estimation/stereo_pipeline.hpp"
#include "tests/unit/estimation/stereo_scene.hpp"

// GCC sees the replaced operator delete inlined next to operator new and takes the
// malloc/free pair below for a mismatch; it is the replacement itself.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  return ::operator new(size);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

namespace scooter::estimation {
namespace {

long allocations_during(const std::function<void()>& f) {
  g_allocations = 0;
  g_counting = true;
  f();
  g_counting = false;
  return g_allocations.load();
}

StereoParams small_params() {
  StereoParams p;
  p.camera = testing::small_camera();
  return p;
}

TEST(StereoPipelineRealTime, ProcessDoesNotAllocateAfterWarmUp) {
  const StereoParams p = small_params();
  const testing::RenderedPair pair = testing::render(testing::random_room(3, 1.0), p.camera);
  cv::Mat left_bgr, right_bgr;
  cv::cvtColor(pair.left, left_bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(pair.right, right_bgr, cv::COLOR_GRAY2BGR);
  StereoPipeline pipeline(p);
  StereoObservation obs;
  pipeline.prepare(obs);
  pipeline.process(left_bgr, right_bgr, 0.0, 0, obs);  // warm-up
  const long grey = allocations_during([&] {
    for (int i = 0; i < 3; ++i) pipeline.process(pair.left, pair.right, 0.1 * i, i, obs);
  });
  const long colour = allocations_during([&] {
    for (int i = 0; i < 3; ++i) pipeline.process(left_bgr, right_bgr, 0.1 * i, i, obs);
  });
  const cv::Mat empty;
  const long refused = allocations_during([&] { pipeline.process(empty, pair.right, 0, 0, obs); });
  // Not covered: raw cameras. cv::remap allocates a few small buffers inside OpenCV per
  // call (4 per pair, measured), so the rectifying pipeline is not allocation-free yet.
  EXPECT_GT(pipeline.matcher().stats().matched, 1000);
  EXPECT_EQ(grey, 0);
  EXPECT_EQ(colour, 0);
  EXPECT_EQ(refused, 0);
}

}  // namespace
}  // namespace scooter::estimation
