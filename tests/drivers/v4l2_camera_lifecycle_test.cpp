// The V4L2 stereo camera's streaming lifecycle against two fake devices: start, pairing by
// timestamp, newest pair only, statistics, side-by-side split, camera trigger, stop.
#include <gtest/gtest.h>

#include "tests/drivers/v4l2_camera_test_support.hpp"

namespace scooter::drivers::v4l2::fake {
namespace {

using LifecycleTest = StereoFixture;

TEST_F(LifecycleTest, StartNegotiatesMapsAndQueuesEveryBuffer) {
  auto& cam = start();
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  for (FakeV4l2Device* device : {&left, &right}) {
    EXPECT_TRUE(device->streaming());
    EXPECT_EQ(device->fourcc(), V4L2_PIX_FMT_GREY);
    EXPECT_EQ(device->width(), kWidth);
    EXPECT_EQ(device->height(), kHeight);
    EXPECT_EQ(device->buffer_count(), 4u);
    EXPECT_EQ(device->count(BufferState::kQueued), 4u);
    EXPECT_DOUBLE_EQ(device->frame_rate(), 20.0);
  }
  EXPECT_EQ(sys.mappings(), 8u);
  EXPECT_EQ(sys.open_fds(), 2u);
  EXPECT_EQ(cam.width(), static_cast<int>(kWidth));
  EXPECT_EQ(cam.height(), static_cast<int>(kHeight));
  EXPECT_DOUBLE_EQ(cam.device(0).frame_rate(), 20.0);
}

TEST_F(LifecycleTest, DeliversAPairOnceWithItsPixelsTimestampAndSequence) {
  auto& cam = start();
  EXPECT_FALSE(cam.latest(frame));  // nothing captured yet
  produce_pair(1'000 * kMs, 2 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  ASSERT_EQ(frame.left.size(), cv::Size(kWidth, kHeight));
  ASSERT_EQ(frame.right.type(), CV_8UC1);
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 0), 0);
  EXPECT_EQ(frame.timestamp_ns, 1'001 * kMs);  // the middle of the two exposures
  EXPECT_EQ(frame.sequence, 1u);
  EXPECT_FALSE(cam.latest(frame));  // taken: no new pair
  EXPECT_EQ(cam.stats().frames, 1u);
  EXPECT_EQ(cam.stats().dropped, 0u);
  // Both buffers went back to their drivers.
  EXPECT_EQ(left.count(BufferState::kQueued), 4u);
  EXPECT_EQ(right.count(BufferState::kQueued), 4u);
}

TEST_F(LifecycleTest, ReusesTheCallersImagesWithoutReallocating) {
  auto& cam = start();
  frame.left.create(kHeight, kWidth, CV_8UC1);
  frame.right.create(kHeight, kWidth, CV_8UC1);
  const uint8_t* left_data = frame.left.data;
  const uint8_t* right_data = frame.right.data;
  for (int i = 0; i < 5; ++i) {
    produce_pair(i * 50 * kMs);
    ASSERT_TRUE(cam.latest(frame));
    EXPECT_EQ(pattern_mismatches(frame.left, static_cast<uint32_t>(i)), 0);
  }
  EXPECT_EQ(frame.left.data, left_data);
  EXPECT_EQ(frame.right.data, right_data);
}

TEST_F(LifecycleTest, KeepsOnlyTheNewestPairAndCountsTheDropped) {
  auto& cam = start();
  for (int i = 0; i < 3; ++i) produce_pair(i * 50 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 2), 0);  // frame 2, not 0 or 1
  EXPECT_EQ(pattern_mismatches(frame.right, 2), 0);
  EXPECT_EQ(frame.sequence, 3u);  // the third pair captured
  EXPECT_EQ(frame.timestamp_ns, 100 * kMs);
  EXPECT_EQ(cam.stats().frames, 1u);
  EXPECT_EQ(cam.stats().dropped, 2u);
  EXPECT_EQ(cam.stats().pairing_failures, 0u);
  EXPECT_EQ(left.count(BufferState::kQueued), 4u);
}

TEST_F(LifecycleTest, ServiceKeepsBuffersCirculatingWhenNobodyTakesPairs) {
  auto& cam = start();
  // Twenty frames on four buffers: service() must pair and re-queue, or the driver starves.
  for (int i = 0; i < 20; ++i) {
    produce_pair(i * 50 * kMs);
    cam.service(i * 50 * kMs);
  }
  EXPECT_EQ(left.frames_lost(), 0u);
  EXPECT_EQ(right.frames_lost(), 0u);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 19), 0);
  EXPECT_EQ(frame.sequence, 20u);
  EXPECT_EQ(cam.stats().dropped, 19u);
}

TEST_F(LifecycleTest, KernelDropsShowAsSequenceGaps) {
  auto& cam = start();
  for (int i = 0; i < 10; ++i) produce_pair(i * 50 * kMs);  // only 4 buffers: 6 lost
  EXPECT_EQ(left.frames_lost(), 6u);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 3), 0);
  produce_pair(10 * 50 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 10), 0);
  EXPECT_EQ(cam.device_stats(0).sequence_gaps, 6u);
  EXPECT_EQ(cam.device_stats(1).sequence_gaps, 6u);
  EXPECT_EQ(cam.device_stats(0).last_sequence, 10u);
  EXPECT_EQ(cam.device_stats(0).frames, 5u);
}

TEST_F(LifecycleTest, StopStreamsOffUnmapsAndCloses) {
  auto& cam = start();
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  produce_pair(50 * kMs);  // held by the driver at stop
  cam.service(50 * kMs);
  cam.stop();
  EXPECT_EQ(cam.state(), CameraState::kStopped);
  EXPECT_FALSE(left.streaming());
  EXPECT_FALSE(right.streaming());
  EXPECT_EQ(left.buffer_count(), 0u);  // REQBUFS(0) after munmap freed them
  EXPECT_EQ(sys.mappings(), 0u);
  EXPECT_EQ(sys.open_fds(), 0u);
  EXPECT_FALSE(cam.latest(frame));
  // And it starts again.
  std::string error;
  ASSERT_TRUE(cam.start(&error)) << error;
  produce_pair(100 * kMs);
  ASSERT_TRUE(cam.latest(frame));
}

TEST_F(LifecycleTest, SideBySideDeviceIsSplitIntoLeftAndRight) {
  use_side_by_side();
  auto& cam = start();
  EXPECT_EQ(wide.width(), 2 * kWidth);
  EXPECT_EQ(cam.device_count(), 1u);
  wide.produce(5 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  ASSERT_EQ(frame.left.size(), cv::Size(kWidth, kHeight));
  ASSERT_EQ(frame.right.size(), cv::Size(kWidth, kHeight));
  EXPECT_EQ(pattern_mismatches(frame.left, 0, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 0, kWidth), 0);
  EXPECT_EQ(frame.timestamp_ns, 5 * kMs);
  EXPECT_EQ(frame.sequence, 1u);
}

TEST_F(LifecycleTest, SideBySideKeepsOnlyTheNewestFrame) {
  use_side_by_side();
  auto& cam = start();
  for (int i = 0; i < 3; ++i) wide.produce(i * 50 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 2, 0), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 2, kWidth), 0);
  EXPECT_EQ(frame.sequence, 3u);
  EXPECT_EQ(cam.stats().dropped, 2u);
  EXPECT_EQ(wide.count(BufferState::kQueued), 4u);
}

TEST_F(LifecycleTest, PairsWithinToleranceAndCountsFramesThatFindNoPartner) {
  auto& cam = start();
  // The right camera misses every other frame: the lone left frames fail to pair.
  for (int i = 0; i < 6; ++i) {
    left.produce(i * 50 * kMs);
    if (i % 2 == 0) right.produce(i * 50 * kMs + 4 * kMs);  // within 5 ms
    cam.service(i * 50 * kMs);
  }
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 4), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 2), 0);  // right's third frame
  EXPECT_EQ(cam.stats().pairing_failures, 2u);       // left frames 1 and 3; 5 may still pair
  EXPECT_EQ(cam.stats().dropped, 2u);
}

TEST_F(LifecycleTest, AFallingBehindCameraPairsNothingUntilItCatchesUp) {
  auto& cam = start();
  int delivered = 0;
  for (int i = 0; i < 6; ++i) {
    produce_pair(i * 50 * kMs, 20 * kMs);  // 20 ms late, tolerance 5 ms
    delivered += cam.latest(frame) ? 1 : 0;
  }
  EXPECT_EQ(delivered, 0);
  EXPECT_GE(cam.stats().pairing_failures, 10u);
  EXPECT_EQ(cam.stats().frames, 0u);
  // Buffers never pile up while nothing pairs.
  EXPECT_GE(left.count(BufferState::kQueued), 2u);
  EXPECT_GE(right.count(BufferState::kQueued), 2u);
  produce_pair(1'000 * kMs, 1 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 6), 0);
}

class RecordingGpio final : public GpioLines {
 public:
  explicit RecordingGpio(bool has_trigger) : has_trigger_(has_trigger) {}
  size_t poll_events(std::span<GpioEvent>, int64_t) override { return 0; }
  bool active(GpioLine) const override { return false; }
  void set(GpioLine line, bool level) override {
    if (line == GpioLine::kCameraTrigger) levels.push_back(level);
  }
  bool has(GpioLine line) const override {
    return line == GpioLine::kCameraTrigger && has_trigger_;
  }
  std::vector<bool> levels;

 private:
  bool has_trigger_;
};

TEST_F(LifecycleTest, PulsesTheCameraTriggerOncePerFramePeriod) {
  RecordingGpio gpio(true);
  camera = std::make_unique<V4l2StereoCamera>(options, sys, &gpio);
  std::string error;
  ASSERT_TRUE(camera->start(&error)) << error;
  for (int t = 0; t <= 200; t += 10) camera->service(t * kMs);  // 20 fps: every 50 ms
  EXPECT_EQ(camera->trigger_pulses(), 5u);                      // 0, 50, 100, 150, 200
  ASSERT_EQ(gpio.levels.size(), 10u);
  for (size_t i = 0; i < gpio.levels.size(); ++i) EXPECT_EQ(gpio.levels[i], i % 2 == 0);
  camera->stop();
  camera->service(300 * kMs);
  EXPECT_EQ(camera->trigger_pulses(), 5u);  // not while stopped
}

TEST_F(LifecycleTest, LeavesAnUnconfiguredTriggerLineAlone) {
  RecordingGpio gpio(false);
  camera = std::make_unique<V4l2StereoCamera>(options, sys, &gpio);
  std::string error;
  ASSERT_TRUE(camera->start(&error)) << error;
  for (int t = 0; t <= 200; t += 10) camera->service(t * kMs);
  EXPECT_EQ(camera->trigger_pulses(), 0u);
  EXPECT_TRUE(gpio.levels.empty());
}

}  // namespace
}  // namespace scooter::drivers::v4l2::fake
