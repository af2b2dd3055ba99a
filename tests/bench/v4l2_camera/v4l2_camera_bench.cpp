// Benchmark of the V4L2 camera's per-cycle work through the fake device at 640x480: what
// service() + latest() cost for GREY, YUYV and MJPG, each with a ratio against a peer measured
// in the same run (memcpy of the same pixels; a naive per-pixel Y loop; imdecode into a fresh
// Mat). The fake's frame production is outside the timed region.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "drivers/v4l2/v4l2_stereo_camera.hpp"
#include "tests/drivers/v4l2_fake_device.hpp"

namespace {

using namespace scooter::drivers;
using namespace scooter::drivers::v4l2;
using namespace scooter::drivers::v4l2::fake;
using Clock = std::chrono::steady_clock;

constexpr uint32_t kWidth = 640;
constexpr uint32_t kHeight = 480;
constexpr int64_t kMs = 1'000'000;

// Median over repetitions of the time of `timed`, with `untimed` run before each.
double median_us(int repetitions, const std::function<void()>& untimed,
                 const std::function<void()>& timed) {
  std::vector<double> times;
  for (int i = 0; i < repetitions; ++i) {
    untimed();
    const auto begin = Clock::now();
    timed();
    times.push_back(std::chrono::duration<double, std::micro>(Clock::now() - begin).count());
  }
  std::nth_element(times.begin(), times.begin() + repetitions / 2, times.end());
  return times[static_cast<size_t>(repetitions / 2)];
}

struct CameraRun {
  FakeV4l2Device left{{FakeFormat{V4L2_PIX_FMT_GREY, {{kWidth, kHeight}}, {30}},
                       FakeFormat{V4L2_PIX_FMT_YUYV, {{kWidth, kHeight}}, {30}},
                       FakeFormat{V4L2_PIX_FMT_MJPEG, {{kWidth, kHeight}}, {30}}}};
  FakeV4l2Device right{left.formats};
  FakeV4l2System sys;
  std::unique_ptr<V4l2StereoCamera> camera;
  StereoFrame frame;
  int64_t t = 0;

  explicit CameraRun(CameraPixelFormat format) {
    sys.add_device("/dev/video0", &left);
    sys.add_device("/dev/video1", &right);
    CameraOptions options;
    options.devices = {"/dev/video0", "/dev/video1"};
    options.width = kWidth;
    options.height = kHeight;
    options.fps = 30;
    options.format = format;
    camera = std::make_unique<V4l2StereoCamera>(options, sys);
    std::string error;
    if (!camera->start(&error)) {
      std::fprintf(stderr, "%s\n", error.c_str());
      std::exit(1);
    }
  }
  void produce() {
    t += 33 * kMs;
    left.produce(t);
    right.produce(t);
  }
  void cycle() {
    camera->service(t);
    if (!camera->latest(frame)) std::exit(2);
  }
};

double camera_cycle_us(CameraPixelFormat format, int repetitions) {
  CameraRun run(format);
  return median_us(
      repetitions, [&] { run.produce(); }, [&] { run.cycle(); });
}

}  // namespace

int main() {
  constexpr int kRepetitions = 200;
  const size_t pixels = size_t{kWidth} * kHeight;

  // GREY against two memcpy of the same pixels.
  std::vector<uint8_t> src(2 * pixels, 7), dst_left(pixels), dst_right(pixels);
  const double memcpy_us = median_us(
      kRepetitions, [] {},
      [&] {
        std::memcpy(dst_left.data(), src.data(), pixels);
        std::memcpy(dst_right.data(), src.data() + pixels, pixels);
      });
  const double grey_us = camera_cycle_us(CameraPixelFormat::kGrey, kRepetitions);

  // YUYV against a naive per-pixel Y extraction of both images.
  std::vector<uint8_t> yuyv(4 * pixels, 9);
  volatile uint8_t sink = 0;
  const double naive_us = median_us(
      kRepetitions, [] {},
      [&] {
        for (size_t i = 0; i < pixels; ++i) dst_left[i] = yuyv[2 * i];
        for (size_t i = 0; i < pixels; ++i) dst_right[i] = yuyv[2 * pixels + 2 * i];
        sink = static_cast<uint8_t>(sink + dst_left[pixels / 2] + dst_right[pixels / 3]);
      });
  const double yuyv_us = camera_cycle_us(CameraPixelFormat::kYuyv, kRepetitions);

  // MJPG against imdecode of the same image (the fake's pattern) into fresh images.
  cv::Mat pattern(kHeight, kWidth, CV_8UC1);
  for (uint32_t y = 0; y < kHeight; ++y) {
    for (uint32_t x = 0; x < kWidth; ++x) {
      pattern.at<uint8_t>(static_cast<int>(y), static_cast<int>(x)) =
          smooth_pattern(x, y, 0, kWidth, kHeight);
    }
  }
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", pattern, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
  const double imdecode_us = median_us(
      kRepetitions / 4, [] {},
      [&] {
        cv::Mat a = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
        cv::Mat b = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
        sink = static_cast<uint8_t>(sink + a.data[0] + b.data[0]);
      });
  const double mjpg_us = camera_cycle_us(CameraPixelFormat::kMjpg, kRepetitions / 4);

  std::printf("V4L2 camera cycle (service + latest, two %ux%u cameras), median of runs:\n", kWidth,
              kHeight);
  std::printf("  GREY  %8.1f us   peer memcpy of the pixels       %8.1f us   ratio %.2f\n", grey_us,
              memcpy_us, grey_us / memcpy_us);
  std::printf("  YUYV  %8.1f us   peer naive per-pixel Y loop     %8.1f us   ratio %.2f\n", yuyv_us,
              naive_us, yuyv_us / naive_us);
  std::printf("  MJPG  %8.1f us   peer imdecode into fresh Mats   %8.1f us   ratio %.2f\n", mjpg_us,
              imdecode_us, mjpg_us / imdecode_us);
  return 0;
}
