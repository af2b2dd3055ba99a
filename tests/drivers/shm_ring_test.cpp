// The shm:NAME frame ring in one process: round trip, newest-only with drop counting,
// restarts of the writer (re-attach, new geometry) and of the reader, a reader started
// before its writer, bad headers and wrong geometry refused with clear messages, a torn
// slot left by a writer that died mid-frame, and the stall watchdog.
#include <gtest/gtest.h>

#include <cstring>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

#include "drivers/mock/shm_frame_ring.hpp"
#include "drivers/mock/shm_frame_writer.hpp"
#include "drivers/mock/shm_object.hpp"
#include "drivers/mock/shm_stereo_camera.hpp"
#include "shm_ring_support.hpp"

namespace scooter::drivers {
namespace {

using mock::ShmCameraOptions;
using mock::ShmFrameWriter;
using mock::ShmRingGeometry;
using mock::ShmStereoCamera;
using testing::fill_pattern;
using testing::frame_is_whole;

constexpr int64_t kMs = 1'000'000;

class ShmRingTest : public ::testing::Test {
 protected:
  ShmRingTest() : name_(testing::unique_ring_name("ring")) { ShmFrameWriter::remove(name_); }
  ~ShmRingTest() override { ShmFrameWriter::remove(name_); }

  ShmRingGeometry geometry(int w = 37, int h = 21, int slots = 4) const { return {w, h, slots}; }
  ShmCameraOptions camera_options(int w = 37, int h = 21, int slots = 4) const {
    ShmCameraOptions o;
    o.name = name_;
    o.width = w;
    o.height = h;
    o.slots = slots;
    return o;
  }
  // Publishes the pattern frame for the writer's next sequence number.
  static void publish(ShmFrameWriter& writer) {
    const ShmRingGeometry& g = writer.geometry();
    cv::Mat left(g.height, g.width, CV_8UC1), right(g.height, g.width, CV_8UC1);
    const uint64_t k = writer.published();
    fill_pattern(left, k, 0);
    fill_pattern(right, k, 1);
    writer.publish(left, right, static_cast<int64_t>(k * 1000 + 7));
  }
  mock::ShmMapping map_ring() const {
    return mock::ShmMapping::open_existing(mock::shm_object_name("frames", name_), true);
  }
  std::string start_error(const ShmCameraOptions& options) {
    ShmStereoCamera camera(options);
    std::string error;
    if (camera.start(&error)) return "(started)";
    return error;
  }

  std::string name_;
};

TEST_F(ShmRingTest, RoundTripCarriesPixelsTimestampAndSequence) {
  ShmFrameWriter writer(name_, geometry());
  EXPECT_FALSE(writer.reattached());
  ShmStereoCamera camera(camera_options());
  std::string error;
  ASSERT_TRUE(camera.start(&error)) << error;
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  StereoFrame frame;
  EXPECT_FALSE(camera.latest(frame));  // nothing yet
  publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.left.cols, 37);
  EXPECT_EQ(frame.left.rows, 21);
  EXPECT_EQ(frame.sequence, 0U);
  EXPECT_TRUE(frame_is_whole(frame, 0));
  EXPECT_FALSE(camera.latest(frame));     // no new pair
  EXPECT_TRUE(frame_is_whole(frame, 0));  // and the old one is left as it was
  EXPECT_EQ(camera.stats().frames, 1U);
  EXPECT_EQ(camera.stats().dropped, 0U);
}

TEST_F(ShmRingTest, CopiesIntoTheCallersImagesWithoutReallocating) {
  ShmFrameWriter writer(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  StereoFrame frame;
  frame.left.create(21, 37, CV_8UC1);
  frame.right.create(21, 37, CV_8UC1);
  const uint8_t* left_data = frame.left.data;
  publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.left.data, left_data);
  EXPECT_TRUE(frame_is_whole(frame, 0));
}

TEST_F(ShmRingTest, ImagesWithStridesRoundTrip) {
  ShmFrameWriter writer(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  cv::Mat big_left(40, 50, CV_8UC1, cv::Scalar(0)), big_right(40, 50, CV_8UC1, cv::Scalar(0));
  cv::Mat left = big_left(cv::Rect(3, 5, 37, 21)), right = big_right(cv::Rect(1, 2, 37, 21));
  ASSERT_FALSE(left.isContinuous());
  fill_pattern(left, 0, 0);
  fill_pattern(right, 0, 1);
  writer.publish(left, right, 7);
  cv::Mat out_left(30, 60, CV_8UC1), out_right(30, 60, CV_8UC1);
  StereoFrame frame;
  frame.left = out_left(cv::Rect(2, 2, 37, 21));
  frame.right = out_right(cv::Rect(5, 1, 37, 21));
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_TRUE(frame_is_whole(frame, 0));
}

TEST_F(ShmRingTest, DeliversTheNewestPairAndCountsTheSupersededAsDropped) {
  ShmFrameWriter writer(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  StereoFrame frame;
  publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  for (int i = 0; i < 3; ++i) publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 3U);
  EXPECT_TRUE(frame_is_whole(frame, 3));
  EXPECT_EQ(camera.stats().dropped, 2U);
  for (int i = 0; i < 10; ++i) publish(writer);  // laps the 4 slots
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 13U);
  EXPECT_TRUE(frame_is_whole(frame, 13));
  EXPECT_EQ(camera.stats().dropped, 11U);
  EXPECT_EQ(camera.stats().frames, 3U);
  EXPECT_EQ(camera.torn_slots(), 0U);
}

TEST_F(ShmRingTest, RestartedWriterReattachesAndTheReaderReopens) {
  StereoFrame frame;
  auto writer = std::make_unique<ShmFrameWriter>(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  publish(*writer);
  publish(*writer);
  ASSERT_TRUE(camera.latest(frame));
  const uint64_t first_generation = camera.generation();
  writer.reset();  // the simulator exits
  camera.service(100 * kMs);
  EXPECT_FALSE(camera.latest(frame));

  writer = std::make_unique<ShmFrameWriter>(name_, geometry());  // and starts again
  EXPECT_TRUE(writer->reattached());
  EXPECT_EQ(writer->published(), 2U);
  EXPECT_FALSE(camera.latest(frame));  // the generation changed: re-open first
  EXPECT_EQ(camera.state(), CameraState::kLost);
  camera.service(110 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  EXPECT_EQ(camera.stats().reopens, 1U);
  EXPECT_NE(camera.generation(), first_generation);
  EXPECT_FALSE(camera.latest(frame));  // frame 1 was delivered before: not again
  publish(*writer);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 2U);  // sequence numbers continue across the restart
  EXPECT_TRUE(frame_is_whole(frame, 2));
}

TEST_F(ShmRingTest, WriterWithANewGeometryReplacesTheRingAndTheReaderRefusesIt) {
  StereoFrame frame;
  auto writer = std::make_unique<ShmFrameWriter>(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  publish(*writer);
  ASSERT_TRUE(camera.latest(frame));
  writer.reset();

  writer = std::make_unique<ShmFrameWriter>(name_, geometry(64, 48, 4));
  EXPECT_FALSE(writer->reattached());
  publish(*writer);
  camera.service(100 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kLost);
  EXPECT_NE(camera.last_error().find("wrong geometry: the ring holds 64x48, 4 slots, expected "
                                     "37x21, 4 slots"),
            std::string::npos)
      << camera.last_error();
  EXPECT_FALSE(camera.latest(frame));

  writer = std::make_unique<ShmFrameWriter>(name_, geometry());  // the right size again
  publish(*writer);
  camera.service(150 * kMs);  // within the backoff: not yet
  EXPECT_EQ(camera.state(), CameraState::kLost);
  camera.service(300 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 2U);
  EXPECT_TRUE(frame_is_whole(frame, 2));
}

TEST_F(ShmRingTest, RestartedReaderPicksUpTheNewestPair) {
  ShmFrameWriter writer(name_, geometry());
  StereoFrame frame;
  {
    ShmStereoCamera camera(camera_options());
    ASSERT_TRUE(camera.start(nullptr));
    publish(writer);
    ASSERT_TRUE(camera.latest(frame));
  }
  publish(writer);
  publish(writer);
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 2U);
  EXPECT_TRUE(frame_is_whole(frame, 2));
  EXPECT_EQ(camera.stats().dropped, 0U);  // frames before this reader are not its drops
}

TEST_F(ShmRingTest, ReaderStartedBeforeItsWriterWaitsForIt) {
  ShmStereoCamera camera(camera_options());
  std::string error;
  ASSERT_TRUE(camera.start(&error)) << error;
  EXPECT_EQ(camera.state(), CameraState::kLost);
  EXPECT_NE(camera.last_error().find("no ring yet"), std::string::npos) << camera.last_error();
  camera.service(0);
  EXPECT_EQ(camera.state(), CameraState::kLost);
  ShmFrameWriter writer(name_, geometry());
  publish(writer);
  camera.service(50 * kMs);  // backoff: the next attempt is at 100 ms
  EXPECT_EQ(camera.state(), CameraState::kLost);
  camera.service(100 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  EXPECT_EQ(camera.stats().reopens, 0U);  // a first open, not a re-open
  StereoFrame frame;
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_TRUE(frame_is_whole(frame, 0));
}

TEST_F(ShmRingTest, BadMagicIsRefused) {
  {
    auto m = mock::ShmMapping::create(mock::shm_object_name("frames", name_), 4096, 0600);
    std::memset(m.data(), 0x42, 4096);
  }
  const std::string error = start_error(camera_options());
  EXPECT_NE(error.find("/scooter-frames-" + name_ +
                       ": bad header: magic 0x4242424242424242, "
                       "expected 0x314d5246434f4353"),
            std::string::npos)
      << error;
}

TEST_F(ShmRingTest, OtherVersionIsRefused) {
  { ShmFrameWriter writer(name_, geometry()); }
  auto m = map_ring();
  ASSERT_TRUE(m);
  mock::ring_header(m.data())->version = 7;
  const std::string error = start_error(camera_options());
  EXPECT_NE(error.find("bad header: version 7"), std::string::npos) << error;
  EXPECT_NE(error.find("expected version 1"), std::string::npos) << error;
}

TEST_F(ShmRingTest, TooSmallObjectIsRefused) {
  { mock::ShmMapping::create(mock::shm_object_name("frames", name_), 16, 0600); }
  const std::string error = start_error(camera_options());
  EXPECT_NE(error.find("bad header: the object has 16 bytes"), std::string::npos) << error;
}

TEST_F(ShmRingTest, TruncatedRingIsRefused) {
  { ShmFrameWriter writer(name_, geometry()); }
  auto m = map_ring();
  ASSERT_TRUE(m);
  mock::ring_header(m.data())->total_bytes += 64;  // claims more than the object holds
  const std::string error = start_error(camera_options());
  EXPECT_NE(error.find("(truncated or corrupt)"), std::string::npos) << error;
}

TEST_F(ShmRingTest, WrongGeometryIsRefusedNamingBoth) {
  ShmFrameWriter writer(name_, geometry(37, 21, 4));
  std::string error = start_error(camera_options(36, 21, 4));
  EXPECT_NE(error.find("wrong geometry: the ring holds 37x21, 4 slots, expected 36x21, 4 slots"),
            std::string::npos)
      << error;
  error = start_error(camera_options(37, 20, 4));
  EXPECT_NE(error.find("expected 37x20, 4 slots"), std::string::npos) << error;
  error = start_error(camera_options(37, 21, 3));
  EXPECT_NE(error.find("expected 37x21, 3 slots"), std::string::npos) << error;
}

TEST_F(ShmRingTest, SlotLeftHalfWrittenByADeadWriterIsCountedAndSkipped) {
  ShmFrameWriter writer(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  StereoFrame frame;
  publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  publish(writer);
  {
    // Frame 1 as a writer would leave it, killed after marking the slot and publishing.
    auto m = map_ring();
    mock::ring_slot(m.data(), writer.geometry(), 1)->seq.store(2 * 1 + 1);
  }
  EXPECT_FALSE(camera.latest(frame));
  EXPECT_EQ(camera.torn_slots(), 1U);
  EXPECT_EQ(camera.stats().buffer_errors, 1U);
  EXPECT_TRUE(frame_is_whole(frame, 0));  // the caller's pair is untouched
  EXPECT_FALSE(camera.latest(frame));     // skipped, not retried forever
  EXPECT_EQ(camera.torn_slots(), 1U);
  publish(writer);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 2U);
  EXPECT_TRUE(frame_is_whole(frame, 2));
  EXPECT_EQ(camera.stats().dropped, 0U);
}

TEST_F(ShmRingTest, StallWatchdogNoticesAWriterThatStopped) {
  ShmFrameWriter writer(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  publish(writer);
  camera.service(0);
  camera.service(900 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  camera.service(1100 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStalled);
  EXPECT_EQ(camera.stats().stalls, 1U);
  camera.service(1200 * kMs);
  EXPECT_EQ(camera.stats().stalls, 1U);  // counted once per stall
  publish(writer);
  StereoFrame frame;
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
}

TEST_F(ShmRingTest, RingRemovedAndMadeAnewBehindAStalledReaderIsReopened) {
  auto writer = std::make_unique<ShmFrameWriter>(name_, geometry());
  ShmStereoCamera camera(camera_options());
  ASSERT_TRUE(camera.start(nullptr));
  publish(*writer);
  publish(*writer);
  camera.service(0);
  StereoFrame frame;
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 1U);
  writer.reset();
  ShmFrameWriter::remove(name_);  // e.g. rm /dev/shm/scooter-frames-*: numbering restarts
  writer = std::make_unique<ShmFrameWriter>(name_, geometry());
  publish(*writer);
  camera.service(2000 * kMs);
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  EXPECT_EQ(camera.stats().reopens, 1U);
  ASSERT_TRUE(camera.latest(frame));
  EXPECT_EQ(frame.sequence, 0U);
  EXPECT_TRUE(frame_is_whole(frame, 0));
}

TEST_F(ShmRingTest, WriterRefusesAnImageOfAnotherSize) {
  ShmFrameWriter writer(name_, geometry());
  cv::Mat left(21, 36, CV_8UC1), right(21, 37, CV_8UC1);
  try {
    writer.publish(left, right, 0);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("left image of 36x21 type 0: expected 37x21 CV_8UC1"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(writer.published(), 0U);
}

TEST_F(ShmRingTest, BadNamesAndGeometriesAreRefused) {
  EXPECT_THROW(ShmFrameWriter("a/b", geometry()), std::invalid_argument);
  try {
    ShmFrameWriter writer(name_, geometry(0, 21, 4));
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("geometry 0x21, 4 slots is out of range"),
              std::string::npos)
        << e.what();
  }
  ShmCameraOptions options = camera_options();
  options.slots = 65;
  EXPECT_THROW(ShmStereoCamera{options}, std::invalid_argument);
}

}  // namespace
}  // namespace scooter::drivers
