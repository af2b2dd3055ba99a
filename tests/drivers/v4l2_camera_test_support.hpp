// Shared set-up for the V4L2 driver tests: two fake cameras (and a side-by-side one)
// behind a fake system, options that fit them, and checks of the delivered images.
#pragma once

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <opencv2/core.hpp>

#include "drivers/v4l2/v4l2_stereo_camera.hpp"
#include "tests/drivers/v4l2_fake_device.hpp"

namespace scooter::drivers::v4l2::fake {

inline constexpr uint32_t kWidth = 64;
inline constexpr uint32_t kHeight = 48;
inline constexpr int64_t kMs = 1'000'000;

inline std::vector<FakeFormat> camera_formats(uint32_t width = kWidth) {
  return {FakeFormat{V4L2_PIX_FMT_GREY, {{width, kHeight}, {width / 2, kHeight / 2}}, {30, 20, 15}},
          FakeFormat{V4L2_PIX_FMT_YUYV, {{width, kHeight}}, {30, 20}},
          FakeFormat{V4L2_PIX_FMT_MJPEG, {{width, kHeight}}, {30, 20}}};
}

// Pixels of image that differ from the exact pattern of frame sequence, shifted by x_offset.
inline int pattern_mismatches(const cv::Mat& image, uint32_t sequence, uint32_t x_offset = 0) {
  int mismatches = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const uint8_t expected =
          exact_pattern(static_cast<uint32_t>(x) + x_offset, static_cast<uint32_t>(y), sequence);
      if (image.at<uint8_t>(y, x) != expected) ++mismatches;
    }
  }
  return mismatches;
}

// Mean absolute difference from the smooth (MJPG) pattern of a full_width-wide frame.
inline double smooth_pattern_error(const cv::Mat& image, uint32_t sequence, uint32_t full_width,
                                   uint32_t x_offset = 0) {
  double sum = 0.0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const int expected = smooth_pattern(static_cast<uint32_t>(x) + x_offset,
                                          static_cast<uint32_t>(y), sequence, full_width, kHeight);
      sum += std::abs(image.at<uint8_t>(y, x) - expected);
    }
  }
  return sum / (image.rows * image.cols);
}

class StereoFixture : public ::testing::Test {
 protected:
  StereoFixture() {
    sys.add_device("/dev/video0", &left);
    sys.add_device("/dev/video2", &right);
    sys.add_device("/dev/video4", &wide);
    options.devices = {"/dev/video0", "/dev/video2"};
    options.width = static_cast<int>(kWidth);
    options.height = static_cast<int>(kHeight);
    options.fps = 20.0;
    options.buffers = 4;
    options.pair_tolerance_ms = 5.0;
    options.stall_timeout_ms = 500.0;
    options.reopen_backoff_ms = 100.0;
    options.reopen_backoff_max_ms = 400.0;
  }

  void TearDown() override {
    camera.reset();
    // Whatever happened, the driver let go of everything and never made a blocking call.
    EXPECT_EQ(sys.open_fds(), 0u);
    EXPECT_EQ(sys.mappings(), 0u);
    EXPECT_EQ(sys.blocking_calls(), 0);
  }

  V4l2StereoCamera& make() {
    camera = std::make_unique<V4l2StereoCamera>(options, sys);
    return *camera;
  }
  V4l2StereoCamera& start() {
    make();
    std::string error;
    EXPECT_TRUE(camera->start(&error)) << error;
    return *camera;
  }
  std::string start_error() {
    make();
    std::string error;
    EXPECT_FALSE(camera->start(&error));
    EXPECT_EQ(error, camera->last_error());
    return error;
  }
  void use_side_by_side() {
    options.side_by_side = true;
    options.devices = {"/dev/video4"};
  }
  // Both cameras capture; the right one offset_ns later.
  void produce_pair(int64_t t_ns, int64_t offset_ns = 0) {
    left.produce(t_ns);
    right.produce(t_ns + offset_ns);
  }

  FakeV4l2Device left{camera_formats(), "Left Camera", "usb-0000:00:14.0-1"};
  FakeV4l2Device right{camera_formats(), "Right Camera", "usb-0000:00:14.0-2"};
  FakeV4l2Device wide{camera_formats(2 * kWidth), "Stereo Camera", "usb-0000:00:14.0-3"};
  FakeV4l2System sys;
  CameraOptions options;
  std::unique_ptr<V4l2StereoCamera> camera;
  StereoFrame frame;
};

}  // namespace scooter::drivers::v4l2::fake
