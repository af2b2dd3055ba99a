// The shm ring between two processes (fork): a writer process publishes frames that the
// reader here takes; the writer exits and a new writer process re-attaches, and the reader
// re-opens on its own and goes on receiving whole frames with increasing sequence numbers.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <thread>

#include "drivers/mock/shm_frame_writer.hpp"
#include "drivers/mock/shm_stereo_camera.hpp"
#include "shm_ring_support.hpp"

namespace scooter::drivers {
namespace {

using mock::ShmCameraOptions;
using mock::ShmFrameWriter;
using mock::ShmStereoCamera;

constexpr int kWidth = 64;
constexpr int kHeight = 48;

int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// The child: one writer process publishing `count` frames, 2 ms apart.
pid_t spawn_writer(const std::string& name, int count) {
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  int status = 0;
  try {
    ShmFrameWriter writer(name, {kWidth, kHeight, 4});
    cv::Mat left(kHeight, kWidth, CV_8UC1), right(kHeight, kWidth, CV_8UC1);
    for (int i = 0; i < count; ++i) {
      const uint64_t k = writer.published();
      testing::fill_pattern(left, k, 0);
      testing::fill_pattern(right, k, 1);
      writer.publish(left, right, static_cast<int64_t>(k * 1000 + 7));
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  } catch (...) {
    status = 1;
  }
  ::_exit(status);
}

struct Received {
  uint64_t frames = 0;
  uint64_t broken = 0;
  uint64_t first = 0;
  uint64_t last = 0;
  bool backwards = false;
};

// Services and reads the camera until the frame with sequence `until` or a timeout.
Received receive(ShmStereoCamera& camera, uint64_t until) {
  Received r;
  StereoFrame frame;
  const int64_t deadline = monotonic_ns() + 30'000'000'000;
  while (monotonic_ns() < deadline) {
    camera.service(monotonic_ns());
    if (camera.latest(frame)) {
      if (r.frames == 0) r.first = frame.sequence;
      if (r.frames > 0 && frame.sequence <= r.last) r.backwards = true;
      r.last = frame.sequence;
      ++r.frames;
      if (!testing::frame_is_whole(frame, frame.sequence)) ++r.broken;
      if (frame.sequence >= until) break;
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  }
  return r;
}

bool exited_cleanly(pid_t pid) {
  int status = -1;
  return ::waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

TEST(ShmRingProcesses, FramesCrossProcessesAndSurviveAWriterRestart) {
  const std::string name = testing::unique_ring_name("procs");
  ShmFrameWriter::remove(name);
  ShmCameraOptions options;
  options.name = name;
  options.width = kWidth;
  options.height = kHeight;
  options.slots = 4;
  options.reopen_backoff_min_ns = 5'000'000;
  options.reopen_backoff_max_ns = 50'000'000;
  ShmStereoCamera camera(options);
  std::string error;
  ASSERT_TRUE(camera.start(&error)) << error;  // before any writer: waits for it

  const pid_t first = spawn_writer(name, 100);
  ASSERT_GT(first, 0);
  const Received a = receive(camera, 99);
  ASSERT_TRUE(exited_cleanly(first));
  EXPECT_GT(a.frames, 10U);
  EXPECT_EQ(a.last, 99U);
  EXPECT_EQ(a.broken, 0U);
  EXPECT_FALSE(a.backwards);
  EXPECT_EQ(camera.stats().frames + camera.stats().dropped + camera.torn_slots(),
            a.last - a.first + 1);

  const pid_t second = spawn_writer(name, 50);  // re-attaches: sequence goes on from 100
  ASSERT_GT(second, 0);
  const Received b = receive(camera, 149);
  ASSERT_TRUE(exited_cleanly(second));
  EXPECT_GT(b.frames, 5U);
  EXPECT_GE(b.first, 100U);
  EXPECT_EQ(b.last, 149U);
  EXPECT_EQ(b.broken, 0U);
  EXPECT_FALSE(b.backwards);
  EXPECT_EQ(camera.stats().reopens, 1U);
  ShmFrameWriter::remove(name);
}

}  // namespace
}  // namespace scooter::drivers
