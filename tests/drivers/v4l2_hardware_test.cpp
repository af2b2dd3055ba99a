// The V4L2 driver on real cameras, where there are some: SCOOTER_V4L2_DEVICES=LEFT,RIGHT
// (or one side-by-side device with SCOOTER_V4L2_SIDE_BY_SIDE=1), else /dev/video0 split side
// by side. Streams for up to 3 s and checks pairs arrive. Exits 77 (skipped) without a camera.
#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "drivers/stereo_camera_factory.hpp"

namespace {

constexpr int kSkip = 77;

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec * 1'000'000'000LL + ts.tv_nsec;
}

}  // namespace

int main() {
  using namespace scooter::drivers;
  const char* env = std::getenv("SCOOTER_V4L2_DEVICES");       // NOLINT(concurrency-mt-unsafe)
  const char* sbs = std::getenv("SCOOTER_V4L2_SIDE_BY_SIDE");  // NOLINT(concurrency-mt-unsafe)
  CameraOptions options;
  std::string uri = "v4l2";
  if (env != nullptr && *env != '\0') {
    uri = std::string("v4l2:") + env;
    options.side_by_side = sbs != nullptr && std::string(sbs) == "1";
  } else if (access("/dev/video0", F_OK) == 0) {
    options.devices = {"/dev/video0"};
    options.side_by_side = true;
    options.width = 320;
    options.height = 240;
  } else {
    std::printf("skipped: no V4L2 camera (/dev/video0 absent, SCOOTER_V4L2_DEVICES unset)\n");
    return kSkip;
  }
  const char* format = std::getenv("SCOOTER_V4L2_FORMAT");  // NOLINT(concurrency-mt-unsafe)
  if (format != nullptr && !parse_camera_pixel_format(format, &options.format)) {
    std::printf("SCOOTER_V4L2_FORMAT=%s: expected GREY, YUYV or MJPG\n", format);
    return 1;
  }
  auto camera = open_stereo_camera(uri, options);
  std::string error;
  if (!camera->start(&error)) {
    std::printf("FAILED to start %s: %s\n", uri.c_str(), error.c_str());
    return 1;
  }
  StereoFrame frame;
  int pairs = 0;
  const int64_t begin = monotonic_ns();
  while (monotonic_ns() - begin < 3'000'000'000LL && pairs < 20) {
    camera->service(monotonic_ns());
    if (camera->latest(frame)) ++pairs;
    usleep(10'000);
  }
  const CameraStats stats = camera->stats();
  std::printf(
      "%d pairs of %dx%d in %.2f s; dropped %llu, pairing failures %llu, buffer errors "
      "%llu, stalls %llu\n",
      pairs, camera->width(), camera->height(), static_cast<double>(monotonic_ns() - begin) * 1e-9,
      static_cast<unsigned long long>(stats.dropped),
      static_cast<unsigned long long>(stats.pairing_failures),
      static_cast<unsigned long long>(stats.buffer_errors),
      static_cast<unsigned long long>(stats.stalls));
  camera->stop();
  return pairs > 0 ? 0 : 1;
}
