// Benchmark: the loop's side of recording. One cycle reads 20 CAN frames, writes 3 and takes
// a 640x480 stereo pair, through the recorder's decorators and directly (the peer, measured in
// the same run); thread CPU time per cycle, p50 and p99, and their ratio. Then the writer's
// CPU time per pair (two PNGs at record.png_compression 1, the index line, the CAN lines).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <vector>

#include "drivers/recorder.hpp"
#include "tests/bench/bench_timing.hpp"
#include "tests/drivers/record_fakes.hpp"

namespace drv = scooter::drivers;

namespace {

struct Loop {
  drv::CanBus& bus;
  drv::StereoCamera& camera;
  drv::test::FakeBus& fake_bus;
  drv::test::FakeCamera& fake_camera;
  drv::StereoFrame frame;
  std::array<drv::CanFrame, 64> rx{};

  double cycle(int i) {
    const int64_t now = static_cast<int64_t>(i) * 50'000'000;
    for (int k = 0; k < 20; ++k) fake_bus.arrive(drv::test::frame(0x110 + (k & 1), now, 1));
    fake_camera.capture(now, static_cast<uint64_t>(i % 7));  // outside the camera's latest()
    const double t0 = scooter::bench::thread_cpu_us();
    bus.service(now);
    (void)bus.read(rx);
    for (int k = 0; k < 3; ++k) (void)bus.write(drv::test::frame(0x210 + k, now, 2));
    (void)camera.latest(frame);
    return scooter::bench::thread_cpu_us() - t0;
  }
};

}  // namespace

int main() {
  constexpr int kCycles = 400;
  drv::test::FakeBus plain_bus, rec_bus;
  drv::test::FakeCamera plain_cam(640, 480), rec_cam(640, 480);
  const std::string dir = drv::test::fresh_dir("bench");
  drv::RecorderOptions options;
  options.directory = dir;
  drv::Recorder recorder(options);
  drv::CanBus& bus = recorder.record(rec_bus);
  drv::StereoCamera& camera = recorder.record(rec_cam);
  recorder.start();
  Loop plain{plain_bus, plain_cam, plain_bus, plain_cam, {}, {}};
  Loop recorded{bus, camera, rec_bus, rec_cam, {}, {}};
  for (Loop* l : {&plain, &recorded}) {
    l->frame.left.create(480, 640, CV_8UC1);
    l->frame.right.create(480, 640, CV_8UC1);
  }
  std::vector<double> a, b;
  for (int i = 0; i < kCycles; ++i) {
    a.push_back(plain.cycle(i));
    while (!recorder.has_room(64)) std::this_thread::sleep_for(std::chrono::microseconds(200));
    b.push_back(recorded.cycle(i));
  }
  while (!recorder.idle()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  // The writer's CPU time: the process's minus this thread's.
  timespec proc{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &proc);
  const double process_us =
      static_cast<double>(proc.tv_sec) * 1e6 + static_cast<double>(proc.tv_nsec) * 1e-3;
  const double writer_us = process_us - scooter::bench::thread_cpu_us();
  const drv::RecordingCounts c = recorder.finish();
  std::printf("loop cycle (20 CAN frames in, 3 out, one 640x480 pair), %d cycles, thread CPU:\n",
              kCycles);
  std::printf("  direct      p50 %8.1f us  p99 %8.1f us\n", scooter::bench::percentile(a, 0.5),
              scooter::bench::percentile(a, 0.99));
  std::printf("  recorded    p50 %8.1f us  p99 %8.1f us\n", scooter::bench::percentile(b, 0.5),
              scooter::bench::percentile(b, 0.99));
  std::printf("  ratio recorded/direct: p50 %.2f, p99 %.2f\n",
              scooter::bench::percentile(b, 0.5) / scooter::bench::percentile(a, 0.5),
              scooter::bench::percentile(b, 0.99) / scooter::bench::percentile(a, 0.99));
  std::printf("writer: %llu pairs, %llu CAN frames, dropped %llu + %llu, %.2f ms CPU per pair\n",
              static_cast<unsigned long long>(c.frames_written),
              static_cast<unsigned long long>(c.can_rx + c.can_tx),
              static_cast<unsigned long long>(c.can_dropped),
              static_cast<unsigned long long>(c.frames_dropped),
              writer_us / 1000.0 / static_cast<double>(std::max<uint64_t>(1, c.frames_written)));
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return 0;
}
