// The shm ring's seqlock under a real race: a writer thread laps a 2-slot ring as fast as
// it can while the reader takes frames. Every frame delivered must be whole (one sequence
// number in both images and the timestamp); the torn ones must be counted, not delivered.
// Labelled "concurrency": also runs under ThreadSanitizer.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "drivers/mock/shm_frame_writer.hpp"
#include "drivers/mock/shm_stereo_camera.hpp"
#include "shm_ring_support.hpp"

namespace scooter::drivers {
namespace {

using mock::ShmCameraOptions;
using mock::ShmFrameWriter;
using mock::ShmStereoCamera;

TEST(ShmRingConcurrency, TornSlotsAreDetectedAndNeverDelivered) {
  const std::string name = testing::unique_ring_name("race");
  ShmFrameWriter::remove(name);
  constexpr int kWidth = 160;
  constexpr int kHeight = 120;
  ShmFrameWriter writer(name, {kWidth, kHeight, 2});
  ShmCameraOptions options;
  options.name = name;
  options.width = kWidth;
  options.height = kHeight;
  options.slots = 2;
  ShmStereoCamera camera(options);
  ASSERT_TRUE(camera.start(nullptr));

  // Three patterns, frame k carrying pattern k % 3: frames k and k + 2, which share a slot,
  // differ, so a copy that mixes them is caught. The reader checks each frame against the
  // pattern its sequence number says.
  std::array<cv::Mat, 6> images;
  for (int i = 0; i < 6; ++i) {
    images[static_cast<size_t>(i)].create(kHeight, kWidth, CV_8UC1);
    testing::fill_pattern(images[static_cast<size_t>(i)], static_cast<uint64_t>(i / 2), i % 2);
  }
  std::atomic<bool> stop{false};
  std::thread writer_thread([&] {
    while (!stop.load(std::memory_order_relaxed)) {
      const uint64_t k = writer.published();
      const size_t p = static_cast<size_t>(k % 3) * 2;
      writer.publish(images[p], images[p + 1], static_cast<int64_t>(k * 1000 + 7));
    }
  });

  StereoFrame frame;
  uint64_t delivered = 0;
  uint64_t broken = 0;
  uint64_t last_sequence = 0;
  bool backwards = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline &&
         (camera.torn_slots() < 5 || delivered < 200)) {
    if (!camera.latest(frame)) continue;
    if (delivered > 0 && frame.sequence <= last_sequence) backwards = true;
    last_sequence = frame.sequence;
    ++delivered;
    const bool whole = testing::matches_pattern(frame.left, frame.sequence % 3, 0) &&
                       testing::matches_pattern(frame.right, frame.sequence % 3, 1) &&
                       frame.timestamp_ns == static_cast<int64_t>(frame.sequence * 1000 + 7);
    if (!whole) ++broken;
  }
  stop = true;
  writer_thread.join();

  EXPECT_EQ(broken, 0U) << "torn frames were delivered";
  EXPECT_FALSE(backwards);
  EXPECT_GE(delivered, 200U);
  EXPECT_GE(camera.torn_slots(), 5U) << "the race never tore a slot: the test proved nothing";
  EXPECT_EQ(camera.stats().buffer_errors, camera.torn_slots());
  EXPECT_EQ(camera.stats().frames, delivered);
  // Every frame from the first taken to the last is delivered, dropped or torn.
  RecordProperty("delivered", static_cast<int>(delivered));
  RecordProperty("torn", static_cast<int>(camera.torn_slots()));
  ShmFrameWriter::remove(name);
}

}  // namespace
}  // namespace scooter::drivers
