// The V4L2 stereo camera under the faults a real camera shows: error-flagged and truncated
// buffers, ENODEV mid-stream with reopen and backoff, a stalled camera and the watchdog,
// EINTR and EAGAIN, fewer buffers than asked.
#include <gtest/gtest.h>

#include "tests/drivers/v4l2_camera_test_support.hpp"

namespace scooter::drivers::v4l2::fake {
namespace {

using FaultTest = StereoFixture;
using ::testing::HasSubstr;

TEST_F(FaultTest, ErrorFlaggedBufferIsCountedAndRequeued) {
  auto& cam = start();
  left.next_frame_error = true;
  produce_pair(0);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.stats().buffer_errors, 1u);
  EXPECT_EQ(cam.device_stats(0).buffer_errors, 1u);
  EXPECT_EQ(cam.device_stats(1).buffer_errors, 0u);
  EXPECT_EQ(left.count(BufferState::kQueued), 4u);  // back with the driver
  produce_pair(50 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 1), 0);
  EXPECT_EQ(pattern_mismatches(frame.right, 1), 0);
  EXPECT_EQ(cam.stats().pairing_failures, 1u);  // right frame 0 lost its partner
}

TEST_F(FaultTest, TruncatedBufferIsCountedAndRequeued) {
  auto& cam = start();
  right.next_frame_bytes = kWidth * kHeight / 2;
  produce_pair(0);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.stats().buffer_errors, 1u);
  EXPECT_EQ(cam.device_stats(1).buffer_errors, 1u);
  EXPECT_EQ(right.count(BufferState::kQueued), 4u);
  produce_pair(50 * kMs);
  EXPECT_TRUE(cam.latest(frame));
}

TEST_F(FaultTest, UnpluggedCameraIsClosedReportedAndReopenedWithBackoff) {
  auto& cam = start();
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  left.unplug();
  produce_pair(50 * kMs);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.state(), CameraState::kLost);
  EXPECT_THAT(cam.last_error(), HasSubstr("/dev/video0"));
  EXPECT_THAT(cam.last_error(), HasSubstr("ENODEV"));
  // Both devices let go: nothing mapped, nothing open, the right one stopped.
  EXPECT_EQ(sys.open_fds(), 0u);
  EXPECT_EQ(sys.mappings(), 0u);
  EXPECT_FALSE(right.streaming());

  cam.service(100 * kMs);  // schedules the first retry one backoff later
  EXPECT_EQ(cam.next_reopen_ns(), 200 * kMs);
  cam.service(150 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kLost);
  cam.service(200 * kMs);  // still unplugged: fails, backoff doubles
  EXPECT_EQ(cam.state(), CameraState::kLost);
  EXPECT_THAT(cam.last_error(), HasSubstr("/dev/video0: cannot open"));
  EXPECT_EQ(cam.next_reopen_ns(), 400 * kMs);
  cam.service(400 * kMs);
  EXPECT_EQ(cam.next_reopen_ns(), 800 * kMs);
  cam.service(800 * kMs);
  EXPECT_EQ(cam.next_reopen_ns(), 1'200 * kMs);  // capped at reopen_backoff_max_ms
  EXPECT_EQ(cam.stats().reopens, 0u);
  EXPECT_EQ(sys.open_fds(), 0u);  // failed attempts leave nothing open

  left.replug();
  cam.service(1'199 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kLost);
  cam.service(1'200 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  EXPECT_EQ(cam.stats().reopens, 1u);
  EXPECT_TRUE(left.streaming());
  EXPECT_TRUE(right.streaming());
  produce_pair(1'250 * kMs);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);  // a fresh device starts at sequence 0
  EXPECT_EQ(cam.stats().frames, 2u);
}

TEST_F(FaultTest, BackoffStartsAgainAfterASuccessfulReopen) {
  auto& cam = start();
  left.unplug();
  EXPECT_FALSE(cam.latest(frame));
  cam.service(0);
  cam.service(100 * kMs);  // fails: next 300
  EXPECT_EQ(cam.next_reopen_ns(), 300 * kMs);
  left.replug();
  cam.service(300 * kMs);
  ASSERT_EQ(cam.state(), CameraState::kStreaming);
  left.unplug();
  cam.service(350 * kMs);  // notices the loss while draining
  ASSERT_EQ(cam.state(), CameraState::kLost);
  cam.service(360 * kMs);
  EXPECT_EQ(cam.next_reopen_ns(), 460 * kMs);  // the first backoff again
}

TEST_F(FaultTest, DeviceLostWhileRequeueingIsHandledLikeAnUnplug) {
  auto& cam = start();
  left.injected[VIDIOC_QBUF] = {ENODEV};
  produce_pair(0);
  EXPECT_TRUE(cam.latest(frame));  // the pair is delivered, then the re-queue fails
  EXPECT_EQ(cam.state(), CameraState::kLost);
  EXPECT_THAT(cam.last_error(), HasSubstr("VIDIOC_QBUF"));
  cam.service(0);
  cam.service(100 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  EXPECT_EQ(cam.stats().reopens, 1u);
}

TEST_F(FaultTest, WatchdogMarksAStalledCameraAndClearsWhenFramesReturn) {
  auto& cam = start();
  cam.service(0);
  produce_pair(10 * kMs);
  cam.service(50 * kMs);
  cam.service(500 * kMs);  // 450 ms since the last frame: not yet
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  cam.service(551 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStalled);
  EXPECT_EQ(cam.stats().stalls, 1u);
  cam.service(2'000 * kMs);
  EXPECT_EQ(cam.stats().stalls, 1u);  // one stall, however long
  produce_pair(2'010 * kMs);
  cam.service(2'050 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 1), 0);
}

TEST_F(FaultTest, OneStalledCameraOfTwoStallsThePairAndIsCountedAsFailures) {
  auto& cam = start();
  cam.service(0);
  for (int i = 1; i <= 10; ++i) {
    left.produce(i * 50 * kMs);  // the right camera has stopped
    cam.service(i * 50 * kMs);
  }
  EXPECT_EQ(cam.state(), CameraState::kStreaming);  // 500 ms: not yet over the timeout
  left.produce(550 * kMs);
  cam.service(550 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStalled);
  EXPECT_EQ(cam.stats().stalls, 1u);
  EXPECT_FALSE(cam.latest(frame));
  EXPECT_EQ(cam.stats().pairing_failures, 8u);  // 11 left frames, the newest 3 still held
  EXPECT_EQ(left.frames_lost(), 0u);            // the left one keeps streaming
  EXPECT_EQ(cam.stats().frames, 0u);
  right.produce(600 * kMs);
  left.produce(600 * kMs);
  cam.service(600 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  EXPECT_TRUE(cam.latest(frame));
}

TEST_F(FaultTest, InterruptedCallsAreRetried) {
  auto& cam = start();
  left.injected[VIDIOC_DQBUF] = {EINTR, EINTR, EINTR};
  right.injected[VIDIOC_QBUF] = {EINTR};
  sys.poll_errors = {EINTR, EINTR};
  produce_pair(0);
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(right.count(BufferState::kQueued), 4u);
  EXPECT_EQ(cam.stats().buffer_errors, 0u);
}

TEST_F(FaultTest, EagainMeansNotYetAndTheFrameComesNextTime) {
  auto& cam = start();
  left.injected[VIDIOC_DQBUF] = {EAGAIN};
  produce_pair(0);
  EXPECT_FALSE(cam.latest(frame));
  ASSERT_TRUE(cam.latest(frame));
  EXPECT_EQ(pattern_mismatches(frame.left, 0), 0);
  EXPECT_EQ(cam.stats().pairing_failures, 0u);
}

TEST_F(FaultTest, FewerBuffersThanAskedAreUsed) {
  left.max_buffers = 3;
  right.max_buffers = 2;
  auto& cam = start();
  EXPECT_EQ(cam.device(0).buffer_count(), 3);
  EXPECT_EQ(cam.device(1).buffer_count(), 2);
  for (int i = 0; i < 10; ++i) {
    produce_pair(i * 50 * kMs);
    cam.service(i * 50 * kMs);
    ASSERT_TRUE(cam.latest(frame)) << "pair " << i;
    EXPECT_EQ(pattern_mismatches(frame.right, static_cast<uint32_t>(i)), 0);
  }
  EXPECT_EQ(left.frames_lost() + right.frames_lost(), 0u);
}

TEST_F(FaultTest, TooFewBuffersIsAnErrorNamingTheDevice) {
  right.max_buffers = 1;
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("/dev/video2"));
  EXPECT_THAT(error, HasSubstr("granted 1 of 4 buffers asked, at least 2"));
  EXPECT_EQ(sys.open_fds(), 0u);
}

TEST_F(FaultTest, MissingDeviceIsAnErrorNamingIt) {
  options.devices = {"/dev/video0", "/dev/v4l/by-path/nothing-video-index0"};
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/v4l/by-path/nothing-video-index0: cannot open"));
  EXPECT_THAT(error, HasSubstr("No such file or directory"));
  EXPECT_EQ(sys.open_fds(), 0u);
}

TEST_F(FaultTest, AFailedStreamOnLeavesNothingOpenOrMapped) {
  right.injected[VIDIOC_STREAMON] = {EIO};
  const std::string error = start_error();
  EXPECT_THAT(error, HasSubstr("camera /dev/video2 (Right Camera): VIDIOC_STREAMON failed"));
  EXPECT_THAT(error, HasSubstr("Input/output error"));
  EXPECT_FALSE(left.streaming());
  EXPECT_EQ(left.buffer_count(), 0u);
  EXPECT_EQ(sys.open_fds(), 0u);
  EXPECT_EQ(sys.mappings(), 0u);
}

TEST_F(FaultTest, AReopenThatFailsHalfwayRetriesWithBackoff) {
  auto& cam = start();
  left.unplug();
  EXPECT_FALSE(cam.latest(frame));
  left.replug();
  left.injected[VIDIOC_REQBUFS] = {EBUSY};  // e.g. another process holds the camera
  cam.service(0);
  cam.service(100 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kLost);
  EXPECT_THAT(cam.last_error(), HasSubstr("VIDIOC_REQBUFS 4 mmap buffers refused"));
  EXPECT_EQ(sys.open_fds(), 0u);
  cam.service(300 * kMs);
  EXPECT_EQ(cam.state(), CameraState::kStreaming);
  produce_pair(350 * kMs);
  EXPECT_TRUE(cam.latest(frame));
}

}  // namespace
}  // namespace scooter::drivers::v4l2::fake
